//! hopperd as a process: bad input, SIGTERM, axis-error and stale-encoder faults, the reset,
//! and a plan of another layout version, with the test as the drives (lock-step over `shm:`).
#![allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)

mod proc;

use can_driver::cansimple::Message;
use ipc_types::*;
use proc::*;
use std::time::Duration;

const T: Duration = Duration::from_secs(20);

fn lockstep_args<'a>(bus: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut v = vec!["--bus", bus, "--lockstep", "--arm", "--allow-non-rt"];
    v.extend_from_slice(extra);
    v
}

#[test]
fn bad_input_exits_2_naming_the_option_or_key() {
    let dir = std::env::temp_dir().join(unique("badcfg"));
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = dir.join("hopperd.toml");
    let text = daemon::config::DEFAULT_HOPPERD_TOML.replace("priority = 80", "priority = 0");
    std::fs::write(&cfg, text).unwrap();
    let sched = dir.join("sched.toml");
    std::fs::write(&sched, "apex_m = [0.7, nan]").unwrap();
    let cfg_s = cfg.to_str().unwrap();
    let sched_s = sched.to_str().unwrap();
    let cases: [(&[&str], &str); 6] = [
        (&["--config", cfg_s], "rt.priority"),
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
    let (bus, prefix) = (unique("axerr"), unique("axerr"));
    let ipc = Ipcs::open(&prefix);
    let mut drives = Drives::open(&bus);
    let d = hopperd(&prefix, &lockstep_args(&format!("shm:{bus}"), &[]));
    assert!(
        drives.serve_until(T, |d| d.armed() && d.torques > 10),
        "never armed"
    );
    drives.axis_error = 0x40;
    let mut events = Vec::new();
    drives.serve_until(Duration::from_secs(5), |_| {
        events.extend(ipc.drain_events());
        !fault_reasons(&events).is_empty()
    });
    // Many more cycles with the error still reported: still one fault event.
    let n = drives.torques;
    drives.serve_until(T, |d| d.torques > n + 50);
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
    let n = drives.torques;
    drives.serve_until(T, |d| d.torques > n + 3);
    let r = ipc.command(&mut drives, CommandKind::Reset);
    assert_eq!(r.status, CommandStatus::Accepted.code());
    assert_eq!(r.phase, Phase::Idle.code());
    let n = drives.torques;
    drives.serve_until(T, |d| d.torques > n + 3);
    assert!(
        drives
            .seen
            .iter()
            .any(|m| matches!(m, Message::ClearErrors { .. }))
    );
    assert_eq!(ipc.last_state().unwrap().phase, Phase::Idle.code());
    signal(&d, libc::SIGTERM);
    drives.serve_until(Duration::from_secs(2), |_| false);
    assert_eq!(finish(d, T).0, Some(0));
}

#[test]
fn a_silent_encoder_is_a_stale_encoder_fault() {
    let (bus, prefix) = (unique("stale"), unique("stale"));
    let ipc = Ipcs::open(&prefix);
    let mut drives = Drives::open(&bus);
    let d = hopperd(
        &prefix,
        &lockstep_args(&format!("shm:{bus}"), &["--lockstep-timeout-s", "0.02"]),
    );
    assert!(
        drives.serve_until(T, |d| d.armed() && d.torques > 10),
        "never armed"
    );
    drives.answering[1] = false; // the leg encoder goes silent
    let mut events = Vec::new();
    drives.serve_until(T, |_| {
        events.extend(ipc.drain_events());
        !fault_reasons(&events).is_empty()
    });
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
    let (bus, prefix) = (unique("layout"), unique("layout"));
    let ipc = Ipcs::open(&prefix);
    let mut drives = Drives::open(&bus);
    let d = hopperd(&prefix, &lockstep_args(&format!("shm:{bus}"), &[]));
    assert!(
        drives.serve_until(T, |d| d.armed() && d.torques > 10),
        "never armed"
    );
    let mut plan = Plan::zeroed();
    plan.header.layout_version = LAYOUT_VERSION + 1;
    ipc.plans.send_copy(plan).unwrap();
    let n = drives.torques;
    drives.serve_until(T, |d| d.torques > n + 20);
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
