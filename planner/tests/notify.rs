//! Under systemd (a fake NOTIFY_SOCKET here) hopper-planner says READY=1 once its ports are open,
//! pings WATCHDOG=1 while its loop goes round, and says STOPPING=1 on SIGTERM.
#![allow(clippy::unwrap_used)]

use proc_rt::child::ChildProcess;
use proc_rt::testing::{FakeSystemd, count, unique_name};
use std::time::Duration;

#[test]
fn the_planner_notifies_systemd_ready_watchdog_and_stopping() {
    let systemd = FakeSystemd::bind("planner-notify").unwrap();
    let mut env = systemd.env(100_000);
    env.push(("HOPPER_IPC_PREFIX".into(), unique_name("planner-notify")));
    let child = ChildProcess::spawn(
        "hopper-planner",
        env!("CARGO_BIN_EXE_hopper-planner").as_ref(),
        &[],
        &env,
    )
    .unwrap();
    let mut seen = systemd.collect_until(Duration::from_secs(10), |m| count(m, "WATCHDOG=1") >= 3);
    let out = child.stop(Duration::from_secs(10));
    seen.extend(systemd.collect(Duration::from_millis(200)));
    assert_eq!(out.code(), Some(0), "{}", out.stderr_tail);
    assert_eq!(
        seen.first().map(String::as_str),
        Some("READY=1"),
        "{seen:?}"
    );
    assert!(count(&seen, "WATCHDOG=1") >= 3, "{seen:?}");
    assert_eq!(
        seen.last().map(String::as_str),
        Some("STOPPING=1"),
        "{seen:?}"
    );
}
