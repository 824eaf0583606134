//! What the CLI tests that run the stack share: the `hopper` binary, its output, the stack's
//! executables, and waiting for a line of a child's stderr.
#![allow(dead_code, clippy::unwrap_used)] // each test binary uses part of it; tests may unwrap

use launcher::Binaries;
use serde_json::Value;
use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Output};
use std::time::Duration;

pub const HOPPER: &str = env!("CARGO_BIN_EXE_hopper");

pub fn hopper(args: &[&str]) -> Output {
    Command::new(HOPPER).args(args).output().unwrap()
}

/// The repository's config/ directory.
pub fn config_dir() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../config")
}

/// config/`can` written into `dir` with the simulated drive watchdog at 1 s of wall time instead
/// of 50 ms (a debug stack and a recorder on 2 busy cores stall that long).
pub fn write_slow_can(can: &str, dir: &std::path::Path) {
    let text = std::fs::read_to_string(config_dir().join(can)).unwrap();
    let slow = launcher::config::relaxed_can(&text, 1.0).unwrap();
    std::fs::write(dir.join(can), slow).unwrap();
}

pub fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

pub fn last_json(out: &Output) -> Value {
    let stdout = text(&out.stdout);
    let line = stdout.lines().last().unwrap_or_default();
    serde_json::from_str(line).unwrap_or_else(|e| panic!("not JSON: {line:?}: {e}"))
}

/// The stack's executables, built by cargo in this test's profile so they are never stale
/// (HOPPER_BIN_DIR: taken from there), as the stack tests do.
pub fn binaries() -> Binaries {
    if std::env::var_os(launcher::binaries::BIN_DIR_ENV).is_some() {
        return Binaries::find().unwrap();
    }
    Binaries::build(!cfg!(debug_assertions)).unwrap()
}

/// Waits for `needle` on the child's stderr (which is then drained into `log` by a thread).
pub fn wait_stderr(
    child: &mut Child,
    needle: &str,
    timeout: Duration,
) -> std::thread::JoinHandle<String> {
    let stderr = child.stderr.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    let wanted = needle.to_string();
    let h = std::thread::spawn(move || {
        let mut all = String::new();
        let mut told = false;
        for line in BufReader::new(stderr).lines() {
            let line = line.unwrap_or_default();
            if !told && line.contains(&wanted) {
                let _ = tx.send(());
                told = true;
            }
            all.push_str(&line);
            all.push('\n');
        }
        all
    });
    rx.recv_timeout(timeout)
        .unwrap_or_else(|_| panic!("no {needle:?} on stderr within {timeout:?}"));
    h
}

/// Kills and reaps the child when dropped (a failed assertion leaves no process behind).
pub struct KillOnDrop(pub Child);

impl Drop for KillOnDrop {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// A running `hopper log record --out <out> <args>`, started once it is recording.
pub struct Recorder {
    child: KillOnDrop,
    log: std::thread::JoinHandle<String>,
}

impl Recorder {
    pub fn start(out: &std::path::Path, args: &[&str]) -> Self {
        let mut child = KillOnDrop(
            Command::new(HOPPER)
                .args(["log", "record", "--out", out.to_str().unwrap()])
                .args(args)
                .stderr(std::process::Stdio::piped())
                .spawn()
                .unwrap(),
        );
        let log = wait_stderr(&mut child.0, "Ctrl-C stops", Duration::from_secs(20));
        Recorder { child, log }
    }

    /// Stops it as Ctrl-C would (SIGTERM); asserts it exits 0 and returns its stderr.
    pub fn stop(mut self) -> String {
        // SAFETY: plain signal to our own child.
        unsafe { libc::kill(self.child.0.id() as i32, libc::SIGTERM) };
        let status = self.child.0.wait().unwrap();
        let log = self.log.join().unwrap();
        assert!(status.success(), "log record: {status}\n{log}");
        log
    }
}

/// The stack in lock-step on `bus` with the hopperd config `config` and the study schedule.
pub fn start_stack(bus: &str, config: &std::path::Path, bins: &Binaries) -> launcher::Stack {
    let mut spec = launcher::StackSpec::new(bus);
    spec.config = Some(config.to_path_buf());
    spec.schedule =
        Some(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/study-apex.toml"));
    launcher::Stack::start(&spec, bins).unwrap()
}

/// Waits (up to 240 s) until the stack has made `hops` hops.
pub fn wait_hops(stack: &mut launcher::Stack, hops: usize) {
    stack
        .wait_for_hops(
            hops,
            Duration::from_secs(240),
            Duration::from_secs(5),
            &mut |_| {},
        )
        .unwrap();
}

/// The only test of a binary gets its own IPC namespace (`HOPPER_IPC_PREFIX` = `tag` + pid, set
/// before any thread of it runs) and an empty scratch directory; returns its shm bus and the
/// directory.
pub fn private_namespace(tag: &str) -> (String, std::path::PathBuf) {
    let pid = std::process::id();
    // SAFETY: called first in the only test of its binary; no thread of ours runs yet, and every
    // later reader (this process's iceoryx2 helpers and the child processes) sees the same value.
    unsafe { std::env::set_var(ipc_types::services::PREFIX_ENV, format!("{tag}{pid}")) };
    launcher::quiet_ipc_logs();
    let dir = std::env::temp_dir().join(format!("hopper-{tag}-{pid}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    (format!("shm:{tag}{pid}"), dir)
}

/// `hopper log record --config CONFIG` into `rec` while the stack on `config` hops `hops` times
/// in lock-step; the recorder's log.
pub fn record_hops(
    bus: &str,
    config: &std::path::Path,
    rec: &std::path::Path,
    hops: usize,
) -> String {
    let bins = binaries();
    let recorder = Recorder::start(rec, &["--config", config.to_str().unwrap()]);
    let mut stack = start_stack(bus, config, &bins);
    wait_hops(&mut stack, hops);
    let log = recorder.stop();
    let _ = stack.stop();
    log
}
