//! Shared by the hopper_sim_* tests (included with `#[path]`): start hopper-sim on a private shm
//! bus, talk to it as the controller would, read its final counters. The process is a
//! proc_rt::child::ChildProcess, as the launcher's.
#![allow(dead_code)] // each test file uses a part
#![allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report

use std::path::PathBuf;
use std::time::{Duration, Instant};

use can_driver::cansimple::{Message, axis_state, decode};
use can_driver::layout::{CanLayout, DEFAULT_CAN_TOML};
use can_driver::{BusEvent, CanBus, open_bus};
use proc_rt::child::ChildProcess;
use proc_rt::testing::unique_name;

pub const ACTUATOR: u8 = 1;
pub const LEG: u8 = 2;
pub const BODY: u8 = 3;

/// How long a run that should end may take before it is killed (a failure).
const EXIT_WAIT: Duration = Duration::from_secs(60);

/// A bus name no other test (or test run) uses.
pub fn unique_bus(tag: &str) -> String {
    format!("shm:{}", unique_name(&format!("hs-{tag}")))
}

/// The default layout with its watchdog replaced, written to a temporary file.
pub fn layout_file(tag: &str, watchdog_s: f64) -> (PathBuf, CanLayout) {
    let text = DEFAULT_CAN_TOML.replacen(
        "watchdog_s = 0.05",
        &format!("watchdog_s = {watchdog_s}"),
        1,
    );
    assert_ne!(
        text, DEFAULT_CAN_TOML,
        "the default layout changed its watchdog line"
    );
    let path = std::env::temp_dir().join(format!(
        "{}.toml",
        unique_name(&format!("hopper-sim-{tag}"))
    ));
    std::fs::write(&path, &text).unwrap();
    let layout = CanLayout::from_toml_str(&text, "test").unwrap();
    (path, layout)
}

/// hopper-sim run with `args` to its exit (killed after a minute): exit code and stderr.
pub fn exit_of(args: &[&str]) -> (Option<i32>, String) {
    let out = spawn(args).wait(EXIT_WAIT);
    (out.code(), out.stderr_tail)
}

fn spawn(args: &[&str]) -> ChildProcess {
    let args: Vec<String> = args.iter().map(|a| a.to_string()).collect();
    ChildProcess::spawn(
        "hopper-sim",
        env!("CARGO_BIN_EXE_hopper-sim").as_ref(),
        &args,
        &[],
    )
    .unwrap()
}

/// A running hopper-sim (`--stats-json`); killed if the test panics.
pub struct Sim(ChildProcess);

impl Sim {
    pub fn spawn(bus: &str, extra: &[&str]) -> Sim {
        Sim(spawn(&[&["--bus", bus, "--stats-json"], extra].concat()))
    }

    pub fn terminate(&self) {
        self.0.terminate();
    }

    /// Wait for the exit (SIGTERM first when `stop`); the exit code, the JSON stats and stderr.
    pub fn finish(self, stop: bool) -> (Option<i32>, serde_json::Value, String) {
        let out = if stop {
            self.0.stop(EXIT_WAIT)
        } else {
            self.0.wait(EXIT_WAIT)
        };
        let stats = serde_json::from_str(out.stdout.trim()).unwrap_or(serde_json::Value::Null);
        (out.code(), stats, out.stderr_tail)
    }
}

/// hopper-sim on a bus of its own with the default layout at another drive watchdog, and the
/// controller's end of the bus (opened first, so no frame of the run is missed).
pub struct Session {
    pub bus: String,
    pub layout: CanLayout,
    pub client: Client,
    pub sim: Sim,
    layout_path: PathBuf,
}

impl Session {
    /// `args` go to hopper-sim after `--bus`, `--stats-json` and `--can-config`.
    pub fn start(tag: &str, watchdog_s: f64, args: &[&str]) -> Session {
        let bus = unique_bus(tag);
        let (layout_path, layout) = layout_file(tag, watchdog_s);
        let client = Client::open(&bus);
        // The idealised robot, whose estimates are a reference plant's state (hopper-sim's
        // default is the robot profile).
        let can_config = [
            "--can-config",
            layout_path.to_str().unwrap(),
            "--realism",
            "ideal",
        ];
        let sim = Sim::spawn(&bus, &[&can_config[..], args].concat());
        Session {
            bus,
            layout,
            client,
            sim,
            layout_path,
        }
    }

    /// Waits (20 s at most) for a message `pred` accepts, then arms the actuator (closed loop).
    pub fn arm_after(&mut self, what: &str, pred: impl FnMut(u8, &Message) -> bool) {
        self.client.wait_for(what, Duration::from_secs(20), pred);
        self.client.arm();
    }

    /// [`Sim::finish`], and the layout file removed.
    pub fn finish(self, stop: bool) -> (Option<i32>, serde_json::Value, String) {
        let _ = std::fs::remove_file(&self.layout_path);
        self.sim.finish(stop)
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

    /// Set_Axis_State(closed loop) to the actuator.
    pub fn arm(&mut self) {
        self.send(
            ACTUATOR,
            Message::SetAxisState {
                state: axis_state::CLOSED_LOOP_CONTROL,
            },
        );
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
