//! The plant's contract for its users: reproducible terrain, bit-identical runs, inputs checked
//! with errors that name the offending quantity.

#![allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report

use control::ModelParams;
use plant_sim::{
    Phase, Plant, PlantError, PlantEvent, Terrain, hop, simulate_stance, validate_params,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const P: ModelParams = ModelParams::HOPPER_C;

#[test]
fn terrain_is_the_seeded_stream_in_any_query_order() {
    let t = Terrain::new(42, 0.01).unwrap();
    // Step i is the i-th draw of the seeded generator, scaled to ±amplitude.
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    let sequential: Vec<f64> = (0..50)
        .map(|_| 0.01 * (2.0 * rng.random::<f64>() - 1.0))
        .collect();
    let backwards: Vec<f64> = (0..50).rev().map(|i| t.ground_m(i)).collect();
    for (i, g) in sequential.iter().enumerate() {
        assert_eq!(t.ground_m(i), *g);
        assert_eq!(backwards[49 - i], *g);
        assert!(g.abs() <= 0.01);
    }
    let other = Terrain::new(43, 0.01).unwrap();
    assert!((0..50).any(|i| other.ground_m(i) != t.ground_m(i)));
    assert!((0..50).all(|i| Terrain::new(42, 0.0).unwrap().ground_m(i) == 0.0));
}

#[test]
fn terrain_rejects_a_bad_amplitude() {
    for a in [-0.01, f64::NAN, f64::INFINITY] {
        let err = Terrain::new(1, a).unwrap_err();
        assert!(err.to_string().contains("terrain_amplitude_m"), "{err}");
    }
}

/// Two plants fed the same commands produce bit-identical states, energies and events.
#[test]
fn plant_runs_are_bit_identical() {
    let run = || {
        let mut plant = Plant::new(P, Terrain::new(9, 0.01).unwrap(), 0.68).unwrap();
        let mut trace = Vec::new();
        for i in 0..1500 {
            let u = if plant.state().phase == Phase::Stance {
                3.0 + (i % 7) as f64
            } else {
                0.0
            };
            let report = plant.advance(u, 1e-3);
            let s = plant.state();
            let bits = [
                s.t_s,
                s.hip_y_m,
                s.hip_dy_m_per_s,
                s.la_m,
                s.dla_m_per_s,
                s.l_m,
                plant.energy().total_j(),
            ];
            trace.push((
                bits.map(f64::to_bits),
                s.carriage,
                s.leg,
                report.events().collect::<Vec<_>>(),
            ));
        }
        trace
    };
    let (a, b) = (run(), run());
    assert!(
        a.iter()
            .any(|(_, _, _, ev)| ev.iter().any(|e| matches!(e, PlantEvent::Liftoff { .. })))
    );
    assert_eq!(a, b);
}

/// The step index advances at each apex after a stance, the ground follows the terrain, and the
/// events come in the order touchdown, lift-off, apex.
#[test]
fn steps_advance_at_apexes_over_the_terrain() {
    let terrain = Terrain::new(5, 0.01).unwrap();
    let mut plant = Plant::new(P, terrain, 0.7).unwrap();
    let mut order = Vec::new();
    for _ in 0..2500 {
        let u = if plant.state().phase == Phase::Stance {
            7.0
        } else {
            0.0
        };
        let report = plant.advance(u, 1e-3);
        for e in report.events() {
            let s = plant.state();
            match e {
                PlantEvent::Touchdown { ground_m, .. } => {
                    assert_eq!(ground_m, terrain.ground_m(s.step));
                    order.push('T');
                }
                PlantEvent::Liftoff { dl_m_per_s, .. } => {
                    assert!(dl_m_per_s > 0.0);
                    order.push('L');
                }
                PlantEvent::Apex { .. } => order.push('A'),
            }
        }
        let s = plant.state();
        assert_eq!(s.ground_m, terrain.ground_m(s.step));
        if s.phase == Phase::Flight {
            assert_eq!((s.l_m, s.dl_m_per_s, s.leg), (P.l0_m, 0.0, None));
        } else {
            assert!((s.l_m - (s.hip_y_m - s.ground_m)).abs() < 1e-15);
        }
    }
    let order: String = order.into_iter().collect();
    assert!(order.starts_with("TLATLA"), "{order}");
    assert!(
        !order.contains("TT") && !order.contains("LL") && !order.contains("AA"),
        "{order}"
    );
    assert_eq!(plant.state().step, order.matches('A').count());
}

#[test]
fn advance_rejects_bad_inputs_and_does_not_move() {
    let mut plant = Plant::new(P, Terrain::flat(), 0.7).unwrap();
    let before = plant.state();
    for (u, dt, name) in [
        (f64::NAN, 1e-3, "u_a"),
        (1.0, 0.0, "dt_s"),
        (1.0, f64::INFINITY, "dt_s"),
    ] {
        let report = plant.advance(u, dt);
        let err = report.rejected.expect("must be rejected");
        assert!(err.to_string().contains(name), "{err}");
        assert!(report.is_empty());
        assert_eq!(plant.state(), before);
    }
}

#[test]
fn constructors_reject_bad_inputs_naming_them() {
    let cases: Vec<(Result<(), PlantError>, &str)> = vec![
        (
            Plant::new(P, Terrain::flat(), P.l0_m).map(|_| ()),
            "start_apex_m",
        ),
        (hop(&P, 0.5, 0.0, 1.0).map(|_| ()), "apex_m"),
        (hop(&P, 0.7, f64::NAN, 1.0).map(|_| ()), "ground_m"),
        (hop(&P, 0.7, 0.0, f64::INFINITY).map(|_| ()), "u_a"),
        (
            simulate_stance(&P, [-1e-3, P.l0_m, 0.0, -1.0], 1.0, None).map(|_| ()),
            "la_m",
        ),
        (
            simulate_stance(&P, [0.2, P.l0_m, 0.0, -1.0], 1.0, None).map(|_| ()),
            "la_m",
        ),
        (
            simulate_stance(&P, [0.0, P.l0_m + 1e-3, 0.0, -1.0], 1.0, None).map(|_| ()),
            "l_m",
        ),
        (
            simulate_stance(&P, [0.0, P.l0_m, -0.1, -1.0], 1.0, None).map(|_| ()),
            "dla_m_per_s",
        ),
        (
            simulate_stance(&P, [0.0, P.l0_m, 0.0, f64::NAN], 1.0, None).map(|_| ()),
            "dl_m_per_s",
        ),
        (
            simulate_stance(&P, [0.0, P.l0_m, 0.0, -1.0], f64::NAN, None).map(|_| ()),
            "u_a",
        ),
        (
            simulate_stance(&P, [0.0, P.l0_m, 0.0, -1.0], 1.0, Some(1e-9)).map(|_| ()),
            "record_dt_s",
        ),
    ];
    for (result, name) in cases {
        let err = result.expect_err(name);
        assert!(
            err.to_string().contains(name),
            "expected `{name}` in: {err}"
        );
    }
}

#[test]
fn unphysical_parameters_are_refused_by_name() {
    let cases = [
        (ModelParams { ms_kg: 0.0, ..P }, "ms_kg"),
        (ModelParams { me_kg: -1.0, ..P }, "me_kg"),
        (
            ModelParams {
                k_n_per_m: f64::NAN,
                ..P
            },
            "k_n_per_m",
        ),
        (ModelParams { f1_n: -0.1, ..P }, "f1_n"),
        (ModelParams { la_max_m: 0.0, ..P }, "la_max_m"),
    ];
    for (p, name) in cases {
        let err = validate_params(&p).unwrap_err();
        assert!(err.to_string().contains(name), "{err}");
        let err = hop(&p, 0.7, 0.0, 1.0).unwrap_err();
        assert!(
            matches!(err, PlantError::InvalidParam { name: n, .. } if n == name),
            "{err}"
        );
    }
}

/// At u = 0 from a touchdown just below the lift-off threshold the stance cannot end: the solver
/// says so instead of running forever.
#[test]
fn a_stance_that_comes_to_rest_is_an_error() {
    let err = simulate_stance(&P, [0.0, P.l0_m, 0.0, -0.02], 0.0, None).unwrap_err();
    assert!(matches!(err, PlantError::StanceAtRest { .. }), "{err}");
}

/// A hop too low to clear the next step lands on it at its apex: the touchdown reports the
/// foot's height as the ground, the stance starts at L = L0, and the energy still closes.
#[test]
fn a_step_higher_than_the_hop_is_landed_on_at_the_apex() {
    let amplitude = 0.2;
    let seed = (0..1000)
        .find(|s| {
            let t = Terrain::new(*s, amplitude).unwrap();
            t.ground_m(1) > t.ground_m(0) + 0.1
        })
        .unwrap();
    let terrain = Terrain::new(seed, amplitude).unwrap();
    // Start 5 cm above touchdown: with u = 0 the next apex is lower still, under the next step.
    let mut plant = Plant::new(P, terrain, terrain.ground_m(0) + P.l0_m + 0.05).unwrap();
    let e0 = plant.energy().total_j();
    let mut landing = None;
    for _ in 0..1500 {
        let report = plant.advance(0.0, 1e-3);
        let events: Vec<PlantEvent> = report.events().collect();
        if let [
            ..,
            PlantEvent::Apex { height_m, .. },
            PlantEvent::Touchdown { ground_m, .. },
        ] = events[..]
        {
            landing = Some((height_m, ground_m));
            break;
        }
    }
    let (apex, ground) = landing.expect("no landing at an apex");
    assert!(ground < terrain.ground_m(1));
    assert!((ground - (apex - P.l0_m)).abs() < 1e-12);
    let s = plant.state();
    assert_eq!((s.phase, s.step, s.ground_m), (Phase::Stance, 1, ground));
    assert!((plant.energy().total_j() - e0).abs() < 1e-6);
}
