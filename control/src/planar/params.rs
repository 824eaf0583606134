//! Parameters of the planar hopper: the 1D model plus the leg's mass distribution, and the
//! flight leg-angle law (eq. 17). Plain data; the config's planar
//! parts are `crate::params::PlanarParts`, loaded by `crate::config::parse_config`.

use crate::params::ModelParams;
use serde::{Deserialize, Serialize};

/// How the leg (rod and foot, the unsprung mass `m_f` of the 1D model) is built. docs/hopper-model.md §6:
/// the leg mass is m_f and its inertia about the hip m_f·(L0/2)² unless better figures are known;
/// with the centre of mass at L0/2 from the hip that is a point mass at mid-leg.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LegParams {
    /// Distance of the leg's centre of mass from the hip with the rod on its extension stop.
    pub com_from_hip_m: f64,
    /// Moment of inertia of the leg about the hip with the rod on its extension stop.
    pub inertia_hip_kg_m2: f64,
}

/// The flight leg-angle law: r_θ = θ0 + K (ẋ_r − ẋ_hip) (eq. 17), tracked by partial feedback
/// linearisation with a critically damped-or-not second-order error dynamics.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlightGains {
    /// θ0, the constant touchdown angle (negative: foot ahead of the hip).
    pub theta0_rad: f64,
    /// K of eq. (17), rad per m/s.
    pub k_rad_s_per_m: f64,
    /// ẋ_r, the forward speed reference.
    pub xdot_ref_m_per_s: f64,
    /// Natural frequency of the leg-angle error dynamics in flight.
    pub omega_rad_per_s: f64,
    /// Damping ratio of the leg-angle error dynamics.
    pub zeta: f64,
    /// Largest hip torque the leg-angle actuator gives (|τ| ≤ this).
    pub tau_max_n_m: f64,
}

/// The planar hopper: the 1D model and the leg.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarParams {
    pub model: ModelParams,
    pub leg: LegParams,
}

impl LegParams {
    /// docs/hopper-model.md §6 for Hopper C: centre of mass at L0/2, inertia m_f (L0/2)² about the hip.
    pub const HOPPER_2D: LegParams = LegParams {
        com_from_hip_m: 0.267,
        inertia_hip_kg_m2: 0.95 * 0.267 * 0.267,
    };
}

impl FlightGains {
    /// The paper's θ0 = −4.5° and ẋ_r = 0.66 m/s; K and the error dynamics are this project's
    /// choice (the paper does not give them), see docs/model-2d.md.
    pub const HOPPER_2D: FlightGains = FlightGains {
        theta0_rad: -4.5 * std::f64::consts::PI / 180.0,
        k_rad_s_per_m: 0.4,
        xdot_ref_m_per_s: 0.66,
        omega_rad_per_s: 30.0,
        zeta: 1.0,
        tau_max_n_m: 20.0,
    };
}

impl PlanarParams {
    pub const HOPPER_2D: PlanarParams = PlanarParams {
        model: ModelParams::HOPPER_C,
        leg: LegParams::HOPPER_2D,
    };

    /// The leg mass m_l (= m_f).
    pub fn leg_mass_kg(&self) -> f64 {
        self.model.mf_kg
    }

    /// m_s + m_l: the whole robot.
    pub fn total_mass_kg(&self) -> f64 {
        self.model.ms_kg + self.model.mf_kg
    }

    /// d_f: distance of the leg's centre of mass from the foot.
    pub fn com_from_foot_m(&self) -> f64 {
        self.model.l0_m - self.leg.com_from_hip_m
    }

    /// I_c: the leg's inertia about its own centre of mass.
    pub fn inertia_com_kg_m2(&self) -> f64 {
        let d = self.leg.com_from_hip_m;
        self.leg.inertia_hip_kg_m2 - self.leg_mass_kg() * d * d
    }

    /// I_f: the leg's inertia about the foot (it turns about the foot in stance).
    pub fn inertia_foot_kg_m2(&self) -> f64 {
        let d = self.com_from_foot_m();
        self.inertia_com_kg_m2() + self.leg_mass_kg() * d * d
    }

    /// I_eff = I_hip − (m_l d_l)²/(m_s + m_l): the inertia the hip torque sees in flight, where
    /// the body's reaction to the leg swing takes part of it (docs/model-2d.md §4).
    pub fn flight_inertia_kg_m2(&self) -> f64 {
        let md = self.leg_mass_kg() * self.leg.com_from_hip_m;
        self.leg.inertia_hip_kg_m2 - md * md / self.total_mass_kg()
    }

    /// The leg data describe a physical leg: centre of mass on the rod, inertia about it ≥ 0.
    pub fn check(&self) -> Result<(), &'static str> {
        let d = self.leg.com_from_hip_m;
        if !(d.is_finite() && (0.0..=self.model.l0_m).contains(&d)) {
            return Err("leg.com_from_hip_m must lie in [0, model.l0_m]");
        }
        let i = self.leg.inertia_hip_kg_m2;
        // A relative slack so that the default point mass (I_c = 0 up to rounding) passes.
        let floor = self.leg_mass_kg() * d * d;
        if !(i.is_finite() && i >= floor * (1.0 - 1e-12)) {
            return Err("leg.inertia_hip_kg_m2 must be >= model.mf_kg * leg.com_from_hip_m^2");
        }
        if i <= 0.0 {
            return Err("leg.inertia_hip_kg_m2 must be > 0");
        }
        Ok(())
    }
}
