//! Model and controller parameters, in SI units with the unit in every name.
//!
//! These are plain data. Loading them from TOML and validating them is `crate::config`.

use crate::planar::{FlightGains, LegParams, PlanarParams};
use serde::{Deserialize, Serialize};

/// The physical parameters of the 1D hopper (Table I of the paper plus the assumed carriage travel).
///
/// The plant simulator uses the *true* values; a controller may be given different (believed) ones.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelParams {
    /// Natural leg length L0 (leg rod at its extension stop).
    pub l0_m: f64,
    /// Effective (reflected) actuator mass of the carriage L_a.
    pub me_kg: f64,
    /// Sprung mass (body, carriage, motor).
    pub ms_kg: f64,
    /// Unsprung mass (foot and leg rod).
    pub mf_kg: f64,
    /// Spring constant.
    pub k_n_per_m: f64,
    /// Spring pre-load: compression at L = L0, L_a = 0.
    pub c_m: f64,
    /// Actuator force per ampere.
    pub gamma_n_per_a: f64,
    /// Actuator viscous friction.
    pub b1_n_s_per_m: f64,
    /// Actuator Coulomb friction (a force).
    pub f1_n: f64,
    /// Leg viscous friction.
    pub b2_n_s_per_m: f64,
    /// Leg Coulomb friction (a force).
    pub f2_n: f64,
    /// Gravity.
    pub g_m_per_s2: f64,
    /// Carriage travel: L_a in [0, la_max_m] (home stop at 0, travel stop at la_max_m). Assumed, not in the paper.
    pub la_max_m: f64,
}

/// The current the actuator may be commanded, in amperes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CurrentLimits {
    pub u_min_a: f64,
    pub u_max_a: f64,
}

/// EFL gain parameters of eq. (15) and the arctan smoothing of Coulomb friction.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EflParams {
    /// Natural frequency of the dominant pole pair.
    pub omega_n_rad_per_s: f64,
    /// Damping ratio of the dominant pole pair.
    pub zeta: f64,
    /// The two fast real poles (their magnitudes).
    pub p3_rad_per_s: f64,
    pub p4_rad_per_s: f64,
    /// sgn(v) ≈ (2/π)·atan(v/μ) in the EFL's model only.
    pub mu_m_per_s: f64,
}

/// Simulation settings that are not in the paper (docs/hopper-model.md §1, assumed).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimParams {
    /// Controller sample period, zero-order hold.
    pub control_period_s: f64,
    /// Terrain height per step is uniform in ±terrain_amplitude_m.
    pub terrain_amplitude_m: f64,
    /// Seed of the terrain RNG.
    pub seed: u64,
}

/// The controller-assumed friction grid of the robustness study.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobustnessGrid {
    pub f1_min_n: f64,
    pub f1_max_n: f64,
    pub b1_min_n_s_per_m: f64,
    pub b1_max_n_s_per_m: f64,
}

/// What the planar robot adds to the 1D one: the `[leg]` and `[flight]` sections of
/// `config/hopper-2d.toml`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarParts {
    pub leg: LegParams,
    pub flight: FlightGains,
}

/// One robot's config: everything in `config/hopper-c.toml`, and for the planar robot
/// (`config/hopper-2d.toml`) the planar parts too.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "ConfigFile", into = "ConfigFile")]
pub struct HopperConfig {
    pub model: ModelParams,
    pub limits: CurrentLimits,
    pub efl: EflParams,
    pub sim: SimParams,
    pub robustness: RobustnessGrid,
    /// `Some` for the planar robot.
    pub planar: Option<PlanarParts>,
}

/// The file's layout: the planar sections are two optional top-level tables, both or neither.
#[derive(Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ConfigFile {
    model: ModelParams,
    limits: CurrentLimits,
    efl: EflParams,
    sim: SimParams,
    robustness: RobustnessGrid,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    leg: Option<LegParams>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    flight: Option<FlightGains>,
}

impl TryFrom<ConfigFile> for HopperConfig {
    type Error = &'static str;

    fn try_from(f: ConfigFile) -> Result<Self, Self::Error> {
        let planar = match (f.leg, f.flight) {
            (Some(leg), Some(flight)) => Some(PlanarParts { leg, flight }),
            (None, None) => None,
            _ => return Err("a planar config has both `[leg]` and `[flight]`"),
        };
        Ok(HopperConfig {
            model: f.model,
            limits: f.limits,
            efl: f.efl,
            sim: f.sim,
            robustness: f.robustness,
            planar,
        })
    }
}

impl From<HopperConfig> for ConfigFile {
    fn from(c: HopperConfig) -> Self {
        ConfigFile {
            model: c.model,
            limits: c.limits,
            efl: c.efl,
            sim: c.sim,
            robustness: c.robustness,
            leg: c.planar.map(|p| p.leg),
            flight: c.planar.map(|p| p.flight),
        }
    }
}

impl ModelParams {
    /// Table I of the paper with the carriage travel assumed in docs/hopper-model.md §1.
    pub const HOPPER_C: ModelParams = ModelParams {
        l0_m: 0.534,
        me_kg: 7.11,
        ms_kg: 8.475,
        mf_kg: 0.95,
        k_n_per_m: 2389.0,
        c_m: 0.021,
        gamma_n_per_a: 51.1,
        b1_n_s_per_m: 3.333,
        f1_n: 1.52,
        b2_n_s_per_m: 1.18,
        f2_n: 1.03,
        g_m_per_s2: 9.81,
        la_max_m: 0.10,
    };

    /// ρ of eq. (19): the fraction of momentum lost when the rod drags the foot off the ground.
    pub fn rho(&self) -> f64 {
        self.mf_kg / (self.ms_kg + self.mf_kg)
    }
}

impl HopperConfig {
    /// The embedded default: Hopper C. `config/hopper-c.toml` holds the same values (a test checks it).
    pub const HOPPER_C: HopperConfig = HopperConfig {
        model: ModelParams::HOPPER_C,
        limits: CurrentLimits {
            u_min_a: 0.0,
            u_max_a: 20.0,
        },
        efl: EflParams {
            omega_n_rad_per_s: 10.0,
            zeta: 0.8,
            p3_rad_per_s: 75.0,
            p4_rad_per_s: 100.0,
            mu_m_per_s: 0.05,
        },
        sim: SimParams {
            control_period_s: 0.001,
            terrain_amplitude_m: 0.01,
            seed: 1,
        },
        robustness: RobustnessGrid {
            f1_min_n: 0.0,
            f1_max_n: 1.75,
            b1_min_n_s_per_m: 0.0,
            b1_max_n_s_per_m: 30.0,
        },
        planar: None,
    };

    /// The planar robot: Hopper C with the leg and the flight law of docs/hopper-model.md §6.
    /// `config/hopper-2d.toml` holds the same values (a test checks it).
    pub const HOPPER_2D: HopperConfig = HopperConfig {
        planar: Some(PlanarParts {
            leg: LegParams::HOPPER_2D,
            flight: FlightGains::HOPPER_2D,
        }),
        ..HopperConfig::HOPPER_C
    };

    /// The planar dynamics' parameters (the model and the leg), for the planar robot.
    pub fn planar_params(&self) -> Option<PlanarParams> {
        self.planar.map(|p| PlanarParams {
            model: self.model,
            leg: p.leg,
        })
    }
}
