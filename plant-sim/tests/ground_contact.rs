//! The compliant floor (a realism profile's `[ground]`) under either robot: what its damper
//! dissipates, the rigid limit, a floor that never pulls, the robot's weight on it; and the
//! planar robot on it with its leg upright is the 1D robot on it.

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

/// The two robots, each started at an apex of hip height `apex_m`: the 1D one, and the planar
/// one moving forward at the study's 0.66 m/s with its leg at the study's θ0 = −4.5°.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Robot {
    OneD,
    Planar,
}

const ROBOTS: [Robot; 2] = [Robot::OneD, Robot::Planar];

impl Robot {
    fn at(self, apex_m: f64) -> Plant {
        let start = PlanarStart {
            apex_m,
            dx_m_per_s: 0.66,
            theta_rad: theta0_rad(),
        };
        self.started(start)
    }

    fn started(self, start: PlanarStart) -> Plant {
        match self {
            Robot::OneD => Plant::new(P, Terrain::flat(), start.apex_m).unwrap(),
            Robot::Planar => {
                Plant::planar(PlanarParams::HOPPER_2D, Terrain::flat(), start).unwrap()
            }
        }
    }

    fn on_floor(self, apex_m: f64, contact: GroundContact) -> Plant {
        let mut plant = self.at(apex_m);
        plant.set_ground_contact(contact).unwrap();
        plant
    }
}

/// The planar robot with its leg upright and no forward speed: θ stays 0.
fn upright(apex_m: f64) -> Plant {
    let start = PlanarStart {
        apex_m,
        dx_m_per_s: 0.0,
        theta_rad: 0.0,
    };
    Robot::Planar.started(start)
}

fn on(mut plant: Plant, contact: GroundContact) -> Plant {
    plant.set_ground_contact(contact).unwrap();
    plant
}

/// The study's touchdown angle θ0 = −4.5°.
fn theta0_rad() -> f64 {
    -4.5f64.to_radians()
}

/// The planar robot's leg brought back to θ0 in flight (a PD law at 30 rad/s, critically
/// damped, as the study's flight law without its speed feedback), so that it keeps hopping;
/// none in stance, and none for the 1D robot.
fn flight_leg_torque_n_m(plant: &Plant) -> f64 {
    let s = plant.state();
    // The robot hopping in place (`upright`) keeps its leg upright.
    let target_rad = match s.hip_dx_m_per_s == 0.0 {
        true => 0.0,
        false => theta0_rad(),
    };
    match plant.planar_params() {
        Some(p) if s.phase == Phase::Flight => {
            let (w, zeta) = (30.0, 1.0);
            let v = w * w * (target_rad - s.theta_rad) - 2.0 * zeta * w * s.dtheta_rad_per_s;
            p.flight_inertia_kg_m2() * v
        }
        _ => 0.0,
    }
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
        let report = plant.advance_with_hip_torque(u, flight_leg_torque_n_m(plant), dt_s);
        assert!(
            report.rejected.is_none() && !report.work_limit_hit,
            "{report:?}"
        );
        let events: Vec<PlantEvent> = report.events().collect();
        each(plant, &events);
    }
}

/// The apexes and lift-off L̇s of `t_s` of hopping at `u_a`.
fn hops(mut plant: Plant, u_a: f64, t_s: f64) -> (Vec<f64>, Vec<f64>) {
    let (mut apexes, mut dls) = (Vec::new(), Vec::new());
    run(&mut plant, u_a, t_s, 1e-3, |_, ev| {
        for e in ev {
            match *e {
                PlantEvent::Apex { height_m, .. } => apexes.push(height_m),
                PlantEvent::Liftoff { dl_m_per_s, .. } => dls.push(dl_m_per_s),
                PlantEvent::Touchdown { .. } => {}
            }
        }
    });
    (apexes, dls)
}

/// The first apex after a hop at `u_a` and the lift-off's L̇.
fn first_hop(plant: Plant, u_a: f64) -> (f64, f64) {
    let (apexes, dls) = hops(plant, u_a, 1.5);
    (apexes[0], dls[0])
}

/// A drop at u = 0 from 0.1 m above touchdown: the foot hits the floor at 1.4 m/s, bounces on
/// it and the robot comes back up. What the plant books as the floor's dissipation is
/// ∫ cg·ṗ² dt with ṗ taken by finite differences of the floor's compression sampled every 2 µs
/// (on the foot and, after it left, on the recovering surface: the damper is the same), and
/// the ledger closes. The planar robot's foot also loses its horizontal speed at touchdown
/// (its grip: an impact in x only).
#[test]
fn a_drop_onto_the_floor_loses_what_its_damper_dissipates() {
    for robot in ROBOTS {
        drop_onto_the_floor(robot);
    }
}

fn drop_onto_the_floor(robot: Robot) {
    let contact = floor(1.5e5, 150.0);
    let mut plant = robot.on_floor(P.l0_m + 0.1, contact);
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
    assert!(booked_j > 0.5, "{robot:?}: {booked_j} J");
    assert!(
        releases >= 2,
        "{robot:?}: the foot bounced {releases} times"
    );
    assert!(
        (booked_j - predicted_j).abs() < 1e-3 * booked_j,
        "{robot:?}: booked {booked_j} J, ∫cg ṗ² {predicted_j} J"
    );
    assert!(worst_j < 1e-9, "{robot:?}: the ledger drifts {worst_j} J");
    let touchdown_j = plant.energy().touchdown_j;
    match robot {
        Robot::OneD => assert_eq!(touchdown_j, 0.0),
        // The grip stops only the foot's horizontal 0.66 m/s, the rigid ground all of its
        // velocity: less is lost, but something.
        Robot::Planar => {
            let mut rigid = robot.at(P.l0_m + 0.1);
            run(&mut rigid, 0.0, 0.2, 1e-3, |_, _| {});
            let rigid_j = rigid.energy().touchdown_j;
            assert!(
                touchdown_j > 0.01 && touchdown_j < 0.5 * rigid_j,
                "{touchdown_j} J, rigid {rigid_j} J"
            );
        }
    }
}

/// The rigid ground is the limit of a stiff floor damped enough not to throw the foot back: the
/// clipped Kelvin–Voigt floor returns the foot with a restitution set by its damping ratio ζ
/// alone (e^-2 ≈ 0.14 at ζ = 1), so ζ = 3 here, and kg grows tenfold at each step.
/// For the planar robot this checks its touchdown on the floor (the grip's impact in x, the floor
/// stopping the foot vertically) against the rigid touchdown map (the foot stopped dead).
#[test]
fn a_stiff_damped_floor_approaches_the_rigid_liftoff() {
    for robot in ROBOTS {
        stiff_damped_floor(robot);
    }
}

fn stiff_damped_floor(robot: Robot) {
    let (rigid_apex_m, rigid_dl) = first_hop(robot.at(0.7), 6.0);
    let mut last_err = f64::INFINITY;
    for kg in [1e5, 1e6, 1e7] {
        let (apex_m, dl) = first_hop(robot.on_floor(0.7, floor(kg, damping_for(kg, 3.0))), 6.0);
        let err = (dl - rigid_dl).abs();
        assert!(
            err < 0.2 * last_err,
            "{robot:?}, kg {kg}: lift-off L̇ off by {err} m/s"
        );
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
    for robot in ROBOTS {
        floor_never_pulls(robot);
    }
}

fn floor_never_pulls(robot: Robot) {
    let kg = 1.5e5;
    let mut plant = robot.on_floor(0.7, floor(kg, damping_for(kg, 3.0)));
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
    assert!(liftoffs >= 2, "{robot:?}: {liftoffs} lift-offs");
    assert!(min_n >= 0.0, "{robot:?}: {min_n} N");
}

/// At rest on the floor (u = 0, once the hops and then the body's bouncing on its leg have died
/// out, the leg held by its friction) the robot presses it by its weight: p = (ms + mf)·g / kg.
/// The planar robot stands upright (inclined, it falls over: it has no stance hip torque).
#[test]
fn the_robot_at_rest_presses_the_floor_by_its_weight() {
    let kg = 1e5;
    let contact = floor(kg, damping_for(kg, 1.0));
    for plant in [Robot::OneD.at(P.l0_m + 0.05), upright(P.l0_m + 0.05)] {
        rests_on_the_floor(on(plant, contact), kg);
    }
}

fn rests_on_the_floor(mut plant: Plant, kg: f64) {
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
fn a_bad_floor_or_a_second_floor_is_refused() {
    for robot in ROBOTS {
        let mut plant = robot.at(0.7);
        for (bad, name) in [
            (floor(-1.0, 100.0), "ground.stiffness_n_per_m"),
            (floor(f64::NAN, 100.0), "ground.stiffness_n_per_m"),
            (floor(1e5, -1.0), "ground.damping_n_s_per_m"),
        ] {
            let e = plant.set_ground_contact(bad).unwrap_err();
            assert!(
                matches!(e, PlantError::InvalidParam { name: n, .. } if n == name),
                "{robot:?}: {e}"
            );
        }
        plant.set_ground_contact(floor(1e5, 100.0)).unwrap();
        let e = plant.set_ground_contact(floor(1e5, 100.0)).unwrap_err();
        assert!(
            e.to_string().contains("on a compliant floor already"),
            "{e}"
        );
    }
}

/// With its leg upright (θ = θ̇ = 0, no forward speed) the planar robot on the floor is the 1D
/// robot on it: the foot's coupling to the leg's turn vanishes and the touchdown's grip has
/// nothing to stop. Not bit for bit (the planar field computes the foot's acceleration through
/// its mass matrix), so to 1e-9 over 3 s of hopping at 6 A with the foot bouncing.
#[test]
fn the_upright_planar_robot_on_the_floor_is_the_1d_robot_on_it() {
    let contact = floor(1.5e5, 150.0);
    let (apex_1d, dl_1d) = hops(Robot::OneD.on_floor(0.7, contact), 6.0, 3.0);
    let (apex_2d, dl_2d) = hops(on(upright(0.7), contact), 6.0, 3.0);
    assert!(apex_1d.len() >= 4, "{apex_1d:?}");
    assert_eq!((apex_1d.len(), dl_1d.len()), (apex_2d.len(), dl_2d.len()));
    for (a, b) in apex_1d.iter().zip(&apex_2d).chain(dl_1d.iter().zip(&dl_2d)) {
        assert!((a - b).abs() < 1e-9, "{a} vs {b}");
    }
}

/// Without damping the floor dissipates nothing: the foot bounces on it elastically, the robot
/// pushes off it with the rod on its stop (the floor's spring still pressed when the rod arrives)
/// and leaves it at zero compression; the floor's account stays at 0 and the ledger closes.
#[test]
fn an_undamped_floor_dissipates_nothing_and_pushes_the_robot_off() {
    for robot in ROBOTS {
        undamped_floor(robot);
    }
}

fn undamped_floor(robot: Robot) {
    let mut plant = robot.on_floor(0.7, floor(1e5, 0.0));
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
    assert!(liftoffs >= 2, "{robot:?}: {liftoffs} lift-offs");
    // The planar robot's foot, whose pad the inclined leg unloads sooner, is in the air when
    // the rod arrives: it lifts off at once.
    assert!(
        pushed_off || robot == Robot::Planar,
        "{robot:?} never pushed off"
    );
    assert!(
        plant.energy().ground_damping_j.abs() < 1e-9,
        "{:?}",
        plant.energy()
    );
    assert!(worst_j < 1e-5, "{robot:?}: the ledger drifts {worst_j} J");
}
