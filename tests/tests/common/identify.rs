//! Online identification from a wrong friction, in process: shared by the identify stack tests.

use super::{HOPS, current_loop_for, study_schedule};
use control::controller::ControllerKind;
use control::identify::{Estimator, EstimatorParams};
use control::observer::ObserverParams;
use control::{HopperConfig, ModelParams};
use plant_sim::closed_loop::{
    IdentInputs, IdentifiedRun, Replan, run_apex_schedule_identifying_on,
};
use studies::closed_loop::{LoopSetup, ReplanChoice, loop_settings, observer_for};
use studies::schedule::Schedule;

/// The robustness grid's far corner, `hopper study identify`'s default start.
pub const WRONG_F1_N: f64 = 1.75;
pub const WRONG_B1_N_S_PER_M: f64 = 30.0;

pub fn wrong_belief() -> ModelParams {
    ModelParams {
        f1_n: WRONG_F1_N,
        b1_n_s_per_m: WRONG_B1_N_S_PER_M,
        ..HopperConfig::HOPPER_C.model
    }
}

/// The lead hopper-planner's estimator takes its modelled current with: the commands' timing
/// on the positions' clock (it regresses the positions as read, whatever the observer's
/// look-ahead).
pub fn planner_lead_s() -> f64 {
    planner::online_model::CURRENT_LEAD_S
}

/// A state directory of `test`'s own whose identified.toml holds the wrong belief (γ the
/// config's): the planner's starting belief.
pub fn state_dir_with_wrong_belief(test: &str) -> std::path::PathBuf {
    use control::identified::{FILE_NAME, FORMAT_VERSION, Identified};
    let dir = std::env::temp_dir().join(format!("{test}-{}-state", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let m = wrong_belief();
    let saved = Identified {
        format_version: FORMAT_VERSION,
        saved_unix_s: 0.0,
        gamma_n_per_a: m.gamma_n_per_a,
        b1_n_s_per_m: m.b1_n_s_per_m,
        f1_n: m.f1_n,
        k_n_per_m: Some(m.k_n_per_m),
        gamma_std_n_per_a: 0.0,
        b1_std_n_s_per_m: 0.0,
        f1_std_n: 0.0,
        k_std_n_per_m: Some(0.0),
        windows: 0,
    };
    std::fs::write(dir.join(FILE_NAME), saved.to_toml()).unwrap();
    dir
}

/// The in-process setup of the stack's run: Hopper C on `realism` with hopperd's observer, the
/// study schedule's first [`HOPS`] hops, from the wrong belief.
pub fn setup(kind: ControllerKind, realism: plant_sim::realism::Realism) -> (LoopSetup, Schedule) {
    let cfg = HopperConfig::HOPPER_C;
    let (initial_apex_m, apex_m) = study_schedule();
    let setup = LoopSetup {
        cfg,
        believed: wrong_belief(),
        kind,
        jounce_ff: false,
        seed: cfg.sim.seed,
        realism,
        observer: observer_for(
            &realism,
            cfg.sim.control_period_s,
            Some(studies::closed_loop::ObserverGains::SHIPPED),
        )
        .unwrap(),
        // The stack's planner plans once, at touchdown, on the ground raised by the foot sink
        // it learns without the apex trim (`--trim-apex off`: identify_stack.rs).
        replan: ReplanChoice::Always(Replan::Off),
        sink_weight: studies::closed_loop::sink_weight_for(&realism, true),
        apex_trim: None,
        current_loop: current_loop_for(&realism),
    };
    let schedule = Schedule {
        initial_apex_m,
        apex_m: apex_m[..HOPS].to_vec(),
    };
    (setup, schedule)
}

/// The identifying run on what hopper-planner reads on hopper/state (the observer's positions,
/// the current modelled from the commands, each reaching the loop `lead_s` into the period),
/// with the planner's estimator settings, from the wrong belief.
pub fn on_published_inputs(
    setup: &LoopSetup,
    schedule: &Schedule,
    kind: ControllerKind,
    lead_s: f64,
) -> IdentifiedRun {
    let cfg = setup.cfg;
    // Built as the study builds it (the current-loop measures hopperd.toml has by default).
    let controller = setup.controller(kind, &wrong_belief()).unwrap();
    let settings = loop_settings(setup, schedule).unwrap();
    let estimator = Estimator::new(
        &cfg.model,
        EstimatorParams::DEFAULT,
        settings.control_period_s,
    )
    .unwrap()
    .starting_at(&wrong_belief())
    .unwrap();
    let inputs = IdentInputs::Published {
        current_bandwidth_rad_per_s: ObserverParams::DEFAULT.current_bandwidth_rad_per_s,
        current_lead_s: lead_s,
        pll_bandwidth_rad_per_s: planner::online_model::PLL_BANDWIDTH_RAD_PER_S,
    };
    run_apex_schedule_identifying_on(
        &cfg,
        &controller,
        estimator,
        inputs,
        &schedule.apex_m,
        &settings,
    )
    .unwrap()
}
