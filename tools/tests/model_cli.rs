//! `hopper model stance|trajectory` run as a user runs them: the real binary, its exit code, its output.

#![allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report

use control::HopperConfig;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const JSON_KEYS: [&str; 8] = [
    "solver",
    "apex_in_m",
    "current_a",
    "liftoff_velocity_m_s",
    "stance_time_s",
    "next_apex_m",
    "la_max_m",
    "pieces",
];

fn hopper(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_hopper"))
        .args(args)
        .output()
        .unwrap()
}

fn stdout(o: &Output) -> String {
    String::from_utf8(o.stdout.clone()).unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8(o.stderr.clone()).unwrap()
}

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

fn default_config() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/hopper-c.toml")
}

/// The JSON object on the last line of a successful `model stance --json`.
fn stance_json(args: &[&str]) -> serde_json::Value {
    let mut all = vec!["model", "stance", "--json"];
    all.extend_from_slice(args);
    let o = hopper(&all);
    assert!(o.status.success(), "{all:?}: {}", stderr(&o));
    let out = stdout(&o);
    let last = out.lines().last().unwrap();
    serde_json::from_str(last).unwrap_or_else(|e| panic!("last line is not JSON ({e}): {last}"))
}

fn num(v: &serde_json::Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} missing or not a number in {v}"))
}

/// Asserts exit code 2 and that stderr contains every one of `words`.
fn assert_input_error(o: &Output, words: &[&str]) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(2), "stderr: {err}");
    for w in words {
        assert!(err.contains(w), "stderr lacks {w:?}: {err}");
    }
}

#[test]
fn stance_with_no_arguments_prints_a_summary() {
    let o = hopper(&["model", "stance"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    for w in [
        "model.k_n_per_m",
        "N/m",
        "touchdown velocity",
        "lift-off velocity",
        "stance time",
        "next apex",
        "La max",
        "pieces",
    ] {
        assert!(out.contains(w), "summary lacks {w:?}:\n{out}");
    }
}

#[test]
fn json_last_line_has_every_key_and_echoes_the_inputs() {
    for solver in ["analytic", "numeric"] {
        let v = stance_json(&["--apex", "0.7", "--current", "8", "--solver", solver]);
        for k in JSON_KEYS {
            assert!(v.get(k).is_some(), "{k} missing in {v}");
        }
        assert_eq!(v["solver"], solver);
        assert_eq!(num(&v, "apex_in_m"), 0.7);
        assert_eq!(num(&v, "current_a"), 8.0);
        assert!(v["pieces"].as_u64().unwrap() >= 1, "{v}");
        assert!(
            num(&v, "stance_time_s") > 0.0 && num(&v, "liftoff_velocity_m_s") > 0.0,
            "{v}"
        );
    }
}

#[test]
fn the_default_config_file_gives_the_same_result_as_the_embedded_one() {
    let path = default_config();
    let from_file = stance_json(&["--config", path.to_str().unwrap()]);
    assert_eq!(from_file, stance_json(&[]));
}

#[test]
fn analytic_and_numeric_agree() {
    for (apex, current) in [("0.65", "6"), ("0.55", "0"), ("0.8", "20"), ("0.6", "3")] {
        let a = stance_json(&["--apex", apex, "--current", current, "--solver", "analytic"]);
        let n = stance_json(&["--apex", apex, "--current", current, "--solver", "numeric"]);
        let dv = (num(&a, "liftoff_velocity_m_s") - num(&n, "liftoff_velocity_m_s")).abs();
        let dh = (num(&a, "next_apex_m") - num(&n, "next_apex_m")).abs();
        assert!(
            dv <= 1e-6,
            "apex {apex} current {current}: lift-off velocity differs by {dv} m/s"
        );
        assert!(
            dh <= 1e-6,
            "apex {apex} current {current}: next apex differs by {dh} m"
        );
    }
}

#[test]
fn a_ground_offset_shifts_the_next_apex_by_the_same_height() {
    let flat = stance_json(&["--apex", "0.7"]);
    let raised = stance_json(&["--apex", "0.8", "--ground", "0.1"]);
    let d = num(&raised, "next_apex_m") - num(&flat, "next_apex_m");
    assert!((d - 0.1).abs() < 1e-9, "next apex moved by {d} m");
}

/// The rows of a CSV written by `model trajectory`, after checking its header.
fn trajectory(solver: &str, dt: &str) -> Vec<Vec<String>> {
    let dir = std::env::temp_dir().join(format!("hopper-model-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join(format!("{solver}-{dt}.csv"));
    let o = hopper(&[
        "model",
        "trajectory",
        "--solver",
        solver,
        "--dt-s",
        dt,
        "--csv",
        csv.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("t_s,la_m,l_m,dla_m_per_s,dl_m_per_s,mode")
    );
    lines
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect()
}

#[test]
fn the_trajectory_csv_runs_from_touchdown_to_liftoff_with_increasing_time() {
    let l0_m = HopperConfig::HOPPER_C.model.l0_m; // the embedded default config's L0
    for solver in ["analytic", "numeric"] {
        let rows = trajectory(solver, "0.001");
        let stance = stance_json(&["--solver", solver]);
        assert!(rows.len() > 10, "{solver}: only {} rows", rows.len());
        let t: Vec<f64> = rows.iter().map(|r| r[0].parse().unwrap()).collect();
        assert!(
            t.windows(2).all(|w| w[1] > w[0]),
            "{solver}: t_s not increasing"
        );
        assert_eq!(t[0], 0.0);
        assert!(
            (t[t.len() - 1] - num(&stance, "stance_time_s")).abs() < 1e-9,
            "{solver}: ends at {}",
            t[t.len() - 1]
        );
        for r in &rows {
            assert_eq!(r.len(), 6, "{r:?}");
            assert!(
                r[1..5]
                    .iter()
                    .all(|x| x.parse::<f64>().unwrap().is_finite()),
                "{r:?}"
            );
            assert!(r[5].contains('/'), "mode label {:?}", r[5]);
        }
        let first_l: f64 = rows[0][2].parse().unwrap();
        let last_l: f64 = rows[rows.len() - 1][2].parse().unwrap();
        assert!(
            (first_l - l0_m).abs() < 1e-9 && (last_l - l0_m).abs() < 1e-6,
            "{solver}: L {first_l} .. {last_l}"
        );
    }
}

#[test]
fn the_trajectory_sample_period_sets_the_row_count() {
    let coarse = trajectory("analytic", "0.002").len();
    let fine = trajectory("analytic", "0.0005").len();
    // Same stance, 4x the rate: 4x the rows up to the end row on each.
    assert!(
        (fine as f64 / coarse as f64 - 4.0).abs() < 0.1,
        "{coarse} vs {fine}"
    );
}

#[test]
fn each_config_error_exits_2_naming_file_line_key_and_rule() {
    // (fixture, dotted key or quoted text, the start of the line the error must name, rule words)
    let cases: [(&str, &str, &str, &[&str]); 9] = [
        (
            "missing_key.toml",
            "model.k_n_per_m",
            "[model]",
            &["missing key"],
        ),
        (
            "unknown_key.toml",
            "model.gama_n_per_a",
            "gama_n_per_a",
            &["unknown key", "did you mean `model.gamma_n_per_a`"],
        ),
        (
            "wrong_unit.toml",
            "model.l0_mm",
            "l0_mm",
            &["wrong unit", "this project takes SI", "use `model.l0_m`"],
        ),
        (
            "nonpositive_mass.toml",
            "model.ms_kg",
            "ms_kg",
            &["must be > 0"],
        ),
        (
            "negative_friction.toml",
            "model.f1_n",
            "f1_n",
            &["must be >= 0"],
        ),
        (
            "u_min_above_u_max.toml",
            "limits.u_min_a",
            "u_min_a",
            &["greater than `limits.u_max_a`"],
        ),
        (
            "nan.toml",
            "model.k_n_per_m",
            "k_n_per_m",
            &["must be a finite number"],
        ),
        (
            "wrong_type.toml",
            "efl.zeta",
            "zeta",
            &["must be a number", "found a string"],
        ),
        (
            "syntax_error.toml",
            "f2_n = 1.03.5",
            "f2_n",
            &["TOML syntax error"],
        ),
    ];
    for (file, key, line_start, words) in cases {
        let path = fixture(file);
        let text = std::fs::read_to_string(&path).unwrap();
        let line = text
            .lines()
            .position(|l| l.starts_with(line_start))
            .unwrap()
            + 1;
        let located = format!("{}:{line}: ", path.display());
        let mut expect = vec![key, located.as_str()];
        expect.extend_from_slice(words);
        let o = hopper(&["model", "stance", "--config", path.to_str().unwrap()]);
        assert_input_error(&o, &expect);
        assert_eq!(
            stderr(&o).lines().count(),
            1,
            "{file}: one error, got {}",
            stderr(&o)
        );
    }
}

#[test]
fn a_missing_config_file_exits_2_naming_it() {
    let o = hopper(&["model", "stance", "--config", "/nonexistent/hopper.toml"]);
    assert_input_error(&o, &["cannot read config file /nonexistent/hopper.toml"]);
}

#[test]
fn bad_arguments_exit_2_with_a_clear_message() {
    let c = HopperConfig::HOPPER_C;
    let min_flat = format!("= {} m", c.model.l0_m);
    let min_raised = format!("= {} m", 0.1 + c.model.l0_m);
    let limits = format!("[{}, {}] A", c.limits.u_min_a, c.limits.u_max_a);
    let cases: [(&[&str], &[&str]); 8] = [
        (
            &["--apex", "0.5"],
            &["--apex 0.5 m", "not above ground + L0", &min_flat],
        ),
        (
            &["--apex", "0.6", "--ground", "0.1"],
            &["not above ground + L0", &min_raised],
        ),
        (&["--current", "25"], &["--current 25 A", &limits]),
        (&["--current", "-1"], &["--current -1 A", "limits.u_min_a"]),
        (
            &["--current", "nan"],
            &["--current must be a finite number"],
        ),
        (&["--apex", "inf"], &["--apex must be a finite number"]),
        (&["--apex", "high"], &["invalid value 'high'", "--apex"]),
        (
            &["--solver", "euler"],
            &["invalid value 'euler'", "analytic", "numeric"],
        ),
    ];
    for (args, words) in cases {
        let mut all = vec!["model", "stance"];
        all.extend_from_slice(args);
        assert_input_error(&hopper(&all), words);
    }
}

#[test]
fn a_bad_sample_period_or_csv_path_exits_2() {
    for dt in ["0", "-0.001", "nan", "1e-9"] {
        let o = hopper(&[
            "model",
            "trajectory",
            "--dt-s",
            dt,
            "--csv",
            "/tmp/unused.csv",
        ]);
        assert_input_error(&o, &["--dt-s must be a finite number >= "]);
    }
    let o = hopper(&["model", "trajectory", "--csv", "/nonexistent/dir/t.csv"]);
    assert_input_error(&o, &["cannot create CSV file /nonexistent/dir/t.csv"]);
}
