//! The loop's mechanics: sampling and zero-order hold, touchdown seen at the next sample, zero
//! current in flight, the metrics of docs/hopper-model.md §5, input validation.

#![allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)

use control::HopperConfig;
use control::controller::{Controller, ControllerKind};
use control::ff::Reach;
use control::planar::controller::{EnergyTarget, PlanarController};
use plant_sim::closed_loop::{
    ClosedLoopError, HopRecord, LoopSettings, Replan, RunResult, Sample, run_apex_schedule,
    run_apex_schedule_traced,
};
use plant_sim::{Phase, Terrain};

const CFG: HopperConfig = HopperConfig::HOPPER_C;
const SCHEDULE: [f64; 3] = [0.674, 0.714, 0.70];

fn settings() -> LoopSettings {
    LoopSettings {
        control_period_s: 0.001,
        start_apex_m: 0.634,
        terrain: Terrain::new(3, 0.01).unwrap(),
        realism: plant_sim::realism::Realism::IDEAL,
        detection: plant_sim::closed_loop::Detection::PlantEvents,
        observer: None,
        replan: Replan::Off,
        sink_weight: None,
        apex_trim: None,
    }
}

fn trace(kind: ControllerKind) -> (RunResult, Vec<Sample>) {
    let c = Controller::new(kind, &CFG.model, CFG.limits, &CFG.efl, false).unwrap();
    let mut samples = Vec::new();
    let r = run_apex_schedule_traced(&CFG, &c, &SCHEDULE, &settings(), &mut |s| samples.push(*s))
        .unwrap();
    (r, samples)
}

#[test]
fn samples_are_one_period_apart_and_flight_gets_zero_current() {
    let (_, samples) = trace(ControllerKind::Efl);
    for w in samples.windows(2) {
        assert!((w[1].state.t_s - w[0].state.t_s - 0.001).abs() < 1e-9);
    }
    for s in samples.iter().filter(|s| s.reference.is_none()) {
        assert_eq!(s.command.u_a, 0.0);
    }
    assert!(
        samples
            .iter()
            .any(|s| s.reference.is_some() && s.command.u_a > 0.0)
    );
}

#[test]
fn a_touchdown_is_acted_on_at_the_first_sample_in_stance() {
    let (r, samples) = trace(ControllerKind::Ff);
    let mut starts = 0;
    for w in samples.windows(2) {
        if w[1].reference.is_some() && w[0].reference.is_none() {
            starts += 1;
            assert_eq!(w[0].state.phase, Phase::Flight);
            assert_eq!(w[1].state.phase, Phase::Stance);
            let reference = w[1].reference.unwrap();
            assert_eq!(reference.t_since_plan_s, 0.0);
            // The plan starts from the state measured at that sample.
            assert!((reference.derivatives[0] - w[1].state.l_m).abs() < 1e-12);
        }
        if w[1].state.phase == Phase::Stance && w[0].state.phase == Phase::Flight {
            assert!(w[1].reference.is_some());
        }
    }
    assert_eq!(starts, r.hops.len());
}

#[test]
fn ff_holds_one_current_per_stance() {
    let (r, samples) = trace(ControllerKind::Ff);
    for (i, hop) in r.hops.iter().enumerate() {
        let currents: Vec<f64> = samples
            .iter()
            .filter(|s| s.hop == i && s.reference.is_some())
            .map(|s| s.command.u_a)
            .collect();
        assert_eq!(currents.len(), hop.stance_samples);
        assert!(currents.iter().all(|&u| u == hop.u_ff_a));
    }
}

fn hop(desired: f64, achieved: f64, ground: f64) -> HopRecord {
    HopRecord {
        desired_apex_m: desired,
        achieved_apex_m: achieved,
        clearance_m: desired - (ground + CFG.model.l0_m),
        ground_m: ground,
        u_ff_a: 0.0,
        predicted_apex_m: desired,
        reach: Reach::Reached,
        mean_current_a: 1.0,
        max_current_a: 2.0,
        saturated_samples: 0,
        stance_samples: 1,
        fallback: false,
        planar: None,
    }
}

#[test]
fn ae_and_sse_follow_model_section_5() {
    let l0 = CFG.model.l0_m;
    // Clearances 0.1 m and 0.2 m; errors +0.01 m and −0.04 m: relative 0.1 and −0.2.
    let r = RunResult {
        kind: ControllerKind::Ff,
        hops: vec![
            hop(l0 + 0.1, l0 + 0.11, 0.0),
            hop(l0 + 0.21, l0 + 0.17, 0.01),
        ],
        stalled_at: None,
    };
    let (e1, e2) = (0.1f64, -0.2f64);
    assert!((r.ae_pct() - 100.0 * (e1.abs() + e2.abs()) / 2.0).abs() < 1e-9);
    assert!((r.sse() - (e1 * e1 + e2 * e2)).abs() < 1e-12);
    assert_eq!(r.max_current_a(), 2.0);
}

#[test]
fn bad_inputs_are_refused() {
    let c = Controller::new(ControllerKind::Ff, &CFG.model, CFG.limits, &CFG.efl, false).unwrap();
    assert!(matches!(
        run_apex_schedule(&CFG, &c, &[], &settings()),
        Err(ClosedLoopError::EmptySchedule)
    ));
    let nan = [0.7, f64::NAN];
    assert!(matches!(
        run_apex_schedule(&CFG, &c, &nan, &settings()),
        Err(ClosedLoopError::Input { .. })
    ));
    let zero_period = LoopSettings {
        control_period_s: 0.0,
        ..settings()
    };
    assert!(matches!(
        run_apex_schedule(&CFG, &c, &SCHEDULE, &zero_period),
        Err(ClosedLoopError::Input {
            what: "control_period_s",
            ..
        })
    ));
    let underground = LoopSettings {
        start_apex_m: 0.3,
        ..settings()
    };
    assert!(matches!(
        run_apex_schedule(&CFG, &c, &SCHEDULE, &underground),
        Err(ClosedLoopError::Plant(_))
    ));
    // Each robot needs its own controller.
    assert!(matches!(
        run_apex_schedule(&HopperConfig::HOPPER_2D, &c, &SCHEDULE, &settings()),
        Err(ClosedLoopError::Robot { .. })
    ));
    let planar = HopperConfig::HOPPER_2D;
    let pc = PlanarController::new(
        &planar.planar_params().unwrap(),
        planar.limits,
        &planar.efl,
        planar.planar.unwrap().flight,
        EnergyTarget::Naive,
    )
    .unwrap();
    assert!(matches!(
        run_apex_schedule(&CFG, &pc, &SCHEDULE, &settings()),
        Err(ClosedLoopError::Robot { .. })
    ));
}

/// An identifying run on a drive timing its model of the current cannot take is refused with
/// the estimator's own error: a lead past the period, or the parameter named.
#[test]
fn a_bad_drive_timing_of_an_identifying_run_is_the_estimators_error() {
    use control::identify::{Estimator, EstimatorParams, IdentError};
    use plant_sim::closed_loop::{IdentInputs, run_apex_schedule_identifying_on};
    let c = Controller::new(ControllerKind::Ff, &CFG.model, CFG.limits, &CFG.efl, false).unwrap();
    let run = |current_bandwidth_rad_per_s: f64, current_lead_s: f64| {
        let estimator = Estimator::new(&CFG.model, EstimatorParams::DEFAULT, 0.001).unwrap();
        let inputs = IdentInputs::Published {
            current_bandwidth_rad_per_s,
            current_lead_s,
            pll_bandwidth_rad_per_s: f64::INFINITY,
        };
        run_apex_schedule_identifying_on(&CFG, &c, estimator, inputs, &SCHEDULE, &settings())
            .map(|_| ())
    };
    assert!(matches!(
        run(1000.0, 0.002),
        Err(ClosedLoopError::Estimator(
            IdentError::LeadBeyondPeriod { .. }
        ))
    ));
    let err = run(0.0, 0.0005).unwrap_err();
    assert!(
        matches!(
            err,
            ClosedLoopError::Estimator(IdentError::Param {
                name: "current_bandwidth_rad_per_s",
                ..
            })
        ),
        "{err}"
    );
    assert!(run(1000.0, 0.0005).is_ok());
}
