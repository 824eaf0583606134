//! hopperd as a process: bad input, SIGTERM, axis-error and stale-encoder faults, the reset,
//! and a plan of another layout version, with the test as the drives (lock-step over `shm:`).
#![allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)

mod proc;

use can_driver::cansimple::Message;
use ipc_types::*;
use proc::*;
use proc_rt::child::ChildProcess;
use proc_rt::testing::as_nobody_without_rt_rights;
use std::time::Duration;

const T: Duration = Duration::from_secs(20);

fn lockstep_args<'a>(bus: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut v = vec!["--bus", bus, "--lockstep", "--arm", "--allow-non-rt"];
    v.extend_from_slice(extra);
    v
}

/// hopperd in lock-step (`--arm`, `extra` added) on a bus and IPC prefix of its own named after
/// `name`, the test being its drives and IPC peer; returns once it is armed and commanding.
fn armed_lockstep(name: &str, extra: &[&str]) -> (Ipcs, Drives, ChildProcess) {
    let (bus, prefix) = (unique(name), unique(name));
    let ipc = Ipcs::open(&prefix);
    let mut drives = Drives::open(&bus);
    let d = hopperd(&prefix, &lockstep_args(&format!("shm:{bus}"), extra));
    assert!(
        drives.serve_until(T, |d| d.armed() && d.torques > 10),
        "never armed"
    );
    (ipc, drives, d)
}

#[test]
fn bad_input_exits_2_naming_the_option_or_key() {
    let dir = std::env::temp_dir().join(unique("badcfg"));
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = dir.join("hopperd.toml");
    let text = stack_config::DEFAULT_HOPPERD_TOML.replace("priority = 80", "priority = 0");
    std::fs::write(&cfg, text).unwrap();
    let sched = dir.join("sched.toml");
    std::fs::write(&sched, "apex_m = [0.7, nan]").unwrap();
    // Issue 15, finding 7: `rt.core = 99` with --allow-non-rt ran with no RT setup at all.
    let cores = dir.join("cores");
    std::fs::create_dir_all(&cores).unwrap();
    let core99 = cores.join("hopperd.toml");
    std::fs::write(
        &core99,
        stack_config::DEFAULT_HOPPERD_TOML.replace("core = 1 ", "core = 99 "),
    )
    .unwrap();
    let config = |f: &str| {
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../config")
            .join(f)
    };
    for f in ["hopper-c.toml", "can.toml"] {
        std::fs::copy(config(f), cores.join(f)).unwrap();
    }
    let cfg_s = cfg.to_str().unwrap();
    let sched_s = sched.to_str().unwrap();
    let core99_s = core99.to_str().unwrap();
    let cases: [(&[&str], &str); 8] = [
        (&["--config", cfg_s], "rt.priority"),
        (&["--config", core99_s, "--allow-non-rt"], "`rt.core` = 99"),
        (
            &["--lockstep-timeout-s", "-1"],
            "--lockstep-timeout-s: must be finite and > 0",
        ),
        (&["--controller", "pid"], "--controller"),
        (&["--bus", "shm:"], "--bus"),
        (&["--schedule", sched_s], "apex_m[1]"),
        (
            &["--config", "/nonexistent/hopperd.toml"],
            "/nonexistent/hopperd.toml",
        ),
        (&["--no-such-option"], "--no-such-option"),
    ];
    for (args, needle) in cases {
        let (code, _, err) = finish(hopperd(&unique("bad"), args), T);
        assert_eq!(code, Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {needle:?} not in {err}");
    }
}

#[test]
fn sigterm_sends_zero_torque_then_idle_and_exits_0() {
    let (bus, prefix) = (unique("term"), unique("term"));
    let mut drives = Drives::open(&bus);
    let d = hopperd(
        &prefix,
        &lockstep_args(&format!("shm:{bus}"), &["--stats-json"]),
    );
    assert!(
        drives.serve_until(T, |d| d.armed() && d.torques > 20),
        "never armed"
    );
    signal(&d, libc::SIGTERM);
    // hopperd ends its cycle, sends the safe frames and exits.
    drives.serve_until(Duration::from_secs(3), |_| false);
    let (code, out, err) = finish(d, T);
    assert_eq!(code, Some(0), "{err}");
    let last_torque = drives
        .seen
        .iter()
        .rev()
        .find_map(|m| match m {
            Message::SetInputTorque { torque_nm } => Some(*torque_nm),
            _ => None,
        })
        .unwrap();
    assert_eq!(last_torque, 0.0);
    assert_eq!(
        drives.seen.last(),
        Some(&Message::SetAxisState { state: 1 }),
        "the last frame sets the axis idle"
    );
    let json: serde_json::Value = serde_json::from_str(out.lines().last().unwrap()).unwrap();
    assert!(json["cycles"].as_u64().unwrap() > 20, "{json}");
    assert_eq!(json["deadline_misses"], 0);
}

#[test]
fn an_axis_error_faults_once_and_stays_latched_until_reset() {
    let (ipc, mut drives, d) = armed_lockstep("axerr", &[]);
    drives.axis_error = 0x40;
    let mut events = events_until_fault(&ipc, &mut drives, Duration::from_secs(5));
    // Many more cycles with the error still reported: still one fault event.
    drives.serve_torques(T, 50);
    events.extend(ipc.drain_events());
    assert_eq!(
        fault_reasons(&events),
        vec![(FaultReason::AxisError, NodeCode::Actuator)]
    );
    let after_fault = drives
        .seen
        .iter()
        .rposition(|m| *m == Message::SetAxisState { state: 1 })
        .expect("the actuator was set idle");
    assert!(drives.seen[after_fault..].iter().all(|m| !matches!(
        m,
        Message::SetInputTorque { torque_nm } if *torque_nm != 0.0
    )));
    assert_eq!(ipc.last_state().unwrap().phase, Phase::Fault.code());
    // Latched: arming is refused until the reset, which clears the drives' errors.
    let r = ipc.command(&mut drives, CommandKind::Arm);
    assert_eq!(r.status, CommandStatus::WrongPhase.code());
    assert_eq!(r.fault_reason, FaultReason::AxisError.code());
    drives.axis_error = 0;
    drives.serve_torques(T, 3);
    let r = ipc.command(&mut drives, CommandKind::Reset);
    assert_eq!(r.status, CommandStatus::Accepted.code());
    assert_eq!(r.phase, Phase::Idle.code());
    drives.serve_torques(T, 3);
    assert!(drives.saw_clear_errors());
    assert_eq!(ipc.last_state().unwrap().phase, Phase::Idle.code());
    signal(&d, libc::SIGTERM);
    drives.serve_until(Duration::from_secs(2), |_| false);
    assert_eq!(finish(d, T).0, Some(0));
}

#[test]
fn a_silent_encoder_is_a_stale_encoder_fault() {
    let (ipc, mut drives, d) = armed_lockstep("stale", &["--lockstep-timeout-s", "0.02"]);
    drives.answering[1] = false; // the leg encoder goes silent
    let events = events_until_fault(&ipc, &mut drives, T);
    assert_eq!(
        fault_reasons(&events),
        vec![(FaultReason::StaleEncoder, NodeCode::LegEncoder)]
    );
    let fault = events
        .iter()
        .find(|e| e.kind == EventKind::Fault.code())
        .unwrap();
    assert_eq!(fault.value, 5.0, "silent for stale_encoder_cycles = 5");
    signal(&d, libc::SIGTERM);
    drives.serve_until(Duration::from_secs(2), |_| false);
    let (code, _, err) = finish(d, T);
    assert_eq!(code, Some(0));
    assert!(err.contains("FAULT StaleEncoder"), "{err}");
}

#[test]
fn a_plan_of_another_layout_version_is_refused_with_a_clear_message() {
    let (ipc, mut drives, d) = armed_lockstep("layout", &[]);
    let mut plan = Plan::zeroed();
    plan.header.layout_version = LAYOUT_VERSION + 1;
    ipc.plans.send_copy(plan).unwrap();
    drives.serve_torques(T, 20);
    signal(&d, libc::SIGTERM);
    drives.serve_until(Duration::from_secs(2), |_| false);
    let (code, _, err) = finish(d, T);
    assert_eq!(code, Some(0));
    let want = format!(
        "refused a plan on hopper/plan: plan has ipc-types layout version {}, this process speaks version {LAYOUT_VERSION}",
        LAYOUT_VERSION + 1
    );
    assert!(err.contains(&want), "{err}");
}

#[test]
fn without_rt_rights_it_names_each_missing_one_and_refuses_with_exit_2() {
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } != 0 {
        eprintln!("skipped: dropping to nobody with zero RT limits needs root");
        return;
    }
    let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_hopperd"));
    cmd.args(["--bus", &format!("shm:{}", unique("norights"))]);
    as_nobody_without_rt_rights(&mut cmd);
    let out = ChildProcess::spawn_command("hopperd", cmd).unwrap().wait(T);
    let (code, err) = (out.code(), out.stderr_tail);
    assert_eq!(code, Some(2), "{err}");
    for needle in [
        "SCHED_FIFO",
        "mlockall",
        "--allow-non-rt",
        "rt.priority = 80",
    ] {
        assert!(err.contains(needle), "{needle:?} not in {err}");
    }
}

/// Armed and in flight, then the leg compressed: in stance 1.
fn in_stance(drives: &mut Drives, ipc: &Ipcs) {
    drives.compression_m = 0.01;
    let mut events = Vec::new();
    assert!(
        drives.serve_until(T, |_| {
            events.extend(ipc.drain_events());
            events.iter().any(|e| e.kind == EventKind::Touchdown.code())
        }),
        "no touchdown"
    );
}

#[test]
fn a_plan_out_of_range_and_la_outside_its_soft_limits_are_faults() {
    for case in ["plan", "la"] {
        let (ipc, mut drives, d) = armed_lockstep(case, &[]);
        in_stance(&mut drives, &ipc);
        let want = if case == "plan" {
            let mut plan = Plan::zeroed();
            plan.stance_id = 1;
            plan.validity = PlanValidity::Reached.code();
            plan.u_ff_a = 1e3; // far beyond the current limits
            plan.dt_s = 0.001;
            plan.n_samples = 10;
            ipc.plans.send_copy(plan).unwrap();
            (FaultReason::PlanOutOfRange, NodeCode::None)
        } else {
            drives.la_m = 0.15; // beyond la_max_m = 0.105, within the geometry (2 × 0.1 m)
            (FaultReason::LaOutOfLimits, NodeCode::Actuator)
        };
        let mut events = events_until_fault(&ipc, &mut drives, T);
        drives.serve_torques(T, 20);
        events.extend(ipc.drain_events());
        assert_eq!(fault_reasons(&events), vec![want], "{case}");
        assert_eq!(ipc.last_state().unwrap().u_a, 0.0, "{case}");
        signal(&d, libc::SIGTERM);
        drives.serve_until(Duration::from_secs(2), |_| false);
        assert_eq!(finish(d, T).0, Some(0), "{case}");
    }
}

#[test]
fn stats_come_every_second_and_count_every_wake_up() {
    let (bus, prefix) = (unique("stats"), unique("stats"));
    let node = ipc_types::services::node().unwrap();
    let sub = ipc_types::services::open_stats_in(&node, Some(&prefix))
        .unwrap()
        .subscriber_builder()
        .create()
        .unwrap();
    // Real time, no drives: the loop idles (no faults in idle) and accounts every cycle.
    let d = hopperd(&prefix, &["--bus", &format!("shm:{bus}"), "--allow-non-rt"]);
    let mut got: Vec<Stats> = Vec::new();
    let start = std::time::Instant::now();
    while got.len() < 3 && start.elapsed() < T {
        while let Some(s) = sub.receive().unwrap() {
            got.push(*s);
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    signal(&d, libc::SIGINT);
    let (code, _, err) = finish(d, T);
    assert_eq!(code, Some(0), "SIGINT ends like SIGTERM: {err}");
    assert!(got.len() >= 3, "{} stats samples", got.len());
    for w in got.windows(2) {
        assert_eq!(
            w[1].cycles - w[0].cycles,
            1000,
            "one sample per 1000 cycles at 1 kHz"
        );
        assert!(w[1].t_s > w[0].t_s);
    }
    for s in &got {
        s.validate().unwrap();
        let binned: u64 = s.latency_bins.iter().sum::<u64>() + s.latency_overflow;
        assert_eq!(binned, s.cycles, "every wake-up is in the histogram");
        assert_eq!(s.faults, 0);
        assert!(s.compute_max_s > 0.0);
    }
}

/// Issue 15, finding 6: NaN estimates were dropped and counted but never a fault, however many
/// in a row. Now three in a row (safety.rejected_estimates_max) are.
#[test]
fn nan_estimates_in_a_row_are_an_implausible_estimate_fault() {
    let (ipc, mut drives, d) =
        armed_lockstep("nan", &["--lockstep-timeout-s", "0.02", "--stats-json"]);
    drives.nan_leg = true;
    let events = events_until_fault(&ipc, &mut drives, T);
    // The NaN never reaches the estimate (the decoder refuses the frame, the leg keeps its last
    // value); three in a row are a fault, and every NaN frame is counted as rejected.
    assert_eq!(
        fault_reasons(&events),
        vec![(FaultReason::ImplausibleEstimate, NodeCode::LegEncoder)]
    );
    assert_eq!(ipc.last_state().unwrap().u_a, 0.0);
    signal(&d, libc::SIGTERM);
    drives.serve_until(Duration::from_secs(2), |_| false);
    let (code, out, _) = finish(d, T);
    assert_eq!(code, Some(0));
    let json: serde_json::Value = serde_json::from_str(out.lines().last().unwrap()).unwrap();
    assert!(json["can_rejected_frames"].as_u64().unwrap() >= 3, "{json}");
}

/// Issue 15, finding 3: "a second hopperd on the same IPC prefix and bus starts without error;
/// both drive node 1". Now the second refuses to start, naming the first (an flock per bus and
/// per IPC namespace); and one that got past the lock (another lock directory) is seen by the
/// first as a foreign commander of its drives: a fault.
#[test]
fn a_second_hopperd_on_the_bus_or_namespace_is_refused_or_faults_the_first() {
    let (bus_name, prefix) = (unique("second"), unique("second"));
    let bus = format!("shm:{bus_name}");
    let ipc = Ipcs::open(&prefix);
    let mut drives = Drives::open(&bus_name);
    let first = hopperd(&prefix, &lockstep_args(&bus, &[]));
    assert!(
        drives.serve_until(T, |d| d.armed() && d.torques > 10),
        "never armed"
    );
    for (label, bus, prefix, what) in [
        ("same bus", bus.clone(), unique("other"), "the bus"),
        (
            "same namespace",
            format!("shm:{}", unique("other")),
            prefix.clone(),
            "the IPC namespace",
        ),
    ] {
        let (code, _, err) = finish(
            hopperd(
                &prefix,
                &["--bus", &bus, "--lockstep", "--arm", "--allow-non-rt"],
            ),
            T,
        );
        assert_eq!(code, Some(1), "{label}: {err}");
        assert!(
            err.contains(what) && err.contains("is held by another process"),
            "{label}: {err}"
        );
        assert!(
            err.contains(&format!("hopperd pid {}", first.pid())),
            "{label}: the holder is named: {err}"
        );
    }
    // One that ignores the lock: its torque commands are foreign to the first.
    let dir = std::env::temp_dir().join(unique("locks"));
    let rogue = hopperd_with(
        &unique("rogue"),
        &["--bus", &bus, "--allow-non-rt"],
        vec![(
            proc_rt::lock::LOCK_DIR_ENV.to_string(),
            dir.display().to_string(),
        )],
    );
    let events = events_until_fault(&ipc, &mut drives, T);
    assert_eq!(
        fault_reasons(&events),
        vec![(FaultReason::ForeignCommand, NodeCode::Actuator)]
    );
    signal(&rogue, libc::SIGTERM);
    let _ = finish(rogue, T);
    signal(&first, libc::SIGTERM);
    drives.serve_until(Duration::from_secs(2), |_| false);
    assert_eq!(finish(first, T).0, Some(0));
}
