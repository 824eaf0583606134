//! `config::KEYS` is the one list of keys the loader checks against and the docs print: it must be
//! exactly the fields of `HopperConfig`, with the right TOML kind and a working accessor.

#![allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report

use control::HopperConfig;
use control::config::{KEYS, Kind, ORDERED_PAIRS, PLANAR_SECTIONS, SECTIONS, key_spec};

#[test]
fn keys_are_exactly_the_serialized_fields_of_hopper_config() {
    // The planar robot's config has every section.
    let cfg = HopperConfig::HOPPER_2D;
    let table = toml::Table::try_from(cfg).unwrap();
    let mut serialized = Vec::new();
    for (section, value) in &table {
        assert!(
            SECTIONS.contains(&section.as_str()) || PLANAR_SECTIONS.contains(&section.as_str()),
            "section {section} not in SECTIONS"
        );
        for (name, v) in value.as_table().unwrap() {
            serialized.push(format!("{section}.{name}"));
            let spec = key_spec(&format!("{section}.{name}"))
                .unwrap_or_else(|| panic!("{section}.{name} not in KEYS"));
            match spec.kind {
                Kind::Float => assert_eq!(v.as_float(), (spec.get)(&cfg), "{section}.{name}"),
                Kind::Integer => {
                    assert_eq!(v.as_integer().map(|i| i as f64), (spec.get)(&cfg))
                }
            }
        }
    }
    let mut listed: Vec<String> = KEYS.iter().map(|s| s.dotted()).collect();
    serialized.sort();
    listed.sort();
    assert_eq!(serialized, listed);
}

#[test]
fn every_key_with_a_unit_ends_with_its_si_suffix() {
    for spec in KEYS {
        assert_eq!(
            spec.si_suffix.is_empty(),
            spec.unit.is_empty(),
            "{}",
            spec.name
        );
        if !spec.si_suffix.is_empty() {
            assert!(
                spec.name.ends_with(&format!("_{}", spec.si_suffix)),
                "{}",
                spec.name
            );
        }
    }
}

#[test]
fn ordered_pairs_name_known_keys() {
    for (lo, hi) in ORDERED_PAIRS {
        assert!(
            key_spec(lo).is_some() && key_spec(hi).is_some(),
            "{lo} {hi}"
        );
    }
}
