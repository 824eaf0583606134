//! The planar robot's stack and in-process runs, shared by the planar stack tests.

use control::HopperConfig;
use control::planar::controller::{EnergyTarget, PlanarController};
use launcher::StackSpec;
use plant_sim::closed_loop::{RunResult, run_apex_schedule};
use plant_sim::realism::Realism;
use std::path::PathBuf;

const HOPPERD_2D: &str = include_str!("../../../config/hopperd-2d.toml");
const MODEL_2D: &str = include_str!("../../../config/hopper-2d.toml");
const CAN_2D: &str = include_str!("../../../config/can-2d.toml");

/// config/hopperd-2d.toml and the files it names in a directory of this test's own, with the
/// simulated drive watchdog at 0.5 s instead of 50 ms (lock-step stands still while hopperd is
/// silent, but the watchdog runs on the wall clock, and a shared VM stalls processes for 50 ms
/// at times: tests/tests/lockstep.rs does the same for 1D). Nothing else changes.
pub fn tolerant_2d_config() -> PathBuf {
    let dir = std::env::temp_dir().join(format!("stack-2d-{}-config", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let can = launcher::config::relaxed_can(CAN_2D, 0.5).unwrap();
    std::fs::write(dir.join("hopperd-2d.toml"), HOPPERD_2D).unwrap();
    std::fs::write(dir.join("hopper-2d.toml"), MODEL_2D).unwrap();
    std::fs::write(dir.join("can-2d.toml"), can).unwrap();
    dir.join("hopperd-2d.toml")
}

/// `hopper study 2d --corrected` in process over the first `n` hops of the study schedule.
pub fn in_process(cfg: &HopperConfig, n: usize) -> RunResult {
    in_process_on(cfg, n, Realism::IDEAL)
}

/// `hopper study 2d --corrected --realism` on `realism`'s robot (its touchdown and lift-off
/// detected as hopperd does on a realistic profile, no observer: hopperd-2d.toml has none).
pub fn in_process_on(cfg: &HopperConfig, n: usize, realism: Realism) -> RunResult {
    let (initial_apex_m, apex_m) = super::study_schedule();
    let (params, flight) = (cfg.planar_params().unwrap(), cfg.planar.unwrap().flight);
    let controller = PlanarController::new(
        &params,
        cfg.limits,
        &cfg.efl,
        flight,
        EnergyTarget::Corrected,
    )
    .unwrap();
    let settings = super::study_settings(cfg, initial_apex_m, realism, None);
    run_apex_schedule(cfg, &controller, &apex_m[..n], &settings).unwrap()
}

/// The planar model and the stack of `hopper study 2d`'s run (its schedule, seed and start) on
/// the realism profile `realism`, on the bus `name`.
pub fn study_2d_stack(name: &str, realism: &str) -> (HopperConfig, StackSpec) {
    let cfg = control::config::parse_config(MODEL_2D, "config/hopper-2d.toml").unwrap();
    let mut spec = StackSpec::new(&super::bus(name));
    spec.config = Some(tolerant_2d_config());
    spec.schedule = Some(super::study_schedule_file(name));
    spec.seed = Some(cfg.sim.seed);
    spec.start_apex_m = Some(super::study_schedule().0);
    spec.realism = Some(realism.into());
    (cfg, spec)
}
