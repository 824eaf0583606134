//! `config/hopper-2d.toml` parses to exactly `HopperConfig::HOPPER_2D`, its 1D sections are checked
//! as `config/hopper-c.toml` is (same messages, same lines), and the planar sections get the same
//! kinds of errors: unknown key with a suggestion, wrong unit, missing key, wrong type, rules.

#![allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report

use control::HopperConfig;
use control::config::{KEYS, PLANAR_SECTIONS, parse_config};

const TEXT: &str = include_str!("../../config/hopper-2d.toml");

fn err(text: &str) -> String {
    parse_config(text, "t.toml").unwrap_err().to_string()
}

fn line_of(needle: &str) -> usize {
    TEXT.lines()
        .position(|l| l.trim_start().starts_with(needle))
        .unwrap()
        + 1
}

#[test]
fn the_shipped_file_is_the_built_in_config() {
    assert_eq!(
        parse_config(TEXT, "t.toml").unwrap(),
        HopperConfig::HOPPER_2D
    );
    let table: toml::Table = toml::from_str(TEXT).unwrap();
    for spec in KEYS.iter().filter(|s| PLANAR_SECTIONS.contains(&s.section)) {
        let v = table[spec.section][spec.name].as_float();
        assert_eq!(v, (spec.get)(&HopperConfig::HOPPER_2D), "{}", spec.dotted());
    }
}

#[test]
fn a_1d_mistake_is_reported_as_for_hopper_c_on_its_line() {
    let bad = TEXT.replace("k_n_per_m = 2389.0", "k_lbf_per_in = 13.6");
    let m = err(&bad);
    let line = line_of("k_n_per_m = 2389.0");
    assert!(m.starts_with(&format!("t.toml:{line}: wrong unit")), "{m}");
    assert!(m.contains("use `model.k_n_per_m`"), "{m}");
}

#[test]
fn planar_mistakes_name_the_key_the_line_and_the_rule() {
    let cases = [
        (
            "com_from_hip_m = 0.267",
            "com_from_hip_cm = 26.7",
            "wrong unit",
            "leg.com_from_hip_m",
        ),
        (
            "k_rad_s_per_m = 0.4",
            "k_rad_s_per_mm = 0.4",
            "wrong unit",
            "flight.k_rad_s_per_m",
        ),
        (
            "zeta = 1.0 ",
            "zeta = \"one\" ",
            "must be a number",
            "flight.zeta",
        ),
        (
            "omega_rad_per_s = 30.0",
            "omgea_rad_per_s = 30.0",
            "did you mean",
            "flight.omega_rad_per_s",
        ),
        (
            "tau_max_n_m = 20.0",
            "tau_max_n_m = -1.0",
            "must be > 0",
            "flight.tau_max_n_m",
        ),
        (
            "theta0_rad = -0.07853981633974483",
            "theta0_rad = nan",
            "finite",
            "flight.theta0_rad",
        ),
    ];
    for (from, to, what, key) in cases {
        assert!(TEXT.contains(from), "{from}");
        let line = line_of(from);
        let m = err(&TEXT.replace(from, to));
        assert!(m.starts_with(&format!("t.toml:{line}: ")), "{to}: {m}");
        assert!(m.contains(what) && m.contains(key), "{to}: {m}");
    }
}

#[test]
fn a_missing_planar_key_or_section_is_named() {
    let m = err(&TEXT.replace("tau_max_n_m = 20.0", ""));
    assert!(m.contains("missing key `flight.tau_max_n_m`"), "{m}");
    let no_leg: String = TEXT
        .lines()
        .filter(|l| {
            !l.starts_with("[leg]") && !l.starts_with("com_from") && !l.starts_with("inertia_hip")
        })
        .collect::<Vec<_>>()
        .join("\n");
    assert!(err(&no_leg).contains("missing section `[leg]`"));
}

#[test]
fn an_unphysical_leg_is_refused() {
    // Inertia about the hip below m_l d² would be a negative inertia about the centre of mass.
    let m = err(&TEXT.replace("inertia_hip_kg_m2 = 0.06772455", "inertia_hip_kg_m2 = 0.01"));
    // Named as every other rule: the key (on its line) and what it must be.
    assert!(m.contains("`leg.inertia_hip_kg_m2`: must be >="), "{m}");
}
