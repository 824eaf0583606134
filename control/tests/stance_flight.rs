//! Flight maps and input validation of the stance solver.

#![allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report

use control::ModelParams;
use control::flight::{
    FlightError, apex_after_liftoff, touchdown_from_apex, velocity_after_liftoff,
};
use control::stance::{StanceError, StanceModel, StanceState};

const P: ModelParams = ModelParams::HOPPER_C;

#[test]
fn touchdown_velocity_is_free_fall_from_the_apex() {
    let (apex, ground) = (0.70, 0.01);
    let td = touchdown_from_apex(&P, apex, ground).unwrap();
    // Energy of the fall: ½ v² = g (apex − ground − L0).
    let fall = apex - ground - P.l0_m;
    assert!((0.5 * td.dl_m_per_s.powi(2) - P.g_m_per_s2 * fall).abs() < 1e-12);
    assert!(td.dl_m_per_s < 0.0, "falling: dL < 0");
    assert_eq!((td.l_m, td.la_m, td.dla_m_per_s), (P.l0_m, 0.0, 0.0));
    let at_leg_length = touchdown_from_apex(&P, ground + P.l0_m, ground).unwrap();
    assert_eq!(at_leg_length.dl_m_per_s, 0.0);
}

#[test]
fn bad_flight_inputs_are_refused() {
    assert!(matches!(
        touchdown_from_apex(&P, 0.5, 0.0),
        Err(FlightError::ApexBelowTouchdown { .. })
    ));
    assert!(matches!(
        touchdown_from_apex(&P, f64::NAN, 0.0),
        Err(FlightError::NotFinite {
            what: "apex height",
            ..
        })
    ));
    assert!(matches!(
        touchdown_from_apex(&P, 0.7, f64::INFINITY),
        Err(FlightError::NotFinite {
            what: "ground height",
            ..
        })
    ));
    assert!(apex_after_liftoff(&P, 0.0, f64::NAN).is_nan());
}

#[test]
fn apex_after_liftoff_loses_the_foot_momentum() {
    let v = 2.0;
    let v_plus = velocity_after_liftoff(&P, v);
    assert!((v_plus - (1.0 - P.rho()) * v).abs() < 1e-15);
    let ground = -0.004;
    let apex = apex_after_liftoff(&P, ground, v);
    // The whole robot rises ballistically from ground + L0 with v+.
    let rise = apex - ground - P.l0_m;
    assert!((P.g_m_per_s2 * rise - 0.5 * v_plus * v_plus).abs() < 1e-12);
    // Without the foot's mass the apex would be higher by the ρ loss.
    let no_foot = ModelParams { mf_kg: 0.0, ..P };
    assert!(apex_after_liftoff(&no_foot, ground, v) > apex);
    assert_eq!(apex_after_liftoff(&P, ground, -1.0), ground + P.l0_m);
}

#[test]
fn round_trip_without_losses_or_actuation_returns_to_the_apex() {
    // With (almost) no friction, no foot mass and u = 0 the stance is elastic: the apex repeats
    // (viscous losses of 1e-3 N·s/m cost ~1e-5 m).
    let p = ModelParams {
        b1_n_s_per_m: 1e-3,
        b2_n_s_per_m: 1e-3,
        f1_n: 0.0,
        f2_n: 0.0,
        mf_kg: 0.0,
        ..P
    };
    let model = StanceModel::new(&p).unwrap();
    let td = touchdown_from_apex(&p, 0.70, 0.0).unwrap();
    let sol = model.solve(&td, 0.0).unwrap();
    assert!(
        (sol.next_apex_m(0.0) - 0.70).abs() < 1e-4,
        "next apex {}",
        sol.next_apex_m(0.0)
    );
}

#[test]
fn bad_stance_inputs_are_refused_with_the_field_named() {
    let model = StanceModel::new(&P).unwrap();
    let td = touchdown_from_apex(&P, 0.65, 0.0).unwrap();
    let cases: [(StanceState, f64, &str); 6] = [
        (td, f64::NAN, "u_a"),
        (
            StanceState {
                dl_m_per_s: f64::INFINITY,
                ..td
            },
            6.0,
            "dl_m_per_s",
        ),
        (
            StanceState {
                la_m: f64::NAN,
                ..td
            },
            6.0,
            "la_m",
        ),
        (
            StanceState {
                l_m: P.l0_m + 1e-6,
                ..td
            },
            6.0,
            "l_m",
        ),
        (StanceState { la_m: -1e-6, ..td }, 6.0, "la_m"),
        (
            StanceState {
                la_m: P.la_max_m + 1e-6,
                ..td
            },
            6.0,
            "la_m",
        ),
    ];
    for (x, u, field) in cases {
        match model.solve(&x, u) {
            Err(StanceError::InvalidInput { what, .. }) => assert_eq!(what, field),
            other => panic!("{field}: expected InvalidInput, got {other:?}"),
        }
    }
}

#[test]
fn bad_parameters_are_refused_with_the_field_named() {
    let cases: [(ModelParams, &str); 5] = [
        (ModelParams { me_kg: 0.0, ..P }, "me_kg"),
        (
            ModelParams {
                k_n_per_m: f64::NAN,
                ..P
            },
            "k_n_per_m",
        ),
        (ModelParams { f1_n: -1.0, ..P }, "f1_n"),
        (
            ModelParams {
                la_max_m: -0.1,
                ..P
            },
            "la_max_m",
        ),
        (
            ModelParams {
                b2_n_s_per_m: f64::INFINITY,
                ..P
            },
            "b2_n_s_per_m",
        ),
    ];
    for (p, field) in cases {
        match StanceModel::new(&p) {
            Err(StanceError::InvalidParams { what, .. }) => assert_eq!(what, field),
            other => panic!(
                "{field}: expected InvalidParams, got {:?}",
                other.map(|_| ())
            ),
        }
    }
}

#[test]
fn undamped_sliding_mode_is_refused_as_degenerate() {
    let p = ModelParams {
        b1_n_s_per_m: 0.0,
        b2_n_s_per_m: 0.0,
        ..P
    };
    assert!(matches!(
        StanceModel::new(&p),
        Err(StanceError::Degenerate { .. })
    ));
    // The robustness study's b1 = 0 with b2 > 0 is fine.
    assert!(
        StanceModel::new(&ModelParams {
            b1_n_s_per_m: 0.0,
            ..P
        })
        .is_ok()
    );
}

#[test]
fn a_stance_that_cannot_lift_off_says_so() {
    // A heavily damped leg: the body settles on the spring and never returns to L0.
    let p = ModelParams {
        b2_n_s_per_m: 200.0,
        ..P
    };
    let model = StanceModel::new(&p).unwrap();
    let td = touchdown_from_apex(&p, 0.56, 0.0).unwrap();
    match model.solve(&td, 0.0) {
        Err(StanceError::NoLiftoff { t_s }) => assert!(t_s > 0.0),
        other => panic!(
            "expected NoLiftoff, got {:?}",
            other.map(|s| s.stance_time_s())
        ),
    }
}
