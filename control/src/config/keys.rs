//! [`KEYS`]: every key of the config with its unit, meaning and rule. The structure check reads
//! the keys from `HopperConfig`'s serde impl; this table adds what a person needs to read (the
//! unit, the meaning: `hopper model` prints them, the errors quote them) and each value's rule. A
//! test checks that it matches the fields of [`HopperConfig`] exactly, so it cannot drift.

use crate::params::HopperConfig;
use config_check::Rule;

/// The 1D robot's sections, in the order they are checked and documented.
pub const SECTIONS: [&str; 5] = ["model", "limits", "efl", "sim", "robustness"];

/// The sections the planar robot adds (`config/hopper-2d.toml`): both or neither.
pub const PLANAR_SECTIONS: [&str; 2] = ["leg", "flight"];

/// The TOML type a key takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// A number; a TOML integer is accepted too (`k_n_per_m = 2389`).
    Float,
    /// A non-negative integer.
    Integer,
}

/// One key of the config file.
#[derive(Debug, Clone, Copy)]
pub struct KeySpec {
    pub section: &'static str,
    pub name: &'static str,
    /// The SI unit suffix the name ends with (`n_per_m`), empty for a dimensionless key.
    pub si_suffix: &'static str,
    /// The unit as a person writes it (`N/m`), empty for a dimensionless key.
    pub unit: &'static str,
    pub meaning: &'static str,
    pub kind: Kind,
    pub rule: Rule,
    /// The value of this key in a config, as f64 (exact for every value the file can hold);
    /// None for a planar key of a 1D config.
    pub get: fn(&HopperConfig) -> Option<f64>,
}

impl KeySpec {
    /// `model.k_n_per_m`.
    pub fn dotted(&self) -> String {
        format!("{}.{}", self.section, self.name)
    }

    /// The name without its unit suffix: the quantity (`k`, `la_max`).
    pub fn stem(&self) -> &'static str {
        config_check::names::stem(self.name, self.si_suffix)
    }
}

/// `key!(model.l0_m, suffix, unit, rule, meaning)`; `key!(planar leg.com_from_hip_m, ..)` for a
/// key of the planar parts.
macro_rules! key {
    (@ $sec:ident . $name:ident, $get:expr, $suffix:expr, $unit:expr, $rule:ident, $meaning:expr) => {
        KeySpec {
            section: stringify!($sec),
            name: stringify!($name),
            si_suffix: $suffix,
            unit: $unit,
            meaning: $meaning,
            kind: Kind::Float,
            rule: Rule::$rule,
            get: $get,
        }
    };
    (planar $sec:ident . $name:ident, $($rest:tt)*) => {
        key!(@ $sec.$name, |c: &HopperConfig| c.planar.map(|p| p.$sec.$name), $($rest)*)
    };
    ($sec:ident . $name:ident, $($rest:tt)*) => {
        key!(@ $sec.$name, |c: &HopperConfig| Some(c.$sec.$name), $($rest)*)
    };
}

/// Every key of the config files, section by section: the 1D robot's, then the planar parts'.
pub const KEYS: &[KeySpec] = &[
    key!(model.l0_m, "m", "m", Positive, "natural leg length L0"),
    key!(
        model.me_kg,
        "kg",
        "kg",
        Positive,
        "effective actuator mass of the carriage"
    ),
    key!(
        model.ms_kg,
        "kg",
        "kg",
        Positive,
        "sprung mass (body, carriage, motor)"
    ),
    key!(
        model.mf_kg,
        "kg",
        "kg",
        Positive,
        "unsprung mass (foot and leg rod)"
    ),
    key!(
        model.k_n_per_m,
        "n_per_m",
        "N/m",
        Positive,
        "spring constant"
    ),
    key!(
        model.c_m,
        "m",
        "m",
        NonNegative,
        "spring pre-load (compression at L = L0, La = 0)"
    ),
    key!(
        model.gamma_n_per_a,
        "n_per_a",
        "N/A",
        Positive,
        "actuator force per ampere"
    ),
    key!(
        model.b1_n_s_per_m,
        "n_s_per_m",
        "N·s/m",
        NonNegative,
        "actuator viscous friction"
    ),
    key!(
        model.f1_n,
        "n",
        "N",
        NonNegative,
        "actuator Coulomb friction"
    ),
    key!(
        model.b2_n_s_per_m,
        "n_s_per_m",
        "N·s/m",
        NonNegative,
        "leg viscous friction"
    ),
    key!(model.f2_n, "n", "N", NonNegative, "leg Coulomb friction"),
    key!(model.g_m_per_s2, "m_per_s2", "m/s²", Positive, "gravity"),
    key!(
        model.la_max_m,
        "m",
        "m",
        Positive,
        "carriage travel stop (La in [0, la_max])"
    ),
    key!(
        limits.u_min_a,
        "a",
        "A",
        Finite,
        "lowest current the actuator is commanded"
    ),
    key!(
        limits.u_max_a,
        "a",
        "A",
        Finite,
        "highest current the actuator is commanded"
    ),
    key!(
        efl.omega_n_rad_per_s,
        "rad_per_s",
        "rad/s",
        Positive,
        "EFL dominant pole pair natural frequency"
    ),
    key!(
        efl.zeta,
        "",
        "",
        Positive,
        "EFL dominant pole pair damping ratio"
    ),
    key!(
        efl.p3_rad_per_s,
        "rad_per_s",
        "rad/s",
        Positive,
        "EFL fast real pole p3 (magnitude)"
    ),
    key!(
        efl.p4_rad_per_s,
        "rad_per_s",
        "rad/s",
        Positive,
        "EFL fast real pole p4 (magnitude)"
    ),
    key!(
        efl.mu_m_per_s,
        "m_per_s",
        "m/s",
        Positive,
        "arctan smoothing of Coulomb friction in the EFL"
    ),
    key!(
        sim.control_period_s,
        "s",
        "s",
        Positive,
        "controller sample period (zero-order hold)"
    ),
    key!(
        sim.terrain_amplitude_m,
        "m",
        "m",
        NonNegative,
        "terrain height per step uniform in ±this"
    ),
    KeySpec {
        section: "sim",
        name: "seed",
        si_suffix: "",
        unit: "",
        meaning: "seed of the terrain RNG",
        kind: Kind::Integer,
        rule: Rule::NonNegative,
        // A u64 seed shown as f64 only in summaries; validation never needs it.
        get: |c: &HopperConfig| Some(c.sim.seed as f64),
    },
    key!(
        robustness.f1_min_n,
        "n",
        "N",
        NonNegative,
        "lowest f1 the controller assumes"
    ),
    key!(
        robustness.f1_max_n,
        "n",
        "N",
        NonNegative,
        "highest f1 the controller assumes"
    ),
    key!(
        robustness.b1_min_n_s_per_m,
        "n_s_per_m",
        "N·s/m",
        NonNegative,
        "lowest b1 the controller assumes"
    ),
    key!(
        robustness.b1_max_n_s_per_m,
        "n_s_per_m",
        "N·s/m",
        NonNegative,
        "highest b1 the controller assumes"
    ),
    key!(
        planar leg.com_from_hip_m,
        "m",
        "m",
        NonNegative,
        "leg centre of mass from the hip (rod on its stop)"
    ),
    key!(
        planar leg.inertia_hip_kg_m2,
        "kg_m2",
        "kg·m²",
        Positive,
        "leg inertia about the hip (rod on its stop)"
    ),
    key!(
        planar flight.theta0_rad,
        "rad",
        "rad",
        Finite,
        "touchdown angle θ0 of eq. (17)"
    ),
    key!(
        planar flight.k_rad_s_per_m,
        "rad_s_per_m",
        "rad·s/m",
        NonNegative,
        "gain K of eq. (17)"
    ),
    key!(
        planar flight.xdot_ref_m_per_s,
        "m_per_s",
        "m/s",
        Finite,
        "forward speed reference of eq. (17)"
    ),
    key!(
        planar flight.omega_rad_per_s,
        "rad_per_s",
        "rad/s",
        Positive,
        "leg-angle error dynamics natural frequency"
    ),
    key!(
        planar flight.zeta,
        "",
        "",
        Positive,
        "leg-angle error dynamics damping ratio"
    ),
    key!(
        planar flight.tau_max_n_m,
        "n_m",
        "N·m",
        Positive,
        "largest hip torque of the leg-angle actuator"
    ),
];

/// Keys bounded by physics (key, lowest, highest, unit): a current no drive gives, a control
/// period no hopping robot runs at (config-check's shared bounds).
pub const BOUNDED: [(&str, f64, f64, &str); 3] = {
    use config_check::rules::{CONTROL_PERIOD_RANGE_S as P, PHYSICAL_CURRENT_MAX_A as I};
    [
        ("limits.u_min_a", -I, I, "A"),
        ("limits.u_max_a", -I, I, "A"),
        ("sim.control_period_s", P.0, P.1, "s"),
    ]
};

/// Pairs (low, high) that must satisfy low <= high.
pub const ORDERED_PAIRS: [(&str, &str); 3] = [
    ("limits.u_min_a", "limits.u_max_a"),
    ("robustness.f1_min_n", "robustness.f1_max_n"),
    ("robustness.b1_min_n_s_per_m", "robustness.b1_max_n_s_per_m"),
];

/// The spec of a dotted key (`model.l0_m`).
pub fn key_spec(dotted: &str) -> Option<&'static KeySpec> {
    let (section, name) = dotted.split_once('.')?;
    KEYS.iter().find(|s| s.section == section && s.name == name)
}
