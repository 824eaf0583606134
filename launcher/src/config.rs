//! A daemon config that rides out the stalls of a loaded (virtual) machine, for tests and runs
//! where a few ms without CPU must not end the run.
//!
//! hopperd's defaults are right for the robot: an encoder silent for 5 cycles is a fault, and a
//! drive that hears no command for 50 ms stops (config/can.toml `timing.watchdog_s`; hopper-sim
//! emulates that, in lock-step too, on the wall clock). A shared VM stalls a process for tens of
//! ms now and then (proc-rt/README-rt.md), which those checks rightly call faults. The relaxed
//! config is the embedded one with both limits raised (and the drives' heartbeat limit with the
//! encoders'), `rt.core` on a CPU this machine has (hopperd refuses one it has not: a 1-CPU VM
//! has no core 1); everything else is unchanged.

use std::path::{Path, PathBuf};

const HOPPERD_TOML: &str = stack_config::DEFAULT_HOPPERD_TOML;
const CAN_TOML: &str = include_str!("../../config/can.toml");
const CAN_2D_TOML: &str = include_str!("../../config/can-2d.toml");
const MODEL_TOML: &str = include_str!("../../config/hopper-c.toml");

/// The model file the relaxed config names, as text.
#[derive(Debug, Clone, Copy)]
pub struct ModelText<'a> {
    pub toml: &'a str,
    /// A planar model (config/hopper-2d.toml): the CAN layout gets the leg-angle axis and the
    /// boom encoder (config/can-2d.toml).
    pub planar: bool,
}

/// Writes `hopperd.toml`, `can.toml` and `hopper-c.toml` into `dir`: the embedded configs with
/// `safety.stale_encoder_cycles = stale_cycles` and `timing.watchdog_s = watchdog_s`. Returns
/// the hopperd.toml to pass as `StackSpec::config` (the launcher gives hopper-sim the same CAN
/// and model files).
pub fn write_relaxed_config(
    dir: &Path,
    stale_cycles: u32,
    watchdog_s: f64,
) -> std::io::Result<PathBuf> {
    let model = ModelText {
        toml: MODEL_TOML,
        planar: false,
    };
    write_relaxed_config_with_model(dir, stale_cycles, watchdog_s, model)
}

/// As [`write_relaxed_config`], with `model` as the model file (written as `hopper-c.toml`, the
/// name the embedded hopperd.toml gives) and, for a planar model, config/can-2d.toml's layout.
pub fn write_relaxed_config_with_model(
    dir: &Path,
    stale_cycles: u32,
    watchdog_s: f64,
    model: ModelText<'_>,
) -> std::io::Result<PathBuf> {
    let stale = format!("stale_encoder_cycles = {stale_cycles} ");
    // The drives' heartbeats (every 10 ms) may be as late as the estimates, plus one period.
    let beats = format!(
        "stale_heartbeat_periods = {} ",
        heartbeat_periods_for(stale_cycles)
    );
    // The loop's core must be one this machine has (hopperd refuses another): the robot's 1, or
    // on a smaller machine (a 1-CPU VM) its last.
    let core = format!("core = {} ", rt_core_here(1));
    let daemon = HOPPERD_TOML
        .replace("stale_encoder_cycles = 5 ", &stale)
        .replace("stale_heartbeat_periods = 3 ", &beats)
        .replace("core = 1 ", &core);
    if !(daemon.contains(&stale) && daemon.contains(&beats) && daemon.contains(&core)) {
        return Err(std::io::Error::other(
            "config/hopperd.toml no longer has the lines write_relaxed_config changes",
        ));
    }
    let can = relaxed_can(
        if model.planar { CAN_2D_TOML } else { CAN_TOML },
        watchdog_s,
    )?;
    std::fs::create_dir_all(dir)?;
    std::fs::write(dir.join("hopperd.toml"), daemon)?;
    std::fs::write(dir.join("can.toml"), can)?;
    std::fs::write(dir.join("hopper-c.toml"), model.toml)?;
    Ok(dir.join("hopperd.toml"))
}

/// `wanted` if this process may run on that CPU, else the highest one it may (a machine with
/// fewer cores than the robot), or `wanted` when the affinity mask cannot be read.
pub fn rt_core_here(wanted: usize) -> usize {
    match proc_rt::rt::setup::allowed_cores() {
        Some(cores) if !cores.contains(&wanted) => cores.into_iter().max().unwrap_or(wanted),
        _ => wanted,
    }
}

/// The heartbeat limit (in heartbeat periods of config/can.toml, 10 ms) that lets a heartbeat be
/// as late as `stale_cycles` cycles (1 ms) of silent estimates, plus one period; at least the
/// robot's 3.
pub fn heartbeat_periods_for(stale_cycles: u32) -> u32 {
    (stale_cycles.div_ceil(10) + 1).max(3)
}

/// A CAN layout's text (config/can.toml or config/can-2d.toml) with the drives' watchdog at
/// `watchdog_s` instead of the robot's 50 ms; an error if the line is no longer there.
pub fn relaxed_can(can_toml: &str, watchdog_s: f64) -> std::io::Result<String> {
    let watchdog = format!("watchdog_s = {watchdog_s} ");
    let can = can_toml.replace("watchdog_s = 0.05 ", &watchdog);
    if can.contains(&watchdog) {
        Ok(can)
    } else {
        Err(std::io::Error::other(
            "the CAN layout no longer has the `watchdog_s = 0.05 ` line relaxed_can changes",
        ))
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use stack_config::DaemonConfig;

    #[test]
    fn the_relaxed_config_loads_with_the_two_limits_raised() {
        let dir = std::env::temp_dir().join(format!("launcher-relaxed-{}", std::process::id()));
        let path = write_relaxed_config(&dir, 200, 0.5).unwrap();
        let d = DaemonConfig::load(&path).unwrap();
        assert_eq!(d.safety.stale_encoder_cycles, 200);
        assert_eq!(d.safety.stale_heartbeat_periods, 21);
        assert_eq!(heartbeat_periods_for(5), 3);
        let can = can_driver_layout(&d.resolve(&path, &d.files.can_config));
        assert!(can.contains("watchdog_s = 0.5 "), "{can}");
        let model = d.resolve(&path, &d.files.model_config);
        assert!(model.is_file());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_planar_model_gets_the_planar_can_layout() {
        let dir = std::env::temp_dir().join(format!("launcher-relaxed-2d-{}", std::process::id()));
        let model = ModelText {
            toml: include_str!("../../config/hopper-2d.toml"),
            planar: true,
        };
        let path = write_relaxed_config_with_model(&dir, 5, 0.5, model).unwrap();
        let d = DaemonConfig::load(&path).unwrap();
        let can = can_driver_layout(&d.resolve(&path, &d.files.can_config));
        // (config/can.toml has [leg_angle] commented out: a section line must start with it.)
        let section = |name: &str| can.lines().any(|l| l.starts_with(name));
        assert!(section("[leg_angle]") && section("[boom_encoder]"), "{can}");
        assert!(can.contains("watchdog_s = 0.5 "), "{can}");
        let text = std::fs::read_to_string(d.resolve(&path, &d.files.model_config)).unwrap();
        let m = control::config::parse_config(&text, "relaxed model").unwrap();
        assert!(m.planar.is_some());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    fn can_driver_layout(p: &Path) -> String {
        std::fs::read_to_string(p).unwrap()
    }
}
