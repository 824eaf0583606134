//! The robot as it is, around the plant: the drive's current loop, sensing as the drive does it,
//! the bus's timing, and the robot's own mechanics off the ones the controller believes (spring,
//! rest length, foot mass, and the carriage's static, Stribeck and asymmetric friction) and the
//! compliant floor under the foot.
//!
//! [`Realism`] is one robot's effects, as numbers (a profile file gives them, a range draws
//! them: [`profile`]). [`RealRobot`] wraps the [`crate::Plant`] with them: the controller
//! commands it and reads its [`RealRobot::measured`] state; the apex metrics keep reading the
//! true one. With every effect off ([`Realism::IDEAL`]) it is the plant itself, stepped and read
//! exactly as before, so the idealised study's figures stay bit for bit.
//!
//! Each effect has its own section and can be switched off alone (`enabled = false`), so the
//! ablation is measured. Everything random is drawn from one seeded generator: the same
//! profile and seed give the same run.

pub mod drive;
pub mod profile;
mod robot;
pub mod sensing;
pub mod timing;

pub use crate::ground::GroundContact;
pub use drive::{CurrentLoop, DriveEffects};
pub use profile::{DEFAULT_PROFILE, Drawn, Profile, ProfileError};
pub use robot::RealRobot;
pub use sensing::{Pll, SensingEffects};
pub use timing::TimingEffects;

use crate::modes::CarriageFriction;
use control::HopperConfig;
use control::identify::DriveTiming;

/// One robot's effects, drawn (every range resolved to a number).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Realism {
    pub drive: DriveEffects,
    pub sensing: SensingEffects,
    pub timing: TimingEffects,
    pub plant: TruePlant,
    pub ground: GroundEffects,
    /// The drive's own loop rate: the current loop and the encoder PLL run at it, and the plant
    /// is stepped at it (ODrive v3: 8 kHz).
    pub drive_rate_hz: f64,
    /// Seed of the noise, jitter and frame losses.
    pub seed: u64,
    /// A lost estimate frame is sent again with the encoder's last estimate, and the controller
    /// takes it as new (corrects its observer with it): what hopper-sim's emulator does, since
    /// hopperd in lock-step waits for a frame from every node each cycle. Off (a real bus: the
    /// frame is missing, and the observer predicts over it) unless a comparison with hopper-sim
    /// asks for it; not a profile key.
    pub lost_estimates_resent: bool,
}

/// The robot's mechanics off the nominal values the controller believes (`config/hopper-c.toml`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruePlant {
    pub enabled: bool,
    /// Actual / nominal leg spring stiffness k.
    pub spring_k_ratio: f64,
    /// Actual − nominal rest length L0 of the leg, metres.
    pub rest_length_offset_m: f64,
    /// Actual / nominal foot (unsprung) mass m_f.
    pub foot_mass_ratio: f64,
    /// The carriage's static (breakaway) friction over its kinetic one (≥ 1).
    pub static_friction_ratio: f64,
    /// Stribeck velocity: the friction falls from static to kinetic over about this speed.
    pub stribeck_velocity_m_per_s: f64,
    /// Kinetic friction moving towards the home stop over moving away from it.
    pub coulomb_asymmetry_ratio: f64,
}

impl TruePlant {
    pub const IDEAL: TruePlant = TruePlant {
        enabled: false,
        spring_k_ratio: 1.0,
        rest_length_offset_m: 0.0,
        foot_mass_ratio: 1.0,
        static_friction_ratio: 1.0,
        stribeck_velocity_m_per_s: 0.005,
        coulomb_asymmetry_ratio: 1.0,
    };

    /// The carriage's friction on the robot whose kinetic friction away from home is `f1_n`:
    /// `None` when it is the model's symmetric Coulomb friction.
    pub fn carriage_friction(&self, f1_n: f64) -> Option<CarriageFriction> {
        let coulomb = self.static_friction_ratio == 1.0 && self.coulomb_asymmetry_ratio == 1.0;
        if !self.enabled || coulomb {
            return None;
        }
        let neg_n = f1_n * self.coulomb_asymmetry_ratio;
        Some(CarriageFriction {
            kinetic_pos_n: f1_n,
            kinetic_neg_n: neg_n,
            static_pos_n: f1_n * self.static_friction_ratio,
            static_neg_n: neg_n * self.static_friction_ratio,
            stribeck_velocity_m_per_s: self.stribeck_velocity_m_per_s,
        })
    }
}

/// The floor under the foot: compliant (a Kelvin–Voigt spring and damper, the foot with its own
/// mass on it) or, off, the model's rigid ground (the foot stops dead at touchdown).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroundEffects {
    pub enabled: bool,
    /// The foot pad on the floor: normal force per metre of penetration.
    pub stiffness_n_per_m: f64,
    /// Normal force per m/s of penetration rate.
    pub damping_n_s_per_m: f64,
}

impl GroundEffects {
    /// The rigid ground (also what a profile without `[ground]` gives).
    pub const RIGID: GroundEffects = GroundEffects {
        enabled: false,
        stiffness_n_per_m: 1e5,
        damping_n_s_per_m: 0.0,
    };

    /// The compliant floor, `None` when the ground is rigid.
    pub fn contact(&self) -> Option<GroundContact> {
        self.enabled.then_some(GroundContact {
            stiffness_n_per_m: self.stiffness_n_per_m,
            damping_n_s_per_m: self.damping_n_s_per_m,
        })
    }
}

/// What a start from rest on a profile with the compliant floor says.
pub const AT_REST_RIGID_GROUND: &str = "a start from rest stands on the rigid ground (the \
    compliant floor under a resting robot is not built yet): the profile's [ground] is not applied";

impl Realism {
    /// Every effect off: the plant is the controller's own model.
    pub const IDEAL: Realism = Realism {
        drive: DriveEffects::IDEAL,
        sensing: SensingEffects::IDEAL,
        timing: TimingEffects::IDEAL,
        plant: TruePlant::IDEAL,
        ground: GroundEffects::RIGID,
        drive_rate_hz: 8000.0,
        seed: 1,
        lost_estimates_resent: false,
    };

    /// No effect is on.
    pub fn is_ideal(&self) -> bool {
        let on = [
            self.drive.enabled,
            self.sensing.enabled,
            self.timing.enabled,
            self.plant.enabled,
            self.ground.enabled,
        ];
        !on.contains(&true)
    }

    /// The effects for the plant a run starts: from an apex either robot stands on the
    /// profile's floor; a start from rest stands on the rigid ground (the floor's static
    /// compression under a resting robot is not built), so it gets the same effects on the
    /// rigid ground and the notice a caller must show ([`AT_REST_RIGID_GROUND`]). The one
    /// decision hopper-sim makes and `hopper run` reports.
    pub fn for_start(&self, from_rest: bool) -> (Realism, Option<&'static str>) {
        match from_rest {
            true => self.on_rigid_ground(AT_REST_RIGID_GROUND),
            false => (*self, None),
        }
    }

    fn on_rigid_ground(&self, why: &'static str) -> (Realism, Option<&'static str>) {
        if !self.ground.enabled {
            return (*self, None);
        }
        let mut rigid = *self;
        rigid.ground = GroundEffects::RIGID;
        (rigid, Some(why))
    }

    /// The robot the plant integrates: `believed` with the true mechanics of [`TruePlant`].
    pub fn true_config(&self, believed: &HopperConfig) -> HopperConfig {
        let mut cfg = *believed;
        let p = &self.plant;
        if p.enabled {
            cfg.model.k_n_per_m *= p.spring_k_ratio;
            cfg.model.l0_m += p.rest_length_offset_m;
            cfg.model.mf_kg *= p.foot_mass_ratio;
        }
        cfg
    }

    /// When a command reaches the actuator and how its current follows it, as the online
    /// estimator models the current between samples (`control::identify::MeanCurrent`): the
    /// drive's current loop, the bus's latency with its jitter's mean, the estimates' age and
    /// the encoders' PLL (at the drives' rate) the positions come through; each instantaneous
    /// with its effect off.
    pub fn drive_timing(&self) -> DriveTiming {
        DriveTiming {
            current_bandwidth_rad_per_s: if self.drive.enabled {
                self.drive.current_bandwidth_rad_per_s
            } else {
                f64::INFINITY
            },
            command_latency_s: if self.timing.enabled {
                self.timing.command_latency_s + self.timing.latency_jitter_s / 2.0
            } else {
                0.0
            },
            position_age_s: if self.sensing.enabled {
                self.sensing.estimate_age_s
            } else {
                0.0
            },
            pll_bandwidth_rad_per_s: if self.sensing.enabled {
                self.sensing.pll_bandwidth_rad_per_s
            } else {
                f64::INFINITY
            },
            pll_rate_hz: self.drive_rate_hz,
        }
    }

    /// Drive-loop steps in one control period of `period_s` (at least one).
    pub fn substeps(&self, period_s: f64) -> usize {
        // `as` saturates; the profile's checks keep both factors finite and positive.
        ((self.drive_rate_hz * period_s).round() as usize).max(1)
    }
}
