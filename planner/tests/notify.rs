//! Under systemd (a fake NOTIFY_SOCKET here) hopper-planner says READY=1 once its ports are open,
//! pings WATCHDOG=1 while its loop goes round, and says STOPPING=1 on SIGTERM.
#![allow(clippy::unwrap_used)]

use std::os::unix::net::UnixDatagram;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[test]
fn the_planner_notifies_systemd_ready_watchdog_and_stopping() {
    let dir = std::env::temp_dir().join(format!("planner-notify-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let sock_path = dir.join("notify.sock");
    let sock = UnixDatagram::bind(&sock_path).unwrap();
    sock.set_read_timeout(Some(Duration::from_millis(200)))
        .unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_hopper-planner"))
        .env("NOTIFY_SOCKET", &sock_path)
        .env("WATCHDOG_USEC", "100000")
        .env(
            "HOPPER_IPC_PREFIX",
            format!("planner-notify-{}", std::process::id()),
        )
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut seen = Vec::new();
    let mut buf = [0u8; 256];
    let end = Instant::now() + Duration::from_secs(10);
    while Instant::now() < end && seen.iter().filter(|m| *m == "WATCHDOG=1").count() < 3 {
        if let Ok(n) = sock.recv(&mut buf) {
            seen.push(String::from_utf8_lossy(&buf[..n]).trim().to_string());
        }
    }
    // SAFETY: our own child's pid.
    unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    let status = child.wait().unwrap();
    while let Ok(n) = sock.recv(&mut buf) {
        seen.push(String::from_utf8_lossy(&buf[..n]).trim().to_string());
    }
    std::fs::remove_dir_all(&dir).unwrap();
    assert_eq!(status.code(), Some(0));
    assert_eq!(
        seen.first().map(String::as_str),
        Some("READY=1"),
        "{seen:?}"
    );
    assert!(
        seen.iter().filter(|m| *m == "WATCHDOG=1").count() >= 3,
        "{seen:?}"
    );
    assert_eq!(
        seen.last().map(String::as_str),
        Some("STOPPING=1"),
        "{seen:?}"
    );
}
