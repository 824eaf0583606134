//! hopperd's command line (COMMON.md's contract) and the apex schedule file of `--schedule`.

use clap::Parser;
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// hopperd: the hopper's real-time control daemon.
///
/// Exit codes: 0 after SIGINT/SIGTERM (zero current sent, drives idle), 2 for bad input
/// (arguments, config files, missing real-time rights without --allow-non-rt), 1 for a failure
/// while running (the bus, the clock, iceoryx2).
#[derive(Debug, Clone, Parser)]
#[command(name = "hopperd", version)]
pub struct Options {
    /// Daemon config (TOML like config/hopperd.toml; its [files] are relative to it).
    /// Default: the embedded config/hopperd.toml with its embedded model and CAN configs.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// CAN bus: `shm:<name>`, `vcan0`, `can0` (default: bus.spec of the daemon config).
    #[arg(long, value_name = "SPEC")]
    pub bus: Option<String>,
    /// Controller law in stance: ff, efl or ffefl (default: controller.kind of the config).
    #[arg(long, value_name = "KIND")]
    pub controller: Option<String>,
    /// The state observer between the drives' estimates and the controller: on or off
    /// (default: observer.enabled of the config; off for the paper's idealised robot, whose
    /// readings are its state).
    #[arg(long, value_name = "on|off")]
    pub observer: Option<String>,
    /// How the FF plans a stance: one-shot (at touchdown), receding (hopper-planner solves it
    /// again during the stance from the samples hopperd marks), or auto (receding for the FF
    /// alone) (default: controller.ff_horizon of the config).
    #[arg(long, value_name = "auto|one-shot|receding")]
    pub ff_horizon: Option<String>,
    /// The EFL's order, 4 (the paper's) or 5 (with the drives' current loop, docs/model.md §5)
    /// (default: controller.efl_order of the config; 4 for the paper's idealised robot, whose
    /// drives have no current loop).
    #[arg(long, value_name = "4|5")]
    pub efl_order: Option<String>,
    /// Lock-step with `hopper-sim --lockstep`: after each torque command wait for one fresh
    /// estimate of every node; time is cycle × period; the touchdown cycle waits for its plan.
    #[arg(long)]
    pub lockstep: bool,
    /// Apex schedule (TOML like config/study-apex.toml: `apex_m = [...]`): stance n aims at
    /// entry n − 1, as the in-process study; the last entry is held after the list.
    #[arg(long, value_name = "FILE")]
    pub schedule: Option<PathBuf>,
    /// Arm as soon as every node has been heard (simulation runs and tests).
    #[arg(long)]
    pub arm: bool,
    /// Armed while standing still on the foot, begin a launch stance after 0.2 s, planned by
    /// hopper-planner from the resting state (a start from standstill); without it an armed
    /// robot on the ground stays armed until its leg extends.
    #[arg(long)]
    pub launch_from_rest: bool,
    /// Run the loop without SCHED_FIFO / mlockall / pinning when the rights are missing
    /// (a warning names them) instead of refusing to start.
    #[arg(long)]
    pub allow_non_rt: bool,
    /// On exit, print one JSON line of the run's figures on stdout.
    #[arg(long)]
    pub stats_json: bool,
    /// Lock-step: wall-clock time to wait for the nodes' estimates after a command (seconds);
    /// the plan of a touchdown cycle is awaited at most this or 0.8 × the CAN layout's
    /// timing.watchdog_s, whichever is shorter (the simulated drive trips after watchdog_s).
    #[arg(long, value_name = "S", default_value_t = 1.0)]
    pub lockstep_timeout_s: f64,
    /// Stop after this many cycles (tests, benchmarks); default: run until SIGINT/SIGTERM.
    #[arg(long, value_name = "N")]
    pub max_cycles: Option<u64>,
}

/// The apex schedule file: `apex_m` is required; `initial_apex_m` (the simulator's start apex,
/// `hopper-sim --start-apex-m`) is allowed and not used by hopperd. Other keys are refused.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScheduleFile {
    pub apex_m: Vec<f64>,
    #[serde(default)]
    pub initial_apex_m: Option<f64>,
}

/// Reads and checks a schedule: at least one entry, every entry finite and > 0.
pub fn load_schedule(path: &Path) -> Result<Vec<f64>, String> {
    let file = path.display();
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("--schedule {file}: cannot read: {e}"))?;
    parse_schedule(&text, &file.to_string())
}

pub fn parse_schedule(text: &str, origin: &str) -> Result<Vec<f64>, String> {
    let s: ScheduleFile =
        toml::from_str(text).map_err(|e| format!("{origin}: {}", e.to_string().trim_end()))?;
    if s.apex_m.is_empty() {
        return Err(format!("{origin}: apex_m: must list at least one apex"));
    }
    if let Some((i, h)) = s
        .apex_m
        .iter()
        .enumerate()
        .find(|(_, h)| !(h.is_finite() && **h > 0.0))
    {
        return Err(format!(
            "{origin}: apex_m[{i}]: must be finite and > 0, got {h}"
        ));
    }
    Ok(s.apex_m)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)
mod tests {
    use super::*;

    #[test]
    fn the_study_schedule_parses_and_bad_entries_are_named() {
        let study = include_str!("../../../config/study-apex.toml");
        let s = parse_schedule(study, "study").unwrap();
        assert_eq!(s.len(), 37);
        assert_eq!(s[0], 0.674);
        let e = parse_schedule("apex_m = [0.6, -1.0]", "f.toml").unwrap_err();
        assert!(e.starts_with("f.toml: apex_m[1]: "), "{e}");
        let e = parse_schedule("apex_m = []", "f.toml").unwrap_err();
        assert!(e.contains("apex_m"), "{e}");
        let e = parse_schedule("initial_apex_m = 0.6", "f.toml").unwrap_err();
        assert!(e.contains("apex_m"), "{e}");
    }
}
