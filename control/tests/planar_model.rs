//! The planar equations of motion against their Lagrangian and the impact laws:
//! * with friction off, the rate of change of the energy (T + V of docs/model-2d.md) along the
//!   equations equals the actuators' power γ u L̇a + τ θ̇, in stance and in flight (central
//!   differences of the energy functions, so a wrong coefficient in an equation shows);
//! * the touchdown map conserves the angular momentum about the contact point and keeps the hip's
//!   radial velocity; the lift-off map conserves linear momentum and the leg's angular momentum
//!   about the hip; both lose energy, never gain it; at θ = 0 both are the 1D maps;
//! * the flight PFL torque gives θ̈ = v exactly; eq. (17) and the energy offset reduce to 1D at θ = 0.

#![allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report

use control::ModelParams;
use control::planar::dynamics::{
    FlightState, StanceState2d, flight_accel, flight_energy, liftoff, stance_accel, stance_energy,
    touchdown,
};
use control::planar::leg_angle::LegAngleLaw;
use control::planar::{FlightGains, PlanarParams, correction};

fn frictionless() -> PlanarParams {
    PlanarParams {
        model: ModelParams {
            b1_n_s_per_m: 0.0,
            f1_n: 0.0,
            b2_n_s_per_m: 0.0,
            f2_n: 0.0,
            ..ModelParams::HOPPER_C
        },
        ..PlanarParams::HOPPER_2D
    }
}

/// A spread of states: `i` picks angles, rates and lengths over the range a hop visits.
fn stance(i: usize) -> StanceState2d {
    let f = i as f64;
    StanceState2d {
        la_m: 0.01 + 0.008 * (f % 7.0),
        l_m: 0.45 + 0.012 * (f % 6.0),
        theta_rad: -0.2 + 0.037 * (f % 11.0),
        dla_m_per_s: -0.4 + 0.13 * (f % 5.0),
        dl_m_per_s: -1.5 + 0.31 * (f % 9.0),
        dtheta_rad_per_s: -0.5 + 0.29 * (f % 8.0),
    }
}

fn flight(i: usize) -> FlightState {
    let f = i as f64;
    FlightState {
        x_m: 0.1 * f,
        y_m: 0.6 + 0.01 * (f % 5.0),
        theta_rad: -0.2 + 0.037 * (f % 11.0),
        la_m: 0.01 * (f % 4.0),
        dx_m_per_s: 0.2 + 0.11 * (f % 7.0),
        dy_m_per_s: -1.8 + 0.4 * (f % 9.0),
        dtheta_rad_per_s: -2.0 + 0.5 * (f % 8.0),
        dla_m_per_s: -0.3 + 0.1 * (f % 6.0),
    }
}

#[test]
fn stance_energy_changes_at_the_actuators_power() {
    let p = frictionless();
    let (u, tau, h) = (5.0, 0.7, 1e-6);
    for i in 0..60 {
        let s = stance(i);
        let a = stance_accel(&p, &s, u, tau, 0.0, 0.0);
        let step = |k: f64| StanceState2d {
            la_m: s.la_m + k * s.dla_m_per_s,
            l_m: s.l_m + k * s.dl_m_per_s,
            theta_rad: s.theta_rad + k * s.dtheta_rad_per_s,
            dla_m_per_s: s.dla_m_per_s + k * a.ddla_m_per_s2,
            dl_m_per_s: s.dl_m_per_s + k * a.ddl_m_per_s2,
            dtheta_rad_per_s: s.dtheta_rad_per_s + k * a.ddtheta_rad_per_s2,
        };
        let e = |k: f64| stance_energy(&p, &step(k), 0.01).total_j();
        let rate = (e(h) - e(-h)) / (2.0 * h);
        let power = p.model.gamma_n_per_a * u * s.dla_m_per_s + tau * s.dtheta_rad_per_s;
        assert!(
            (rate - power).abs() < 1e-5 * (1.0 + power.abs()),
            "{i}: {rate} vs {power}"
        );
    }
}

#[test]
fn flight_energy_changes_at_the_actuators_power() {
    let p = frictionless();
    let (u, tau, h) = (3.0, -1.3, 1e-6);
    for i in 0..60 {
        let f = flight(i);
        let a = flight_accel(&p, &f, u, tau, 0.0);
        let step = |k: f64| FlightState {
            x_m: f.x_m + k * f.dx_m_per_s,
            y_m: f.y_m + k * f.dy_m_per_s,
            theta_rad: f.theta_rad + k * f.dtheta_rad_per_s,
            la_m: f.la_m + k * f.dla_m_per_s,
            dx_m_per_s: f.dx_m_per_s + k * a.ddx_m_per_s2,
            dy_m_per_s: f.dy_m_per_s + k * a.ddy_m_per_s2,
            dtheta_rad_per_s: f.dtheta_rad_per_s + k * a.ddtheta_rad_per_s2,
            dla_m_per_s: f.dla_m_per_s + k * a.ddla_m_per_s2,
        };
        let e = |k: f64| flight_energy(&p, &step(k)).total_j();
        let rate = (e(h) - e(-h)) / (2.0 * h);
        let power = p.model.gamma_n_per_a * u * f.dla_m_per_s + tau * f.dtheta_rad_per_s;
        assert!(
            (rate - power).abs() < 1e-5 * (1.0 + power.abs()),
            "{i}: {rate} vs {power}"
        );
    }
}

/// Body and leg as point-like bodies: (mass, position, velocity) and the leg's spin inertia.
struct Bodies {
    hip: ([f64; 2], [f64; 2]),
    leg: ([f64; 2], [f64; 2]),
    spin: f64,
}

fn bodies_in_flight(p: &PlanarParams, f: &FlightState) -> Bodies {
    let (s, c) = f.theta_rad.sin_cos();
    let d = p.leg.com_from_hip_m;
    let w = f.dtheta_rad_per_s;
    Bodies {
        hip: ([f.x_m, f.y_m], [f.dx_m_per_s, f.dy_m_per_s]),
        leg: (
            [f.x_m - d * s, f.y_m - d * c],
            [f.dx_m_per_s - d * c * w, f.dy_m_per_s + d * s * w],
        ),
        spin: w,
    }
}

fn bodies_in_stance(p: &PlanarParams, s: &StanceState2d, foot: [f64; 2]) -> Bodies {
    let (sn, c) = s.theta_rad.sin_cos();
    let (l, dl, w) = (s.l_m, s.dl_m_per_s, s.dtheta_rad_per_s);
    let d = p.com_from_foot_m();
    Bodies {
        hip: (
            [foot[0] + l * sn, foot[1] + l * c],
            [dl * sn + l * w * c, dl * c - l * w * sn],
        ),
        leg: (
            [foot[0] + d * sn, foot[1] + d * c],
            [d * w * c, -d * w * sn],
        ),
        spin: w,
    }
}

/// Angular momentum about `o` (counter-clockwise positive; θ̇ > 0 turns the leg clockwise).
fn angular_momentum(p: &PlanarParams, b: &Bodies, o: [f64; 2]) -> f64 {
    let cross = |(r, v): ([f64; 2], [f64; 2])| (r[0] - o[0]) * v[1] - (r[1] - o[1]) * v[0];
    p.model.ms_kg * cross(b.hip) + p.leg_mass_kg() * cross(b.leg) - p.inertia_com_kg_m2() * b.spin
}

fn momentum(p: &PlanarParams, b: &Bodies) -> [f64; 2] {
    let (ms, ml) = (p.model.ms_kg, p.leg_mass_kg());
    [
        ms * b.hip.1[0] + ml * b.leg.1[0],
        ms * b.hip.1[1] + ml * b.leg.1[1],
    ]
}

/// A leg with inertia about its own centre too, so that every term of the impact maps counts.
fn with_leg_inertia() -> PlanarParams {
    PlanarParams {
        leg: control::planar::LegParams {
            com_from_hip_m: 0.2,
            inertia_hip_kg_m2: 0.06,
        },
        ..PlanarParams::HOPPER_2D
    }
}

#[test]
fn touchdown_conserves_the_angular_momentum_about_the_foot() {
    let p = with_leg_inertia();
    for i in 0..40 {
        let mut f = flight(i);
        f.dy_m_per_s = -f.dy_m_per_s.abs() - 0.1;
        let td = touchdown(&p, &f);
        let foot = [td.foot_x_m, f.y_m - p.model.l0_m * f.theta_rad.cos()];
        let before = bodies_in_flight(&p, &f);
        let after = bodies_in_stance(&p, &td.stance, foot);
        let (h0, h1) = (
            angular_momentum(&p, &before, foot),
            angular_momentum(&p, &after, foot),
        );
        assert!((h0 - h1).abs() < 1e-12, "{i}: {h0} vs {h1}");
        let e = [f.theta_rad.sin(), f.theta_rad.cos()];
        let radial = |b: &Bodies| b.hip.1[0] * e[0] + b.hip.1[1] * e[1];
        assert!((radial(&before) - radial(&after)).abs() < 1e-12);
        assert!(td.loss_j >= -1e-12, "{i}: gained {}", -td.loss_j);
    }
}

#[test]
fn liftoff_conserves_momentum_and_the_legs_angular_momentum_about_the_hip() {
    let p = with_leg_inertia();
    for i in 0..40 {
        let mut s = stance(i);
        s.l_m = p.model.l0_m;
        s.dl_m_per_s = s.dl_m_per_s.abs() + 0.1;
        let foot = [0.3, 0.01];
        let lo = liftoff(&p, &s, foot[0], foot[1]);
        let before = bodies_in_stance(&p, &s, foot);
        let after = bodies_in_flight(&p, &lo.flight);
        let (m0, m1) = (momentum(&p, &before), momentum(&p, &after));
        assert!(
            (m0[0] - m1[0]).abs() < 1e-12 && (m0[1] - m1[1]).abs() < 1e-12,
            "{i}"
        );
        let hip = before.hip.0;
        let leg_only = |b: &Bodies| Bodies {
            hip: (hip, [0.0, 0.0]),
            leg: b.leg,
            spin: b.spin,
        };
        let h0 = angular_momentum(&p, &leg_only(&before), hip);
        let h1 = angular_momentum(&p, &leg_only(&after), hip);
        assert!((h0 - h1).abs() < 1e-12, "{i}: {h0} vs {h1}");
        assert!(lo.loss_j >= -1e-12, "{i}: gained {}", -lo.loss_j);
    }
}

#[test]
fn at_theta_zero_the_maps_are_the_1d_maps() {
    let p = PlanarParams::HOPPER_2D;
    let m = &p.model;
    let f = FlightState {
        y_m: 0.56,
        dy_m_per_s: -1.3,
        ..FlightState::default()
    };
    let td = touchdown(&p, &f);
    assert_eq!(td.stance.dl_m_per_s, -1.3);
    assert_eq!(td.stance.dtheta_rad_per_s, 0.0);
    assert!((td.loss_j - 0.5 * m.mf_kg * 1.3 * 1.3).abs() < 1e-12);
    let s = StanceState2d {
        l_m: m.l0_m,
        dl_m_per_s: 2.0,
        ..StanceState2d::default()
    };
    let lo = liftoff(&p, &s, 0.0, 0.0);
    assert_eq!(
        lo.flight.dy_m_per_s,
        control::flight::velocity_after_liftoff(m, 2.0)
    );
    assert_eq!(
        (lo.flight.dx_m_per_s, lo.flight.dtheta_rad_per_s),
        (0.0, 0.0)
    );
}

#[test]
fn the_flight_pfl_torque_gives_the_linear_error_dynamics() {
    let p = PlanarParams::HOPPER_2D;
    let gains = FlightGains {
        tau_max_n_m: 1e9,
        ..FlightGains::HOPPER_2D
    };
    let law = LegAngleLaw::new(&p, gains);
    for i in 0..40 {
        let f = flight(i);
        let tau = law.torque_n_m(f.theta_rad, f.dtheta_rad_per_s, f.dx_m_per_s);
        let a = flight_accel(&p, &f, 0.0, tau, 0.0);
        let r = gains.theta0_rad + gains.k_rad_s_per_m * (gains.xdot_ref_m_per_s - f.dx_m_per_s);
        let w = gains.omega_rad_per_s;
        let v = w * w * (r - f.theta_rad) - 2.0 * gains.zeta * w * f.dtheta_rad_per_s;
        assert!(
            (a.ddtheta_rad_per_s2 - v).abs() < 1e-9 * (1.0 + v.abs()),
            "{i}"
        );
    }
    // Saturation holds the torque inside its limit.
    let limited = LegAngleLaw::new(&p, FlightGains::HOPPER_2D);
    assert_eq!(
        limited.torque_n_m(3.0, 0.0, 0.0),
        -FlightGains::HOPPER_2D.tau_max_n_m
    );
}

#[test]
fn the_energy_offset_vanishes_for_an_upright_leg_and_is_a_deficit_when_inclined() {
    let p = PlanarParams::HOPPER_2D;
    let h = 0.66;
    let aim = |theta_td_rad, dtheta_td_rad_per_s| correction::Aim {
        h_des_m: h,
        ground_m: 0.004,
        theta_td_rad,
        dtheta_td_rad_per_s,
    };
    assert!(correction::energy_offset_j(&p, &aim(0.0, 0.0)).abs() < 1e-12);
    assert_eq!(correction::corrected_target_m(&p, &aim(0.0, 0.0)), h);
    let e = correction::energy_offset_j(&p, &aim(-0.08, 1.2));
    assert!(e < 0.0);
    assert!(correction::corrected_target_m(&p, &aim(-0.08, 1.2)) > h);
}
