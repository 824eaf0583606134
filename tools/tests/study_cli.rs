//! The study and bench subcommands, run as a user runs them: JSON last lines, files written,
//! argument errors with exit code 2. Small cases only (a few hops, a 3×3 grid).

#![allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn hopper(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_hopper"))
        .args(args)
        .output()
        .expect("run hopper")
}

/// A fresh scratch directory per test.
fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("hopper-study-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A three-hop schedule inside the reachable set, to keep the runs short.
fn short_schedule(dir: &Path) -> PathBuf {
    let p = dir.join("short.toml");
    std::fs::write(&p, "initial_apex_m = 0.634\napex_m = [0.66, 0.70, 0.68]\n").unwrap();
    p
}

/// `hopper study <args> --schedule <the short schedule> --json --out <dir>` in a fresh scratch
/// directory `name`: the directory, the output and its JSON last line.
fn study_on_short_schedule(name: &str, args: &[&str]) -> (PathBuf, Output, Value) {
    let dir = scratch(name);
    let sched = short_schedule(&dir);
    let mut all = vec!["study"];
    all.extend_from_slice(args);
    all.extend(["--schedule", sched.to_str().unwrap()]);
    all.extend(["--json", "--out", dir.to_str().unwrap()]);
    let out = hopper(&all);
    let v = last_json(&out);
    (dir, out, v)
}

fn last_json(out: &Output) -> Value {
    assert!(
        out.status.success(),
        "exit {:?}\nstdout:\n{}\nstderr:\n{}",
        out.status.code(),
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8(out.stdout.clone()).unwrap();
    let line = stdout.lines().last().expect("some output");
    serde_json::from_str(line).unwrap_or_else(|e| panic!("last line {line:?} is not JSON: {e}"))
}

fn num(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} missing or not a number in {v}"))
}

fn assert_png(path: &Path) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(
        bytes.starts_with(b"\x89PNG\r\n\x1a\n"),
        "{} is not a PNG",
        path.display()
    );
    assert!(
        bytes.len() > 10_000,
        "{} is only {} bytes",
        path.display(),
        bytes.len()
    );
}

fn csv_rows(path: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    text.lines().map(str::to_string).collect()
}

fn assert_input_error(args: &[&str], needle: &str) {
    let out = hopper(args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: stderr {stderr}");
    assert!(
        stderr.contains(needle),
        "{args:?}: stderr lacks {needle:?}:\n{stderr}"
    );
}

#[test]
fn reach_writes_its_map_and_a_json_summary() {
    let d = scratch("reach");
    let out = hopper(&[
        "study",
        "reach",
        "--points",
        "5",
        "--json",
        "--out",
        d.to_str().unwrap(),
    ]);
    let v = last_json(&out);
    assert_eq!(v["points"], 5);
    assert!(num(&v, "u_top_min_a") > 0.0 && num(&v, "u_top_max_a") <= 20.0);
    let rows = csv_rows(&d.join("reach.csv"));
    assert_eq!(rows.len(), 6);
    assert!(rows[0].starts_with("apex_m,clearance_m,next_clearance_u0_m"));
    assert_png(&d.join("reach.png"));
}

#[test]
fn apex_ff_with_true_parameters_meets_the_paper_goal() {
    // The paper's goal is for its idealised robot: `--realism ideal`.
    let (d, _, v) = study_on_short_schedule(
        "apex-ff",
        &[
            "apex",
            "--controller",
            "ff",
            "--seed",
            "5",
            "--realism",
            "ideal",
        ],
    );
    assert_eq!(v["controller"], "ff");
    assert_eq!(v["hops"], 3);
    assert!(num(&v, "ae_pct") <= 0.7, "{v}");
    assert!(num(&v, "sse") >= 0.0);
    let (mean, max) = (num(&v, "mean_current_a"), num(&v, "max_current_a"));
    assert!(mean > 0.0 && mean <= max && max <= 20.0, "{v}");
    let rows = csv_rows(&d.join("apex-ff.csv"));
    assert_eq!(rows.len(), 4);
    assert!(rows[0].contains("desired_apex_m") && rows[0].contains("achieved_apex_m"));
    assert_png(&d.join("apex-ff.png"));
}

#[test]
fn apex_efl_and_ffefl_report_their_metrics() {
    for c in ["efl", "ffefl"] {
        let (d, _, v) =
            study_on_short_schedule("apex-efl", &["apex", "--controller", c, "--efl-jounce-ff"]);
        assert_eq!(v["controller"], c);
        assert_eq!(v["hops"], 3);
        let ae = num(&v, "ae_pct");
        assert!(ae.is_finite() && (0.0..100.0).contains(&ae), "{v}");
        assert!(num(&v, "max_current_a") <= 20.0);
        assert_png(&d.join(format!("apex-{c}.png")));
    }
}

#[test]
fn robustness_small_grid_summarises_every_cell() {
    let (d, out, v) = study_on_short_schedule(
        "robust",
        &[
            "robustness",
            "--controller",
            "ff",
            "--grid",
            "3x3",
            "--realism",
            "ideal",
        ],
    );
    assert_eq!(v["controller"], "ff");
    assert_eq!(v["cells"], 9);
    let (lo, hi) = (num(&v, "sse_min"), num(&v, "sse_max"));
    assert!(0.0 <= lo && lo <= hi, "{v}");
    // FF with the true friction beats FF with the linear-only belief and every grid cell.
    assert!(num(&v, "sse_true") <= num(&v, "sse_linear_only"), "{v}");
    assert!(num(&v, "sse_true") <= lo, "{v}");
    let rows = csv_rows(&d.join("robustness-ff.csv"));
    assert_eq!(rows.len(), 10);
    assert_eq!(rows[0], "f1_n,b1_n_s_per_m,sse,ae_pct");
    assert_png(&d.join("robustness-ff.png"));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("9/9 done"),
        "no final progress line:\n{stderr}"
    );
}

#[test]
fn tracking_compares_efl_with_the_constant_current() {
    let d = scratch("tracking");
    let out = hopper(&["study", "tracking", "--json", "--out", d.to_str().unwrap()]);
    let v = last_json(&out);
    assert_eq!(num(&v, "ff_current_a"), 6.0);
    let mean = num(&v, "efl_mean_current_a");
    assert!(mean > 0.0 && mean <= num(&v, "efl_max_current_a"), "{v}");
    assert!(num(&v, "efl_rms_error_m") >= 0.0);
    assert!(csv_rows(&d.join("tracking.csv")).len() > 50);
    assert_png(&d.join("tracking.png"));
}

#[test]
fn bench_ff_prints_median_and_p99() {
    let v = last_json(&hopper(&["bench", "ff", "--solves", "40", "--json"]));
    assert_eq!(v["solves"], 40);
    let (median, p99) = (num(&v, "median_ns"), num(&v, "p99_ns"));
    assert!(median > 0.0 && median <= p99, "{v}");
}

#[test]
fn bad_arguments_exit_2_and_say_what_is_wrong() {
    let d = scratch("bad");
    let file = d.join("a-file");
    std::fs::write(&file, "x").unwrap();
    let bad_sched = d.join("bad.toml");
    std::fs::write(&bad_sched, "initial_apex_m = 0.634\napex_m = [0.2]\n").unwrap();
    let out = d.to_str().unwrap();
    assert_input_error(
        &["study", "robustness", "--controller", "ff", "--grid", "1x3"],
        "grid",
    );
    assert_input_error(
        &[
            "study",
            "robustness",
            "--controller",
            "ff",
            "--grid",
            "3by3",
        ],
        "grid",
    );
    assert_input_error(&["study", "apex", "--controller", "pid"], "pid");
    for ms in ["11", "-0.5", "nan"] {
        let args = [
            "study",
            "apex",
            "--controller",
            "ff",
            "--predict-ahead-ms",
            ms,
        ];
        assert_input_error(&args, "--predict-ahead-ms");
    }
    let args = ["study", "identify", "--ff", "rolling"];
    assert_input_error(&args, "--ff");
    assert_input_error(&["study", "apex"], "--controller");
    for (schedule, names) in [
        ("/nonexistent/s.toml", "/nonexistent/s.toml"),
        (bad_sched.to_str().unwrap(), "apex_m[0]"),
    ] {
        let args = [
            "study",
            "apex",
            "--controller",
            "ff",
            "--schedule",
            schedule,
        ];
        assert_input_error(&[&args[..], &["--out", out]].concat(), names);
    }
    assert_input_error(
        &["study", "reach", "--out", file.to_str().unwrap()],
        "not a directory",
    );
    assert_input_error(
        &["study", "reach", "--points", "1", "--out", out],
        "--points",
    );
    assert_input_error(
        &["study", "tracking", "--current-a", "25", "--out", out],
        "--current-a",
    );
    assert_input_error(
        &["study", "tracking", "--config", "/nonexistent/c.toml"],
        "/nonexistent/c.toml",
    );
    assert_input_error(&["bench", "ff", "--solves", "0"], "--solves");
}

fn realism_file(name: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../config/realism")
        .join(name)
        .to_str()
        .unwrap()
        .to_string()
}

#[test]
fn study_apex_runs_on_the_robot_by_default_and_ideal_is_the_paper_robot() {
    let args = ["apex", "--controller", "ff", "--seed", "5"];
    let study =
        |name: &str, extra: &[&str]| study_on_short_schedule(name, &[&args[..], extra].concat()).2;
    let keys = ["ae_pct", "sse", "mean_current_a", "max_current_a", "hops"];
    // `--realism ideal` (the embedded copy) is the file config/realism/ideal.toml, and the
    // summary of the idealised robot carries no profile, as before profiles existed.
    let ideal = study("realism-ideal", &["--realism", "ideal"]);
    let ideal_file = study(
        "realism-ideal-file",
        &["--realism", &realism_file("ideal.toml")],
    );
    for key in keys {
        assert_eq!(
            ideal[key], ideal_file[key],
            "{key}: {ideal} vs {ideal_file}"
        );
    }
    assert!(ideal.get("realism").is_none(), "{ideal}");
    assert_eq!(ideal_file["plan_fallbacks"], 0);
    // Without `--realism` the robot as it is: the embedded robot.toml, the file's twin.
    let plain = study("realism-none", &[]);
    let robot_file = study(
        "realism-robot-file",
        &["--realism", &realism_file("robot.toml")],
    );
    for key in keys {
        assert_eq!(
            plain[key], robot_file[key],
            "{key}: {plain} vs {robot_file}"
        );
    }
    assert_eq!(plain["realism"], "robot", "{plain}");
    assert!(
        num(&plain, "ae_pct") > 100.0 * num(&ideal, "ae_pct"),
        "{plain} vs {ideal}"
    );
}

#[test]
fn a_bad_realism_profile_exits_2_naming_the_line_and_the_key() {
    let d = scratch("bad-realism");
    let text = std::fs::read_to_string(realism_file("robot.toml")).unwrap();
    let bad = d.join("bad.toml");
    std::fs::write(
        &bad,
        text.replace("leg_count_m = 1e-6", "leg_count_m = -1e-6"),
    )
    .unwrap();
    let bad = bad.to_str().unwrap();
    assert_input_error(
        &["study", "apex", "--controller", "ff", "--realism", bad],
        "`sensing.leg_count_m`",
    );
    assert_input_error(
        &[
            "study",
            "apex",
            "--controller",
            "ff",
            "--realism",
            "/nonexistent/r.toml",
        ],
        "/nonexistent/r.toml",
    );
}

#[test]
fn montecarlo_shards_merge_to_the_single_run() {
    let d = scratch("montecarlo");
    let sched = short_schedule(&d);
    let base = [
        "study",
        "montecarlo",
        "--robots",
        "4",
        "--controller",
        "ffefl",
        "--schedule",
        sched.to_str().unwrap(),
        "--json",
    ];
    let whole = d.join("whole");
    let one = last_json(&hopper(
        &[&base[..], &["--out", whole.to_str().unwrap()]].concat(),
    ));
    assert_eq!(one["robots"], 4);
    assert_eq!(one["controller"], "ffefl");
    let (median, p95, max) = (
        num(&one, "ae_median_pct"),
        num(&one, "ae_p95_pct"),
        num(&one, "ae_max_pct"),
    );
    assert!(median <= p95 && p95 <= max, "{one}");
    let shards = d.join("shards");
    for k in ["1/2", "2/2"] {
        let out = hopper(
            &[
                &base[..],
                &["--shard", k, "--out", shards.to_str().unwrap()],
            ]
            .concat(),
        );
        assert_eq!(last_json(&out)["robots"], 2, "shard {k}");
    }
    let merged_dir = d.join("merged");
    let merged = last_json(&hopper(&[
        "study",
        "montecarlo",
        "merge",
        shards.to_str().unwrap(),
        "--json",
        "--out",
        merged_dir.to_str().unwrap(),
    ]));
    for key in [
        "robots",
        "ae_median_pct",
        "ae_p95_pct",
        "ae_max_pct",
        "sse_p95",
    ] {
        assert_eq!(merged[key], one[key], "{key}: {merged} vs {one}");
    }
    assert_eq!(
        std::fs::read_to_string(merged_dir.join("montecarlo-ffefl.csv")).unwrap(),
        std::fs::read_to_string(whole.join("montecarlo-ffefl.csv")).unwrap()
    );
    assert_png(&merged_dir.join("montecarlo-ffefl.png"));
    assert_input_error(&["study", "montecarlo", "--shard", "3/2"], "shard");
    assert_input_error(
        &[
            "study",
            "montecarlo",
            "--robots",
            "0",
            "--out",
            d.to_str().unwrap(),
        ],
        "--robots",
    );
    assert_input_error(
        &[
            "study",
            "montecarlo",
            "merge",
            d.join("nothing").to_str().unwrap(),
        ],
        "nothing",
    );
}

#[test]
fn study_tracking_on_a_realism_profile() {
    let d = scratch("tracking-realism");
    let run = |extra: &[&str]| {
        let out = d.to_str().unwrap();
        last_json(&hopper(
            &[&["study", "tracking", "--json", "--out", out][..], extra].concat(),
        ))
    };
    let plain = run(&["--realism", "ideal"]);
    let ideal = realism_file("ideal.toml");
    let with_ideal = run(&["--realism", &ideal]);
    assert_eq!(plain["efl_rms_error_m"], with_ideal["efl_rms_error_m"]);
    assert_eq!(plain["ff_next_apex_m"], with_ideal["ff_next_apex_m"]);
    // The default is the robot profile.
    let real = run(&[]);
    assert_eq!(real["realism"], "robot", "{real}");
    // The constant 6 A makes less force through a 0.9-efficient screw: a lower next apex.
    assert!(
        num(&real, "ff_next_apex_m") < num(&plain, "ff_next_apex_m") - 0.01,
        "{real}"
    );
    assert!(
        num(&real, "efl_rms_error_m") > num(&plain, "efl_rms_error_m"),
        "{real}"
    );
}
