//! The saved identified parameters: written and read back the same, a corrupt or
//! out-of-bounds file refused with the key and file named, and the config's values used then.

#![allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report

use control::ModelParams;
use control::identified::{Identified, IdentifiedError, starting_belief};
use control::identify::EstimatorParams;

fn bounds() -> [[f64; 2]; 4] {
    EstimatorParams::DEFAULT.bounds_for(&ModelParams::HOPPER_C)
}

fn saved() -> Identified {
    Identified {
        format_version: 2,
        saved_unix_s: 1_766_000_000.0,
        gamma_n_per_a: 45.99,
        b1_n_s_per_m: 3.4,
        f1_n: 1.45,
        k_n_per_m: Some(2270.0),
        gamma_std_n_per_a: 0.02,
        b1_std_n_s_per_m: 0.9,
        f1_std_n: 0.1,
        k_std_n_per_m: Some(4.0),
        windows: 12,
    }
}

#[test]
fn a_saved_file_reads_back_the_same_and_becomes_the_belief() {
    let text = saved().to_toml();
    assert_eq!(Identified::parse(&text, "f", &bounds()).unwrap(), saved());
    let config = ModelParams::HOPPER_C;
    let (belief, why) = starting_belief(&config, Some(&text), "f");
    assert!(why.is_none());
    assert_eq!(belief.gamma_n_per_a, 45.99);
    assert_eq!(belief.f1_n, 1.45);
    assert_eq!(belief.k_n_per_m, 2270.0);
    assert_eq!(saved().age_s(1_766_000_060.0), 60.0);
}

/// A file of format 1 (before k was identified) is still read: its k is the config's.
#[test]
fn a_format_1_file_keeps_the_config_s_k() {
    let v1 = Identified {
        format_version: 1,
        k_n_per_m: None,
        k_std_n_per_m: None,
        ..saved()
    };
    let text = v1.to_toml();
    assert!(!text.contains("k_n_per_m"), "{text}");
    let config = ModelParams::HOPPER_C;
    let (belief, why) = starting_belief(&config, Some(&text), "f");
    assert!(why.is_none(), "{why:?}");
    assert_eq!((belief.f1_n, belief.k_n_per_m), (1.45, config.k_n_per_m));
}

#[test]
fn no_file_is_the_config() {
    let config = ModelParams::HOPPER_C;
    assert_eq!(starting_belief(&config, None, "f"), (config, None));
}

#[test]
fn a_corrupt_file_is_refused_and_the_config_used() {
    let config = ModelParams::HOPPER_C;
    let good = saved().to_toml();
    let cases = [
        ("garbage", "not = [toml".to_string()),
        ("unknown key", format!("{good}extra = 1\n")),
        ("missing key", good.replace("f1_n = 1.45\n", "")),
        ("NaN", good.replace("f1_n = 1.45", "f1_n = nan")),
        (
            "out of bounds",
            good.replace("gamma_n_per_a = 45.99", "gamma_n_per_a = 500.0"),
        ),
        (
            "negative std",
            good.replace("f1_std_n = 0.1", "f1_std_n = -1.0"),
        ),
        (
            "version",
            good.replace("format_version = 2", "format_version = 7"),
        ),
        (
            "k out of bounds",
            good.replace("k_n_per_m = 2270.0", "k_n_per_m = 3500.0"),
        ),
        (
            "format 2 without k",
            good.replace("k_n_per_m = 2270.0\n", ""),
        ),
        (
            "format 1 with k",
            good.replace("format_version = 2", "format_version = 1"),
        ),
    ];
    for (what, text) in cases {
        assert_ne!(text, good, "{what}: the case must change the file");
        let (belief, why) = starting_belief(&config, Some(&text), "state/identified.toml");
        assert_eq!(belief, config, "{what}");
        let why = why.unwrap_or_else(|| panic!("{what}: accepted"));
        let msg = why.to_string();
        assert!(msg.contains("state/identified.toml"), "{what}: {msg}");
        let named = [
            ("out of bounds", "gamma_n_per_a"),
            ("k out of bounds", "k_n_per_m"),
        ];
        if let Some((_, want)) = named.iter().find(|(w, _)| *w == what) {
            assert!(
                matches!(why, IdentifiedError::Value { key, .. } if key == *want),
                "{msg}"
            );
        }
    }
}
