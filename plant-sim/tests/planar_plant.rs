//! The planar plant against physics and against the 1D plant: with friction off the energy
//! account closes over hops; with θ ≡ 0 (started upright, no hip torque) it takes the 1D plant's
//! steps exactly.

#![allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report

use control::ModelParams;
use control::planar::leg_angle::LegAngleLaw;
use control::planar::{FlightGains, PlanarParams};
use plant_sim::{Phase, PlanarStart, Plant, PlantEvent, Terrain};

/// A current profile that pumps energy in stance: u while the leg is in stance, 0 in flight.
fn current(stance: bool, t_s: f64) -> f64 {
    if stance {
        4.0 + 2.0 * (7.0 * t_s).sin()
    } else {
        0.0
    }
}

#[test]
fn energy_closes_to_1e6_j_over_hops_with_friction_off() {
    let model = ModelParams {
        b1_n_s_per_m: 0.0,
        f1_n: 0.0,
        b2_n_s_per_m: 0.0,
        f2_n: 0.0,
        ..ModelParams::HOPPER_C
    };
    let p = PlanarParams {
        model,
        ..PlanarParams::HOPPER_2D
    };
    let start = PlanarStart {
        apex_m: 0.65,
        dx_m_per_s: 0.6,
        theta_rad: -0.08,
    };
    let mut plant = Plant::planar(p, Terrain::new(3, 0.01).unwrap(), start).unwrap();
    let e0 = plant.energy().total_j();
    let (mut apexes, mut worst) = (0, 0.0f64);
    while apexes < 6 {
        let s = plant.state();
        assert!(s.t_s < 10.0, "no hops");
        let stance = s.phase == Phase::Stance;
        // A leg-swing torque in flight, passive in stance: both actuators do work.
        let tau = if stance {
            0.0
        } else {
            -3.0 * (s.theta_rad + 0.08) - 0.3 * s.dtheta_rad_per_s
        };
        let r = plant.advance_with_hip_torque(current(stance, s.t_s), tau, 1e-3);
        assert!(!r.fallen && r.rejected.is_none());
        apexes += r
            .events()
            .filter(|e| matches!(e, PlantEvent::Apex { .. }))
            .count();
        worst = worst.max((plant.energy().total_j() - e0).abs());
    }
    let e = plant.energy();
    // The test means something: energy went in and out of every store.
    assert!(e.actuator_work_j > 1.0 && e.leg_actuator_work_j.abs() > 1e-3);
    assert!(e.touchdown_j > 0.1 && e.liftoff_j > 0.1);
    eprintln!("energy drift over 6 hops: {worst:.3e} J");
    assert!(worst < 1e-6, "energy drift {worst} J");
}

/// With the true (stick–slip) friction the account closes too: every loss is booked.
#[test]
fn energy_closes_with_stick_slip_friction() {
    let start = PlanarStart {
        apex_m: 0.62,
        dx_m_per_s: 0.7,
        theta_rad: -0.08,
    };
    let p = PlanarParams::HOPPER_2D;
    let law = LegAngleLaw::new(&p, FlightGains::HOPPER_2D);
    let mut plant = Plant::planar(p, Terrain::new(9, 0.01).unwrap(), start).unwrap();
    let e0 = plant.energy().total_j();
    let mut worst = 0.0f64;
    while plant.state().t_s < 3.0 {
        let s = plant.state();
        let stance = s.phase == Phase::Stance;
        let tau = if stance {
            0.0
        } else {
            law.torque_n_m(s.theta_rad, s.dtheta_rad_per_s, s.hip_dx_m_per_s)
        };
        let r = plant.advance_with_hip_torque(current(stance, s.t_s), tau, 1e-3);
        assert!(!r.fallen && r.rejected.is_none());
        worst = worst.max((plant.energy().total_j() - e0).abs());
    }
    let e = plant.energy();
    assert!(e.f1_j > 0.1 && e.f2_j > 0.01 && e.b1_j > 0.1, "{e:?}");
    assert!(worst < 1e-6, "energy drift {worst} J");
}

/// The planar robot started upright at rest over `terrain`: with no hip torque θ stays 0.
fn upright(terrain: Terrain) -> Plant {
    let start = PlanarStart {
        apex_m: 0.65,
        dx_m_per_s: 0.0,
        theta_rad: 0.0,
    };
    Plant::planar(PlanarParams::HOPPER_2D, terrain, start).unwrap()
}

/// Lift-off velocities and apexes of `plant` under the stance current, hop by hop.
fn hops(mut plant: Plant, n: usize) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    let mut lo = f64::NAN;
    while out.len() < n {
        let s = plant.state();
        assert_eq!(s.theta_rad, 0.0);
        let r = plant.advance(current(s.phase == Phase::Stance, s.t_s), 1e-3);
        for e in r.events() {
            match e {
                PlantEvent::Liftoff { dl_m_per_s, .. } => lo = dl_m_per_s,
                PlantEvent::Apex { height_m, .. } => out.push((lo, height_m)),
                PlantEvent::Touchdown { .. } => {}
            }
        }
    }
    out
}

/// Every control sample's state of both robots over `n_s`.
fn samples(n_s: f64, terrain: Terrain) -> Vec<(plant_sim::PlantState, plant_sim::PlantState)> {
    let mut one = Plant::new(ModelParams::HOPPER_C, terrain, 0.65).unwrap();
    let mut two = upright(terrain);
    let mut out = Vec::new();
    while one.state().t_s < n_s {
        let s = one.state();
        out.push((s, two.state()));
        let u = current(s.phase == Phase::Stance, s.t_s);
        one.advance(u, 1e-3);
        two.advance(u, 1e-3);
    }
    out
}

#[test]
fn with_theta_zero_every_sample_of_the_1d_plant_is_reproduced_bit_for_bit() {
    let both = samples(2.5, Terrain::new(7, 0.01).unwrap());
    assert!(both.len() >= 2500);
    // The whole state: the 1D robot's x, ẋ, θ, θ̇ are 0 and so are the upright planar robot's.
    let first_diff = both.iter().position(|(a, b)| a != b);
    assert_eq!(first_diff, None, "first differing sample");
    assert!(both.iter().any(|(a, _)| a.phase == Phase::Stance));
}

#[test]
fn with_theta_zero_the_1d_plant_is_reproduced_bit_for_bit() {
    let terrain = Terrain::new(5, 0.01).unwrap();
    let one_d = hops(Plant::new(ModelParams::HOPPER_C, terrain, 0.65).unwrap(), 5);
    let two_d = hops(upright(terrain), 5);
    // The same arithmetic (see plant_sim::planar's R): equal to the last bit, not merely close.
    assert_eq!(one_d, two_d);
    assert!(one_d.iter().all(|(lo, apex)| *lo > 0.5 && *apex > 0.55));
}
