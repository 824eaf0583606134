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
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;
use ipc_types::services::{self, Ipc};
use ipc_types::*;
use proc_rt::child::ChildProcess;
use std::process::Command;
use std::time::{Duration, Instant};

/// A name unique to this test process and `what` (shm bus and IPC prefix).
pub fn unique(what: &str) -> String {
    proc_rt::testing::unique_name(what)
}

pub fn hopperd(prefix: &str, args: &[&str]) -> ChildProcess {
    hopperd_with(prefix, args, Vec::new())
}

/// [`hopperd`] with more environment.
pub fn hopperd_with(prefix: &str, args: &[&str], mut env: Vec<(String, String)>) -> ChildProcess {
    env.push((services::PREFIX_ENV.into(), prefix.into()));
    env.push(("IOX2_LOG_LEVEL".into(), "Error".into()));
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_hopperd"));
    cmd.args(args).envs(env);
    ChildProcess::spawn_command("hopperd", cmd).unwrap()
}

/// Waits for the child's exit (at most `timeout`, then it is killed), returns (code, stdout,
/// stderr).
pub fn finish(child: ChildProcess, timeout: Duration) -> (Option<i32>, String, String) {
    let out = child.wait(timeout);
    (out.code(), out.stdout, out.stderr_tail)
}

pub fn signal(child: &ChildProcess, sig: i32) {
    child.signal(sig);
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
    /// The actuator's axis state, as the last Set_Axis_State set it (its heartbeat reports it).
    pub axis_state: u8,
    /// Whether the actuator sends its heartbeat.
    pub heartbeats: bool,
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
            axis_state: 1,
            heartbeats: true,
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
        if !self.heartbeats {
            return;
        }
        let hb = Message::Heartbeat {
            axis_error: self.axis_error,
            axis_state: self.axis_state,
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
            // Clear_Errors clears the latched error, as ODrive does (a test that set it by hand
            // and cleared it later raced hopperd reading the old heartbeat after its reset).
            if matches!(m, Message::ClearErrors { .. }) {
                self.axis_error = 0;
            }
            // A drive with an error latched refuses closed loop, as ODrive does.
            if let Message::SetAxisState { state } = m
                && (state != 8 || self.axis_error == 0)
            {
                self.axis_state = state as u8;
            }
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

    /// Rounds until hopperd has sent more than `n` torque commands beyond those seen so far (its
    /// cycles), at most `timeout`.
    pub fn serve_torques(&mut self, timeout: Duration, n: u64) -> bool {
        let from = self.torques;
        self.serve_until(timeout, |d| d.torques > from + n)
    }

    /// Whether hopperd has sent Clear_Errors (after an accepted reset).
    pub fn saw_clear_errors(&self) -> bool {
        self.seen
            .iter()
            .any(|m| matches!(m, Message::ClearErrors { .. }))
    }

    pub fn armed(&self) -> bool {
        self.seen.contains(&Message::SetAxisState { state: 8 })
    }
}

/// A subscriber of the service `factory` opened, with iceoryx2's default queue.
fn subscriber<T: std::fmt::Debug + ZeroCopySend>(
    factory: Result<PubSubFactory<Ipc, T, ()>, services::ServiceError>,
) -> Subscriber<Ipc, T, ()> {
    factory.unwrap().subscriber_builder().create().unwrap()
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
        let events = subscriber(services::open_events_in(&node, p));
        let state = subscriber(services::open_state_in(&node, p));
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

/// Serves the drives until hopperd reports a fault (or `timeout`): the events seen by then.
pub fn events_until_fault(ipc: &Ipcs, drives: &mut Drives, timeout: Duration) -> Vec<Event> {
    let mut events = Vec::new();
    drives.serve_until(timeout, |_| {
        events.extend(ipc.drain_events());
        !fault_reasons(&events).is_empty()
    });
    events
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
