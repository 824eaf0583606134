//! config-check on a small config type of its own: the keys read from serde, the structure
//! errors, and a rule's error at its key's line.

#![allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report

use config_check::rules::{Broken, number, require};
use config_check::{ConfigErrorKind as K, Rule, Schema, ValueKind, check};
use serde::Deserialize;

#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(rename_all = "lowercase")]
enum Mode {
    Fast,
    Slow,
}

#[derive(Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    run: Run,
    #[serde(default)]
    extra: Option<Extra>,
}

#[derive(Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
struct Run {
    period_s: f64,
    count: u32,
    offset: i8,
    mode: Mode,
    name: String,
}

#[derive(Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
struct Extra {
    gain_n_per_m: f64,
}

const GOOD: &str = "\
[run]
period_s = 0.001
count = 3
offset = -1
mode = \"fast\"
name = \"x\"
";

fn rules(f: &File) -> Result<(), Broken> {
    number("run.period_s", f.run.period_s, Rule::Positive)?;
    require("run.count", f.run.count <= 10, || {
        format!("must be <= 10, got {}", f.run.count)
    })
}

fn parse(text: &str) -> Result<File, String> {
    check::parse_valid(text, "f.toml", &Schema::of::<File>(), rules).map_err(|e| e.to_string())
}

#[test]
fn the_schema_is_read_from_serde() {
    let s = Schema::of::<File>();
    let kind = |k: &str| s.fields.iter().find(|f| f.dotted() == k).map(|f| f.kind);
    assert_eq!(kind("run"), Some(ValueKind::Table));
    assert_eq!(kind("run.period_s"), Some(ValueKind::Float));
    assert_eq!(
        kind("run.count"),
        Some(ValueKind::Integer { unsigned: true })
    );
    assert_eq!(
        kind("run.offset"),
        Some(ValueKind::Integer { unsigned: false })
    );
    assert_eq!(kind("run.mode"), Some(ValueKind::Choice(&["fast", "slow"])));
    assert_eq!(kind("run.name"), Some(ValueKind::String));
    let extra = s.field(&["extra"]).unwrap();
    assert!(extra.optional);
    let gain = s.field(&["extra", "gain_n_per_m"]).unwrap();
    assert_eq!(gain.si_suffix, "n_per_m");
}

#[test]
fn a_good_file_parses() {
    let f = parse(GOOD).unwrap();
    assert_eq!(f.run.mode, Mode::Fast);
    assert_eq!(f.extra, None);
    let with_extra = format!("{GOOD}[extra]\ngain_n_per_m = 2\n");
    assert_eq!(
        parse(&with_extra).unwrap().extra,
        Some(Extra { gain_n_per_m: 2.0 })
    );
}

#[test]
fn each_mistake_is_one_line_naming_the_key() {
    let cases = [
        (
            "period_s = 0.001",
            "period_s = 0.0",
            "f.toml:2: `run.period_s` = 0: must be > 0 (s)",
        ),
        (
            "count = 3",
            "count = 11",
            "f.toml:3: `run.count`: must be <= 10, got 11",
        ),
        (
            "count = 3",
            "conut = 3",
            "f.toml:3: unknown key `run.conut`; did you mean `run.count`?",
        ),
        (
            "period_s = 0.001",
            "period_ms = 1",
            "f.toml:2: wrong unit in `run.period_ms` (`ms`): this project takes SI; use `run.period_s` (s)",
        ),
        (
            "period_s = 0.001\n",
            "",
            "f.toml:1: missing key `run.period_s` (s)",
        ),
        (
            "mode = \"fast\"",
            "mode = \"fsat\"",
            "f.toml:5: `run.mode` = \"fsat\": must be one of fast, slow; did you mean \"fast\"?",
        ),
        (
            "name = \"x\"",
            "name = 1",
            "f.toml:6: `run.name` must be a string, found an integer",
        ),
        (
            "count = 3",
            "count = -3",
            "f.toml:3: `run.count` = -3: must be >= 0",
        ),
        (
            "[run]",
            "[rnu]",
            "f.toml:1: unknown section `[rnu]`; did you mean `[run]`?",
        ),
    ];
    for (from, to, want) in cases {
        assert!(GOOD.contains(from), "{from}");
        let got = parse(&GOOD.replacen(from, to, 1)).unwrap_err();
        assert_eq!(got, want);
    }
    let e = check::parse_valid(
        "[run]\nperiod_s = nan\ncount = 1\noffset = 0\nmode = \"slow\"\nname = \"\"\n",
        "f.toml",
        &Schema::of::<File>(),
        rules,
    )
    .unwrap_err();
    assert!(matches!(e.kind, K::NotFinite { .. }), "{e:?}");
    assert_eq!(e.line, Some(2));
}
