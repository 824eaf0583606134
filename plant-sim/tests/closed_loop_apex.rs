//! Apex tracking in the closed loop: FF and FF+EFL with the true parameters hit reachable targets,
//! EFL tracks its reference, and wrong friction hurts FF more than FF+EFL.

#![allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)

use control::controller::{Controller, ControllerKind};
use control::{HopperConfig, ModelParams};
use plant_sim::Terrain;
use plant_sim::closed_loop::{
    LoopSettings, Replan, RunResult, run_apex_schedule, run_apex_schedule_traced,
};

const CFG: HopperConfig = HopperConfig::HOPPER_C;
/// Reachable hop to hop (from config/study-apex.toml's start): climbs, a hold and descents.
const SCHEDULE: [f64; 8] = [0.674, 0.714, 0.754, 0.784, 0.784, 0.739, 0.704, 0.674];
const START_APEX_M: f64 = 0.634;

fn settings(amplitude_m: f64) -> LoopSettings {
    LoopSettings {
        control_period_s: CFG.sim.control_period_s,
        start_apex_m: START_APEX_M,
        terrain: Terrain::new(7, amplitude_m).unwrap(),
        realism: plant_sim::realism::Realism::IDEAL,
        detection: plant_sim::closed_loop::Detection::PlantEvents,
        observer: None,
        replan: Replan::Off,
        sink_weight: None,
        apex_trim: None,
    }
}

fn controller(kind: ControllerKind, believed: &ModelParams, jounce_ff: bool) -> Controller {
    Controller::new(kind, believed, CFG.limits, &CFG.efl, jounce_ff).unwrap()
}

fn run(kind: ControllerKind, believed: &ModelParams, amplitude_m: f64) -> RunResult {
    let c = controller(kind, believed, false);
    run_apex_schedule(&CFG, &c, &SCHEDULE, &settings(amplitude_m)).unwrap()
}

fn max_miss_m(r: &RunResult) -> f64 {
    r.hops
        .iter()
        .map(|h| (h.achieved_apex_m - h.desired_apex_m).abs())
        .fold(0.0, f64::max)
}

#[test]
fn ff_with_true_parameters_hits_every_reachable_target_within_1_mm() {
    for amplitude_m in [0.0, 0.01] {
        let r = run(ControllerKind::Ff, &CFG.model, amplitude_m);
        assert_eq!(r.hops.len(), SCHEDULE.len());
        assert_eq!(r.stalled_at, None);
        for h in &r.hops {
            assert_eq!(h.reach, control::ff::Reach::Reached);
            let miss = h.achieved_apex_m - h.desired_apex_m;
            assert!(miss.abs() <= 1e-3, "amplitude {amplitude_m}: {h:?}");
            // FF holds its planned current through the stance.
            assert!((h.mean_current_a - h.u_ff_a).abs() < 1e-12 && h.max_current_a == h.u_ff_a);
        }
    }
}

#[test]
fn ff_efl_with_true_parameters_hits_every_reachable_target_within_1_mm() {
    let r = run(ControllerKind::FfEfl, &CFG.model, 0.01);
    assert!(max_miss_m(&r) <= 1e-3, "{:?}", r.hops);
}

#[test]
fn efl_tracks_its_reference_and_the_jounce_feed_forward_tightens_it() {
    let mut worst = [0.0f64; 2];
    let mut ae = [0.0f64; 2];
    for (i, jounce_ff) in [false, true].into_iter().enumerate() {
        let c = controller(ControllerKind::Efl, &CFG.model, jounce_ff);
        let mut stance_samples = 0;
        let r = run_apex_schedule_traced(&CFG, &c, &SCHEDULE, &settings(0.0), &mut |s| {
            if let Some(reference) = s.reference {
                stance_samples += 1;
                let e = (s.state.l_m - reference.derivatives[0]).abs();
                worst[i] = worst[i].max(e);
            }
        })
        .unwrap();
        assert!(stance_samples > 100 * SCHEDULE.len());
        ae[i] = r.ae_pct();
    }
    // Leg length follows the plan to within 1 cm (paper's law) and 1 mm (with L''''_ref).
    assert!(
        worst[0] < 0.01,
        "paper's EFL: max |L − L_ref| = {} m",
        worst[0]
    );
    assert!(
        worst[1] < 0.001,
        "EFL with jounce feed-forward: max |L − L_ref| = {} m",
        worst[1]
    );
    assert!(
        worst[1] < worst[0] && ae[1] < ae[0],
        "errors {worst:?}, AE {ae:?}"
    );
}

#[test]
fn wrong_friction_hurts_ff_and_ff_efl_corrects_most_of_it() {
    let truth = run(ControllerKind::Ff, &CFG.model, 0.01);
    for (f1_n, b1) in [(0.0, 0.0), (1.75, 30.0)] {
        let wrong = ModelParams {
            f1_n,
            b1_n_s_per_m: b1,
            ..CFG.model
        };
        let ff = run(ControllerKind::Ff, &wrong, 0.01);
        let ffefl = run(ControllerKind::FfEfl, &wrong, 0.01);
        assert!(
            ff.ae_pct() > truth.ae_pct() + 0.1,
            "f1 {f1_n} b1 {b1}: FF AE {} vs true {}",
            ff.ae_pct(),
            truth.ae_pct()
        );
        assert!(ff.sse() > truth.sse());
        assert!(
            ffefl.ae_pct() < 0.5 * ff.ae_pct(),
            "f1 {f1_n} b1 {b1}: FF+EFL AE {} vs FF {}",
            ffefl.ae_pct(),
            ff.ae_pct()
        );
    }
}
