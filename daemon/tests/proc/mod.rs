//! Process-level test rig: hopperd as a child process on a `shm:` bus and an IPC prefix of its
//! own, the test acting as the three CAN nodes (answering each torque command with estimates,
//! as `hopper-sim --lockstep` does) and as the planner / operator over iceoryx2.
#![allow(dead_code, clippy::unwrap_used)] // shared by several test binaries; tests may unwrap

use can_driver::cansimple::{Message, decode};
use can_driver::layout::CanLayout;
use can_driver::{BusEvent, CanBus, open_bus};
use iceoryx2::port::client::Client;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use ipc_types::services::{self, Ipc};
use ipc_types::*;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// A name unique to this test process and `what` (shm bus and IPC prefix).
pub fn unique(what: &str) -> String {
    format!("t{}{what}", std::process::id())
}

pub fn hopperd(prefix: &str, args: &[&str]) -> Child {
    Command::new(env!("CARGO_BIN_EXE_hopperd"))
        .args(args)
        .env(services::PREFIX_ENV, prefix)
        .env("IOX2_LOG_LEVEL", "Error")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Waits for the child's exit (at most `timeout`), returns (code, stdout, stderr).
pub fn finish(mut child: Child, timeout: Duration) -> (Option<i32>, String, String) {
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > timeout {
            let _ = child.kill();
            break;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let out = child.wait_with_output().unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

pub fn signal(child: &Child, sig: i32) {
    // SAFETY: kill(2) on our own child's pid.
    unsafe {
        libc::kill(child.id() as i32, sig);
    }
}

/// The three encoder nodes and the actuator drive, scripted by the test.
pub struct Drives {
    pub bus: Box<dyn CanBus>,
    pub layout: CanLayout,
    /// Every message received from hopperd, in order.
    pub seen: Vec<Message>,
    /// Carriage position, rod compression and hip height the encoders report (in flight by
    /// default).
    pub la_m: f64,
    pub compression_m: f64,
    pub y_m: f64,
    /// Which of actuator, leg, body answer.
    pub answering: [bool; 3],
    /// The actuator's heartbeat axis error (a heartbeat goes with every answer).
    pub axis_error: u32,
    /// The leg encoder reports a NaN position (raw bytes: the codec refuses to encode one).
    pub nan_leg: bool,
    pub torques: u64,
}

impl Drives {
    pub fn open(bus: &str) -> Self {
        can_driver::shm::quiet_iceoryx2_logs();
        Self {
            bus: open_bus(&format!("shm:{bus}")).unwrap(),
            layout: CanLayout::embedded().unwrap(),
            seen: Vec::new(),
            la_m: 0.0,
            compression_m: 0.0,
            y_m: 0.6,
            answering: [true; 3],
            axis_error: 0,
            nan_leg: false,
            torques: 0,
        }
    }

    /// One set of estimates (and a heartbeat), as after a torque command.
    pub fn answer(&mut self) {
        let l = &self.layout;
        let est = |units: can_driver::units::AxisUnits, x: f64| Message::EncoderEstimates {
            pos_rev: units.rev_from_m(x) as f32,
            vel_rev_s: 0.0,
        };
        let nodes = [
            (
                l.actuator.node_id,
                est(l.actuator.units().unwrap(), self.la_m),
            ),
            (
                l.leg_encoder.node_id,
                est(l.leg_encoder.units().unwrap(), self.compression_m),
            ),
            (
                l.body_encoder.node_id,
                est(l.body_encoder.units().unwrap(), self.y_m),
            ),
        ];
        for (i, (id, m)) in nodes.into_iter().enumerate() {
            if !self.answering[i] {
                continue;
            }
            let mut f = m.encode(id).unwrap();
            if i == 1 && self.nan_leg {
                let mut data = *f.raw_data();
                data[..4].copy_from_slice(&f32::NAN.to_le_bytes());
                f = can_driver::CanFrame::new(f.id(), &data[..f.len()]).unwrap();
            }
            self.bus.send(&f).unwrap();
        }
        let hb = Message::Heartbeat {
            axis_error: self.axis_error,
            axis_state: 8,
            procedure_result: 0,
            trajectory_done: 0,
        };
        self.bus
            .send(&hb.encode(l.actuator.node_id).unwrap())
            .unwrap();
    }

    /// Receives for up to `wait`, answering every torque command; returns at the first one.
    pub fn round(&mut self, wait: Duration) -> bool {
        let deadline = Instant::now() + wait;
        while let Some(left) = deadline.checked_duration_since(Instant::now()) {
            let Ok(Some(BusEvent::Frame(f))) = self.bus.recv_timeout(left) else {
                continue;
            };
            let Ok((_, m)) = decode(&f) else { continue };
            self.seen.push(m);
            if matches!(m, Message::SetInputTorque { .. }) {
                self.torques += 1;
                self.answer();
                return true;
            }
        }
        false
    }

    /// Rounds until `done` holds (checked after each), at most `timeout`.
    pub fn serve_until(&mut self, timeout: Duration, mut done: impl FnMut(&Self) -> bool) -> bool {
        let deadline = Instant::now() + timeout;
        while Instant::now() < deadline {
            self.round(Duration::from_millis(100));
            if done(self) {
                return true;
            }
        }
        false
    }

    pub fn armed(&self) -> bool {
        self.seen.contains(&Message::SetAxisState { state: 8 })
    }
}

/// The test's side of the IPC channels.
pub struct Ipcs {
    pub events: Subscriber<Ipc, Event, ()>,
    pub state: Subscriber<Ipc, StateSample, ()>,
    pub plans: Publisher<Ipc, Plan, ()>,
    pub client: Client<Ipc, CommandRequest, (), CommandResponse, ()>,
    _node: Node<Ipc>,
}

impl Ipcs {
    pub fn open(prefix: &str) -> Self {
        can_driver::shm::quiet_iceoryx2_logs();
        let p = Some(prefix);
        let node = services::node().unwrap();
        let events = services::open_events_in(&node, p)
            .unwrap()
            .subscriber_builder()
            .create()
            .unwrap();
        let state = services::open_state_in(&node, p)
            .unwrap()
            .subscriber_builder()
            .create()
            .unwrap();
        let plans = services::open_plan_in(&node, p)
            .unwrap()
            .publisher_builder()
            .create()
            .unwrap();
        let client = services::open_command_in(&node, p)
            .unwrap()
            .client_builder()
            .create()
            .unwrap();
        Self {
            events,
            state,
            plans,
            client,
            _node: node,
        }
    }

    pub fn drain_events(&self) -> Vec<Event> {
        let mut v = Vec::new();
        while let Some(s) = self.events.receive().unwrap() {
            v.push(*s);
        }
        v
    }

    /// The newest state sample, if any came.
    pub fn last_state(&self) -> Option<StateSample> {
        let mut last = None;
        while let Some(s) = self.state.receive().unwrap() {
            last = Some(*s);
        }
        last
    }

    /// Sends `kind`, serving the drives until the answer comes (at most 10 s).
    pub fn command(&self, drives: &mut Drives, kind: CommandKind) -> CommandResponse {
        let pending = self
            .client
            .send_copy(CommandRequest::new(7, kind, 0.0))
            .unwrap();
        let deadline = Instant::now() + Duration::from_secs(10);
        while Instant::now() < deadline {
            if let Some(r) = pending.receive().unwrap() {
                assert_eq!(r.request_id, 7, "the client's request id comes back");
                return *r.payload();
            }
            drives.round(Duration::from_millis(20));
        }
        panic!("no response to {kind:?}");
    }
}

pub fn fault_reasons(events: &[Event]) -> Vec<(FaultReason, NodeCode)> {
    events
        .iter()
        .filter(|e| e.kind == EventKind::Fault.code())
        .map(|e| {
            (
                FaultReason::from_code(e.reason).unwrap(),
                NodeCode::from_code(e.node).unwrap(),
            )
        })
        .collect()
}

/// Makes `cmd`'s child user `nobody` (uid/gid 65534, no groups, no capabilities: uid 0 is left for
/// good) with RLIMIT_RTPRIO = 0 and RLIMIT_MEMLOCK = 0: a process without any real-time right.
/// Only root can drop to another user; callers skip otherwise.
pub fn as_nobody_without_rt_rights(cmd: &mut Command) {
    use std::os::unix::process::CommandExt;
    const NOBODY: u32 = 65534;
    // SAFETY: only async-signal-safe system calls between fork and exec.
    unsafe {
        cmd.pre_exec(|| {
            let zero = libc::rlimit {
                rlim_cur: 0,
                rlim_max: 0,
            };
            let ok = libc::setrlimit(libc::RLIMIT_RTPRIO, &zero) == 0
                && libc::setrlimit(libc::RLIMIT_MEMLOCK, &zero) == 0
                && libc::setgroups(0, std::ptr::null()) == 0
                && libc::setresgid(NOBODY, NOBODY, NOBODY) == 0
                // Leaving uid 0 for good clears the permitted and effective capabilities.
                && libc::setresuid(NOBODY, NOBODY, NOBODY) == 0;
            if ok {
                Ok(())
            } else {
                Err(std::io::Error::last_os_error())
            }
        });
    }
}
