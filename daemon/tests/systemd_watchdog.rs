//! systemd notification at process level, with the test as the service manager (a unix
//! datagram socket given as NOTIFY_SOCKET): READY=1 once the loop runs, WATCHDOG=1 only while
//! the loop advances (a lock-step loop whose drives are silent stalls), STOPPING=1 on SIGTERM.
#![allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)

mod proc;

use proc::*;
use proc_rt::testing::{FakeSystemd, count};
use std::process::Command;
use std::time::{Duration, Instant};

#[test]
fn watchdog_pings_only_while_the_loop_advances() {
    let (bus, prefix) = (unique("wdog"), unique("wdog"));
    let systemd = FakeSystemd::bind("wdog").unwrap();
    let bus_arg = format!("shm:{bus}");
    let child = hopperd_with(
        &prefix,
        &[
            "--bus",
            &bus_arg,
            "--lockstep",
            "--allow-non-rt",
            "--lockstep-timeout-s",
            "30",
        ],
        systemd.env(100_000),
    );
    // No drives: the first cycle sends its torque and waits for estimates that never come.
    let stalled = systemd.collect(Duration::from_millis(1500));
    assert_eq!(count(&stalled, "READY=1"), 1, "{stalled:?}");
    assert!(
        count(&stalled, "WATCHDOG=1") <= 1,
        "pings while stalled: {stalled:?}"
    );
    // Drives answer: the loop runs and the pings come every 50 ms.
    let mut drives = Drives::open(&bus);
    // The first torque went out before the drives existed: answer it late, as a node would.
    std::thread::sleep(Duration::from_millis(200));
    drives.answer();
    let start = Instant::now();
    let mut running = Vec::new();
    while start.elapsed() < Duration::from_millis(1500) {
        drives.round(Duration::from_millis(5));
        running.extend(systemd.collect(Duration::from_millis(1)));
    }
    assert!(
        drives.torques > 100,
        "the loop did not run ({})",
        drives.torques
    );
    assert!(
        count(&running, "WATCHDOG=1") >= 10,
        "too few pings while running: {running:?}"
    );
    signal(&child, libc::SIGTERM);
    drives.serve_until(Duration::from_millis(500), |_| false);
    let (code, _, err) = finish(child, Duration::from_secs(10));
    let last = systemd.collect(Duration::from_millis(200));
    assert_eq!(code, Some(0), "{err}");
    assert!(last.iter().any(|m| m == "STOPPING=1"), "{last:?}");
}

#[test]
fn the_units_have_the_required_settings_and_pass_systemd_analyze() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/systemd");
    for unit in ["hopperd.service", "hopper-planner.service"] {
        let text = std::fs::read_to_string(dir.join(unit)).unwrap();
        for key in [
            "Type=notify",
            "WatchdogSec=",
            "CPUAffinity=",
            "LimitRTPRIO=",
            "LimitMEMLOCK=infinity",
            "Restart=on-failure",
            "RemoveIPC=no",
        ] {
            assert!(text.lines().any(|l| l.starts_with(key)), "{unit}: no {key}");
        }
    }
    // The planner's unit names the state directory its identified.toml is read from and saved in.
    let planner = std::fs::read_to_string(dir.join("hopper-planner.service")).unwrap();
    let exec = planner
        .lines()
        .find(|l| l.starts_with("ExecStart="))
        .unwrap();
    assert!(
        exec.contains("--identify on") && exec.contains("--state-dir /var/lib/hopper"),
        "{exec}"
    );
    assert!(planner.lines().any(|l| l == "StateDirectory=hopper"));
    let Ok(out) = Command::new("systemd-analyze")
        .arg("verify")
        .arg(dir.join("hopperd.service"))
        .arg(dir.join("hopper-planner.service"))
        .output()
    else {
        eprintln!("skipped: systemd-analyze is not installed");
        return;
    };
    let text =
        String::from_utf8_lossy(&out.stderr).into_owned() + &String::from_utf8_lossy(&out.stdout);
    // The binaries are not installed on a build machine; anything else is a unit error.
    let complaints: Vec<&str> = text
        .lines()
        .filter(|l| !l.contains("is not executable") && !l.trim().is_empty())
        .collect();
    assert!(complaints.is_empty(), "{complaints:#?}");
}
