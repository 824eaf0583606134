//! The flight leg-angle law: the touchdown angle reference of eq. (17),
//! r_θ = θ0 + K (ẋ_r − ẋ_hip), tracked by partial feedback linearisation of θ.
//!
//! In flight the leg angle obeys `I_eff θ̈ = τ + n(q, q̇)` once the hip's reaction is eliminated
//! (docs/model-2d.md §4). For the body-locked robot the gravity and velocity terms cancel in the
//! free-falling frame, n ≡ 0, so the linearising torque is `τ = I_eff·v − n = I_eff·v` with
//! `v = ω² (r_θ − θ) − 2ζω θ̇`: the actuated coordinate θ then follows the linear error dynamics
//! exactly while the hip (unactuated) keeps its ballistic centre of mass. In stance the law is
//! off: the leg angle is passive (τ = 0) and only the series-elastic actuator acts.

use super::params::{FlightGains, PlanarParams};

/// The leg-angle controller on the parameters it believes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegAngleLaw {
    gains: FlightGains,
    inertia_kg_m2: f64,
}

impl LegAngleLaw {
    pub fn new(believed: &PlanarParams, gains: FlightGains) -> LegAngleLaw {
        LegAngleLaw {
            gains,
            inertia_kg_m2: believed.flight_inertia_kg_m2(),
        }
    }

    pub fn gains(&self) -> &FlightGains {
        &self.gains
    }

    /// r_θ of eq. (17) for the measured forward hip velocity.
    pub fn reference_rad(&self, dx_hip_m_per_s: f64) -> f64 {
        let g = &self.gains;
        g.theta0_rad + g.k_rad_s_per_m * (g.xdot_ref_m_per_s - dx_hip_m_per_s)
    }

    /// The hip torque in flight, saturated to ±tau_max; 0 for a non-finite measurement.
    pub fn torque_n_m(&self, theta_rad: f64, dtheta_rad_per_s: f64, dx_hip_m_per_s: f64) -> f64 {
        let g = &self.gains;
        let r = self.reference_rad(dx_hip_m_per_s);
        let w = g.omega_rad_per_s;
        let v = w * w * (r - theta_rad) - 2.0 * g.zeta * w * dtheta_rad_per_s;
        let tau = self.inertia_kg_m2 * v;
        if tau.is_finite() {
            tau.clamp(-g.tau_max_n_m, g.tau_max_n_m)
        } else {
            0.0
        }
    }
}
