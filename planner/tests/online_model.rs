//! The planner's online estimate on a synthetic stream of hopper/state samples: a carriage of
//! known γ, b1, f1 sliding back and forth under a wandering current, published as hopperd would
//! (the positions, the current commanded), with a hop (stance, rise, apex) every second.
#![allow(clippy::unwrap_used)]

use control::carriage_sim::{hopper_c_with as model, wandering_drive as leg_and_current};
use control::{HopperConfig, ModelParams};
use ipc_types::{BeliefSource, ModelResetReason, Phase, StateSample};
use planner::config::PlannerConfig;
use planner::core::PlannerCore;
use planner::online_model::{Belief, ModelUpdate, OnlineModel};

const DT_S: f64 = 0.001;
const TRUE: [f64; 3] = [45.99, 3.333, 1.52];
/// A current loop so fast that the current at a sample is the command of the one before.
const INSTANT_LOOP_RAD_PER_S: f64 = 1e9;

/// `seconds` of state samples of the carriage of parameters `truth`, a hop (stance, rise, apex)
/// a second. Each sample commands the current of the next one (so that the modelled loop has it
/// in effect there), scaled by `current_scale` (a drive that reports amperes wrongly).
fn samples(truth: [f64; 3], seconds: f64, current_scale: f64) -> Vec<StateSample> {
    let run = control::carriage_sim::simulate(&model(truth), 0.066, seconds, DT_S, leg_and_current);
    run.iter()
        .enumerate()
        .map(|(k, s)| {
            let (phase, dy) = match k % 1000 {
                0..200 => (Phase::Stance, -1.0),
                200..600 => (Phase::Flight, 1.0),
                _ => (Phase::Flight, -1.0),
            };
            StateSample {
                cycle: k as u64 + 1,
                t_s: s.t_s,
                phase: phase.code(),
                stance_id: k as u64 / 1000 + 1,
                // The estimator reads the positions as the drives read them; the observer's
                // (predicted ahead, on the belief) say nothing here, so a test that learns
                // from these samples fails if it regressed them.
                la_m: 0.0,
                l_m: ModelParams::HOPPER_C.l0_m,
                la_read_m: s.la_m,
                l_read_m: s.l_m,
                dy_m_per_s: dy,
                u_a: leg_and_current(s.t_s + DT_S).1 * current_scale,
                // The command of the sample before, as sent (no plan replaced it here).
                u_prev_a: leg_and_current(s.t_s).1 * current_scale,
                ..StateSample::zeroed()
            }
        })
        .collect()
}

fn online(start: [f64; 3]) -> OnlineModel {
    let belief = Belief {
        params: model(start),
        source: BeliefSource::SavedFile,
    };
    // The stream's positions are as new as the command before them: no lead to take back.
    OnlineModel::with_current_lead(
        &ModelParams::HOPPER_C,
        &belief,
        true,
        DT_S,
        INSTANT_LOOP_RAD_PER_S,
        0.0,
        f64::INFINITY,
    )
    .unwrap()
}

fn feed(m: &mut OnlineModel, s: &StateSample) -> ModelUpdate {
    let phase = s.validate().unwrap();
    m.on_state(s, phase)
}

#[test]
fn from_a_wrong_belief_the_estimate_and_the_belief_converge_hop_by_hop() {
    let mut m = online([51.1, 30.0, 0.3]);
    let mut hops = 0;
    let mut rebuilds = 0;
    for s in &samples(TRUE, 20.0, 1.0) {
        if let ModelUpdate::Hop { rebuild } = feed(&mut m, s) {
            hops += 1;
            rebuilds += usize::from(rebuild);
        }
    }
    assert_eq!(hops, 20, "an apex a second");
    assert_eq!(m.hops(), 20);
    assert!(rebuilds >= 3, "{rebuilds}");
    let b = m.believed();
    let got = [b.gamma_n_per_a, b.b1_n_s_per_m, b.f1_n];
    for (i, tol) in [0.01, 0.1, 0.1].iter().enumerate() {
        let rel = (got[i] - TRUE[i]).abs() / TRUE[i];
        assert!(rel < *tol, "parameter {i}: {} against {}", got[i], TRUE[i]);
    }
    let sample = m.sample();
    assert_eq!(sample.validate(), Ok((None, BeliefSource::SavedFile)));
    assert_eq!(sample.identifying, 1);
    assert_eq!(sample.hops, 20);
    assert!(sample.samples_used > 10_000, "{sample:?}");
    assert!(sample.windows > 0 && sample.f1_std_n > 0.0, "{sample:?}");
    assert!(
        sample.f1_std_n < 2.0,
        "the confidence shrank below the prior's"
    );
}

#[test]
fn bad_samples_are_skipped_and_counted_and_do_not_spoil_the_estimate() {
    let mut m = online([51.1, 30.0, 0.3]);
    let mut refused = 0;
    for (i, s) in samples(TRUE, 20.0, 1.0).iter().enumerate() {
        let mut s = *s;
        if i % 97 == 0 {
            s.la_m = f64::NAN;
        }
        match s.validate() {
            Ok(phase) => {
                m.on_state(&s, phase);
            }
            Err(_) => {
                refused += 1;
                m.on_refused();
            }
        }
    }
    let sample = m.sample();
    assert!(refused > 200);
    assert!(sample.samples_skipped >= refused, "{sample:?}");
    assert!(
        (m.believed().f1_n - TRUE[2]).abs() / TRUE[2] < 0.15,
        "{sample:?}"
    );
}

#[test]
fn an_estimate_far_out_of_bounds_resets_to_the_config_and_says_why() {
    // The current published 6.5 times too small: the data say γ ≈ 300 N/A (bounds: 100).
    let mut m = online(TRUE);
    let mut reason = None;
    for s in &samples(TRUE, 10.0, TRUE[0] / 300.0) {
        if let ModelUpdate::Reset(r) = feed(&mut m, s) {
            reason.get_or_insert(r);
        }
    }
    assert!(
        matches!(
            reason,
            Some(control::identify::ResetReason::OutOfBounds { param: 0, .. })
        ),
        "{reason:?}"
    );
    let sample = m.sample();
    assert!(sample.resets >= 1);
    assert_eq!(sample.reset_reason, ModelResetReason::OutOfBounds.code());
    assert_eq!(sample.reset_param, 0);
    assert!(sample.reset_value > 100.0, "{sample:?}");
    // The first window saying so was refused as a glitch; hopper/model counts it as dropped.
    let e = m.estimate().expect("identifying");
    assert!(e.windows_refused >= 1, "{e:?}");
    assert_eq!(
        sample.windows_dropped,
        e.windows_dropped + e.windows_refused,
        "{sample:?}"
    );
}

#[test]
fn without_identification_the_belief_stays_and_the_plan_carries_it() {
    let cfg = PlannerConfig::load(None).unwrap();
    let wrong = ModelParams {
        f1_n: 1.75,
        b1_n_s_per_m: 30.0,
        ..cfg.model.model
    };
    let belief = Belief {
        params: wrong,
        source: BeliefSource::SavedFile,
    };
    let mut core = PlannerCore::with_belief(&cfg, &belief, false).unwrap();
    let l0 = HopperConfig::HOPPER_C.model.l0_m;
    let flight = StateSample {
        cycle: 99,
        phase: Phase::Flight.code(),
        y_m: 0.6,
        l_m: l0,
        apex_target_m: 0.674,
        ..StateSample::zeroed()
    };
    let touchdown = StateSample {
        cycle: 100,
        phase: Phase::Stance.code(),
        stance_id: 1,
        l_m: l0 - 0.002,
        y_m: l0 - 0.002 + 0.003,
        dl_m_per_s: -1.2,
        dy_m_per_s: -1.2,
        ..flight
    };
    core.on_state(&flight, 0, true).unwrap();
    core.on_state(&touchdown, 0, true).unwrap();
    let plan = core.plan();
    assert_eq!(plan.from_cycle, 100, "the touchdown sample's cycle");
    assert_eq!((plan.f1_n, plan.b1_n_s_per_m), (1.75, 30.0));
    assert_eq!(plan.gamma_n_per_a, cfg.model.model.gamma_n_per_a);
    assert!(!core.model().identifying());
    // Planned on the belief: another u_FF than the config's own planner gives.
    let mut own = PlannerCore::new(&cfg).unwrap();
    own.on_state(&flight, 0, true).unwrap();
    own.on_state(&touchdown, 0, true).unwrap();
    assert!((own.plan().u_ff_a - plan.u_ff_a).abs() > 1e-3);
    assert_eq!(own.plan().f1_n, cfg.model.model.f1_n);
}

#[test]
fn the_planar_robot_is_not_identified() {
    let mut cfg = PlannerConfig::load(None).unwrap();
    cfg.model = HopperConfig::HOPPER_2D;
    let belief = Belief {
        params: cfg.model.model,
        source: BeliefSource::Config,
    };
    let e = PlannerCore::with_belief(&cfg, &belief, true).err().unwrap();
    assert!(e.to_string().contains("--identify off"), "{e}");
}
