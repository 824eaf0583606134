//! systemd notification at process level, with the test as the service manager (a unix
//! datagram socket given as NOTIFY_SOCKET): READY=1 once the loop runs, WATCHDOG=1 only while
//! the loop advances (a lock-step loop whose drives are silent stalls), STOPPING=1 on SIGTERM.
#![allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)

mod proc;

use proc::*;
use std::os::unix::net::UnixDatagram;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Datagrams received within `d`, one string each.
fn collect(sock: &UnixDatagram, d: Duration) -> Vec<String> {
    let mut v = Vec::new();
    let deadline = Instant::now() + d;
    let mut buf = [0u8; 256];
    while let Some(left) = deadline.checked_duration_since(Instant::now()) {
        sock.set_read_timeout(Some(left.max(Duration::from_millis(1))))
            .unwrap();
        if let Ok(n) = sock.recv(&mut buf) {
            v.push(String::from_utf8_lossy(&buf[..n]).trim().to_string());
        }
    }
    v
}

fn count(msgs: &[String], what: &str) -> usize {
    msgs.iter().filter(|m| m.as_str() == what).count()
}

#[test]
fn watchdog_pings_only_while_the_loop_advances() {
    let (bus, prefix) = (unique("wdog"), unique("wdog"));
    let path = std::env::temp_dir().join(format!("{}.notify", unique("wdog")));
    let _ = std::fs::remove_file(&path);
    let sock = UnixDatagram::bind(&path).unwrap();
    let child = Command::new(env!("CARGO_BIN_EXE_hopperd"))
        .args([
            "--bus",
            &format!("shm:{bus}"),
            "--lockstep",
            "--allow-non-rt",
        ])
        .args(["--lockstep-timeout-s", "30"])
        .env(ipc_types::services::PREFIX_ENV, &prefix)
        .env("NOTIFY_SOCKET", &path)
        .env("WATCHDOG_USEC", "100000")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // No drives: the first cycle sends its torque and waits for estimates that never come.
    let stalled = collect(&sock, Duration::from_millis(1500));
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
        running.extend(collect(&sock, Duration::from_millis(1)));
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
    let last = collect(&sock, Duration::from_millis(200));
    assert_eq!(code, Some(0), "{err}");
    assert!(last.iter().any(|m| m == "STOPPING=1"), "{last:?}");
    let _ = std::fs::remove_file(&path);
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
