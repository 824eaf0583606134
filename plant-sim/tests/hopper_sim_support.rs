//! Shared by the hopper_sim_* tests (included with `#[path]`): start hopper-sim on a private shm
//! bus, talk to it as the controller would, read its final counters.
#![allow(dead_code)] // each test file uses a part
#![allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report

use std::io::Read;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

use can_driver::cansimple::{Message, decode};
use can_driver::layout::{CanLayout, DEFAULT_CAN_TOML};
use can_driver::{BusEvent, CanBus, open_bus};

pub const ACTUATOR: u8 = 1;
pub const LEG: u8 = 2;
pub const BODY: u8 = 3;

static NEXT: AtomicU32 = AtomicU32::new(0);

/// A bus name no other test (or test run) uses.
pub fn unique_bus(tag: &str) -> String {
    let n = NEXT.fetch_add(1, Ordering::Relaxed);
    format!("shm:hs-{tag}-{}-{n}", std::process::id())
}

/// The default layout with its watchdog replaced, written to a temporary file.
pub fn layout_file(tag: &str, watchdog_s: f64) -> (std::path::PathBuf, CanLayout) {
    let text = DEFAULT_CAN_TOML.replacen(
        "watchdog_s = 0.05",
        &format!("watchdog_s = {watchdog_s}"),
        1,
    );
    assert_ne!(
        text, DEFAULT_CAN_TOML,
        "the default layout changed its watchdog line"
    );
    let path = std::env::temp_dir().join(format!("hopper-sim-{tag}-{}.toml", std::process::id()));
    std::fs::write(&path, &text).unwrap();
    let layout = CanLayout::from_toml_str(&text, "test").unwrap();
    (path, layout)
}

/// A running hopper-sim; killed if the test panics.
pub struct Sim {
    child: Option<Child>,
}

impl Sim {
    pub fn spawn(bus: &str, extra: &[&str]) -> Sim {
        let child = Command::new(env!("CARGO_BIN_EXE_hopper-sim"))
            .args(["--bus", bus, "--stats-json"])
            .args(extra)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        Sim { child: Some(child) }
    }

    pub fn terminate(&self) {
        if let Some(c) = &self.child {
            // SAFETY: plain kill(2) on our own child's pid.
            unsafe {
                libc::kill(c.id() as libc::pid_t, libc::SIGTERM);
            }
        }
    }

    /// Wait for the exit (SIGTERM first when `stop`); the exit code, the JSON stats and stderr.
    pub fn finish(mut self, stop: bool) -> (Option<i32>, serde_json::Value, String) {
        if stop {
            self.terminate();
        }
        let mut child = self.child.take().unwrap();
        let status = child.wait().unwrap();
        let (mut out, mut err) = (String::new(), String::new());
        child
            .stdout
            .take()
            .unwrap()
            .read_to_string(&mut out)
            .unwrap();
        child
            .stderr
            .take()
            .unwrap()
            .read_to_string(&mut err)
            .unwrap();
        let stats = serde_json::from_str(out.trim()).unwrap_or(serde_json::Value::Null);
        (status.code(), stats, err)
    }
}

impl Drop for Sim {
    fn drop(&mut self) {
        if let Some(c) = &mut self.child {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// The client end: the controller's view of the bus.
pub struct Client {
    pub bus: Box<dyn CanBus>,
}

impl Client {
    pub fn open(bus: &str) -> Client {
        Client {
            bus: open_bus(bus).unwrap(),
        }
    }

    pub fn send(&mut self, node: u8, msg: Message) {
        self.bus.send(&msg.encode(node).unwrap()).unwrap();
    }

    /// The next decodable CANSimple message within `timeout`.
    pub fn next(&mut self, timeout: Duration) -> Option<(u8, Message)> {
        let deadline = Instant::now() + timeout;
        loop {
            let left = deadline.checked_duration_since(Instant::now())?;
            match self.bus.recv_timeout(left).unwrap() {
                Some(BusEvent::Frame(f)) => {
                    if let Ok(m) = decode(&f) {
                        return Some(m);
                    }
                }
                Some(_) => {}
                None => return None,
            }
        }
    }

    /// Wait until `pred` holds for a message; panics with `what` after `timeout`.
    pub fn wait_for(
        &mut self,
        what: &str,
        timeout: Duration,
        mut pred: impl FnMut(u8, &Message) -> bool,
    ) -> (u8, Message) {
        let deadline = Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.next(left) {
                Some((n, m)) if pred(n, &m) => return (n, m),
                Some(_) => {}
                None => panic!("no {what} within {timeout:?}"),
            }
        }
    }
}

pub fn u64_at(stats: &serde_json::Value, path: &[&str]) -> u64 {
    let mut v = stats;
    for p in path {
        v = &v[*p];
    }
    v.as_u64()
        .unwrap_or_else(|| panic!("stats has no {path:?}: {stats}"))
}
