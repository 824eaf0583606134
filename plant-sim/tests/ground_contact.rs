//! The compliant floor (a realism profile's `[ground]`): what its damper dissipates, the rigid
//! limit, a floor that never pulls, the robot's weight on it, and the planar plant's refusal.

#![allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report

use control::ModelParams;
use control::planar::PlanarParams;
use plant_sim::{GroundContact, Phase, PlanarStart, Plant, PlantError, PlantEvent, Terrain};

const P: ModelParams = ModelParams::HOPPER_C;

fn floor(stiffness_n_per_m: f64, damping_n_s_per_m: f64) -> GroundContact {
    GroundContact {
        stiffness_n_per_m,
        damping_n_s_per_m,
    }
}

/// The damping of a floor of stiffness `kg` that gives the foot alone the damping ratio `zeta`.
fn damping_for(kg: f64, zeta: f64) -> f64 {
    2.0 * zeta * (kg * P.mf_kg).sqrt()
}

fn on_floor(apex_m: f64, contact: GroundContact) -> Plant {
    let mut plant = Plant::new(P, Terrain::flat(), apex_m).unwrap();
    plant.set_ground_contact(contact).unwrap();
    plant
}

/// Steps `plant` for `t_s` in periods of `dt_s`, `u_a` held in stance and 0 in flight; calls
/// `each` after every period with its events.
fn run(
    plant: &mut Plant,
    u_a: f64,
    t_s: f64,
    dt_s: f64,
    mut each: impl FnMut(&Plant, &[PlantEvent]),
) {
    let n = (t_s / dt_s).round() as usize;
    for _ in 0..n {
        let u = if plant.state().phase == Phase::Stance {
            u_a
        } else {
            0.0
        };
        let report = plant.advance(u, dt_s);
        assert!(
            report.rejected.is_none() && !report.work_limit_hit,
            "{report:?}"
        );
        let events: Vec<PlantEvent> = report.events().collect();
        each(plant, &events);
    }
}

/// The first apex after a hop at `u_a` and the lift-off's L̇.
fn first_hop(mut plant: Plant, u_a: f64) -> (f64, f64) {
    let (mut apex, mut dl) = (None, None);
    run(&mut plant, u_a, 1.5, 1e-3, |_, ev| {
        for e in ev {
            match *e {
                PlantEvent::Apex { height_m, .. } => apex = apex.or(Some(height_m)),
                PlantEvent::Liftoff { dl_m_per_s, .. } => dl = dl.or(Some(dl_m_per_s)),
                PlantEvent::Touchdown { .. } => {}
            }
        }
    });
    (apex.unwrap(), dl.unwrap())
}

/// A drop at u = 0 from 0.1 m above touchdown: the foot hits the floor at 1.4 m/s, bounces on
/// it and the robot comes back up. What the plant books as the floor's dissipation is
/// ∫ cg·ṗ² dt with ṗ taken by finite differences of the floor's compression sampled every 2 µs
/// (on the foot and, after it left, on the recovering surface: the damper is the same), and
/// the ledger closes.
#[test]
fn a_drop_onto_the_floor_loses_what_its_damper_dissipates() {
    let contact = floor(1.5e5, 150.0);
    let mut plant = on_floor(P.l0_m + 0.1, contact);
    let e0 = plant.energy().total_j();
    let dt_s = 2e-6;
    let mut last = plant.floor().unwrap().compression_m;
    let (mut predicted_j, mut worst_j, mut releases) = (0.0, 0.0f64, 0);
    let mut was_on = false;
    run(&mut plant, 0.0, 0.5, dt_s, |pl, _| {
        let f = pl.floor().unwrap();
        let dp = f.compression_m - last;
        predicted_j += contact.damping_n_s_per_m * dp * dp / dt_s;
        last = f.compression_m;
        releases += usize::from(was_on && !f.foot_on_floor);
        was_on = f.foot_on_floor;
        worst_j = worst_j.max((pl.energy().total_j() - e0).abs());
    });
    let booked_j = plant.energy().ground_damping_j;
    // The foot's own ½·mf·v² ≈ 0.95 J is the rigid ground's touchdown loss; the bounces and
    // the push-off add to it.
    assert!(booked_j > 0.5, "{booked_j} J");
    assert!(releases >= 2, "the foot bounced {releases} times");
    assert!(
        (booked_j - predicted_j).abs() < 1e-3 * booked_j,
        "booked {booked_j} J, ∫cg ṗ² {predicted_j} J"
    );
    assert!(worst_j < 1e-9, "the ledger drifts {worst_j} J");
    assert_eq!(plant.energy().touchdown_j, 0.0);
}

/// The rigid ground is the limit of a stiff floor damped enough not to throw the foot back: the
/// clipped Kelvin–Voigt floor returns the foot with a restitution set by its damping ratio ζ
/// alone (e^-2 ≈ 0.14 at ζ = 1), so ζ = 3 here, and kg grows tenfold at each step.
#[test]
fn a_stiff_damped_floor_approaches_the_rigid_liftoff() {
    let (rigid_apex_m, rigid_dl) = first_hop(Plant::new(P, Terrain::flat(), 0.7).unwrap(), 6.0);
    let mut last_err = f64::INFINITY;
    for kg in [1e5, 1e6, 1e7] {
        let (apex_m, dl) = first_hop(on_floor(0.7, floor(kg, damping_for(kg, 3.0))), 6.0);
        let err = (dl - rigid_dl).abs();
        assert!(err < 0.2 * last_err, "kg {kg}: lift-off L̇ off by {err} m/s");
        last_err = err;
        if kg == 1e7 {
            assert!(err < 1e-3, "{err} m/s");
            assert!(
                (apex_m - rigid_apex_m).abs() < 1e-4,
                "apex {apex_m} vs {rigid_apex_m}"
            );
        }
    }
}

/// A heavily damped floor would pull the foot back as it leaves (kg·p + cg·ṗ < 0 while the
/// floor is still pressed); it lets go instead: the normal force is never negative, and at each
/// lift-off the floor is left pressed, recovering on its own.
#[test]
fn the_floor_never_pulls_the_foot() {
    let kg = 1.5e5;
    let mut plant = on_floor(0.7, floor(kg, damping_for(kg, 3.0)));
    let (mut liftoffs, mut min_n) = (0, f64::INFINITY);
    run(&mut plant, 6.0, 2.0, 1e-4, |pl, events| {
        let f = pl.floor().unwrap();
        min_n = min_n.min(f.normal_n);
        if events
            .iter()
            .any(|e| matches!(e, PlantEvent::Liftoff { .. }))
        {
            liftoffs += 1;
            assert!(!f.foot_on_floor && f.normal_n == 0.0);
            assert!(f.compression_m > 1e-5, "left at {} m", f.compression_m);
        }
    });
    assert!(liftoffs >= 2, "{liftoffs} lift-offs");
    assert!(min_n >= 0.0, "{min_n} N");
}

/// At rest on the floor (u = 0, once the hops and then the body's bouncing on its leg have died
/// out, the leg held by its friction) the robot presses it by its weight: p = (ms + mf)·g / kg.
#[test]
fn the_robot_at_rest_presses_the_floor_by_its_weight() {
    let kg = 1e5;
    let mut plant = on_floor(P.l0_m + 0.05, floor(kg, damping_for(kg, 1.0)));
    run(&mut plant, 0.0, 40.0, 1e-2, |_, _| {});
    let (s, f) = (plant.state(), plant.floor().unwrap());
    let weight_n = (P.ms_kg + P.mf_kg) * P.g_m_per_s2;
    assert_eq!(s.phase, Phase::Stance);
    assert!(s.hip_dy_m_per_s.abs() < 1e-9, "{}", s.hip_dy_m_per_s);
    let want_m = weight_n / kg;
    assert!(
        (f.compression_m - want_m).abs() < 1e-9 * want_m,
        "{} m vs {want_m} m",
        f.compression_m
    );
    assert!((f.normal_n - weight_n).abs() < 1e-6 * weight_n);
}

#[test]
fn a_bad_floor_or_the_planar_robot_is_refused() {
    let mut plant = Plant::new(P, Terrain::flat(), 0.7).unwrap();
    for (bad, name) in [
        (floor(-1.0, 100.0), "ground.stiffness_n_per_m"),
        (floor(f64::NAN, 100.0), "ground.stiffness_n_per_m"),
        (floor(1e5, -1.0), "ground.damping_n_s_per_m"),
    ] {
        let e = plant.set_ground_contact(bad).unwrap_err();
        assert!(
            matches!(e, PlantError::InvalidParam { name: n, .. } if n == name),
            "{e}"
        );
    }
    let start = PlanarStart {
        apex_m: 0.7,
        dx_m_per_s: 0.5,
        theta_rad: 0.0,
    };
    let mut planar = Plant::planar(PlanarParams::HOPPER_2D, Terrain::flat(), start).unwrap();
    let e = planar.set_ground_contact(floor(1e5, 100.0)).unwrap_err();
    assert!(
        e.to_string()
            .contains("planar plant has the rigid ground contact only"),
        "{e}"
    );
}

/// Without damping the floor dissipates nothing: the foot bounces on it elastically, the robot
/// pushes off it with the rod on its stop (the floor's spring still pressed when the rod arrives)
/// and leaves it at zero compression; the floor's account stays at 0 and the ledger closes.
#[test]
fn an_undamped_floor_dissipates_nothing_and_pushes_the_robot_off() {
    let mut plant = on_floor(0.7, floor(1e5, 0.0));
    let e0 = plant.energy().total_j();
    let (mut pushed_off, mut liftoffs, mut worst_j) = (false, 0, 0.0f64);
    run(&mut plant, 6.0, 2.0, 1e-4, |pl, events| {
        let (s, f) = (pl.state(), pl.floor().unwrap());
        pushed_off |= s.leg == Some(plant_sim::LegMode::AtStop) && f.normal_n > 0.0;
        if events
            .iter()
            .any(|e| matches!(e, PlantEvent::Liftoff { .. }))
        {
            liftoffs += 1;
            assert!(
                f.compression_m.abs() < 1e-12,
                "left at {} m",
                f.compression_m
            );
        }
        worst_j = worst_j.max((pl.energy().total_j() - e0).abs());
    });
    assert!(
        pushed_off && liftoffs >= 2,
        "pushed off {pushed_off}, {liftoffs} lift-offs"
    );
    assert!(
        plant.energy().ground_damping_j.abs() < 1e-9,
        "{:?}",
        plant.energy()
    );
    assert!(worst_j < 1e-5, "the ledger drifts {worst_j} J");
}
