//! The equations of motion of the planar hopper as pure functions (docs/model-2d.md derives them
//! from the Lagrangian). No mode logic here: the caller (the plant) says which Coulomb force acts,
//! holds stuck coordinates, and locates the events; these functions only evaluate.
//!
//! Stance (foot pinned at (x_f, y_g), coordinates L, θ, La):
//! ```text
//! m_s L̈            = m_s L θ̇² − m_s g cos θ + k s − b2 L̇ − F2
//! (m_s L² + I_f) θ̈ = (m_s L + m_l d_f) g sin θ − 2 m_s L L̇ θ̇ + τ
//! m_e L̈a           = −k s + γ u − b1 L̇a − F1,        s = c + La + L0 − L
//! ```
//! Flight (rod on its stop, coordinates x, y, θ, La; τ the hip torque on the leg):
//! ```text
//! I_eff θ̈ = τ,  ẍ = m_l d_l (cos θ θ̈ − sin θ θ̇²)/M,  ÿ = −g − m_l d_l (sin θ θ̈ + cos θ θ̇²)/M
//! m_e L̈a = −k (c + La) + γ u − b1 L̇a − F1
//! ```
//! with M = m_s + m_l, d_l the leg's centre of mass from the hip, d_f = L0 − d_l from the foot,
//! I_f the leg's inertia about the foot and I_eff = I_hip − (m_l d_l)²/M.

use super::params::PlanarParams;
use crate::stance_state::StanceState;

/// The stance state: foot on the ground, leg free to turn about it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StanceState2d {
    pub la_m: f64,
    pub l_m: f64,
    pub theta_rad: f64,
    pub dla_m_per_s: f64,
    pub dl_m_per_s: f64,
    pub dtheta_rad_per_s: f64,
}

impl StanceState2d {
    /// The leg's state (La, L and their rates) with the leg angle θ and its rate.
    pub fn from_leg(leg: &StanceState, theta_rad: f64, dtheta_rad_per_s: f64) -> Self {
        StanceState2d {
            la_m: leg.la_m,
            l_m: leg.l_m,
            theta_rad,
            dla_m_per_s: leg.dla_m_per_s,
            dl_m_per_s: leg.dl_m_per_s,
            dtheta_rad_per_s,
        }
    }
}

/// The planar stance state of a state sample (hopper/state).
impl From<&ipc_types::StateSample> for StanceState2d {
    fn from(s: &ipc_types::StateSample) -> Self {
        StanceState2d::from_leg(&StanceState::from(s), s.theta_rad, s.dtheta_rad_per_s)
    }
}

/// The flight state: hip position and velocity, leg angle, carriage; the rod on its stop (L = L0).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FlightState {
    pub x_m: f64,
    pub y_m: f64,
    pub theta_rad: f64,
    pub la_m: f64,
    pub dx_m_per_s: f64,
    pub dy_m_per_s: f64,
    pub dtheta_rad_per_s: f64,
    pub dla_m_per_s: f64,
}

/// Second derivatives in stance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StanceAccel {
    pub ddla_m_per_s2: f64,
    pub ddl_m_per_s2: f64,
    pub ddtheta_rad_per_s2: f64,
}

/// Second derivatives in flight.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlightAccel {
    pub ddx_m_per_s2: f64,
    pub ddy_m_per_s2: f64,
    pub ddtheta_rad_per_s2: f64,
    pub ddla_m_per_s2: f64,
}

/// Kinetic, gravitational and spring energy; potential energy from height 0 (world frame).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MechanicalEnergy {
    pub kinetic_j: f64,
    pub potential_j: f64,
    pub spring_j: f64,
}

impl MechanicalEnergy {
    pub fn total_j(&self) -> f64 {
        self.kinetic_j + self.potential_j + self.spring_j
    }
}

/// The state just after touchdown, with the kinetic energy the impact took.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Touchdown {
    pub stance: StanceState2d,
    /// Where the foot is pinned.
    pub foot_x_m: f64,
    pub loss_j: f64,
}

/// The state just after lift-off, with the kinetic energy the rod-stop impact took.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Liftoff {
    pub flight: FlightState,
    pub loss_j: f64,
}

/// Spring compression s = c + La + L0 − L.
pub fn spring_compression_m(p: &PlanarParams, la_m: f64, l_m: f64) -> f64 {
    p.model.c_m + la_m + p.model.l0_m - l_m
}

/// Net force on the carriage other than friction: −k s + γ u.
pub fn carriage_force_n(p: &PlanarParams, la_m: f64, l_m: f64, u_a: f64) -> f64 {
    -p.model.k_n_per_m * spring_compression_m(p, la_m, l_m) + p.model.gamma_n_per_a * u_a
}

/// Net radial force on the sprung mass in stance other than friction: spring, gravity's radial
/// part and the centrifugal term, k s − m_s g cos θ + m_s L θ̇².
pub fn stance_leg_force_n(p: &PlanarParams, s: &StanceState2d) -> f64 {
    let m = &p.model;
    m.k_n_per_m * spring_compression_m(p, s.la_m, s.l_m)
        - m.ms_kg * m.g_m_per_s2 * s.theta_rad.cos()
        + m.ms_kg * s.l_m * s.dtheta_rad_per_s * s.dtheta_rad_per_s
}

/// θ̈ in stance: the leg as an inverted pendulum about the foot, with the sprung mass at
/// distance L (Coriolis term from the changing L), under hip torque `tau_n_m` (0: passive).
pub fn stance_theta_accel(p: &PlanarParams, s: &StanceState2d, tau_n_m: f64) -> f64 {
    let m = &p.model;
    let inertia = m.ms_kg * s.l_m * s.l_m + p.inertia_foot_kg_m2();
    let gravity = (m.ms_kg * s.l_m + p.leg_mass_kg() * p.com_from_foot_m()) * m.g_m_per_s2;
    (gravity * s.theta_rad.sin() - 2.0 * m.ms_kg * s.l_m * s.dl_m_per_s * s.dtheta_rad_per_s
        + tau_n_m)
        / inertia
}

/// Stance accelerations; `f1_coulomb_n`, `f2_coulomb_n` are the Coulomb forces acting against
/// the carriage's and the leg's motion (f·sgn(v), or a smoothing of it); `tau_n_m` the hip torque.
pub fn stance_accel(
    p: &PlanarParams,
    s: &StanceState2d,
    u_a: f64,
    tau_n_m: f64,
    f1_coulomb_n: f64,
    f2_coulomb_n: f64,
) -> StanceAccel {
    let m = &p.model;
    let carriage =
        carriage_force_n(p, s.la_m, s.l_m, u_a) - m.b1_n_s_per_m * s.dla_m_per_s - f1_coulomb_n;
    let leg = stance_leg_force_n(p, s) - m.b2_n_s_per_m * s.dl_m_per_s - f2_coulomb_n;
    StanceAccel {
        ddla_m_per_s2: carriage / m.me_kg,
        ddl_m_per_s2: leg / m.ms_kg,
        ddtheta_rad_per_s2: stance_theta_accel(p, s, tau_n_m),
    }
}

/// Flight accelerations under hip torque `tau_n_m` (on the leg; the body lock takes the reaction).
pub fn flight_accel(
    p: &PlanarParams,
    f: &FlightState,
    u_a: f64,
    tau_n_m: f64,
    f1_coulomb_n: f64,
) -> FlightAccel {
    let m = &p.model;
    let md_over_m = p.leg_mass_kg() * p.leg.com_from_hip_m / p.total_mass_kg();
    let (sin, cos) = f.theta_rad.sin_cos();
    let w2 = f.dtheta_rad_per_s * f.dtheta_rad_per_s;
    let ddtheta = tau_n_m / p.flight_inertia_kg_m2();
    let carriage =
        carriage_force_n(p, f.la_m, m.l0_m, u_a) - m.b1_n_s_per_m * f.dla_m_per_s - f1_coulomb_n;
    FlightAccel {
        ddx_m_per_s2: md_over_m * (cos * ddtheta - sin * w2),
        ddy_m_per_s2: -m.g_m_per_s2 - md_over_m * (sin * ddtheta + cos * w2),
        ddtheta_rad_per_s2: ddtheta,
        ddla_m_per_s2: carriage / m.me_kg,
    }
}

/// Height of the foot above 0 in flight: y − L0 cos θ.
pub fn flight_foot_y_m(p: &PlanarParams, f: &FlightState) -> f64 {
    f.y_m - p.model.l0_m * f.theta_rad.cos()
}

/// The hip position and velocity (x, y, ẋ, ẏ) in stance, foot at (`foot_x_m`, `ground_m`).
pub fn stance_hip(s: &StanceState2d, foot_x_m: f64, ground_m: f64) -> (f64, f64, f64, f64) {
    let (sin, cos) = s.theta_rad.sin_cos();
    let (l, dl, w) = (s.l_m, s.dl_m_per_s, s.dtheta_rad_per_s);
    (
        foot_x_m + l * sin,
        ground_m + l * cos,
        dl * sin + l * w * cos,
        dl * cos - l * w * sin,
    )
}

/// Energy in stance (the leg turns about the pinned foot).
pub fn stance_energy(p: &PlanarParams, s: &StanceState2d, ground_m: f64) -> MechanicalEnergy {
    let m = &p.model;
    let cos = s.theta_rad.cos();
    let w = s.dtheta_rad_per_s;
    let kinetic = 0.5 * m.ms_kg * (s.dl_m_per_s * s.dl_m_per_s + s.l_m * s.l_m * w * w)
        + 0.5 * p.inertia_foot_kg_m2() * w * w
        + 0.5 * m.me_kg * s.dla_m_per_s * s.dla_m_per_s;
    let potential = m.g_m_per_s2
        * (m.ms_kg * (ground_m + s.l_m * cos)
            + p.leg_mass_kg() * (ground_m + p.com_from_foot_m() * cos));
    with_spring(p, kinetic, potential, s.la_m, s.l_m)
}

/// Energy in flight (the leg turns about the hip, the rod on its stop).
pub fn flight_energy(p: &PlanarParams, f: &FlightState) -> MechanicalEnergy {
    let m = &p.model;
    let (sin, cos) = f.theta_rad.sin_cos();
    let md = p.leg_mass_kg() * p.leg.com_from_hip_m;
    let (vx, vy, w) = (f.dx_m_per_s, f.dy_m_per_s, f.dtheta_rad_per_s);
    let kinetic = 0.5 * p.total_mass_kg() * (vx * vx + vy * vy) - md * cos * vx * w
        + md * sin * vy * w
        + 0.5 * p.leg.inertia_hip_kg_m2 * w * w
        + 0.5 * m.me_kg * f.dla_m_per_s * f.dla_m_per_s;
    let potential = m.g_m_per_s2 * (p.total_mass_kg() * f.y_m - md * cos);
    with_spring(p, kinetic, potential, f.la_m, m.l0_m)
}

/// The energies with the spring's ½·k·(compression)² at carriage `la_m` and leg length `l_m`.
fn with_spring(
    p: &PlanarParams,
    kinetic_j: f64,
    potential_j: f64,
    la_m: f64,
    l_m: f64,
) -> MechanicalEnergy {
    let sc = spring_compression_m(p, la_m, l_m);
    MechanicalEnergy {
        kinetic_j,
        potential_j,
        spring_j: 0.5 * p.model.k_n_per_m * sc * sc,
    }
}

/// Touchdown: the foot stops dead (inelastic, no slip). The impulse at the foot leaves the hip's
/// velocity along the leg unchanged (the rod slides into the body against the finite spring
/// force only) and conserves the angular momentum about the contact point.
pub fn touchdown(p: &PlanarParams, f: &FlightState) -> Touchdown {
    let m = &p.model;
    let (sin, cos) = f.theta_rad.sin_cos();
    // e = (sin, cos) points foot → hip, e' = (cos, −sin) is de/dθ.
    let v_radial = f.dx_m_per_s * sin + f.dy_m_per_s * cos;
    let v_tangent = f.dx_m_per_s * cos - f.dy_m_per_s * sin;
    let d_f = p.com_from_foot_m();
    let d_l = p.leg.com_from_hip_m;
    let w = f.dtheta_rad_per_s;
    let h_before = m.ms_kg * m.l0_m * v_tangent
        + p.leg_mass_kg() * d_f * (v_tangent - d_l * w)
        + p.inertia_com_kg_m2() * w;
    let w_after = h_before / (m.ms_kg * m.l0_m * m.l0_m + p.inertia_foot_kg_m2());
    let stance = StanceState2d {
        la_m: f.la_m,
        l_m: m.l0_m,
        theta_rad: f.theta_rad,
        dla_m_per_s: f.dla_m_per_s,
        dl_m_per_s: v_radial,
        dtheta_rad_per_s: w_after,
    };
    let ground_m = flight_foot_y_m(p, f);
    let loss_j = flight_energy(p, f).kinetic_j - stance_energy(p, &stance, ground_m).kinetic_j;
    Touchdown {
        stance,
        foot_x_m: f.x_m - m.l0_m * sin,
        loss_j,
    }
}

/// Lift-off: the rod reaches its stop (L = L0, L̇ > 0) and drags the leg along. No external
/// impulse: linear momentum is conserved, and the leg's angular momentum about the hip (every
/// impulse on the leg acts at the hip's pin or along the rod's axis through it).
pub fn liftoff(p: &PlanarParams, s: &StanceState2d, foot_x_m: f64, ground_m: f64) -> Liftoff {
    let m = &p.model;
    let (sin, cos) = s.theta_rad.sin_cos();
    let (x, y, vx, vy) = stance_hip(s, foot_x_m, ground_m);
    let d_f = p.com_from_foot_m();
    let d_l = p.leg.com_from_hip_m;
    let ml = p.leg_mass_kg();
    let w = s.dtheta_rad_per_s;
    // Leg centre of mass velocity before: d_f θ̇ e'.
    let px = m.ms_kg * vx + ml * d_f * w * cos;
    let py = m.ms_kg * vy - ml * d_f * w * sin;
    let p_tangent = px * cos - py * sin;
    let h_leg = (p.inertia_com_kg_m2() - ml * d_l * d_f) * w;
    let total = p.total_mass_kg();
    let w_after = (h_leg + ml * d_l * p_tangent / total) / p.flight_inertia_kg_m2();
    let flight = FlightState {
        x_m: x,
        y_m: y,
        theta_rad: s.theta_rad,
        la_m: s.la_m,
        dx_m_per_s: (px + ml * d_l * w_after * cos) / total,
        dy_m_per_s: (py - ml * d_l * w_after * sin) / total,
        dtheta_rad_per_s: w_after,
        dla_m_per_s: s.dla_m_per_s,
    };
    let loss_j = stance_energy(p, s, ground_m).kinetic_j - flight_energy(p, &flight).kinetic_j;
    Liftoff { flight, loss_j }
}
