//! `hopper run` on a bus the kernel does not call vcan is the robot's: refused before anything
//! starts when no person said `--arm` (no terminal here), and never given the simulator's
//! options. `lo` exists on every Linux machine and has no link kind, so it stands in for a real
//! interface; these runs end before any process is started.
#![allow(clippy::unwrap_used)]

mod support;

use support::{hopper, text};

fn run_refused(args: &[&str]) -> String {
    let mut all = vec!["run", "--no-build"];
    all.extend_from_slice(args);
    let out = hopper(&all);
    let stderr = text(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
    assert!(!stderr.contains("lock-step on"), "{stderr}");
    stderr
}

#[test]
fn a_non_vcan_interface_is_a_real_bus_and_is_not_armed_without_a_person() {
    let e = run_refused(&["--bus", "lo"]);
    assert!(e.contains("lo is a real CAN bus"), "{e}");
    assert!(e.contains("the kernel reports no link kind for lo"), "{e}");
    assert!(e.contains("--arm"), "{e}");
    let e = run_refused(&["--bus", "lo", "--arm", "--lockstep"]);
    assert!(e.contains("--lockstep needs the simulator"), "{e}");
    let e = run_refused(&[
        "--bus",
        "lo",
        "--arm",
        "--realism",
        "config/realism/robot.toml",
    ]);
    assert!(e.contains("--realism"), "{e}");
}

#[test]
fn a_missing_interface_and_arm_on_a_simulated_bus_are_bad_input() {
    let e = run_refused(&["--bus", "nosuchcan9"]);
    assert!(e.contains("no such network interface"), "{e}");
    let e = run_refused(&["--bus", "shm:arming-cli", "--arm"]);
    assert!(e.contains("--arm is for a real bus"), "{e}");
}

/// With `--arm` the real-bus path goes on to check the interface before anything starts: `lo`
/// has no bitrate, so it fails there and nothing is started or armed; `hw check` says the same.
#[test]
fn with_arm_a_real_bus_is_checked_first_and_a_bad_interface_ends_the_run() {
    let out = hopper(&["run", "--no-build", "--bus", "lo", "--arm"]);
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("FAIL interface lo"), "{err}");
    assert!(err.contains("no bitrate set"), "{err}");
    assert!(err.contains("nothing was started or armed"), "{err}");
    assert!(!err.contains("real time on"), "{err}");
    let check = hopper(&["hw", "check", "--bus", "lo"]);
    assert_eq!(check.status.code(), Some(1));
    assert!(
        text(&check.stdout).starts_with("FAIL interface lo (no kind)  up"),
        "{}",
        text(&check.stdout)
    );
}
