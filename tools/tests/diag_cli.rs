//! Every diagnostic subcommand of `hopper` on one short lock-step run of the real stack
//! (hopper-sim, hopper-planner, hopperd started by the launcher crate over a private shm bus and
//! a private HOPPER_IPC_PREFIX), checking what each produced:
//!
//! - `log record --can` while the stack hops: the MCAP opens with the mcap reader, has its five
//!   channels (JSON messages, JSON-schema schemas) with messages, and no state sample was lost;
//! - `tap --json` lines parse; 100 attach/detach cycles of a subscriber during the run leave
//!   hopperd with 0 deadline misses and the recording without a gap;
//! - `cmd apex/reset/disarm/arm` get hopperd's answers with the documented exit codes (an apex
//!   is refused while the schedule runs, with the reachable band), and
//!   `cmd` without a hopperd times out with exit 1;
//! - `replay` reports identical; one recorded current changed by one ulp is reported with its
//!   cycle and field and exit 1;
//! - `log export` writes CSVs with headers and rows, `log plot` a PNG;
//! - `bench ff|ipc|can|loop --json` each print a JSON line with ordered percentiles.
#![allow(clippy::unwrap_used)]

use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

mod support;

use support::{HOPPER, Recorder, binaries, hopper, last_json, text, wait_hops};

/// 100 times: a subscriber on hopper/state attached, one sample taken, detached (one node:
/// what tap does to the daemon's service is the subscriber's connect and disconnect).
fn attach_detach_100() -> u64 {
    let node = ipc_types::services::node().unwrap();
    let mut cycles = 0;
    for _ in 0..100 {
        let service = ipc_types::services::open_state(&node).unwrap();
        let sub = service.subscriber_builder().create().unwrap();
        let end = Instant::now() + Duration::from_secs(10);
        loop {
            if let Some(s) = sub.receive().unwrap() {
                cycles = s.payload().cycle;
                break;
            }
            assert!(
                Instant::now() < end,
                "no state sample within 10 s of attaching"
            );
            std::thread::sleep(Duration::from_millis(1));
        }
    }
    cycles
}

/// The recording with the `u_a` of the `nth` state sample that ran on a plan moved by one ulp;
/// returns its cycle.
fn flip_one_current(from: &Path, to: &Path, nth: usize) -> u64 {
    let bytes = std::fs::read(from).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let mut w = mcap::WriteOptions::new()
        .create(std::io::BufWriter::new(std::fs::File::create(to).unwrap()))
        .unwrap();
    let mut ids = BTreeMap::new();
    let mut channels: Vec<_> = summary.channels.values().collect();
    channels.sort_by_key(|c| c.id);
    for ch in channels {
        let s = ch.schema.as_ref().unwrap();
        let sid = w.add_schema(&s.name, &s.encoding, &s.data).unwrap();
        let id = w
            .add_channel(sid, &ch.topic, &ch.message_encoding, &ch.metadata)
            .unwrap();
        ids.insert(ch.id, id);
    }
    for idx in &summary.metadata_indexes {
        w.write_metadata(&mcap::read::metadata(&bytes, idx).unwrap())
            .unwrap();
    }
    let (mut seen, mut flipped) = (0, None);
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let mut data = m.data.to_vec();
        if m.channel.topic == "hopper/state" && flipped.is_none() {
            let mut v: Value = serde_json::from_slice(&data).unwrap();
            let active =
                v["flags"].as_u64().unwrap() & u64::from(ipc_types::state_flags::PLAN_ACTIVE);
            if active != 0 {
                seen += 1;
                if seen == nth {
                    let u = v["u_a"].as_f64().unwrap();
                    v["u_a"] = Value::from(f64::from_bits(u.to_bits() + 1));
                    flipped = Some(v["cycle"].as_u64().unwrap());
                    data = v.to_string().into_bytes();
                }
            }
        }
        let header = mcap::records::MessageHeader {
            channel_id: ids[&m.channel.id],
            sequence: m.sequence,
            log_time: m.log_time,
            publish_time: m.publish_time,
        };
        w.write_to_known_channel(&header, &data).unwrap();
    }
    w.finish().unwrap();
    flipped.expect("not enough stance samples on a plan")
}

fn check_mcap(path: &Path) -> BTreeMap<String, usize> {
    let bytes = std::fs::read(path).unwrap();
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("the recording has a summary (finished)");
    let mut counts = BTreeMap::new();
    for ch in summary.channels.values() {
        assert_eq!(ch.message_encoding, "json", "{}", ch.topic);
        let schema = ch.schema.as_ref().unwrap();
        assert_eq!(schema.encoding, "jsonschema", "{}", ch.topic);
        let s: Value = serde_json::from_slice(&schema.data).unwrap();
        assert_eq!(s["type"], "object", "{}", ch.topic);
        counts.insert(ch.topic.clone(), 0);
    }
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let v: Value = serde_json::from_slice(&m.data).unwrap();
        assert!(v.is_object());
        *counts.get_mut(&m.channel.topic).unwrap() += 1;
    }
    counts
}

fn csv_rows(path: &Path) -> (String, usize) {
    let t = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = t.lines();
    let header = lines.next().unwrap_or_default().to_string();
    (header, lines.count())
}

/// config/hopperd.toml with its model and CAN files copied into `dir`, the drives' watchdog
/// raised from 50 ms to 1 s of wall time: in lock-step hopper-sim trips the watchdog after that
/// much wall-clock silence, and on 2 busy cores a debug-built stack with a recorder, a tap and
/// 100 attaches beside it can stall that long (a fault would end the run, not test the tools).
/// The JSON of every message of `topic` in the recording at `path`.
fn topic_values(path: &Path, topic: &str) -> Vec<Value> {
    let bytes = std::fs::read(path).unwrap();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic == topic)
        .map(|m| serde_json::from_slice(&m.data).unwrap())
        .collect()
}

/// The friction the planner starts from in this run (the robustness grid's far corner): its
/// plans carry other parameters than hopperd's config, which replay must follow too.
const WRONG_F1_N: f64 = 1.75;

/// A state directory whose identified.toml believes [`WRONG_F1_N`] and a wrong b1.
fn wrong_belief_dir(dir: &Path) -> PathBuf {
    let state = dir.join("planner-state");
    std::fs::create_dir_all(&state).unwrap();
    let m = control::HopperConfig::HOPPER_C.model;
    let text = format!(
        "format_version = 1\nsaved_unix_s = 0.0\ngamma_n_per_a = {}\nb1_n_s_per_m = 30.0\n\
         f1_n = {WRONG_F1_N}\ngamma_std_n_per_a = 0.0\nb1_std_n_s_per_m = 0.0\nf1_std_n = 0.0\n\
         windows = 0\n",
        m.gamma_n_per_a
    );
    std::fs::write(state.join("identified.toml"), text).unwrap();
    state
}

fn configs(dir: &Path) -> PathBuf {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config");
    for f in ["hopperd.toml", "hopper-c.toml"] {
        std::fs::copy(src.join(f), dir.join(f)).unwrap();
    }
    let can = std::fs::read_to_string(src.join("can.toml")).unwrap();
    let slow = can.replacen("watchdog_s = 0.05", "watchdog_s = 1.0", 1);
    assert_ne!(
        slow, can,
        "config/can.toml has no `watchdog_s = 0.05` any more"
    );
    std::fs::write(dir.join("can.toml"), slow).unwrap();
    dir.join("hopperd.toml")
}

fn tmp_dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("hopper-diag-cli-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn every_diagnostic_subcommand_on_a_short_lockstep_run() {
    let t0 = Instant::now();
    let pid = std::process::id();
    let prefix = format!("diagcli{pid}");
    let bus = format!("shm:diagcli{pid}");
    // SAFETY: the only test of this binary; no thread of ours runs yet, and every later reader
    // (this process's iceoryx2 helpers and the child processes) sees the same value.
    unsafe { std::env::set_var(ipc_types::services::PREFIX_ENV, &prefix) };
    launcher::quiet_ipc_logs();
    let dir = tmp_dir();
    let rec = dir.join("run.mcap");
    let bins = binaries();
    let config = configs(&dir);

    let config_arg = config.to_str().unwrap();
    let recorder = Recorder::start(
        &rec,
        &[
            "--can",
            "--bus",
            &bus,
            "--controller",
            "ffefl",
            "--config",
            config_arg,
        ],
    );
    // The planner learns online from a wrong friction: its plans carry the parameters they were
    // solved with (not hopperd's config's), and it publishes hopper/model.
    let mut spec = launcher::StackSpec::new(&bus);
    spec.config = Some(config.clone());
    spec.schedule = Some(Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/study-apex.toml"));
    let state = wrong_belief_dir(&dir);
    spec.planner_args = ["--identify", "on", "--state-dir", state.to_str().unwrap()]
        .map(String::from)
        .to_vec();
    let mut stack = launcher::Stack::start(&spec, &bins).unwrap();
    let tap = Command::new(HOPPER)
        .args([
            "tap",
            "--json",
            "--every",
            "10",
            "--count",
            "50",
            "--duration-s",
            "60",
        ])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let churn = std::thread::spawn(attach_detach_100);
    wait_hops(&mut stack, 6);
    let last_attach_cycle = churn.join().unwrap();
    assert!(last_attach_cycle > 0);
    let tap = tap.wait_with_output().unwrap();
    eprintln!(
        "diag_cli: stack hopped, 100 attaches, tap done at {:.1?}",
        t0.elapsed()
    );

    // hopperd's answers while it hops. The study schedule runs: it sets every target, so an
    // apex is refused (issue 15, finding 4: it used to be accepted and dropped), with the band
    // the next hop can reach in the answer.
    let scheduled = hopper(&["cmd", "--json", "apex", "0.70"]);
    assert_eq!(
        scheduled.status.code(),
        Some(1),
        "{}",
        text(&scheduled.stderr)
    );
    let answer = last_json(&scheduled);
    assert_eq!(answer["status"], "schedulerunning", "{answer}");
    assert!(answer["band_max_m"].as_f64().unwrap() > answer["band_min_m"].as_f64().unwrap());
    assert!(
        text(&scheduled.stderr).contains("--schedule"),
        "{}",
        text(&scheduled.stderr)
    );
    let refused = hopper(&["cmd", "--json", "reset"]);
    assert_eq!(
        refused.status.code(),
        Some(1),
        "reset outside a fault is refused: {} {}",
        text(&refused.stdout),
        text(&refused.stderr)
    );
    assert_eq!(last_json(&refused)["status"], "wrongphase");
    // A negative number is an apex (not an unknown option), refused naming the argument.
    let bad = hopper(&["cmd", "apex", "-1"]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(
        text(&bad.stderr).contains("HEIGHT_M = -1"),
        "{}",
        text(&bad.stderr)
    );
    let disarm = hopper(&["cmd", "--json", "disarm"]);
    assert_eq!(disarm.status.code(), Some(0), "{}", text(&disarm.stderr));
    assert_eq!(last_json(&disarm)["phase"], "idle");
    let arm = hopper(&["cmd", "arm"]);
    assert_eq!(arm.status.code(), Some(0), "{}", text(&arm.stdout));
    stack.run_for(Duration::from_millis(300)).unwrap();

    let recorder_log = recorder.stop();
    assert!(
        recorder_log.contains("state samples lost 0"),
        "{recorder_log}"
    );
    // The recorder's bus queue (can_driver::shm::MAX_QUEUE_FRAMES) rides out ≈ 60 ms without CPU
    // beside lock-step: 0 lost in 5 runs here (2 of them with two busy loops alongside), where
    // the default 256-frame queue lost 1–5 %. A stall beyond that loses frames, counted; the
    // bound leaves room for one.
    let (recorded, lost) = (
        number_after(&recorder_log, "hopper/can "),
        number_after(&recorder_log, "CAN frames lost "),
    );
    assert!(
        recorded > 1000 && lost * 200 <= recorded + lost,
        "{lost} of {} CAN frames lost: {recorder_log}",
        recorded + lost
    );
    let report = stack.stop();
    let hopperd = report.hopperd_stats().expect("hopperd's --stats-json line");
    assert_eq!(hopperd["deadline_misses"], 0, "{hopperd}");

    eprintln!(
        "diag_cli: stack stopped at {:.1?}; {recorder_log}",
        t0.elapsed()
    );
    // The recording.
    let counts = check_mcap(&rec);
    for topic in [
        "hopper/state",
        "hopper/events",
        "hopper/plan",
        "hopper/stats",
        "hopper/model",
        "hopper/can",
    ] {
        assert!(
            counts.get(topic).copied().unwrap_or(0) > 0,
            "{topic}: {counts:?}"
        );
    }
    // hopper/model: the planner's estimate after each hop, identifying from the saved file.
    let models = topic_values(&rec, "hopper/model");
    assert!(
        models
            .iter()
            .all(|m| m["identifying"] == 1 && m["source_name"] == "savedfile"),
        "{models:?}"
    );
    assert!(
        models
            .iter()
            .all(|m| m["f1_std_n"].as_f64().unwrap() >= 0.0)
    );
    // The plans carry the belief they were solved on: the first ones the saved wrong friction.
    let plans = topic_values(&rec, "hopper/plan");
    assert_eq!(plans[0]["f1_n"], WRONG_F1_N, "{}", plans[0]["f1_n"]);
    assert!(plans.iter().all(|p| p["from_cycle"].as_u64().unwrap() > 0));

    // tap --json.
    let lines: Vec<Value> = text(&tap.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("tap line {l:?}: {e}")))
        .collect();
    let states: Vec<&Value> = lines.iter().filter(|v| v["type"] == "state").collect();
    assert_eq!(states.len(), 50, "tap --count 50");
    assert!(
        states
            .iter()
            .all(|v| v["l_m"].is_f64() && v["phase_name"].is_string())
    );
    let cycles: Vec<u64> = states
        .iter()
        .map(|v| v["cycle"].as_u64().unwrap())
        .collect();
    assert!(
        cycles.windows(2).all(|w| w[1] >= w[0] + 10),
        "--every 10: {cycles:?}"
    );

    // replay: identical, then a one-ulp change found.
    let rep = hopper(&["replay", "--json", rec.to_str().unwrap()]);
    assert_eq!(rep.status.code(), Some(0), "{}", text(&rep.stderr));
    let r = last_json(&rep);
    assert_eq!(r["identical"], true);
    assert_eq!(r["missing_cycles"], 0, "{r}");
    assert!(r["on_plan"].as_u64().unwrap() > 100, "{r}");
    let bent = dir.join("bent.mcap");
    let cycle = flip_one_current(&rec, &bent, 40);
    let rep = hopper(&["replay", bent.to_str().unwrap()]);
    assert_eq!(rep.status.code(), Some(1));
    let err = text(&rep.stderr);
    assert!(
        err.contains(&format!("cycle {cycle} ")) && err.contains("u_a recorded"),
        "{err}"
    );

    // export and plot.
    let (csv, rec_path) = (dir.join("csv"), rec.to_str().unwrap());
    let log = |args: &[&str]| {
        let out = hopper(&[&["log"], args].concat());
        assert!(out.status.success(), "log {args:?}: {}", text(&out.stderr));
    };
    log(&["export", rec_path, "--csv", csv.to_str().unwrap()]);
    let (header, rows) = csv_rows(&csv.join("hopper_state.csv"));
    assert!(header.starts_with("log_time_ns,publish_time_ns,") && header.contains(",l_m,"));
    assert_eq!(rows, counts["hopper/state"]);
    let (header, rows) = csv_rows(&csv.join("hopper_plan.samples.csv"));
    assert!(
        header.contains("ddddl_m_per_s4") && rows > 100,
        "{header} {rows}"
    );
    let (header, rows) = csv_rows(&csv.join("hopper_can.csv"));
    assert!(
        rows > 0 && header.ends_with(",data,error,extended,id,len,remote,t_s"),
        "{header}"
    );
    let first = std::fs::read_to_string(csv.join("hopper_can.csv")).unwrap();
    let id = first
        .lines()
        .nth(1)
        .unwrap()
        .split(',')
        .nth(5)
        .unwrap()
        .to_string();
    assert!(
        id.starts_with("0x") && id.len() == 5,
        "CAN id {id:?} not in hex"
    );
    assert!(
        !csv.join("hopper_can.data.csv").exists(),
        "bytes in a file of their own"
    );
    let png = dir.join("fig.png");
    log(&["plot", rec_path, "--out", png.to_str().unwrap()]);
    let bytes = std::fs::read(&png).unwrap();
    assert!(bytes.starts_with(b"\x89PNG") && bytes.len() > 20_000);

    // cmd with nobody serving.
    let lonely = Command::new(HOPPER)
        .args(["cmd", "--timeout-s", "0.3", "arm"])
        .env(ipc_types::services::PREFIX_ENV, format!("nobody{pid}"))
        .output()
        .unwrap();
    assert_eq!(lonely.status.code(), Some(1));
    assert!(text(&lonely.stderr).contains("no answer from hopperd"));

    eprintln!(
        "diag_cli: replay, export, plot, cmd done at {:.1?}",
        t0.elapsed()
    );
    // The benchmarks, after the stack (they measure this machine).
    for (args, key) in [
        (
            &["bench", "ff", "--solves", "20", "--json"][..],
            ("median_ns", "p99_ns"),
        ),
        (
            &["bench", "ipc", "--samples", "300", "--json"][..],
            ("p50_us", "p99_us"),
        ),
        (
            &[
                "bench",
                "can",
                "--samples",
                "200",
                "--frames",
                "2000",
                "--json",
            ][..],
            ("p50_us", "p99_us"),
        ),
        (
            &[
                "bench",
                "loop",
                "--seconds",
                "1",
                "--allow-non-rt",
                "--json",
            ][..],
            ("p50_us", "p99_us"),
        ),
    ] {
        let out = hopper(args);
        assert!(out.status.success(), "{args:?}: {}", text(&out.stderr));
        let v = last_json(&out);
        let v = if v.get("paced").is_some() {
            v["paced"].clone()
        } else {
            v
        };
        let (lo, hi) = (v[key.0].as_f64().unwrap(), v[key.1].as_f64().unwrap());
        assert!(lo > 0.0 && lo <= hi, "{args:?}: {v}");
    }
    let _ = std::fs::remove_dir_all(&dir);
    eprintln!("diag_cli: {:.1} s", t0.elapsed().as_secs_f64());
}

/// The number right after the last `label` in `text`.
fn number_after(text: &str, label: &str) -> u64 {
    let rest = &text[text.rfind(label).unwrap() + label.len()..];
    let digits: String = rest.chars().take_while(char::is_ascii_digit).collect();
    digits.parse().unwrap()
}
