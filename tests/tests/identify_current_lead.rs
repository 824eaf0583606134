//! Why hopper-planner takes its modelled current `CURRENT_LEAD_S` back: in process, on
//! config/realism/robot.toml, FF from the wrong friction, the estimator reading what hopper/state
//! carries (the observer's positions, the current modelled from the commands) with and without
//! the lead, against the study's estimator (the drive's positions and actual current). Prints
//! the figures docs/realism.md quotes ("Online identification", on the stack).
#![allow(clippy::unwrap_used)]

use control::controller::ControllerKind;
use control::identify::{Estimate, Estimator, EstimatorParams};
use control::observer::ObserverParams;
use control::{HopperConfig, ModelParams};
use planner::online_model::CURRENT_LEAD_S;
use plant_sim::closed_loop::{IdentInputs, Replan, run_apex_schedule_identifying_on};
use studies::closed_loop::{LoopSetup, ReplanChoice, loop_settings, observer_for};
use studies::identify::{ae_from_pct, learn, truth};
use studies::schedule::{BUILT_IN, Schedule};

const HOPS: usize = 30;

/// The largest relative error of b1 and f1 in `e` against `truth`.
fn friction_error(e: &Estimate, truth: &ModelParams) -> f64 {
    let rel = |v: f64, t: f64| ((v - t) / t).abs();
    rel(e.b1_n_s_per_m, truth.b1_n_s_per_m).max(rel(e.f1_n, truth.f1_n))
}

#[test]
fn the_lead_makes_the_published_inputs_learn_like_the_drives() {
    let cfg = HopperConfig::HOPPER_C;
    let wrong = ModelParams {
        f1_n: 1.75,
        b1_n_s_per_m: 30.0,
        ..cfg.model
    };
    let profile =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/realism/robot.toml");
    let realism = plant_sim::realism::Profile::load(&profile)
        .unwrap()
        .nominal();
    let base = Schedule::parse(
        BUILT_IN,
        "study-apex",
        cfg.model.l0_m,
        cfg.sim.terrain_amplitude_m,
    )
    .unwrap();
    let schedule = Schedule {
        initial_apex_m: base.initial_apex_m,
        apex_m: base.apex_m[..HOPS].to_vec(),
    };
    let kind = ControllerKind::Ff;
    let setup = LoopSetup {
        cfg,
        believed: wrong,
        kind,
        jounce_ff: false,
        seed: cfg.sim.seed,
        realism,
        observer: observer_for(&realism, true),
        replan: ReplanChoice::Always(Replan::Off),
        sink_weight: studies::closed_loop::sink_weight_for(&realism, true),
        current_loop: control::current_loop::CurrentLoopUse {
            omega_c_rad_per_s: studies::closed_loop::believed_current_bandwidth_rad_per_s(&realism),
            ff: control::current_loop::DEFAULT_FF_CURRENT_LOOP,
            efl_order: control::current_loop::DEFAULT_EFL_ORDER,
        },
    };
    let truth = truth(&cfg.model, &realism);
    let study = learn(&setup, &schedule, kind, wrong).unwrap();
    let study_ae = ae_from_pct(&study.result, 11);
    let study_err = friction_error(&study.estimates[9], &truth);
    eprintln!(
        "study: AE hops 11-{HOPS} {study_ae:.3} %, f1/b1 error at hop 10 {:.1} %",
        100.0 * study_err
    );
    let controller = setup.controller(kind, &wrong).unwrap();
    let settings = loop_settings(&setup, &schedule).unwrap();
    let published = |lead_s: f64| {
        let params = EstimatorParams {
            position_age_s: lead_s,
            ..EstimatorParams::DEFAULT
        };
        let estimator = Estimator::new(&cfg.model, params, settings.control_period_s)
            .unwrap()
            .starting_at(&wrong)
            .unwrap();
        let inputs = IdentInputs::Published {
            current_bandwidth_rad_per_s: ObserverParams::DEFAULT.current_bandwidth_rad_per_s,
        };
        let r = run_apex_schedule_identifying_on(
            &cfg,
            &controller,
            estimator,
            inputs,
            &schedule.apex_m,
            &settings,
        )
        .unwrap();
        let (ae, err) = (
            ae_from_pct(&r.result, 11),
            friction_error(&r.estimates[9], &truth),
        );
        let e = &r.estimates[9];
        eprintln!(
            "hopper/state's inputs, lead {:.3} ms: AE hops 11-{HOPS} {ae:.3} %, at hop 10 b1 \
             {:.3} N·s/m, f1 {:.3} N (error {:.1} %)",
            lead_s * 1e3,
            e.b1_n_s_per_m,
            e.f1_n,
            100.0 * err
        );
        (ae, err)
    };
    let (lagged_ae, lagged_err) = published(0.0);
    let (led_ae, led_err) = published(CURRENT_LEAD_S);
    // With the lead the friction is found within the 10 % by hop 10 and the AE is the
    // study's or better; without it neither (measured: docs/realism.md).
    assert!(led_err < 0.1, "{led_err}");
    assert!(led_ae < study_ae + 0.1, "{led_ae} % against {study_ae} %");
    assert!(
        lagged_err > 0.1 && lagged_ae > study_ae + 0.1,
        "{lagged_err} {lagged_ae}"
    );
}
