//! The numerical plant against cases that can be derived by hand: free fall, a frictionless
//! spring–mass stance, static equilibrium at u = 0, the lift-off momentum map, energy closure.

#![allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report

use control::ModelParams;
use plant_sim::{
    CarriageMode, LegMode, Phase, Plant, PlantEvent, Terrain, hop, simulate_stance,
    simulate_stance_with_step,
};

const P: ModelParams = ModelParams::HOPPER_C;
const DT_S: f64 = 1e-3;

fn frictionless() -> ModelParams {
    ModelParams {
        b1_n_s_per_m: 0.0,
        f1_n: 0.0,
        b2_n_s_per_m: 0.0,
        f2_n: 0.0,
        ..P
    }
}

/// Runs the plant with u_stance in stance and 0 in flight, calling `each` after every period.
fn run(plant: &mut Plant, u_stance_a: f64, t_s: f64, mut each: impl FnMut(&Plant, &[PlantEvent])) {
    let n = (t_s / DT_S).round() as usize;
    for _ in 0..n {
        let u = if plant.state().phase == Phase::Stance {
            u_stance_a
        } else {
            0.0
        };
        let report = plant.advance(u, DT_S);
        assert!(report.rejected.is_none() && report.dropped == 0);
        let events: Vec<PlantEvent> = report.events().collect();
        each(plant, &events);
    }
}

#[test]
fn free_fall_lands_when_and_where_ballistics_says() {
    let terrain = Terrain::new(7, 0.01).unwrap();
    let apex = 0.7;
    let ground = terrain.ground_m(0);
    let mut plant = Plant::new(P, terrain, apex).unwrap();
    let t_expected = (2.0 * (apex - ground - P.l0_m) / P.g_m_per_s2).sqrt();
    let mut touchdown = None;
    run(&mut plant, 0.0, 0.4, |pl, events| {
        let s = pl.state();
        if s.phase == Phase::Flight && touchdown.is_none() {
            let y = apex - 0.5 * P.g_m_per_s2 * s.t_s * s.t_s;
            assert!(
                (s.hip_y_m - y).abs() < 1e-12,
                "t {} y {} vs {y}",
                s.t_s,
                s.hip_y_m
            );
            assert!((s.hip_dy_m_per_s + P.g_m_per_s2 * s.t_s).abs() < 1e-12);
        }
        for e in events {
            if let PlantEvent::Touchdown { t_s, ground_m } = *e {
                touchdown.get_or_insert((t_s, ground_m));
            }
        }
    });
    let (t_s, ground_m) = touchdown.expect("no touchdown");
    assert!(
        (t_s - t_expected).abs() < 1e-12,
        "touchdown at {t_s}, expected {t_expected}"
    );
    assert_eq!(ground_m, ground);
}

/// Frictionless, carriage held home by the pre-load: the leg is a linear spring–mass with
/// gravity, x = L0 − L obeys ms ẍ = −k (x − x_eq), x_eq = ms g / k − c. From x = 0 with ẋ = v the
/// motion is x − x_eq = R cos(ωt − φ), R cos φ = −x_eq, R sin φ = v/ω, and x returns to 0 at
/// t = 2φ/ω with ẋ = −v.
#[test]
fn frictionless_spring_mass_stance_is_symmetric() {
    let p = frictionless();
    for v in [0.5, 1.5, 2.5] {
        let s = simulate_stance(&p, [0.0, p.l0_m, 0.0, -v], 0.0, None).unwrap();
        let omega = (p.k_n_per_m / p.ms_kg).sqrt();
        let x_eq = p.ms_kg * p.g_m_per_s2 / p.k_n_per_m - p.c_m;
        let t_expected = 2.0 * (v / omega).atan2(-x_eq) / omega;
        assert!(
            (s.liftoff[3] - v).abs() < 1e-9,
            "v {v}: lift-off {}",
            s.liftoff[3]
        );
        assert!(
            (s.stance_time_s - t_expected).abs() < 1e-9,
            "v {v}: T {}",
            s.stance_time_s
        );
        assert_eq!(s.mode_sequence, ["home/compress", "home/extend"]);
        assert_eq!(s.la_max_m, 0.0);
    }
}

/// Frictionless with the actuator pushing (the carriage never returns to a stop): the mechanical
/// energy at lift-off equals the touchdown energy plus γ u ΔLa, computed from the states alone.
#[test]
fn frictionless_stance_gains_exactly_the_actuator_work() {
    let p = frictionless();
    let (v, u) = (1.0, 4.0);
    let s = simulate_stance(&p, [0.0, p.l0_m, 0.0, -v], u, None).unwrap();
    assert!(
        !s.mode_sequence[1..]
            .iter()
            .any(|m| m.starts_with("home") || m.starts_with("travel"))
    );
    let mech = |[la, l, dla, dl]: [f64; 4]| {
        let spring = p.c_m + la + p.l0_m - l;
        0.5 * p.ms_kg * dl * dl
            + 0.5 * p.me_kg * dla * dla
            + p.ms_kg * p.g_m_per_s2 * l
            + 0.5 * p.k_n_per_m * spring * spring
    };
    let work = p.gamma_n_per_a * u * s.liftoff[0];
    let gained = mech(s.liftoff) - mech([0.0, p.l0_m, 0.0, -v]);
    assert!(work > 1.0, "the carriage must have moved: work {work} J");
    assert!(
        (gained - work).abs() < 1e-9,
        "gained {gained} J, work {work} J"
    );
}

/// A drop from just above L0 at u = 0 cannot pay the friction of a full stance: the hopper comes
/// to rest with the leg held by static friction, |k (c + L0 − L) − ms g| ≤ f2, carriage home.
#[test]
fn zero_current_comes_to_static_equilibrium() {
    let mut plant = Plant::new(P, Terrain::flat(), P.l0_m + 1e-4).unwrap();
    run(&mut plant, 0.0, 10.0, |_, _| {});
    let s = plant.state();
    assert_eq!(s.phase, Phase::Stance);
    assert_eq!(s.leg, Some(LegMode::Stuck));
    assert_eq!(s.carriage, CarriageMode::Home);
    assert_eq!((s.dl_m_per_s, s.la_m), (0.0, 0.0));
    let net = P.k_n_per_m * (P.c_m + P.l0_m - s.l_m) - P.ms_kg * P.g_m_per_s2;
    assert!(net.abs() <= P.f2_n, "net leg force {net} N exceeds f2");
}

/// Lift-off: the hip keeps ms/(ms+mf) of L̇, then flies ballistically for ms + mf.
#[test]
fn next_apex_follows_from_the_liftoff_momentum_map() {
    for (apex, ground, u) in [(0.6, 0.0, 6.0), (0.75, 0.01, 12.0), (0.7, -0.01, 2.0)] {
        let r = hop(&P, apex, ground, u).unwrap();
        let v_plus = P.ms_kg * r.liftoff_velocity_m_s / (P.ms_kg + P.mf_kg);
        let expected = ground + P.l0_m + v_plus * v_plus / (2.0 * P.g_m_per_s2);
        assert!(
            (r.next_apex_m - expected).abs() < 1e-12,
            "{apex} {u}: {}",
            r.next_apex_m
        );
        // The fall: touchdown at L0 with the free-fall velocity, carriage home.
        let v_td = -(2.0 * P.g_m_per_s2 * (apex - ground - P.l0_m)).sqrt();
        assert!((r.touchdown[3] - v_td).abs() < 1e-12);
        assert!((r.touchdown[1] - P.l0_m).abs() < 1e-12);
        assert_eq!((r.touchdown[0], r.touchdown[2]), (0.0, 0.0));
    }
}

/// Kinetic + potential + spring + all losses − actuator work stays constant along a multi-hop
/// closed-loop run on rough terrain, and every loss mechanism actually takes part.
#[test]
fn energy_closes_along_a_plant_run() {
    let terrain = Terrain::new(3, 0.01).unwrap();
    let mut plant = Plant::new(P, terrain, 0.7).unwrap();
    let e0 = plant.energy().total_j();
    let mut worst = 0.0f64;
    let mut liftoffs = 0;
    run(&mut plant, 8.0, 3.0, |pl, events| {
        worst = worst.max((pl.energy().total_j() - e0).abs());
        liftoffs += events
            .iter()
            .filter(|e| matches!(e, PlantEvent::Liftoff { .. }))
            .count();
    });
    assert!(worst < 1e-6, "energy drift {worst} J");
    assert!(liftoffs >= 3, "only {liftoffs} hops");
    let e = plant.energy();
    for (name, loss) in [
        ("b1", e.b1_j),
        ("f1", e.f1_j),
        ("b2", e.b2_j),
        ("f2", e.f2_j),
        ("stops", e.stop_impacts_j),
        ("touchdown", e.touchdown_j),
        ("liftoff", e.liftoff_j),
        ("work", e.actuator_work_j),
    ] {
        assert!(loss > 0.0, "{name}: {loss} J");
    }
}

/// With u = 0 in flight the spring returns the carriage to its home stop before the next landing.
#[test]
fn carriage_returns_home_in_flight() {
    let mut plant = Plant::new(P, Terrain::flat(), 0.75).unwrap();
    let mut landings = 0;
    let mut left_home = false;
    run(&mut plant, 10.0, 2.5, |pl, events| {
        let s = pl.state();
        left_home |= s.la_m > 0.05;
        if events
            .iter()
            .any(|e| matches!(e, PlantEvent::Touchdown { .. }))
        {
            landings += 1;
            if landings > 1 {
                assert_eq!(s.carriage, CarriageMode::Home, "landing {landings}: {s:?}");
            }
        }
    });
    assert!(landings >= 3 && left_home);
}

#[test]
fn carriage_stops_at_its_travel_limit() {
    let r = hop(&P, 0.7, 0.0, 20.0).unwrap();
    assert_eq!(r.la_max_m, P.la_max_m);
    assert!(r.stance.modes_seen.carriage(CarriageMode::Travel));
}

/// Halving the RK4 step moves the lift-off velocity by < 1e-9 m/s, also in stances with many
/// mode switches (stick, both slides, home and travel stops).
#[test]
fn halving_the_step_changes_liftoff_by_less_than_a_nanometre_per_second() {
    let cases = [
        (-1.5, 1.05), // slide+, stuck, slide-, home
        (-1.0, 6.0),
        (-2.0, 11.15), // travel, slide-, stuck, slide+, travel
        (-0.5, 3.0),
    ];
    for (v, u) in cases {
        let td = [0.0, P.l0_m, 0.0, v];
        let a = simulate_stance_with_step(&P, td, u, None, 1e-4).unwrap();
        let b = simulate_stance_with_step(&P, td, u, None, 5e-5).unwrap();
        let dv = (a.liftoff[3] - b.liftoff[3]).abs();
        let dt = (a.stance_time_s - b.stance_time_s).abs();
        assert!(dv < 1e-9, "v {v} u {u}: Δ lift-off velocity {dv}");
        assert!(dt < 1e-9, "v {v} u {u}: Δ stance time {dt}");
        assert_eq!(a.mode_sequence, b.mode_sequence);
    }
}

#[test]
fn recording_does_not_change_the_result() {
    let td = [0.0, P.l0_m, 0.0, -1.7];
    let plain = simulate_stance(&P, td, 7.0, None).unwrap();
    let rec = simulate_stance(&P, td, 7.0, Some(1e-3)).unwrap();
    assert_eq!(
        plain.liftoff.map(f64::to_bits),
        rec.liftoff.map(f64::to_bits)
    );
    assert!(plain.samples.is_empty());
    let first = rec.samples.first().unwrap();
    let last = rec.samples.last().unwrap();
    assert_eq!(first.x, td);
    assert_eq!(last.x, rec.liftoff);
    assert_eq!(last.t_s, rec.stance_time_s);
    let n_periodic = rec.samples.len() - 1;
    assert_eq!(n_periodic, (rec.stance_time_s / 1e-3).floor() as usize + 1);
    for (i, s) in rec.samples[..n_periodic].iter().enumerate() {
        assert!((s.t_s - i as f64 * 1e-3).abs() < 1e-15);
        let [la_m, l_m, _, _] = s.x;
        assert!(l_m <= P.l0_m && (0.0..=P.la_max_m).contains(&la_m));
    }
}
