//! The realism profile file (`config/realism/ideal.toml`, `config/realism/robot.toml`): each
//! effect's section, every number SI with its unit in its name, each may give a range it is drawn
//! from (`{ nominal = .., range = [lo, hi] }`). Read through `config_check` like the other
//! configs: one error naming file:line, the key and the rule.

use super::drive::DriveEffects;
use super::sensing::{MAX_AGE_STEPS, SensingEffects};
use super::timing::{MAX_IN_FLIGHT, TimingEffects};
use super::{GroundEffects, Realism, TruePlant};
use config_check::rules::{number, require};
use config_check::{Broken, ConfigError, Ranged, Rule, Schema, check};
use rand::Rng;
use serde::Deserialize;
use std::path::Path;

/// Every effect off: the plant is the controller's own model (the paper's idealised study).
pub const IDEAL_TOML: &str = include_str!("../../../config/realism/ideal.toml");
/// The robot as it is, each value with its source.
pub const ROBOT_TOML: &str = include_str!("../../../config/realism/robot.toml");

pub type ProfileError = ConfigError;

/// The profile every simulated run uses unless told otherwise (`--realism`): the embedded
/// config/realism/robot.toml. `--realism ideal` is the paper's idealised robot.
pub const DEFAULT_PROFILE: &str = "robot";

/// A robot drawn from a profile: its effects, and the value each ranged key drew.
#[derive(Debug, Clone, PartialEq)]
pub struct Drawn {
    pub realism: Realism,
    pub values: Vec<(&'static str, f64)>,
}

/// A realism profile as read: nominal values and ranges.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Profile {
    /// Seed of the noise, jitter and losses (and, in a Monte Carlo study, of the draws).
    pub seed: u64,
    pub drive_rate_hz: f64,
    pub drive: DriveSection,
    pub sensing: SensingSection,
    pub timing: TimingSection,
    pub plant: PlantSection,
    /// The floor under the foot; without the section the model's rigid ground.
    pub ground: Option<GroundSection>,
}

/// A profile section: `enabled` and one ranged number per field of its effects (`$effects`, whose
/// fields have the same names), and how a robot's values are picked from it.
macro_rules! section {
    ($name:ident => $effects:ident, $key:literal { $($field:ident),+ $(,)? }) => {
        #[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
        #[serde(deny_unknown_fields)]
        pub struct $name {
            pub enabled: bool,
            $(pub $field: Ranged,)+
        }

        impl $name {
            /// The effects with `pick(dotted key, value)` for each number.
            fn resolve(&self, pick: &mut dyn FnMut(&'static str, &Ranged) -> f64) -> $effects {
                $effects {
                    enabled: self.enabled,
                    $($field: pick(concat!($key, ".", stringify!($field)), &self.$field),)+
                }
            }
        }
    };
}

section!(DriveSection => DriveEffects, "drive" {
    current_bandwidth_rad_per_s, current_limit_a, torque_constant_ratio, screw_efficiency,
});
section!(SensingSection => SensingEffects, "sensing" {
    carriage_count_m, leg_count_m, body_count_m, leg_angle_count_rad, boom_count_m,
    carriage_noise_m, leg_noise_m, body_noise_m, leg_angle_noise_rad, boom_noise_m,
    pll_bandwidth_rad_per_s, estimate_age_s,
});
section!(TimingSection => TimingEffects, "timing" {
    command_latency_s, latency_jitter_s, estimate_loss_probability, command_loss_probability,
});
section!(PlantSection => TruePlant, "plant" {
    spring_k_ratio, rest_length_offset_m, foot_mass_ratio, static_friction_ratio,
    stribeck_velocity_m_per_s, coulomb_asymmetry_ratio,
});

section!(GroundSection => GroundEffects, "ground" {
    stiffness_n_per_m, damping_n_s_per_m,
});

/// Longest command latency with its jitter, in control periods of 1 ms at 8 kHz: the command
/// line holds [`MAX_IN_FLIGHT`] drive steps' worth.
fn max_latency_s(drive_rate_hz: f64) -> f64 {
    MAX_IN_FLIGHT as f64 / drive_rate_hz
}

impl Profile {
    pub fn load(path: &Path) -> Result<Profile, ProfileError> {
        check::load_valid(path, &Schema::of::<Profile>(), Profile::rules)
    }

    pub fn from_toml_str(text: &str, origin: &str) -> Result<Profile, ProfileError> {
        check::parse_valid(text, origin, &Schema::of::<Profile>(), Profile::rules)
    }

    /// The embedded `config/realism/ideal.toml`.
    pub fn ideal() -> Profile {
        Profile::embedded(IDEAL_TOML, "config/realism/ideal.toml")
    }

    /// The embedded `config/realism/robot.toml`.
    pub fn robot() -> Profile {
        Profile::embedded(ROBOT_TOML, "config/realism/robot.toml")
    }

    fn embedded(text: &str, name: &str) -> Profile {
        match Profile::from_toml_str(text, name) {
            Ok(p) => p,
            // A test reads both embedded files, so this cannot be reached in a build that passed.
            Err(e) => panic!("embedded realism profile: {e}"),
        }
    }

    /// The profile `--realism` names: `ideal` or `robot` (the embedded copies of
    /// config/realism/), any other value a file; without one the robot as it is
    /// ([`DEFAULT_PROFILE`]), the default everywhere.
    pub fn named(path: Option<&Path>) -> Result<Profile, ProfileError> {
        let Some(path) = path else {
            return Ok(Profile::robot());
        };
        match path.to_str() {
            Some("ideal") => Ok(Profile::ideal()),
            Some("robot") => Ok(Profile::robot()),
            _ => Profile::load(path),
        }
    }

    /// The nominal robot of the profile `path` names ([`Profile::named`]).
    pub fn nominal_at(path: Option<&Path>) -> Result<Realism, ProfileError> {
        Ok(Profile::named(path)?.nominal())
    }

    /// The nominal robot (single runs: `study apex`, `hopper run`).
    pub fn nominal(&self) -> Realism {
        self.resolve(&mut |_, r| r.nominal)
    }

    /// A robot drawn from the ranges (uniformly; a key without a range keeps its nominal value),
    /// its effects seeded with `seed`; with the value drawn for each key that has a range.
    pub fn draw(&self, rng: &mut impl Rng, seed: u64) -> Drawn {
        let mut values = Vec::new();
        let mut realism = self.resolve(&mut |key, r| {
            let v = r.draw(rng.random::<f64>());
            if r.range.is_some() {
                values.push((key, v));
            }
            v
        });
        realism.seed = seed;
        Drawn { realism, values }
    }

    /// The keys that give a range, in file order.
    pub fn ranged_keys(&self) -> Vec<&'static str> {
        let mut keys = Vec::new();
        self.resolve(&mut |key, r| {
            if r.range.is_some() {
                keys.push(key);
            }
            r.nominal
        });
        keys
    }

    /// The robot with `pick(key, value)` for every number.
    fn resolve(&self, pick: &mut dyn FnMut(&'static str, &Ranged) -> f64) -> Realism {
        Realism {
            drive: self.drive.resolve(pick),
            sensing: self.sensing.resolve(pick),
            timing: self.timing.resolve(pick),
            plant: self.plant.resolve(pick),
            ground: self
                .ground
                .map_or(GroundEffects::RIGID, |g| g.resolve(pick)),
            drive_rate_hz: self.drive_rate_hz,
            seed: self.seed,
            lost_estimates_resent: false,
        }
    }

    fn rules(&self) -> Result<(), Broken> {
        number("drive_rate_hz", self.drive_rate_hz, Rule::Positive)?;
        let (d, s, t, p) = (&self.drive, &self.sensing, &self.timing, &self.plant);
        let positive = [
            (
                "drive.current_bandwidth_rad_per_s",
                &d.current_bandwidth_rad_per_s,
            ),
            ("drive.current_limit_a", &d.current_limit_a),
            ("drive.torque_constant_ratio", &d.torque_constant_ratio),
            ("drive.screw_efficiency", &d.screw_efficiency),
            (
                "sensing.pll_bandwidth_rad_per_s",
                &s.pll_bandwidth_rad_per_s,
            ),
            ("plant.spring_k_ratio", &p.spring_k_ratio),
            ("plant.foot_mass_ratio", &p.foot_mass_ratio),
            (
                "plant.stribeck_velocity_m_per_s",
                &p.stribeck_velocity_m_per_s,
            ),
            ("plant.coulomb_asymmetry_ratio", &p.coulomb_asymmetry_ratio),
            ("plant.static_friction_ratio", &p.static_friction_ratio),
        ];
        let non_negative = [
            ("sensing.carriage_count_m", &s.carriage_count_m),
            ("sensing.leg_count_m", &s.leg_count_m),
            ("sensing.body_count_m", &s.body_count_m),
            ("sensing.carriage_noise_m", &s.carriage_noise_m),
            ("sensing.leg_noise_m", &s.leg_noise_m),
            ("sensing.body_noise_m", &s.body_noise_m),
            ("sensing.leg_angle_count_rad", &s.leg_angle_count_rad),
            ("sensing.boom_count_m", &s.boom_count_m),
            ("sensing.leg_angle_noise_rad", &s.leg_angle_noise_rad),
            ("sensing.boom_noise_m", &s.boom_noise_m),
            ("sensing.estimate_age_s", &s.estimate_age_s),
            ("timing.command_latency_s", &t.command_latency_s),
            ("timing.latency_jitter_s", &t.latency_jitter_s),
            (
                "timing.estimate_loss_probability",
                &t.estimate_loss_probability,
            ),
            (
                "timing.command_loss_probability",
                &t.command_loss_probability,
            ),
        ];
        for (key, r) in positive {
            r.check(key, Rule::Positive)?;
        }
        if let Some(g) = &self.ground {
            g.stiffness_n_per_m
                .check("ground.stiffness_n_per_m", Rule::Positive)?;
            g.damping_n_s_per_m
                .check("ground.damping_n_s_per_m", Rule::NonNegative)?;
        }
        for (key, r) in non_negative {
            r.check(key, Rule::NonNegative)?;
        }
        p.rest_length_offset_m
            .check("plant.rest_length_offset_m", Rule::Finite)?;
        let lowest = p.static_friction_ratio.bounds().0;
        require("plant.static_friction_ratio", lowest >= 1.0, || {
            format!("must be at least 1 (static friction is not below kinetic), got {lowest}")
        })?;
        at_most(
            d.screw_efficiency,
            "drive.screw_efficiency",
            1.0,
            "1 (no screw returns more work than it gets)",
        )?;
        for (key, r) in [
            (
                "timing.estimate_loss_probability",
                &t.estimate_loss_probability,
            ),
            (
                "timing.command_loss_probability",
                &t.command_loss_probability,
            ),
        ] {
            at_most(
                *r,
                key,
                0.5,
                "0.5 (a probability; a bus losing more is broken)",
            )?;
        }
        let age_max_s = (MAX_AGE_STEPS - 1) as f64 / self.drive_rate_hz;
        at_most(
            s.estimate_age_s,
            "sensing.estimate_age_s",
            age_max_s,
            "the drive's buffer of estimates",
        )?;
        let latency = t.command_latency_s.bounds().1 + t.latency_jitter_s.bounds().1;
        let max = max_latency_s(self.drive_rate_hz);
        require("timing.command_latency_s", latency <= max, || {
            format!(
                "with its jitter must be at most {max} s (the line to the drives), got {latency} s"
            )
        })
    }
}

/// Every value `r` may take is at most `max` (`why` says what the bound is).
fn at_most(r: Ranged, key: &str, max: f64, why: &str) -> Result<(), Broken> {
    let v = r.bounds().1;
    require(key, v <= max, || format!("must be at most {why}, got {v}"))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn the_embedded_profiles_read_and_ideal_turns_everything_off() {
        assert!(Profile::ideal().nominal().is_ideal());
        let robot = Profile::robot().nominal();
        assert!(robot.drive.enabled && robot.sensing.enabled && robot.timing.enabled);
        assert!(robot.plant.enabled && robot.ground.enabled);
        assert!(!Profile::ideal().nominal().ground.enabled);
    }

    /// A profile written before the floor was modelled, without `[ground]`, reads as the rigid
    /// ground.
    #[test]
    fn a_profile_without_a_ground_section_has_the_rigid_ground() {
        let start = ROBOT_TOML.find("\n[ground]").unwrap();
        let p = Profile::from_toml_str(&ROBOT_TOML[..start], "robot.toml").unwrap();
        let r = p.nominal();
        assert_eq!(r.ground, GroundEffects::RIGID);
        assert_eq!(r.ground.contact(), None);
        assert_eq!(
            Realism {
                ground: Profile::robot().nominal().ground,
                ..r
            },
            Profile::robot().nominal()
        );
    }

    #[test]
    fn the_robot_is_the_default_and_names_pick_the_embedded_profiles() {
        assert_eq!(Profile::named(None).unwrap(), Profile::robot());
        assert_eq!(
            Profile::named(Some(Path::new("robot"))).unwrap(),
            Profile::robot()
        );
        assert_eq!(
            Profile::named(Some(Path::new("ideal"))).unwrap(),
            Profile::ideal()
        );
        let file = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/realism/ideal.toml");
        assert_eq!(
            Profile::named(Some(Path::new(file))).unwrap(),
            Profile::ideal()
        );
        assert!(
            Profile::nominal_at(Some(Path::new("ideal")))
                .unwrap()
                .is_ideal()
        );
        // Any other name is a file, and a missing one is named in the error.
        let e = Profile::named(Some(Path::new("robots"))).unwrap_err();
        assert!(e.to_string().contains("robots"), "{e}");
    }

    #[test]
    fn a_drawn_robot_lies_inside_its_ranges() {
        let p = Profile::robot();
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let r = p
            .drive
            .screw_efficiency
            .range
            .expect("robot.toml gives a range");
        let mut seen = (f64::INFINITY, f64::NEG_INFINITY);
        for i in 0..500 {
            let drawn = p.draw(&mut rng, i);
            let v = drawn.realism.drive.screw_efficiency;
            assert!(r[0] <= v && v <= r[1], "{v} outside {r:?}");
            seen = (seen.0.min(v), seen.1.max(v));
            assert_eq!(drawn.realism.seed, i);
            assert!(drawn.values.contains(&("drive.screw_efficiency", v)));
            assert_eq!(drawn.values.len(), p.ranged_keys().len());
        }
        // The draws cover the range, not one point of it.
        assert!(seen.1 - seen.0 > 0.8 * (r[1] - r[0]), "{seen:?}");
    }

    fn error_of(from: &str, to: &str) -> String {
        assert!(ROBOT_TOML.contains(from), "{from:?} not in robot.toml");
        let text = ROBOT_TOML.replacen(from, to, 1);
        Profile::from_toml_str(&text, "robot.toml")
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn bad_profiles_are_refused_naming_the_line_and_the_key() {
        for (from, to, want) in [
            (
                "pll_bandwidth_rad_per_s",
                "pll_bandwith_rad_per_s",
                "did you mean `sensing.pll_bandwidth_rad_per_s`",
            ),
            (
                "command_latency_s",
                "command_latency_ms",
                "use `timing.command_latency_s`",
            ),
            (
                "range = [0.85, 0.95]",
                "range = [0.95, 0.85]",
                "`drive.screw_efficiency`",
            ),
            (
                "spring_k_ratio = { nominal = 1.0",
                "spring_k_ratio = { nominal = -1.0",
                "`plant.spring_k_ratio`",
            ),
            (
                "leg_count_m = 1e-6",
                "leg_count_m = nan",
                "`sensing.leg_count_m`",
            ),
            (
                "range = [1.1, 1.5]",
                "range = [0.9, 1.5]",
                "`plant.static_friction_ratio`",
            ),
            (
                "screw_efficiency = { nominal = 0.9",
                "screw_efficiency = { nominal = [0.9]",
                "`drive.screw_efficiency`",
            ),
            (
                "stiffness_n_per_m = { nominal = 1.5e5",
                "stiffness_n_per_m = { nominal = -1.5e5",
                "`ground.stiffness_n_per_m`",
            ),
            (
                "damping_n_s_per_m = { nominal = 150.0",
                "damping_n_s_per_m = { nominal = nan",
                "`ground.damping_n_s_per_m`",
            ),
            (
                "damping_n_s_per_m",
                "damping_n_per_m",
                "`ground.damping_n_s_per_m`",
            ),
            (
                "[ground]\nenabled = true",
                "[ground]\nenabled = 1",
                "`ground.enabled`",
            ),
        ] {
            let e = error_of(from, to);
            assert!(e.starts_with("robot.toml:"), "{e}");
            assert!(e.contains(want), "{to}: {e}");
        }
    }
}
