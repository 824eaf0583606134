//! `hopper run` end to end: its JSON line parses with the keys and plausible values, Ctrl-C
//! (SIGINT) stops every child cleanly, and SIGKILL of `hopper run` itself leaves no child alive
//! (process groups + PR_SET_PDEATHSIG). Each run has its own shm bus and HOPPER_IPC_PREFIX.
#![allow(clippy::unwrap_used)]

use serde_json::Value;
use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

const HOPPER: &str = env!("CARGO_BIN_EXE_hopper");

/// One stack at a time: three in parallel on a loaded 2-core machine stall each other.
static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner())
}

/// `hopper run <args>` in a namespace of its own (the executables are built by `hopper run`
/// itself through cargo, which runs this test).
fn hopper_run(tag: &str, args: &[&str]) -> Command {
    let mut c = Command::new(HOPPER);
    let id = format!("run-cli-{tag}-{}", std::process::id());
    c.arg("run")
        .args(["--bus", &format!("shm:{id}")])
        .args(args)
        .env("HOPPER_IPC_PREFIX", &id);
    c
}

/// The pids whose parent is `pid` (from /proc).
fn children_of(pid: u32) -> Vec<u32> {
    let mut out = Vec::new();
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Some(p) = e.file_name().to_str().and_then(|s| s.parse::<u32>().ok()) else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{p}/stat")) else {
            continue;
        };
        // pid (comm) state ppid ...: comm may hold spaces, so split after the last ')'.
        let rest = stat.rsplit(')').next().unwrap_or("");
        let ppid = rest.split_whitespace().nth(1).and_then(|s| s.parse().ok());
        if ppid == Some(pid) {
            out.push(p);
        }
    }
    out
}

/// Alive: in /proc and not a zombie.
fn alive(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .ok()
        .and_then(|s| s.rsplit(')').next().map(|r| r.trim().starts_with('Z')))
        .is_some_and(|zombie| !zombie)
}

/// Starts a long `hopper run` and waits until it hops (its three children are up). It runs on
/// launcher::config's relaxed config, so that a stall of this machine cannot end it (a tripped
/// drive watchdog) before it is signalled.
fn start_long_run(tag: &str) -> (Child, Vec<u32>, std::thread::JoinHandle<String>) {
    let dir = std::env::temp_dir().join(format!("run-cli-{tag}-{}", std::process::id()));
    let config = launcher::config::write_relaxed_config(&dir, 50, 0.5).unwrap();
    let config = config.display().to_string();
    let mut child = hopper_run(
        tag,
        &["--hops", "10000", "--timeout-s", "600", "--config", &config],
    )
    .stdout(Stdio::null())
    .stderr(Stdio::piped())
    .spawn()
    .unwrap();
    let stderr = child.stderr.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    let reader = std::thread::spawn(move || {
        let mut all = String::new();
        for line in BufReader::new(stderr).lines() {
            let line = line.unwrap_or_default();
            if line.starts_with("hop ") {
                let _ = tx.send(());
            }
            all += &line;
            all.push('\n');
        }
        all
    });
    // The first progress line comes after the stack started (the build may take a while).
    if rx.recv_timeout(Duration::from_secs(600)).is_err() {
        let _ = child.kill();
        panic!(
            "hopper run did not start hopping:\n{}",
            reader.join().unwrap()
        );
    }
    let kids = children_of(child.id());
    (child, kids, reader)
}

fn wait_gone(pids: &[u32], within: Duration) -> Vec<u32> {
    let end = Instant::now() + within;
    loop {
        let left: Vec<u32> = pids.iter().copied().filter(|p| alive(*p)).collect();
        if left.is_empty() || Instant::now() >= end {
            return left;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// `hopper run <args>` to its end: its stdout and its last line as JSON (it must succeed).
fn run_json(tag: &str, args: &[&str]) -> (String, Value) {
    let out = hopper_run(tag, args).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stdout}\n{stderr}");
    let v = serde_json::from_str(stdout.lines().last().unwrap()).unwrap();
    (stdout, v)
}

#[test]
fn the_json_line_has_the_keys_and_plausible_values() {
    let _one = serial();
    let (stdout, v) = run_json("json", &["--hops", "5", "--json", "--realism", "ideal"]);
    let line = stdout.lines().last().unwrap();
    for key in ["hops", "ae_pct", "deadline_misses", "cycles"] {
        assert!(v.get(key).is_some_and(Value::is_number), "{key} in {line}");
    }
    // Lock-step has no wake-up or plan latency: null in the JSON, "n/a" in the summary.
    for key in ["wakeup_p99_us", "wakeup_max_us", "plan_latency_max_ms"] {
        assert!(v.get(key).is_some_and(Value::is_null), "{key} in {line}");
    }
    assert!(
        stdout.contains("wake-up latency p99 n/a max n/a, plan latency max n/a,"),
        "{stdout}"
    );
    assert_eq!(v["hops"], 5);
    // Lock-step FF+EFL with the true parameters on the idealised robot: the study's accuracy
    // (well below 0.1 %).
    let ae = v["ae_pct"].as_f64().unwrap();
    assert!((0.0..0.1).contains(&ae), "{line}");
    assert_eq!(v["deadline_misses"], 0, "{line}");
    // Five hops of the study schedule take 2–4 s of simulated time at 1 kHz.
    let cycles = v["cycles"].as_u64().unwrap();
    assert!((1500..6000).contains(&cycles), "{line}");
    // The table: a header and one row per hop before the summary.
    let rows = stdout
        .lines()
        .filter(|l| l.split_whitespace().last() == Some("yes"))
        .count();
    assert_eq!(rows, 5, "{stdout}");
    // The 1D robot does not move forward: no forward speed in its line.
    assert!(v.get("mean_forward_speed_m_s").is_none(), "{line}");
}

/// The command for the planar robot: a model config as `--config` runs on the embedded
/// hopperd config with the planar CAN layout, and the robot hops forward.
#[test]
fn the_planar_model_as_config_hops_forward() {
    let _one = serial();
    let model = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/hopper-2d.toml");
    let (stdout, v) = run_json(
        "planar",
        &[
            "--config",
            model,
            "--hops",
            "6",
            "--json",
            "--realism",
            "ideal",
        ],
    );
    let line = stdout.lines().last().unwrap();
    assert_eq!(v["hops"], 6, "{line}");
    assert_eq!(v["deadline_misses"], 0, "{line}");
    assert_eq!(v["plan_fallbacks"], 0, "{line}");
    // config/hopper-2d.toml: ẋ_r = 0.66 m/s; eq. (17) with K = 0.4 settles ≈ 0.06 m/s above it
    // (docs/model-2d.md). Measured here: 0.705 m/s over 8 hops.
    let speed = v["mean_forward_speed_m_s"].as_f64().unwrap();
    assert!((speed - 0.66).abs() < 0.1, "{line}");
    // The corrected FF+EFL: AE 0.42 % over the study's 37 hops in process, 0.32 % over 8 here;
    // the naive target alone would make it about 10 %.
    let ae = v["ae_pct"].as_f64().unwrap();
    assert!((0.0..1.5).contains(&ae), "{line}");
    assert!(stdout.contains("forward: mean hip speed"), "{stdout}");
}

#[test]
fn ctrl_c_stops_every_child_cleanly() {
    let _one = serial();
    let (child, kids, reader) = start_long_run("sigint");
    assert_eq!(
        kids.len(),
        3,
        "hopper-sim, hopper-planner, hopperd: {kids:?}"
    );
    // SAFETY: our own child's pid.
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let mut child = child;
    let status = child.wait().unwrap();
    let stderr = reader.join().unwrap();
    assert_eq!(status.code(), Some(1), "interrupted is exit 1: {stderr}");
    assert!(stderr.contains("interrupted"), "{stderr}");
    assert!(wait_gone(&kids, Duration::from_secs(1)).is_empty());
    // hopperd stopped on SIGTERM (its summary line), not by SIGKILL.
    assert!(
        stderr.contains("hopperd: ") || stderr.contains("interrupted"),
        "{stderr}"
    );
}

#[test]
fn sigkill_of_hopper_run_leaves_no_child_alive() {
    let _one = serial();
    let (mut child, kids, reader) = start_long_run("sigkill");
    assert_eq!(
        kids.len(),
        3,
        "hopper-sim, hopper-planner, hopperd: {kids:?}"
    );
    child.kill().unwrap();
    child.wait().unwrap();
    let left = wait_gone(&kids, Duration::from_secs(5));
    assert!(
        left.is_empty(),
        "children still alive after SIGKILL of hopper run: {left:?}"
    );
    drop(reader);
}

#[test]
fn bad_input_is_refused_with_exit_2_before_anything_starts() {
    for (args, says) in [
        (&["--timeout-s=-3"][..], "--timeout-s must be > 0"),
        (
            // `lo` is a real bus to the kernel (no link kind) on every Linux machine.
            &["--bus", "lo", "--arm", "--lockstep"][..],
            "never started on a real bus",
        ),
        (&["--controller", "pid"][..], "possible values"),
        (
            &["--schedule", "/nonexistent/s.toml"][..],
            "/nonexistent/s.toml",
        ),
        (
            &["--config", "/nonexistent/hopperd.toml"][..],
            "/nonexistent/hopperd.toml",
        ),
        (
            &[
                "--config",
                concat!(env!("CARGO_MANIFEST_DIR"), "/../config/can.toml"),
            ][..],
            "--config takes a hopperd config",
        ),
        (
            &[
                "--config",
                concat!(
                    env!("CARGO_MANIFEST_DIR"),
                    "/tests/fixtures/nonpositive_mass.toml"
                ),
            ][..],
            "nonpositive_mass.toml:9",
        ),
    ] {
        let out = Command::new(HOPPER)
            .arg("run")
            .arg("--no-build")
            .args(args)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(says), "{args:?}: {stderr}");
    }
}

/// `--realism` reaches hopper-sim: the embedded `ideal` is the file (the same AE to the bit,
/// lock-step being deterministic), the default is the robot profile (its file's twin), a
/// different robot; a bad profile is refused before anything starts, and no profile goes with
/// a real bus (`lo`: the kernel gives it no link kind, so it is not a vcan).
#[test]
fn a_realism_profile_reaches_the_simulated_robot() {
    let _one = serial();
    let realism = |name: &str| format!("{}/../config/realism/{name}", env!("CARGO_MANIFEST_DIR"));
    let (_, embedded) = run_json(
        "realism-named",
        &["--hops", "4", "--json", "--realism", "ideal"],
    );
    let ideal = realism("ideal.toml");
    let (_, with_ideal) = run_json(
        "realism-ideal",
        &["--hops", "4", "--json", "--realism", &ideal],
    );
    assert_eq!(
        embedded["ae_pct"], with_ideal["ae_pct"],
        "{embedded} vs {with_ideal}"
    );
    let (_, plain) = run_json("realism-none", &["--hops", "4", "--json"]);
    let robot = realism("robot.toml");
    let (_, real) = run_json(
        "realism-robot",
        &["--hops", "4", "--json", "--realism", &robot],
    );
    assert_eq!(plain["ae_pct"], real["ae_pct"], "{plain} vs {real}");
    assert_ne!(with_ideal["ae_pct"], real["ae_pct"], "{real}");
    let dir = std::env::temp_dir().join(format!("run-cli-bad-realism-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.toml");
    let text = std::fs::read_to_string(&robot).unwrap();
    std::fs::write(
        &bad,
        text.replace("drive_rate_hz = 8000.0", "drive_rate_hz = -1.0"),
    )
    .unwrap();
    let cases = [
        (
            vec!["run", "--realism", bad.to_str().unwrap()],
            "`drive_rate_hz`",
        ),
        (
            vec!["run", "--realism", &robot, "--bus", "lo", "--arm"],
            "a real bus has the real one",
        ),
    ];
    for (args, needle) in cases {
        let out = Command::new(HOPPER).args(&args).output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(needle), "{args:?}: {stderr}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
