//! The closed loop the apex and robustness studies run, as `plant_sim::closed_loop` builds it:
//! the numeric plant with the true parameters at its own fine step, the controller (believing its
//! own parameters) sampled every control period with zero-order hold, over an apex schedule on
//! seeded terrain; and the metrics of MODEL.md §5 (`RunResult::ae_pct`, `RunResult::sse`).
//!
//! The controller sees touchdown at the first sample in stance and plans from the state measured
//! there (full state estimation, as in the paper); the reference time starts at that sample.

use crate::CliError;
use crate::study::schedule::Schedule;
use crate::study_cmd::{ControllerName, ScheduleRunArgs};
use control::HopperConfig;
use control::ModelParams;
use control::controller::{Controller, ControllerKind};
use plant_sim::Terrain;
pub use plant_sim::closed_loop::RunResult;
use plant_sim::closed_loop::{LoopSettings, run_apex_schedule};

pub fn kind(name: ControllerName) -> ControllerKind {
    match name {
        ControllerName::Ff => ControllerKind::Ff,
        ControllerName::Efl => ControllerKind::Efl,
        ControllerName::Ffefl => ControllerKind::FfEfl,
    }
}

/// Everything one run needs.
#[derive(Debug, Clone, Copy)]
pub struct LoopSetup {
    /// The plant's (true) parameters, limits, EFL gains and control period.
    pub cfg: HopperConfig,
    /// The parameters the controller believes.
    pub believed: ModelParams,
    pub kind: ControllerKind,
    pub jounce_ff: bool,
    pub seed: u64,
}

impl LoopSetup {
    /// The setup and schedule a `study apex`/`study robustness` command asks for, controller
    /// believing the true parameters (the robustness grid then changes `believed`).
    pub fn from_args(
        args: &ScheduleRunArgs,
        cfg: HopperConfig,
    ) -> Result<(LoopSetup, Schedule), CliError> {
        let schedule = Schedule::load(
            args.schedule.as_deref(),
            cfg.model.l0_m,
            cfg.sim.terrain_amplitude_m,
        )?;
        let setup = LoopSetup {
            cfg,
            believed: cfg.model,
            kind: kind(args.controller),
            jounce_ff: args.efl_jounce_ff,
            seed: args.seed.unwrap_or(cfg.sim.seed),
        };
        Ok((setup, schedule))
    }
}

/// Runs the whole schedule and returns one record per apex. A run in which the hopper stops
/// hopping is not an error: its remaining hops count as reaching only ground + L0.
pub fn run(setup: &LoopSetup, schedule: &Schedule) -> Result<RunResult, CliError> {
    let cfg = &setup.cfg;
    let controller = Controller::new(
        setup.kind,
        &setup.believed,
        cfg.limits,
        &cfg.efl,
        setup.jounce_ff,
    )
    .map_err(|e| CliError::Input(format!("controller: {e}")))?;
    let terrain = Terrain::new(setup.seed, cfg.sim.terrain_amplitude_m)
        .map_err(|e| CliError::Input(format!("terrain: {e}")))?;
    let settings = LoopSettings {
        control_period_s: cfg.sim.control_period_s,
        start_apex_m: schedule.initial_apex_m,
        terrain,
    };
    run_apex_schedule(&cfg.model, &controller, &schedule.apex_m, &settings)
        .map_err(|e| CliError::Runtime(e.to_string()))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report
mod tests {
    use super::*;

    #[test]
    fn ff_with_true_parameters_tracks_a_short_schedule_closely() {
        let cfg = HopperConfig::HOPPER_C;
        let setup = LoopSetup {
            cfg,
            believed: cfg.model,
            kind: ControllerKind::Ff,
            jounce_ff: false,
            seed: 3,
        };
        let schedule = Schedule {
            initial_apex_m: 0.634,
            apex_m: vec![0.66, 0.70, 0.68],
        };
        let r = run(&setup, &schedule).unwrap();
        assert_eq!(r.hops.len(), 3);
        assert_eq!(r.stalled_at, None);
        for h in &r.hops {
            assert!(h.ground_m.abs() <= cfg.sim.terrain_amplitude_m);
            assert!((h.achieved_apex_m - h.desired_apex_m).abs() < 1e-3, "{h:?}");
        }
    }
}
