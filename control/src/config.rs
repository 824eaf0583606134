//! Loading and validating the TOML config.
//!
//! Pure: it parses a string (the caller reads the file) and names the file only in its errors.
//! Parsing runs in three passes so that every mistake gets ONE error that says what to fix:
//! 1. TOML syntax (the toml crate's span becomes `file:line`);
//! 2. structure against [`KEYS`]: unknown sections and keys (with the closest known one), a key in
//!    the wrong section, a known quantity with a non-SI unit suffix, missing keys, wrong types;
//! 3. values ([`validate`]): finite, signs, ordered ranges.
//!
//! [`KEYS`] is the one list of every key with its unit, meaning and rule; a test checks that it
//! matches the fields of [`HopperConfig`] exactly, so it cannot drift from `params.rs`.

use crate::params::{HopperConfig, PlanarParts};
use std::fmt;
use toml::Spanned;
use toml::de::{DeTable, DeValue};

/// The sections of the config file, in the order they are checked and documented.
pub const SECTIONS: [&str; 5] = ["model", "limits", "efl", "sim", "robustness"];

/// The TOML type a key takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// A number; a TOML integer is accepted too (`k_n_per_m = 2389`).
    Float,
    /// A non-negative integer.
    Integer,
}

/// The rule a single value must obey (every float must also be finite).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rule {
    Positive,
    NonNegative,
    Finite,
}

impl Rule {
    pub fn describe(self) -> &'static str {
        match self {
            Rule::Positive => "> 0",
            Rule::NonNegative => ">= 0",
            Rule::Finite => "finite",
        }
    }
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
    /// The value of this key in a config, as f64 (exact for every value the file can hold).
    pub get: fn(&HopperConfig) -> f64,
}

impl KeySpec {
    /// `model.k_n_per_m`.
    pub fn dotted(&self) -> String {
        format!("{}.{}", self.section, self.name)
    }

    /// The name without its unit suffix: the quantity (`k`, `la_max`).
    pub fn stem(&self) -> &'static str {
        if self.si_suffix.is_empty() {
            return self.name;
        }
        let cut = self.name.len() - self.si_suffix.len() - 1;
        &self.name[..cut]
    }

    fn unit_or_dimensionless(&self) -> &'static str {
        if self.unit.is_empty() {
            "dimensionless"
        } else {
            self.unit
        }
    }
}

macro_rules! key {
    ($sec:ident . $name:ident, $suffix:expr, $unit:expr, $rule:ident, $meaning:expr) => {
        KeySpec {
            section: stringify!($sec),
            name: stringify!($name),
            si_suffix: $suffix,
            unit: $unit,
            meaning: $meaning,
            kind: Kind::Float,
            rule: Rule::$rule,
            get: |c: &HopperConfig| c.$sec.$name,
        }
    };
}

/// Every key of the config file, section by section.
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
        get: |c: &HopperConfig| c.sim.seed as f64,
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
];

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

/// What is wrong, for code that wants to match on it; [`ConfigError`]'s Display says it in words.
#[derive(Debug, Clone)]
pub enum ConfigErrorKind {
    Syntax {
        message: String,
    },
    UnknownSection {
        suggestion: Option<String>,
    },
    UnknownKey {
        suggestion: Option<String>,
    },
    /// A known key placed under another section.
    WrongSection {
        belongs_in: &'static str,
    },
    /// A known quantity written with a non-SI unit suffix (`l0_mm`) or none (`l0`).
    WrongUnit {
        found_unit: Option<String>,
        si_key: &'static KeySpec,
    },
    MissingSection,
    MissingKey,
    WrongType {
        expected: &'static str,
        found: &'static str,
    },
    NotFinite {
        value: f64,
    },
    NotPositive {
        value: f64,
    },
    Negative {
        value: f64,
    },
    /// `key` > `other` where key <= other is required.
    OutOfOrder {
        value: f64,
        other: &'static str,
        other_value: f64,
    },
    /// Any other refusal by the deserializer (should not occur after the structure check).
    Invalid {
        message: String,
    },
    /// A mistake in a planar section (`[leg]`, `[flight]`), worded as for the 1D keys.
    Planar {
        message: String,
    },
}

/// One config error: the file, the line where known, the dotted key, and what is wrong.
#[derive(Debug, Clone)]
pub struct ConfigError {
    pub source: String,
    pub line: Option<usize>,
    /// The dotted key (`model.k_n_per_m`), a section name, or empty for a syntax error.
    pub key: String,
    pub kind: ConfigErrorKind,
}

impl std::error::Error for ConfigError {}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(line) => write!(f, "{}:{}: ", self.source, line)?,
            None => write!(f, "{}: ", self.source)?,
        }
        self.describe(f)
    }
}

impl ConfigError {
    fn new(
        source: &str,
        line: Option<usize>,
        key: impl Into<String>,
        kind: ConfigErrorKind,
    ) -> Self {
        ConfigError {
            source: source.to_string(),
            line,
            key: key.into(),
            kind,
        }
    }

    fn describe(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        use ConfigErrorKind as K;
        let key = &self.key;
        let spec = key_spec(key);
        let rule_text = |s: Option<&KeySpec>| match s {
            Some(s) => format!(
                "{} ({}, {})",
                s.rule.describe(),
                s.meaning,
                s.unit_or_dimensionless()
            ),
            None => planar_rule_text(key),
        };
        match &self.kind {
            K::Syntax { message } => write!(f, "TOML syntax error: {message}"),
            K::UnknownSection { suggestion } => {
                write!(f, "unknown section `[{key}]`")?;
                match suggestion {
                    Some(s) => write!(f, "; did you mean `[{s}]`?"),
                    None => write!(f, "; the sections are {}", SECTIONS.join(", ")),
                }
            }
            K::UnknownKey { suggestion } => {
                write!(f, "unknown key `{key}`")?;
                match suggestion {
                    Some(s) => write!(f, "; did you mean `{s}`?"),
                    None => write!(f, "; the keys of its section are {}", section_keys(key)),
                }
            }
            K::WrongSection { belongs_in } => {
                write!(
                    f,
                    "key `{key}` is in the wrong section; it belongs in `[{belongs_in}]`"
                )
            }
            K::WrongUnit {
                found_unit: Some(u),
                si_key,
            } => write!(
                f,
                "wrong unit in `{key}` (`{u}`): this project takes SI; use `{}` ({})",
                si_key.dotted(),
                si_key.unit
            ),
            K::WrongUnit {
                found_unit: None,
                si_key,
            } => write!(
                f,
                "no unit in `{key}`: this project takes SI with the unit in the key; use `{}` ({})",
                si_key.dotted(),
                si_key.unit
            ),
            K::MissingSection => {
                write!(f, "missing section `[{key}]` (keys: {})", section_keys(key))
            }
            K::MissingKey => match spec {
                Some(s) => write!(
                    f,
                    "missing key `{key}` ({}, {})",
                    s.meaning,
                    s.unit_or_dimensionless()
                ),
                None => write!(f, "missing key `{key}`"),
            },
            K::WrongType { expected, found } => {
                write!(f, "`{key}` must be {expected}, found {found}")
            }
            K::NotFinite { value } => write!(f, "`{key}` = {value}: must be a finite number"),
            K::NotPositive { value } => write!(f, "`{key}` = {value}: must be {}", rule_text(spec)),
            K::Negative { value } => write!(f, "`{key}` = {value}: must be {}", rule_text(spec)),
            K::OutOfOrder {
                value,
                other,
                other_value,
            } => write!(
                f,
                "`{key}` = {value} is greater than `{other}` = {other_value}: must be `{key}` <= `{other}`"
            ),
            K::Invalid { message } => write!(f, "invalid config: {message}"),
            K::Planar { message } => write!(f, "{message}"),
        }
    }
}

/// The keys of the section of a dotted key (or of a section name), for messages.
fn section_keys(key_or_section: &str) -> String {
    let section = key_or_section.split('.').next().unwrap_or(key_or_section);
    let names: Vec<&str> = KEYS
        .iter()
        .filter(|s| s.section == section)
        .map(|s| s.name)
        .collect();
    names.join(", ")
}

/// Parses and validates a config of either robot: `config/hopper-c.toml`, or the planar
/// `config/hopper-2d.toml` (the same sections plus `[leg]` and `[flight]`, which make
/// [`HopperConfig::planar`] `Some`). `source` names the text in errors (usually the file path).
pub fn parse_config(text: &str, source: &str) -> Result<HopperConfig, ConfigError> {
    let doc = DeTable::parse(text).map_err(|e| toml_error(&e, text, source, true))?;
    let planar = PLANAR_SECTIONS
        .iter()
        .any(|s| doc.get_ref().contains_key(*s));
    if planar {
        parse_planar(text, source, doc.get_ref())
    } else {
        parse_1d_config(text, source)
    }
}

/// Parses and validates a 1D config only: the planar sections are refused as unknown, for the
/// commands that have no use for them (the 1D studies, `hopper model`).
pub fn parse_1d_config(text: &str, source: &str) -> Result<HopperConfig, ConfigError> {
    let doc = DeTable::parse(text).map_err(|e| toml_error(&e, text, source, true))?;
    let lines = check_structure(doc.get_ref(), text, source)?;
    // After the structure check this cannot fail on any input we know of; if it does, say so plainly.
    let cfg: HopperConfig =
        toml::from_str(text).map_err(|e| toml_error(&e, text, source, false))?;
    validate(&cfg, source).map_err(|mut e| {
        e.line = lines.iter().find(|(k, _)| *k == e.key).map(|(_, l)| *l);
        e
    })?;
    Ok(cfg)
}

/// Checks every value rule: finite numbers, signs, ordered ranges. The first violation is returned.
pub fn validate(cfg: &HopperConfig, source: &str) -> Result<(), ConfigError> {
    for spec in KEYS.iter().filter(|s| s.kind == Kind::Float) {
        check_value(spec, (spec.get)(cfg))
            .map_err(|kind| ConfigError::new(source, None, spec.dotted(), kind))?;
    }
    for (lo, hi) in ORDERED_PAIRS {
        let (Some(lo_spec), Some(hi_spec)) = (key_spec(lo), key_spec(hi)) else {
            continue;
        };
        let (lo_v, hi_v) = ((lo_spec.get)(cfg), (hi_spec.get)(cfg));
        if lo_v > hi_v {
            let kind = ConfigErrorKind::OutOfOrder {
                value: lo_v,
                other: hi,
                other_value: hi_v,
            };
            return Err(ConfigError::new(source, None, lo, kind));
        }
    }
    Ok(())
}

fn check_value(spec: &KeySpec, value: f64) -> Result<(), ConfigErrorKind> {
    if !value.is_finite() {
        return Err(ConfigErrorKind::NotFinite { value });
    }
    match spec.rule {
        Rule::Positive if value <= 0.0 => Err(ConfigErrorKind::NotPositive { value }),
        Rule::NonNegative if value < 0.0 => Err(ConfigErrorKind::Negative { value }),
        _ => Ok(()),
    }
}

fn line_of(text: &str, offset: usize) -> usize {
    let end = offset.min(text.len());
    text.as_bytes()[..end]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

fn toml_error(e: &toml::de::Error, text: &str, source: &str, syntax: bool) -> ConfigError {
    let line = e.span().map(|s| line_of(text, s.start));
    let mut message = e.message().trim().to_string();
    // Quote the offending line: the toml crate's message alone ("invalid float") lacks context.
    let quoted = line.and_then(|l| text.lines().nth(l - 1)).map(str::trim);
    if let Some(q) = quoted.filter(|q| !q.is_empty()) {
        message = format!("{message} (in `{q}`)");
    }
    let kind = if syntax {
        ConfigErrorKind::Syntax { message }
    } else {
        ConfigErrorKind::Invalid { message }
    };
    ConfigError::new(source, line, "", kind)
}

/// Dotted key → line, for every key found, so value errors can name the line.
type KeyLines = Vec<(String, usize)>;

type Entry<'a, 'i> = (
    &'a Spanned<std::borrow::Cow<'i, str>>,
    &'a Spanned<DeValue<'i>>,
);

/// Entries of a table in file order, so the first error reported is the first in the file.
fn in_file_order<'a, 'i>(table: &'a DeTable<'i>) -> Vec<Entry<'a, 'i>> {
    let mut entries: Vec<Entry> = table.iter().collect();
    entries.sort_by_key(|(k, _)| k.span().start);
    entries
}

fn check_structure(doc: &DeTable, text: &str, source: &str) -> Result<KeyLines, ConfigError> {
    let mut lines = KeyLines::new();
    let mut section_lines = Vec::new();
    for (name, value) in in_file_order(doc) {
        let line = line_of(text, name.span().start);
        let name = name.get_ref().as_ref();
        if !SECTIONS.contains(&name) {
            return Err(unknown_top_level(name, source, line));
        }
        let DeValue::Table(table) = value.get_ref() else {
            let kind = ConfigErrorKind::WrongType {
                expected: "a table",
                found: type_name(value.get_ref()),
            };
            return Err(ConfigError::new(source, Some(line), name, kind));
        };
        section_lines.push((name.to_string(), line));
        check_section(name, table, text, source, &mut lines)?;
    }
    check_missing(&lines, &section_lines, source)?;
    Ok(lines)
}

fn unknown_top_level(name: &str, source: &str, line: usize) -> ConfigError {
    if let Some(spec) = KEYS.iter().find(|s| s.name == name) {
        let kind = ConfigErrorKind::WrongSection {
            belongs_in: spec.section,
        };
        return ConfigError::new(source, Some(line), name, kind);
    }
    let suggestion = closest(name, SECTIONS.iter().copied()).map(str::to_string);
    ConfigError::new(
        source,
        Some(line),
        name,
        ConfigErrorKind::UnknownSection { suggestion },
    )
}

fn check_section(
    section: &str,
    table: &DeTable,
    text: &str,
    source: &str,
    lines: &mut KeyLines,
) -> Result<(), ConfigError> {
    for (name, value) in in_file_order(table) {
        let line = line_of(text, name.span().start);
        let dotted = format!("{section}.{}", name.get_ref());
        let Some(spec) = KEYS
            .iter()
            .find(|s| s.section == section && s.name == name.get_ref().as_ref())
        else {
            let kind = classify_unknown(section, name.get_ref());
            return Err(ConfigError::new(source, Some(line), dotted, kind));
        };
        check_type(spec, value.get_ref())
            .map_err(|kind| ConfigError::new(source, Some(line), &dotted, kind))?;
        lines.push((dotted, line));
    }
    Ok(())
}

fn check_missing(
    lines: &KeyLines,
    sections: &[(String, usize)],
    source: &str,
) -> Result<(), ConfigError> {
    for section in SECTIONS {
        let Some((_, line)) = sections.iter().find(|(s, _)| s == section) else {
            return Err(ConfigError::new(
                source,
                None,
                section,
                ConfigErrorKind::MissingSection,
            ));
        };
        for spec in KEYS.iter().filter(|s| s.section == section) {
            let dotted = spec.dotted();
            if !lines.iter().any(|(k, _)| *k == dotted) {
                return Err(ConfigError::new(
                    source,
                    Some(*line),
                    dotted,
                    ConfigErrorKind::MissingKey,
                ));
            }
        }
    }
    Ok(())
}

fn check_type(spec: &KeySpec, value: &DeValue) -> Result<(), ConfigErrorKind> {
    match (spec.kind, value) {
        (Kind::Float, DeValue::Float(_) | DeValue::Integer(_)) => Ok(()),
        (Kind::Integer, DeValue::Integer(i)) => match i64::from_str_radix(i.as_str(), i.radix()) {
            Ok(v) if v >= 0 => Ok(()),
            // from_str_radix only fails on what TOML would have refused already; report it as negative
            // only when it is, else as a type error.
            Ok(v) => Err(ConfigErrorKind::Negative { value: v as f64 }),
            Err(_) => Err(ConfigErrorKind::WrongType {
                expected: "a non-negative integer",
                found: "an integer out of range",
            }),
        },
        (Kind::Float, other) => Err(ConfigErrorKind::WrongType {
            expected: expected_number(spec),
            found: type_name(other),
        }),
        (Kind::Integer, other) => Err(ConfigErrorKind::WrongType {
            expected: "a non-negative integer",
            found: type_name(other),
        }),
    }
}

fn expected_number(spec: &KeySpec) -> &'static str {
    if spec.unit.is_empty() {
        "a number"
    } else {
        "a number (in the key's SI unit)"
    }
}

fn type_name(value: &DeValue) -> &'static str {
    match value {
        DeValue::String(_) => "a string",
        DeValue::Integer(_) => "an integer",
        DeValue::Float(_) => "a float",
        DeValue::Boolean(_) => "a boolean",
        DeValue::Datetime(_) => "a date-time",
        DeValue::Array(_) => "an array",
        DeValue::Table(_) => "a table",
    }
}

/// Words a unit suffix is made of, SI or not, so that `l0_mm` or `k_lbf_per_in` is recognised as
/// "the right quantity in the wrong unit" rather than a mere typo.
const UNIT_WORDS: &[&str] = &[
    "m", "mm", "cm", "um", "km", "in", "inch", "inches", "ft", "feet", "foot", "yd", "mi", "meter",
    "meters", "metre", "metres", "kg", "g", "mg", "gram", "grams", "lb", "lbs", "lbf", "lbm", "oz",
    "kgf", "n", "kn", "newton", "newtons", "s", "ms", "us", "sec", "secs", "second", "seconds",
    "min", "h", "hr", "a", "ma", "ka", "amp", "amps", "ampere", "amperes", "per", "rad", "deg",
    "degree", "degrees", "rev", "hz", "khz", "rpm", "s2", "sec2", "m2", "in2", "ft2", "mps", "ips",
    "fps", "pct", "percent", "ratio",
];

fn looks_like_unit(suffix: &str) -> bool {
    !suffix.is_empty() && suffix.split('_').all(|w| UNIT_WORDS.contains(&w))
}

fn classify_unknown(section: &str, name: &str) -> ConfigErrorKind {
    if let Some(spec) = same_quantity(section, name) {
        let found = name[spec.stem().len()..].trim_start_matches('_');
        return ConfigErrorKind::WrongUnit {
            found_unit: (!found.is_empty()).then(|| found.to_string()),
            si_key: spec,
        };
    }
    if let Some(spec) = KEYS.iter().find(|s| s.name == name) {
        return ConfigErrorKind::WrongSection {
            belongs_in: spec.section,
        };
    }
    let names = KEYS.iter().filter(|s| s.section == section).map(|s| s.name);
    let suggestion = closest(name, names).map(|n| format!("{section}.{n}"));
    ConfigErrorKind::UnknownKey { suggestion }
}

/// The key of `section` measuring the same quantity as `name` in another unit, if any
/// (the longest stem wins: `la_max_cm` is `la_max`, not some shorter stem).
fn same_quantity(section: &str, name: &str) -> Option<&'static KeySpec> {
    KEYS.iter()
        .filter(|s| s.section == section && !s.si_suffix.is_empty())
        .filter(|s| {
            name == s.stem()
                || name
                    .strip_prefix(s.stem())
                    .and_then(|r| r.strip_prefix('_'))
                    .is_some_and(looks_like_unit)
        })
        .max_by_key(|s| s.stem().len())
}

/// The candidate nearest to `name` by edit distance, if near enough to be a plausible typo.
fn closest<'a>(name: &str, candidates: impl Iterator<Item = &'a str>) -> Option<&'a str> {
    let limit = (name.chars().count() / 3).max(2);
    candidates
        .map(|c| (edit_distance(name, c), c))
        .filter(|(d, _)| *d <= limit)
        .min_by_key(|(d, _)| *d)
        .map(|(_, c)| c)
}

/// Levenshtein distance, by characters.
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut diag = row[0];
        row[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let next = (diag + usize::from(ca != *cb))
                .min(row[j] + 1)
                .min(row[j + 1] + 1);
            diag = row[j + 1];
            row[j + 1] = next;
        }
    }
    row[b.len()]
}

// ---------------------------------------------------------------------------------------------
// The planar (2D) config, `config/hopper-2d.toml`: the 1D sections, checked by `parse_config` as
// they are, plus `[leg]` and `[flight]`, checked against `PLANAR_KEYS` with the same rules and
// messages (unknown key with a suggestion, wrong unit, missing key, wrong type, value rules).

/// The sections the planar config adds to [`SECTIONS`].
pub const PLANAR_SECTIONS: [&str; 2] = ["leg", "flight"];

/// One key of a planar section: like [`KeySpec`], reading the [`PlanarParts`].
#[derive(Debug, Clone, Copy)]
pub struct PlanarKeySpec {
    pub section: &'static str,
    pub name: &'static str,
    pub si_suffix: &'static str,
    pub unit: &'static str,
    pub meaning: &'static str,
    pub rule: Rule,
    pub get: fn(&PlanarParts) -> f64,
}

impl PlanarKeySpec {
    pub fn dotted(&self) -> String {
        format!("{}.{}", self.section, self.name)
    }

    fn stem(&self) -> &'static str {
        if self.si_suffix.is_empty() {
            return self.name;
        }
        &self.name[..self.name.len() - self.si_suffix.len() - 1]
    }
}

macro_rules! planar_key {
    ($sec:ident . $name:ident, $suffix:expr, $unit:expr, $rule:ident, $meaning:expr) => {
        PlanarKeySpec {
            section: stringify!($sec),
            name: stringify!($name),
            si_suffix: $suffix,
            unit: $unit,
            meaning: $meaning,
            rule: Rule::$rule,
            get: |c: &PlanarParts| c.$sec.$name,
        }
    };
}

/// Every key of `[leg]` and `[flight]`.
pub const PLANAR_KEYS: &[PlanarKeySpec] = &[
    planar_key!(
        leg.com_from_hip_m,
        "m",
        "m",
        NonNegative,
        "leg centre of mass from the hip (rod on its stop)"
    ),
    planar_key!(
        leg.inertia_hip_kg_m2,
        "kg_m2",
        "kg·m²",
        Positive,
        "leg inertia about the hip (rod on its stop)"
    ),
    planar_key!(
        flight.theta0_rad,
        "rad",
        "rad",
        Finite,
        "touchdown angle θ0 of eq. (17)"
    ),
    planar_key!(
        flight.k_rad_s_per_m,
        "rad_s_per_m",
        "rad·s/m",
        NonNegative,
        "gain K of eq. (17)"
    ),
    planar_key!(
        flight.xdot_ref_m_per_s,
        "m_per_s",
        "m/s",
        Finite,
        "forward speed reference of eq. (17)"
    ),
    planar_key!(
        flight.omega_rad_per_s,
        "rad_per_s",
        "rad/s",
        Positive,
        "leg-angle error dynamics natural frequency"
    ),
    planar_key!(
        flight.zeta,
        "",
        "",
        Positive,
        "leg-angle error dynamics damping ratio"
    ),
    planar_key!(
        flight.tau_max_n_m,
        "n_m",
        "N·m",
        Positive,
        "largest hip torque of the leg-angle actuator"
    ),
];

/// The planar parts of a parsed config, for what runs the planar robot only (`hopper study 2d`):
/// a 1D config is refused as a file without `[leg]` is.
pub fn require_planar(cfg: &HopperConfig, source: &str) -> Result<PlanarParts, ConfigError> {
    cfg.planar.ok_or_else(|| {
        let message = format!(
            "missing section `[leg]` (keys: {})",
            planar_section_keys("leg")
        );
        ConfigError::new(source, None, "leg", ConfigErrorKind::Planar { message })
    })
}

fn planar_section_keys(section: &str) -> String {
    let keys: Vec<&str> = PLANAR_KEYS
        .iter()
        .filter(|s| s.section == section)
        .map(|s| s.name)
        .collect();
    keys.join(", ")
}

/// A planar config: the 1D sections give exactly the errors of [`parse_1d_config`] (same
/// lines); the planar sections are checked against [`PLANAR_KEYS`].
fn parse_planar(text: &str, source: &str, doc: &DeTable) -> Result<HopperConfig, ConfigError> {
    parse_1d_config(&without_planar_sections(text), source)?;
    let lines = check_planar_structure(doc, text, source)?;
    let cfg: HopperConfig =
        toml::from_str(text).map_err(|e| toml_error(&e, text, source, false))?;
    let (Some(parts), Some(params)) = (cfg.planar, cfg.planar_params()) else {
        // check_planar_structure has required both sections.
        return Err(ConfigError::new(
            source,
            None,
            "leg",
            ConfigErrorKind::MissingSection,
        ));
    };
    for spec in PLANAR_KEYS {
        let line = lines
            .iter()
            .find(|(k, _)| *k == spec.dotted())
            .map(|(_, l)| *l);
        check_value_rule(spec.rule, (spec.get)(&parts))
            .map_err(|kind| ConfigError::new(source, line, spec.dotted(), kind))?;
    }
    let leg_line = lines
        .iter()
        .find(|(k, _)| k.starts_with("leg."))
        .map(|(_, l)| *l);
    params.check().map_err(|rule| {
        let kind = ConfigErrorKind::Planar {
            message: rule.to_string(),
        };
        ConfigError::new(source, leg_line, "leg", kind)
    })?;
    Ok(cfg)
}

/// The text with the planar sections' lines blanked, so that line numbers stay those of the file.
fn without_planar_sections(text: &str) -> String {
    let mut one_d = String::new();
    let mut in_planar = false;
    for line in text.lines() {
        let t = line.trim_start();
        if t.starts_with('[') {
            let name = t
                .trim_start_matches('[')
                .split([']', '.'])
                .next()
                .unwrap_or("")
                .trim();
            in_planar = PLANAR_SECTIONS.contains(&name);
        }
        if !in_planar {
            one_d.push_str(line);
        }
        one_d.push('\n');
    }
    one_d
}

fn check_planar_structure(
    doc: &DeTable,
    text: &str,
    source: &str,
) -> Result<KeyLines, ConfigError> {
    let mut lines = KeyLines::new();
    let mut section_lines = Vec::new();
    for (name, value) in in_file_order(doc) {
        let line = line_of(text, name.span().start);
        let name = name.get_ref().as_ref();
        if !PLANAR_SECTIONS.contains(&name) {
            continue;
        }
        let DeValue::Table(table) = value.get_ref() else {
            let kind = ConfigErrorKind::WrongType {
                expected: "a table",
                found: type_name(value.get_ref()),
            };
            return Err(ConfigError::new(source, Some(line), name, kind));
        };
        section_lines.push(name.to_string());
        for (key, value) in in_file_order(table) {
            let line = line_of(text, key.span().start);
            let key = key.get_ref().as_ref();
            let dotted = format!("{name}.{key}");
            let Some(spec) = PLANAR_KEYS
                .iter()
                .find(|s| s.section == name && s.name == key)
            else {
                return Err(ConfigError::new(
                    source,
                    Some(line),
                    dotted,
                    classify_planar_unknown(name, key),
                ));
            };
            if !matches!(value.get_ref(), DeValue::Float(_) | DeValue::Integer(_)) {
                let kind = ConfigErrorKind::WrongType {
                    expected: if spec.unit.is_empty() {
                        "a number"
                    } else {
                        "a number (in the key's SI unit)"
                    },
                    found: type_name(value.get_ref()),
                };
                return Err(ConfigError::new(source, Some(line), dotted, kind));
            }
            lines.push((dotted, line));
        }
    }
    for section in PLANAR_SECTIONS {
        if !section_lines.iter().any(|s| s == section) {
            let kind = ConfigErrorKind::Planar {
                message: format!(
                    "missing section `[{section}]` (keys: {})",
                    planar_section_keys(section)
                ),
            };
            return Err(ConfigError::new(source, None, section, kind));
        }
        for spec in PLANAR_KEYS.iter().filter(|s| s.section == section) {
            if !lines.iter().any(|(k, _)| *k == spec.dotted()) {
                let unit = if spec.unit.is_empty() {
                    "dimensionless"
                } else {
                    spec.unit
                };
                let kind = ConfigErrorKind::Planar {
                    message: format!("missing key `{}` ({}, {unit})", spec.dotted(), spec.meaning),
                };
                return Err(ConfigError::new(source, None, spec.dotted(), kind));
            }
        }
    }
    Ok(lines)
}

/// An unknown planar key: the right quantity in a non-SI unit, or a typo of a known key.
fn classify_planar_unknown(section: &str, name: &str) -> ConfigErrorKind {
    let same = PLANAR_KEYS
        .iter()
        .filter(|s| s.section == section && !s.si_suffix.is_empty())
        .filter(|s| {
            name == s.stem()
                || name
                    .strip_prefix(s.stem())
                    .and_then(|r| r.strip_prefix('_'))
                    .is_some_and(looks_like_unit)
        })
        .max_by_key(|s| s.stem().len());
    if let Some(spec) = same {
        let found = name[spec.stem().len()..].trim_start_matches('_');
        let message = if found.is_empty() {
            format!(
                "no unit in `{section}.{name}`: this project takes SI with the unit in the key; use `{}` ({})",
                spec.dotted(),
                spec.unit
            )
        } else {
            format!(
                "wrong unit in `{section}.{name}` (`{found}`): this project takes SI; use `{}` ({})",
                spec.dotted(),
                spec.unit
            )
        };
        return ConfigErrorKind::Planar { message };
    }
    let names = PLANAR_KEYS
        .iter()
        .filter(|s| s.section == section)
        .map(|s| s.name);
    let suggestion = closest(name, names).map(|n| format!("{section}.{n}"));
    ConfigErrorKind::UnknownKey { suggestion }
}

/// The rule of a planar key, as `rule_text` words it for the 1D keys.
fn planar_rule_text(dotted: &str) -> String {
    match PLANAR_KEYS.iter().find(|s| s.dotted() == dotted) {
        Some(s) => {
            let unit = if s.unit.is_empty() {
                "dimensionless"
            } else {
                s.unit
            };
            format!("{} ({}, {unit})", s.rule.describe(), s.meaning)
        }
        None => String::new(),
    }
}

fn check_value_rule(rule: Rule, value: f64) -> Result<(), ConfigErrorKind> {
    if !value.is_finite() {
        return Err(ConfigErrorKind::NotFinite { value });
    }
    match rule {
        Rule::Positive if value <= 0.0 => Err(ConfigErrorKind::NotPositive { value }),
        Rule::NonNegative if value < 0.0 => Err(ConfigErrorKind::Negative { value }),
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn edit_distance_counts_single_edits() {
        assert_eq!(edit_distance("k_n_per_m", "k_n_per_m"), 0);
        assert_eq!(edit_distance("k_n_per_n", "k_n_per_m"), 1);
        assert_eq!(edit_distance("ms_kg", "me_kg"), 1);
        assert_eq!(edit_distance("", "abc"), 3);
        assert_eq!(edit_distance("gamma_n_per_a", "gama_n_per_a"), 1);
    }

    #[test]
    fn stems_strip_the_si_suffix() {
        let stems: Vec<&str> = KEYS.iter().map(|s| s.stem()).collect();
        assert!(stems.contains(&"la_max"));
        assert!(stems.contains(&"omega_n"));
        assert!(stems.contains(&"k"));
        for spec in KEYS {
            if !spec.si_suffix.is_empty() {
                assert!(
                    spec.name.ends_with(&format!("_{}", spec.si_suffix)),
                    "{}",
                    spec.name
                );
                assert!(looks_like_unit(spec.si_suffix), "{}", spec.si_suffix);
            }
        }
    }

    #[test]
    fn a_config_is_planar_exactly_when_it_has_the_planar_sections() {
        let one_d = include_str!("../../config/hopper-c.toml");
        let two_d = include_str!("../../config/hopper-2d.toml");
        let m = parse_config(one_d, "c").map_err(|e| e.to_string());
        assert_eq!(m, Ok(HopperConfig::HOPPER_C));
        let p = parse_config(two_d, "2d").map_err(|e| e.to_string());
        assert_eq!(p, Ok(HopperConfig::HOPPER_2D));
        // A planar file's errors are the planar checks'; a broken file's the 1D parser's.
        let bad = two_d.replace("k_rad_s_per_m = 0.4", "k_rad_s_per_m = nan");
        assert!(parse_config(&bad, "x").is_err());
        let e = parse_config("[model", "y")
            .map(|_| ())
            .map_err(|e| e.to_string());
        assert_eq!(
            e,
            parse_1d_config("[model", "y")
                .map(|_| ())
                .map_err(|e| e.to_string())
        );
        // The 1D-only parser refuses the planar sections as unknown.
        let e = parse_1d_config(two_d, "2d").map_err(|e| e.to_string());
        assert!(
            e.as_ref()
                .is_err_and(|m| m.contains("unknown section `[leg]`")),
            "{e:?}"
        );
    }
}
