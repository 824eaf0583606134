//! Every kind of config mistake gives one error naming the file, the line, the dotted key and the rule.
//! Each case starts from the shipped config and changes one line, so the rest is known to be good.

#![allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report

use control::HopperConfig;
use control::config::{ConfigError, ConfigErrorKind as K, parse_config, validate};

const DEFAULT: &str = include_str!("../../config/hopper-c.toml");
const SOURCE: &str = "cfg/test.toml";

/// The default text with the line defining `name` replaced by `new_line` (None: removed).
fn edit(name: &str, new_line: Option<&str>) -> String {
    let mut found = false;
    let mut out = Vec::new();
    for line in DEFAULT.lines() {
        let t = line.trim_start();
        if t.starts_with(&format!("{name} ")) || t.starts_with(&format!("{name}=")) {
            found = true;
            if let Some(n) = new_line {
                out.push(n.to_string());
            }
        } else {
            out.push(line.to_string());
        }
    }
    assert!(found, "no line for {name} in the default config");
    out.join("\n") + "\n"
}

/// 1-based line of the first line of `text` equal to `line`.
fn line_no(text: &str, line: &str) -> usize {
    text.lines().position(|l| l == line).expect("line present") + 1
}

fn err(text: &str) -> ConfigError {
    match parse_config(text, SOURCE) {
        Ok(_) => panic!("config was accepted:\n{text}"),
        Err(e) => e,
    }
}

/// Replace one line, expect an error on exactly that line, naming `key`, whose message has `words`.
fn err_on_line(name: &str, new_line: &str, key: &str, words: &[&str]) -> ConfigError {
    let text = edit(name, Some(new_line));
    let e = err(&text);
    assert_eq!(e.key, key, "{e}");
    assert_eq!(e.line, Some(line_no(&text, new_line)), "{e}");
    let msg = e.to_string();
    assert!(
        msg.starts_with(&format!("{SOURCE}:{}: ", line_no(&text, new_line))),
        "{msg}"
    );
    assert!(msg.contains(&format!("`{key}`")), "{msg}");
    for w in words {
        assert!(msg.contains(w), "{msg} lacks {w:?}");
    }
    e
}

#[test]
fn the_shipped_config_parses_to_hopper_c() {
    assert_eq!(
        parse_config(DEFAULT, SOURCE).unwrap(),
        HopperConfig::HOPPER_C
    );
}

#[test]
fn a_missing_key_names_the_key_its_unit_and_its_section_line() {
    let text = edit("k_n_per_m", None);
    let e = err(&text);
    assert!(matches!(e.kind, K::MissingKey), "{e:?}");
    assert_eq!(e.key, "model.k_n_per_m");
    assert_eq!(e.line, Some(line_no(&text, "[model]")));
    let msg = e.to_string();
    assert!(
        msg.contains("missing key `model.k_n_per_m`") && msg.contains("N/m"),
        "{msg}"
    );
}

#[test]
fn a_missing_section_is_named() {
    let text = DEFAULT.replace("[robustness]", "# [robustness]");
    // Its keys now belong to [sim]: the first one is reported as in the wrong section.
    let e = err(&text);
    assert!(
        matches!(
            e.kind,
            K::WrongSection {
                belongs_in: "robustness"
            }
        ),
        "{e:?}"
    );
    let cut = DEFAULT.find("[robustness]").unwrap();
    let e = err(&DEFAULT[..cut]);
    assert!(matches!(e.kind, K::MissingSection), "{e:?}");
    assert!(
        e.to_string().contains("missing section `[robustness]`"),
        "{e}"
    );
}

#[test]
fn an_unknown_key_suggests_the_closest_known_key() {
    let e = err_on_line(
        "gamma_n_per_a",
        "gama_n_per_a = 51.1",
        "model.gama_n_per_a",
        &["unknown key", "did you mean `model.gamma_n_per_a`?"],
    );
    assert!(
        matches!(
            e.kind,
            K::UnknownKey {
                suggestion: Some(_)
            }
        ),
        "{e:?}"
    );
}

#[test]
fn an_unknown_key_far_from_every_key_lists_the_section() {
    let e = err_on_line(
        "zeta",
        "wobble_factor = 0.8",
        "efl.wobble_factor",
        &["unknown key", "omega_n_rad_per_s"],
    );
    assert!(
        matches!(e.kind, K::UnknownKey { suggestion: None }),
        "{e:?}"
    );
}

#[test]
fn an_unknown_section_suggests_the_closest() {
    let text = DEFAULT.replace("[model]", "[modle]");
    let e = err(&text);
    assert!(
        matches!(&e.kind, K::UnknownSection { suggestion: Some(s) } if s == "model"),
        "{e:?}"
    );
    assert_eq!(e.line, Some(line_no(&text, "[modle]")));
    assert!(e.to_string().contains("did you mean `[model]`?"), "{e}");
}

#[test]
fn a_key_in_the_wrong_section_says_where_it_belongs() {
    let e = err_on_line(
        "la_max_m",
        "u_max_a = 20.0",
        "model.u_max_a",
        &["wrong section", "[limits]"],
    );
    assert!(
        matches!(
            e.kind,
            K::WrongSection {
                belongs_in: "limits"
            }
        ),
        "{e:?}"
    );
}

#[test]
fn a_wrong_unit_says_si_and_the_key_to_use() {
    let cases = [
        ("l0_m", "l0_mm = 534.0", "model.l0_mm", "mm", "model.l0_m"),
        (
            "k_n_per_m",
            "k_lbf_per_in = 13.6",
            "model.k_lbf_per_in",
            "lbf_per_in",
            "model.k_n_per_m",
        ),
        (
            "la_max_m",
            "la_max_cm = 10.0",
            "model.la_max_cm",
            "cm",
            "model.la_max_m",
        ),
        ("ms_kg", "ms_lb = 18.7", "model.ms_lb", "lb", "model.ms_kg"),
        (
            "omega_n_rad_per_s",
            "omega_n_hz = 1.6",
            "efl.omega_n_hz",
            "hz",
            "efl.omega_n_rad_per_s",
        ),
        (
            "u_max_a",
            "u_max_ma = 20000.0",
            "limits.u_max_ma",
            "ma",
            "limits.u_max_a",
        ),
    ];
    for (name, line, key, unit, si_key) in cases {
        let e = err_on_line(
            name,
            line,
            key,
            &[
                "wrong unit",
                "this project takes SI",
                &format!("use `{si_key}`"),
            ],
        );
        match &e.kind {
            K::WrongUnit {
                found_unit: Some(u),
                si_key: s,
            } => {
                assert_eq!(u, unit);
                assert_eq!(s, si_key);
            }
            other => panic!("{line}: {other:?}"),
        }
    }
}

#[test]
fn a_missing_unit_suffix_is_a_unit_error() {
    let e = err_on_line(
        "l0_m",
        "l0 = 0.534",
        "model.l0",
        &["no unit", "use `model.l0_m`"],
    );
    assert!(
        matches!(
            e.kind,
            K::WrongUnit {
                found_unit: None,
                ..
            }
        ),
        "{e:?}"
    );
}

#[test]
fn a_non_positive_mass_is_refused_with_the_rule() {
    for v in ["0.0", "-8.475"] {
        let line = format!("ms_kg = {v}");
        let e = err_on_line(
            "ms_kg",
            &line,
            "model.ms_kg",
            &["must be > 0", "sprung mass", "kg"],
        );
        assert!(matches!(e.kind, K::NotPositive { .. }), "{e:?}");
    }
}

#[test]
fn other_strictly_positive_parameters_are_checked() {
    for (name, key) in [
        ("k_n_per_m", "model.k_n_per_m"),
        ("gamma_n_per_a", "model.gamma_n_per_a"),
        ("l0_m", "model.l0_m"),
        ("g_m_per_s2", "model.g_m_per_s2"),
        ("la_max_m", "model.la_max_m"),
        ("omega_n_rad_per_s", "efl.omega_n_rad_per_s"),
        ("zeta", "efl.zeta"),
        ("p3_rad_per_s", "efl.p3_rad_per_s"),
        ("p4_rad_per_s", "efl.p4_rad_per_s"),
        ("mu_m_per_s", "efl.mu_m_per_s"),
        ("control_period_s", "sim.control_period_s"),
    ] {
        let line = format!("{name} = 0.0");
        let e = err_on_line(name, &line, key, &["must be > 0"]);
        assert!(matches!(e.kind, K::NotPositive { .. }), "{e:?}");
    }
}

#[test]
fn a_negative_friction_or_amplitude_is_refused() {
    for (name, key) in [
        ("f1_n", "model.f1_n"),
        ("b1_n_s_per_m", "model.b1_n_s_per_m"),
        ("f2_n", "model.f2_n"),
        ("b2_n_s_per_m", "model.b2_n_s_per_m"),
        ("c_m", "model.c_m"),
        ("terrain_amplitude_m", "sim.terrain_amplitude_m"),
        ("f1_min_n", "robustness.f1_min_n"),
    ] {
        let line = format!("{name} = -0.1");
        let e = err_on_line(name, &line, key, &["must be >= 0"]);
        assert!(matches!(e.kind, K::Negative { .. }), "{e:?}");
    }
    // Zero friction is a valid model (the robustness grid starts there).
    assert!(parse_config(&edit("f1_n", Some("f1_n = 0.0")), SOURCE).is_ok());
}

/// Issue 15, finding 7: `u_max_a = 1e12` and `sim.control_period_s = 10` were accepted (a study
/// then failed naming no key). Currents beyond any drive and periods beyond 10 ms are refused.
#[test]
fn currents_and_periods_beyond_physics_are_refused_naming_the_key() {
    for (name, line, key, range) in [
        (
            "u_max_a",
            "u_max_a = 1e12",
            "limits.u_max_a",
            "[-120, 120] A",
        ),
        (
            "control_period_s",
            "control_period_s = 10.0",
            "sim.control_period_s",
            "[0.0001, 0.01] s",
        ),
    ] {
        let e = err_on_line(name, line, key, &[range]);
        assert!(matches!(e.kind, K::Rule { .. }), "{e:?}");
    }
}

#[test]
fn u_min_above_u_max_is_refused() {
    let e = err_on_line(
        "u_min_a",
        "u_min_a = 25.0",
        "limits.u_min_a",
        &["greater than `limits.u_max_a`", "<="],
    );
    assert!(
        matches!(
            e.kind,
            K::OutOfOrder {
                other: "limits.u_max_a",
                ..
            }
        ),
        "{e:?}"
    );
}

#[test]
fn grid_ranges_must_be_ordered() {
    let e = err_on_line(
        "b1_min_n_s_per_m",
        "b1_min_n_s_per_m = 31.0",
        "robustness.b1_min_n_s_per_m",
        &["greater than `robustness.b1_max_n_s_per_m`"],
    );
    assert!(matches!(e.kind, K::OutOfOrder { .. }), "{e:?}");
}

#[test]
fn nan_and_infinities_are_refused() {
    for v in ["nan", "inf", "-inf", "+nan"] {
        let line = format!("k_n_per_m = {v}");
        let e = err_on_line(
            "k_n_per_m",
            &line,
            "model.k_n_per_m",
            &["must be a finite number"],
        );
        assert!(matches!(e.kind, K::NotFinite { .. }), "{e:?}");
    }
    let e = err_on_line("u_max_a", "u_max_a = inf", "limits.u_max_a", &["finite"]);
    assert!(matches!(e.kind, K::NotFinite { .. }), "{e:?}");
}

#[test]
fn a_wrong_type_names_what_was_expected_and_found() {
    let e = err_on_line(
        "k_n_per_m",
        "k_n_per_m = \"2389\"",
        "model.k_n_per_m",
        &["must be a number", "found a string"],
    );
    assert!(
        matches!(
            e.kind,
            K::WrongType {
                found: "a string",
                ..
            }
        ),
        "{e:?}"
    );
    let e = err_on_line(
        "seed",
        "seed = 1.5",
        "sim.seed",
        &["non-negative integer", "found a float"],
    );
    assert!(matches!(e.kind, K::WrongType { .. }), "{e:?}");
    let e = err_on_line("seed", "seed = -1", "sim.seed", &[">= 0"]);
    assert!(matches!(e.kind, K::Negative { .. }), "{e:?}");
    let cut = DEFAULT.find("[robustness]").unwrap();
    let text = format!("robustness = 1\n{}", &DEFAULT[..cut]);
    let e = err(&text);
    assert!(
        matches!(
            e.kind,
            K::WrongType {
                expected: "a table",
                ..
            }
        ),
        "{e:?}"
    );
}

#[test]
fn an_integer_is_accepted_for_a_float() {
    let cfg = parse_config(&edit("k_n_per_m", Some("k_n_per_m = 2389")), SOURCE).unwrap();
    assert_eq!(cfg.model.k_n_per_m, HopperConfig::HOPPER_C.model.k_n_per_m);
}

#[test]
fn a_syntax_error_gives_the_line() {
    let text = edit("f2_n", Some("f2_n = "));
    let e = err(&text);
    assert!(matches!(e.kind, K::Syntax { .. }), "{e:?}");
    assert_eq!(e.line, Some(line_no(&text, "f2_n = ")));
    assert!(e.to_string().starts_with(&format!(
        "{SOURCE}:{}: TOML syntax error",
        line_no(&text, "f2_n = ")
    )));
}

#[test]
fn a_duplicate_key_is_a_syntax_error() {
    let text = edit("f2_n", Some("f2_n = 1.0\nf2_n = 2.0"));
    let e = err(&text);
    assert!(matches!(e.kind, K::Syntax { .. }), "{e:?}");
    assert!(e.line.is_some());
}

#[test]
fn validate_checks_a_config_built_in_code() {
    let mut cfg = HopperConfig::HOPPER_C;
    assert!(validate(&cfg, "code").is_ok());
    cfg.model.me_kg = -1.0;
    let e = validate(&cfg, "code").unwrap_err();
    assert_eq!(e.key, "model.me_kg");
    assert_eq!(e.line, None);
    assert!(
        e.to_string()
            .starts_with("code: `model.me_kg` = -1: must be > 0"),
        "{e}"
    );
}
