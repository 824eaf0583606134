//! Loading and validating the TOML config of either robot: `config/hopper-c.toml`, or the planar
//! `config/hopper-2d.toml` (the same sections plus `[leg]` and `[flight]`, which make
//! [`HopperConfig::planar`] `Some`).
//!
//! Pure: it parses a string (the caller reads the file) and names the file only in its errors.
//! Every mistake gets ONE error naming file:line, the dotted key and the rule
//! ([`config_check::ConfigError`], shared with the daemon and CAN configs):
//! 1. TOML syntax, 2. structure, 3. serde: [`config_check`] against the keys serde gives of
//!    [`HopperConfig`], each given its unit suffix and meaning by [`KEYS`] (unknown keys with the
//!    closest known one, a known quantity in a non-SI unit, missing keys, wrong types);
//! 4. values ([`validate`]): each key's rule in [`KEYS`], the physical bounds of [`BOUNDED`]
//!    (currents, the control period), the ordered ranges, both planar sections or neither, a
//!    physical leg.

mod keys;

pub use config_check::{ConfigError, ConfigErrorKind, Rule};
pub use keys::{BOUNDED, KEYS, KeySpec, Kind, ORDERED_PAIRS, PLANAR_SECTIONS, SECTIONS, key_spec};

use crate::params::{HopperConfig, PlanarParts};
use config_check::check;
use config_check::{Schema, names};

/// The keys of either robot's file, with [`KEYS`]'s suffixes and meanings.
pub fn schema() -> Schema {
    let mut schema = Schema::of::<HopperConfig>();
    for spec in KEYS {
        schema.describe(&spec.dotted(), spec.si_suffix, spec.meaning);
    }
    schema
}

/// Parses and validates a config of either robot. `source` names the text in errors (usually
/// the file path).
pub fn parse_config(text: &str, source: &str) -> Result<HopperConfig, ConfigError> {
    parse_with(text, source, &schema())
}

/// Parses and validates a 1D config only: the planar sections are refused as unknown, for the
/// commands that have no use for them (the 1D studies, `hopper model`).
pub fn parse_1d_config(text: &str, source: &str) -> Result<HopperConfig, ConfigError> {
    parse_with(text, source, &schema().without(&PLANAR_SECTIONS))
}

fn parse_with(text: &str, source: &str, schema: &Schema) -> Result<HopperConfig, ConfigError> {
    let lines = check::structure(text, source, schema)?;
    // One planar section without the other: the other is missing (serde would only say "invalid").
    if let [leg, flight] = PLANAR_SECTIONS.map(|s| lines.has(s))
        && leg != flight
    {
        let missing = if leg { "flight" } else { "leg" };
        return Err(check::missing_section(schema, source, missing));
    }
    let cfg: HopperConfig = check::deserialize(text, source)?;
    validate(&cfg, source).map_err(|e| lines.locate(e))?;
    Ok(cfg)
}

/// The planar parts of a parsed config, for what runs the planar robot only (`hopper study 2d`):
/// a 1D config is refused as a file without `[leg]` is.
pub fn require_planar(cfg: &HopperConfig, source: &str) -> Result<PlanarParts, ConfigError> {
    cfg.planar
        .ok_or_else(|| check::missing_section(&schema(), source, PLANAR_SECTIONS[0]))
}

/// Checks every value rule: finite numbers, signs, ordered ranges, the leg. The first violation
/// is returned (without a line: `parse_config` adds it).
pub fn validate(cfg: &HopperConfig, source: &str) -> Result<(), ConfigError> {
    let error = |key: &str, kind| ConfigError::new(source, None, key, kind);
    for spec in KEYS.iter().filter(|s| s.kind == Kind::Float) {
        let Some(value) = (spec.get)(cfg) else {
            continue;
        };
        spec.rule.check(value).map_err(|kind| {
            error(&spec.dotted(), kind).about(check::about(spec.meaning, spec.si_suffix))
        })?;
    }
    for (key, lo, hi, unit) in BOUNDED {
        let Some(value) = key_spec(key).and_then(|s| (s.get)(cfg)) else {
            continue;
        };
        config_check::rules::within(key, value, (lo, hi), unit)
            .map_err(|(key, kind)| error(&key, kind))?;
    }
    for (lo, hi) in ORDERED_PAIRS {
        let value = |key| key_spec(key).and_then(|s| (s.get)(cfg));
        let (Some(lo_v), Some(hi_v)) = (value(lo), value(hi)) else {
            continue;
        };
        if lo_v > hi_v {
            let kind = ConfigErrorKind::OutOfOrder {
                value: lo_v,
                other: hi,
                other_value: hi_v,
            };
            return Err(error(lo, kind));
        }
    }
    if let Some(Err(rule)) = cfg.planar_params().map(|p| p.check()) {
        // The leg's rules read "leg.<key> must …": the key is named as every other.
        let (key, rule) = rule.split_once(' ').unwrap_or(("leg", rule));
        let kind = ConfigErrorKind::Rule {
            rule: rule.to_string(),
        };
        return Err(error(key, kind));
    }
    Ok(())
}

/// The unit of a suffix as the errors write it (a test checks it against [`KEYS`]' units).
pub fn unit_text(si_suffix: &str) -> String {
    names::unit_text(si_suffix)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stems_strip_the_si_suffix_and_units_read_as_written() {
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
                assert!(names::looks_like_unit(spec.si_suffix), "{}", spec.si_suffix);
                assert_eq!(unit_text(spec.si_suffix), spec.unit, "{}", spec.name);
            }
        }
    }

    #[test]
    fn every_key_is_described_by_the_table() {
        let schema = schema();
        for f in schema.fields.iter().filter(|f| f.path.len() == 2) {
            assert!(
                key_spec(&f.dotted()).is_some(),
                "{} not in KEYS",
                f.dotted()
            );
            assert!(!f.meaning.is_empty(), "{}", f.dotted());
        }
    }

    #[test]
    fn a_config_is_planar_exactly_when_it_has_the_planar_sections() {
        let one_d = include_str!("../../../config/hopper-c.toml");
        let two_d = include_str!("../../../config/hopper-2d.toml");
        let m = parse_config(one_d, "c").map_err(|e| e.to_string());
        assert_eq!(m, Ok(HopperConfig::HOPPER_C));
        let p = parse_config(two_d, "2d").map_err(|e| e.to_string());
        assert_eq!(p, Ok(HopperConfig::HOPPER_2D));
        let bad = two_d.replace("k_rad_s_per_m = 0.4", "k_rad_s_per_m = nan");
        assert!(parse_config(&bad, "x").is_err());
        // The 1D-only parser refuses the planar sections as unknown, listing the 1D ones.
        let e = parse_1d_config(two_d, "2d").map_err(|e| e.to_string());
        assert!(
            e.as_ref().is_err_and(|m| m.contains(
                "unknown section `[leg]`; the sections are model, limits, efl, sim, robustness"
            )),
            "{e:?}"
        );
        // One planar section alone: the other is missing.
        let cut = two_d.find("[flight]").unwrap_or(two_d.len());
        let e = parse_config(&two_d[..cut], "x").map_err(|e| e.to_string());
        assert!(
            e.as_ref()
                .is_err_and(|m| m.contains("missing section `[flight]`")),
            "{e:?}"
        );
        let e = require_planar(&HopperConfig::HOPPER_C, "c").map_err(|e| e.to_string());
        assert!(
            e.as_ref()
                .is_err_and(|m| m.contains("missing section `[leg]`")),
            "{e:?}"
        );
    }
}
