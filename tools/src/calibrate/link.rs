//! `hopper calibrate`'s side of the bus: a 1 kHz loop that sends the actuator one torque command
//! a cycle (zero while idle: an idle ODrive ignores it, and a lock-step hopper-sim takes it as its
//! clock, as it takes hopperd's) and keeps the last estimate, heartbeat and error of each node.
//!
//! Armed, the torque sent is the procedure's plus a viscous damper on the actuator's own speed
//! ([`Link::set_damping`]): the carriage on its spring rings for seconds otherwise (ζ ≈ 0.01 on
//! Hopper C), and a ringing robot has no zero to read.
//!
//! Every cycle checks what must stop the procedure at once: an axis error, a node's estimates
//! silent for [`STALE_CYCLES`], a command for our actuator that we did not send (a second
//! controller: hopperd?), SIGINT/SIGTERM. [`Link::disarm`] idles the drive and waits for its
//! heartbeat to say so; dropping an armed link sends zero torque and IDLE, so that no path out of
//! the procedure, a panic included, leaves the drive armed.

use can_driver::cansimple::{Message, axis_state, decode};
use can_driver::layout::CanLayout;
use can_driver::{BusEvent, CanBus};
use std::time::{Duration, Instant};

/// Cycles without an estimate from a node before the procedure stops (50 ms at 1 kHz).
pub const STALE_CYCLES: u64 = 50;
/// How long a drive may take to confirm closed loop or idle, in cycles.
pub const STATE_TIMEOUT_CYCLES: u64 = 500;
/// The loop's period.
pub const PERIOD_S: f64 = 0.001;

/// What was last heard from one node (positions in encoder revolutions).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Seen {
    pub node_id: u8,
    pub pos_rev: f64,
    pub vel_rev_s: f64,
    /// The cycle of the last estimate (None: never).
    pub estimate_cycle: Option<u64>,
    pub axis_state: Option<u8>,
    pub axis_error: u32,
}

/// The three nodes, in the calibration's order: actuator, leg encoder, body encoder.
pub const ACTUATOR: usize = 0;
pub const LEG: usize = 1;
pub const BODY: usize = 2;

pub struct Link {
    bus: Box<dyn CanBus>,
    pub nodes: [Seen; 3],
    torque_nm: f64,
    /// N·m per rev/s of the actuator's speed, and the most torque sent either way.
    damping_nm_per_rev_s: f64,
    max_torque_nm: f64,
    armed: bool,
    pub cycle: u64,
    next: Instant,
    /// A command for our actuator seen on the bus (not ours): its description.
    foreign: Option<String>,
}

impl Link {
    pub fn new(bus: Box<dyn CanBus>, layout: &CanLayout) -> Self {
        let seen = |node_id| Seen {
            node_id,
            ..Seen::default()
        };
        Self {
            bus,
            nodes: [
                seen(layout.actuator.node_id),
                seen(layout.leg_encoder.node_id),
                seen(layout.body_encoder.node_id),
            ],
            torque_nm: 0.0,
            damping_nm_per_rev_s: 0.0,
            max_torque_nm: 0.0,
            armed: false,
            cycle: 0,
            next: Instant::now(),
            foreign: None,
        }
    }

    /// The torque (N·m, the motor's sense) sent from the next cycle on.
    pub fn set_torque_nm(&mut self, torque_nm: f64) {
        self.torque_nm = torque_nm;
    }

    /// The damper on the actuator's speed (N·m per rev/s, ≥ 0) and the bound of the torque sent.
    pub fn set_damping(&mut self, nm_per_rev_s: f64, max_torque_nm: f64) {
        self.damping_nm_per_rev_s = nm_per_rev_s.max(0.0);
        self.max_torque_nm = max_torque_nm.abs();
    }

    /// What goes out this cycle: zero unless armed; armed, the procedure's torque and the damper.
    fn torque_out_nm(&self) -> f64 {
        if !self.armed {
            return 0.0;
        }
        let damped = self.torque_nm - self.damping_nm_per_rev_s * self.nodes[ACTUATOR].vel_rev_s;
        let limit = self.max_torque_nm.max(self.torque_nm.abs());
        if damped.is_finite() {
            damped.clamp(-limit, limit)
        } else {
            0.0
        }
    }

    /// One cycle: the torque command out, what came in until the next deadline, the checks.
    pub fn tick(&mut self) -> Result<(), String> {
        self.step()?;
        self.check()
    }

    /// One cycle without the checks (the way out: disarming must go on through them).
    fn step(&mut self) -> Result<(), String> {
        let cmd = Message::SetInputTorque {
            torque_nm: self.torque_out_nm() as f32,
        };
        self.send(cmd)?;
        self.cycle += 1;
        let period = Duration::from_secs_f64(PERIOD_S);
        self.next += period;
        let now = Instant::now();
        if self.next < now {
            self.next = now + period; // a stall: start afresh, never catch up in a burst
        }
        loop {
            let now = Instant::now();
            if now >= self.next {
                break;
            }
            match self.bus.recv_timeout(self.next - now) {
                Ok(Some(event)) => self.take(&event),
                Ok(None) => {}
                Err(e) => return Err(format!("receiving from {}: {e}", self.bus.name())),
            }
        }
        Ok(())
    }

    /// `n` cycles.
    pub fn run(&mut self, n: u64) -> Result<(), String> {
        for _ in 0..n {
            self.tick()?;
        }
        Ok(())
    }

    fn send(&mut self, m: Message) -> Result<(), String> {
        let id = self.nodes[ACTUATOR].node_id;
        let frame = m.encode(id).map_err(|e| format!("encoding {m}: {e}"))?;
        self.bus
            .send(&frame)
            .map_err(|e| format!("sending {m} to node {id} on {}: {e}", self.bus.name()))
    }

    fn take(&mut self, event: &BusEvent) {
        let BusEvent::Frame(frame) = event else {
            return;
        };
        let Ok((id, message)) = decode(frame) else {
            return;
        };
        let Some(node) = self.nodes.iter_mut().find(|n| n.node_id == id) else {
            return;
        };
        match message {
            Message::EncoderEstimates { pos_rev, vel_rev_s } => {
                node.pos_rev = f64::from(pos_rev);
                node.vel_rev_s = f64::from(vel_rev_s);
                node.estimate_cycle = Some(self.cycle);
            }
            Message::Heartbeat {
                axis_error,
                axis_state,
                ..
            } => {
                node.axis_state = Some(axis_state);
                node.axis_error |= axis_error;
            }
            m @ (Message::SetInputTorque { .. } | Message::SetAxisState { .. }) => {
                self.foreign = Some(format!("{m} for node {id}"));
            }
            _ => {}
        }
    }

    /// Whatever must stop the procedure now.
    fn check(&self) -> Result<(), String> {
        if proc_rt::signals::stop_requested() {
            return Err("interrupted (SIGINT/SIGTERM)".into());
        }
        if let Some(f) = &self.foreign {
            return Err(format!(
                "another controller is on the bus ({f}, not sent by hopper calibrate): stop \
                 hopperd (systemctl stop hopperd) before calibrating"
            ));
        }
        for n in &self.nodes {
            if n.axis_error != 0 {
                return Err(format!(
                    "node {} reports axis error 0x{:X} (odrivetool dump_errors; docs/hardware.md §5)",
                    n.node_id, n.axis_error
                ));
            }
            let silent = self.cycle - n.estimate_cycle.unwrap_or(0);
            if self.cycle > STALE_CYCLES && silent > STALE_CYCLES {
                return Err(format!(
                    "no encoder estimate from node {} for {silent} ms (power, wiring, its \
                     encoder_msg_rate_ms)",
                    n.node_id
                ));
            }
        }
        Ok(())
    }

    /// Closed loop at zero torque, confirmed by the actuator's heartbeat.
    pub fn arm(&mut self) -> Result<(), String> {
        self.torque_nm = 0.0;
        self.armed = true;
        self.nodes[ACTUATOR].axis_state = None;
        self.send(Message::SetAxisState {
            state: axis_state::CLOSED_LOOP_CONTROL,
        })?;
        self.wait_state(axis_state::CLOSED_LOOP_CONTROL, "closed loop", true)
    }

    /// Zero torque and IDLE, confirmed by the actuator's heartbeat.
    pub fn disarm(&mut self) -> Result<(), String> {
        self.torque_nm = 0.0;
        self.nodes[ACTUATOR].axis_state = None;
        self.send(Message::SetAxisState {
            state: axis_state::IDLE,
        })?;
        self.armed = false;
        self.wait_state(axis_state::IDLE, "idle", false)
    }

    fn wait_state(&mut self, state: u32, what: &str, checked: bool) -> Result<(), String> {
        for _ in 0..STATE_TIMEOUT_CYCLES {
            if checked {
                self.tick()?;
            } else {
                self.step()?;
            }
            if self.nodes[ACTUATOR].axis_state.map(u32::from) == Some(state) {
                return Ok(());
            }
        }
        Err(format!(
            "the actuator (node {}) did not report {what} within {} ms (last state {:?})",
            self.nodes[ACTUATOR].node_id, STATE_TIMEOUT_CYCLES, self.nodes[ACTUATOR].axis_state
        ))
    }

    pub fn is_armed(&self) -> bool {
        self.armed
    }
}

impl Drop for Link {
    /// Best effort on a path that skipped [`Link::disarm`] (a panic): zero torque, then IDLE.
    fn drop(&mut self) {
        if self.armed {
            let _ = self.send(Message::SetInputTorque { torque_nm: 0.0 });
            let _ = self.send(Message::SetAxisState {
                state: axis_state::IDLE,
            });
        }
    }
}
