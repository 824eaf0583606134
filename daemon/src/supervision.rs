//! Drive and bus supervision: what hopperd watches besides the encoder estimates.
//!
//! - **Heartbeats** of the drives (the actuator; on the planar robot also the leg-angle axis):
//!   their age in cycles, the axis state and the axis error they report.
//! - **Get_Error**: hopperd asks every drive for its active errors every `get_error_period_s`
//!   (a remote frame; ODrive's heartbeat has been seen reporting no error after a motor was
//!   unplugged, Get_Error does report it).
//! - **Get_Iq** of the actuator: the measured current against the command of the last two cycles.
//! - **Foreign commands**: a Set_Input_Torque or Set_Axis_State for one of our drives that this
//!   hopperd did not send (it never receives its own frames: SocketCAN does not loop them back to
//!   the sending socket, and hopperd's two shm nodes ignore each other).
//! - **The bus**: bus-off, and the rate of error frames.
//!
//! **Arming.** `Arm` is refused (`NotReady`) until every drive has sent a heartbeat that is fresh
//! and reports no error, no Get_Error answer reports one, the bus is not off and no foreign
//! command was seen since the last reset. Once armed, the drives are asked into closed loop
//! (Set_Axis_State CLOSED_LOOP, sent again every heartbeat period) until each one's heartbeat
//! reports it; only then may the phase machine start the flight. A drive that has not confirmed
//! within `closed_loop_timeout_s` is a fault ([`FaultReason::ArmTimeout`]).
//!
//! **While active** (armed, flight, stance), each of these is a fault, in this order: bus-off, too
//! many error frames, a foreign command, a heartbeat older than the limit, a heartbeat axis error,
//! a Get_Error with bits set, an axis state other than closed loop (once confirmed), the closed-
//! loop timeout, and the measured current further than `iq_tolerance_a` from the command for
//! `iq_mismatch_s`. Nothing here allocates.

use crate::phase::Fault;
use can_driver::BusErrorKind;
use can_driver::cansimple::{Decoded, Message, NodeRole, axis_state};
use can_driver::layout::CanLayout;
use can_driver::units::AxisUnits;
use ipc_types::{FaultReason, NodeCode};

/// The limits, in cycles of the control period (from the daemon config and the CAN layout).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WatchLimits {
    /// A drive's heartbeat may be this many cycles old.
    pub stale_heartbeat_cycles: u32,
    /// One heartbeat period: Set_Axis_State is sent again this often while unconfirmed.
    pub heartbeat_cycles: u32,
    pub closed_loop_timeout_cycles: u32,
    /// Get_Error is asked of every drive this often.
    pub get_error_cycles: u32,
    pub iq_tolerance_a: f64,
    pub iq_mismatch_cycles: u32,
    /// Error frames are counted over windows of this many cycles ...
    pub error_window_cycles: u32,
    /// ... and more than this many in one window are a fault.
    pub error_frames_max: u32,
}

/// What the supervisor knows of one drive.
#[derive(Debug, Clone, Copy, PartialEq)]
struct DriveSlot {
    node_id: u8,
    node: NodeCode,
    heard: bool,
    /// Cycles since its last heartbeat.
    age_cycles: u32,
    axis_state: u8,
    /// A heartbeat came since the last arming (only such a one may confirm closed loop).
    heard_since_arming: bool,
    /// The last Get_Error answer's active errors.
    active_errors: u32,
}

impl DriveSlot {
    fn new(node_id: u8, node: NodeCode) -> Self {
        Self {
            node_id,
            node,
            heard: false,
            age_cycles: 0,
            axis_state: 0,
            heard_since_arming: false,
            active_errors: 0,
        }
    }

    fn closed_loop(&self) -> bool {
        u32::from(self.axis_state) == axis_state::CLOSED_LOOP_CONTROL
    }
}

fn fault(reason: FaultReason, node: NodeCode, value: f64) -> Fault {
    Fault {
        reason,
        node,
        value,
    }
}

/// Where the arming stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Arming {
    /// Drives not enabled.
    Off,
    /// Asked into closed loop this many cycles ago, not every drive has confirmed.
    Waiting(u32),
    /// Every drive's heartbeat has reported closed loop since the arming.
    Confirmed,
}

/// The supervisor of the drives and the bus.
#[derive(Debug, Clone)]
pub struct DriveWatch {
    limits: WatchLimits,
    drives: [DriveSlot; 2],
    /// Drives in use: 1 (1D) or 2 (planar: the leg-angle axis too).
    n: usize,
    actuator_units: AxisUnits,
    /// The actuator's Get_Iq measurement of this cycle (model amperes), if one came, and the
    /// last one.
    iq_a: Option<f64>,
    last_iq_a: f64,
    /// The currents commanded in the last two cycles (newest first).
    sent_a: [f64; 2],
    /// The cycle since which every Get_Iq missed the command (while active).
    mismatch_since: Option<u64>,
    /// The first foreign command seen (the node it addressed), since the last reset.
    foreign: Option<u8>,
    bus_off: bool,
    /// A bus-off not yet reported (so an idle hopperd latches it as well).
    bus_off_new: bool,
    window_errors: u32,
    window_age: u32,
    /// More error frames than the limit in a window: the count.
    error_burst: Option<u32>,
    arming: Arming,
    cycle: u64,
}

impl DriveWatch {
    /// The actuator of `layout`, and with `planar` its leg-angle axis.
    pub fn new(layout: &CanLayout, planar: bool, limits: WatchLimits) -> Result<Self, String> {
        let units = layout.actuator.units().map_err(|e| e.to_string())?;
        let mut drives = [DriveSlot::new(layout.actuator.node_id, NodeCode::Actuator); 2];
        let mut n = 1;
        if planar {
            let axis = layout
                .leg_angle
                .ok_or("CAN layout: the planar robot needs a [leg_angle] section")?;
            drives[1] = DriveSlot::new(axis.node_id, NodeCode::LegAngle);
            n = 2;
        }
        Ok(Self {
            limits,
            drives,
            n,
            actuator_units: units,
            iq_a: None,
            last_iq_a: 0.0,
            sent_a: [0.0; 2],
            mismatch_since: None,
            foreign: None,
            bus_off: false,
            bus_off_new: false,
            window_errors: 0,
            window_age: 0,
            error_burst: None,
            arming: Arming::Off,
            cycle: 0,
        })
    }

    fn drives(&self) -> &[DriveSlot] {
        &self.drives[..self.n]
    }

    fn slot_mut(&mut self, node_id: u8) -> Option<&mut DriveSlot> {
        self.drives[..self.n]
            .iter_mut()
            .find(|d| d.node_id == node_id)
    }

    /// One decoded message from the bus (a frame this hopperd did not send).
    pub fn on_decoded(&mut self, d: &Decoded) {
        let is_drive = matches!(d.role, NodeRole::Actuator | NodeRole::LegAngle);
        match d.message {
            // Its axis error is the estimator's (every node's heartbeat): see crate::safety.
            Message::Heartbeat { axis_state, .. } => {
                if let Some(s) = self.slot_mut(d.node_id) {
                    s.heard = true;
                    s.heard_since_arming = true;
                    s.age_cycles = 0;
                    s.axis_state = axis_state;
                }
            }
            Message::Error { active_errors, .. } => {
                if let Some(s) = self.slot_mut(d.node_id) {
                    s.active_errors = active_errors;
                }
            }
            Message::Iq { measured_a, .. } if d.role == NodeRole::Actuator => {
                let a = self
                    .actuator_units
                    .model_current_a_from_iq_a(f64::from(measured_a));
                self.iq_a = Some(a);
            }
            Message::SetInputTorque { .. } | Message::SetAxisState { .. } if is_drive => {
                self.foreign.get_or_insert(d.node_id);
            }
            _ => {}
        }
    }

    /// A bus-off reported by the controller.
    pub fn on_bus_off(&mut self) {
        if !self.bus_off {
            self.bus_off_new = true;
        }
        self.bus_off = true;
    }

    /// An error frame of class `kind`; "restarted" ends a bus-off.
    pub fn on_bus_error(&mut self, kind: BusErrorKind) {
        if kind == BusErrorKind::Restarted {
            self.bus_off = false;
            return;
        }
        self.window_errors = self.window_errors.saturating_add(1);
        if self.window_errors > self.limits.error_frames_max {
            self.error_burst.get_or_insert(self.window_errors);
        }
    }

    /// A bus-off not reported yet: the fault to latch even when idle. Reported once.
    pub fn take_new_bus_off(&mut self) -> Option<Fault> {
        std::mem::take(&mut self.bus_off_new)
            .then(|| fault(FaultReason::BusOff, NodeCode::None, 0.0))
    }

    /// Why `Arm` must be refused now, if it must.
    pub fn not_ready(&self) -> Option<Fault> {
        if self.bus_off {
            return Some(fault(FaultReason::BusOff, NodeCode::None, 0.0));
        }
        if let Some(id) = self.foreign {
            return Some(fault(
                FaultReason::ForeignCommand,
                NodeCode::None,
                f64::from(id),
            ));
        }
        self.drive_fault(false)
    }

    /// The first drive fault of the heartbeats and Get_Error answers; with `confirmed`, a drive
    /// not in closed loop is one. (A heartbeat's axis error is checked with the estimates, for
    /// every node: [`crate::safety::Safety::check_inputs`].)
    fn drive_fault(&self, confirmed: bool) -> Option<Fault> {
        let limit = self.limits.stale_heartbeat_cycles;
        for s in self.drives() {
            if !s.heard || s.age_cycles > limit {
                // Never heard: −1.
                let age = if s.heard {
                    f64::from(s.age_cycles)
                } else {
                    -1.0
                };
                return Some(fault(FaultReason::StaleHeartbeat, s.node, age));
            }
            if s.active_errors != 0 {
                return Some(fault(
                    FaultReason::DriveError,
                    s.node,
                    f64::from(s.active_errors),
                ));
            }
            if confirmed && !s.closed_loop() {
                return Some(fault(
                    FaultReason::AxisNotClosedLoop,
                    s.node,
                    f64::from(s.axis_state),
                ));
            }
        }
        None
    }

    /// The fault of an active cycle (armed, flight, stance), if any.
    pub fn check(&self) -> Option<Fault> {
        if self.bus_off {
            return Some(fault(FaultReason::BusOff, NodeCode::None, 0.0));
        }
        if let Some(n) = self.error_burst {
            return Some(fault(FaultReason::BusErrors, NodeCode::None, f64::from(n)));
        }
        if let Some(id) = self.foreign {
            let node = self
                .drives()
                .iter()
                .find(|d| d.node_id == id)
                .map_or(NodeCode::None, |d| d.node);
            return Some(fault(FaultReason::ForeignCommand, node, f64::from(id)));
        }
        let confirmed = self.arming == Arming::Confirmed;
        if let Some(f) = self.drive_fault(confirmed) {
            return Some(f);
        }
        if let Arming::Waiting(n) = self.arming
            && n > self.limits.closed_loop_timeout_cycles
        {
            let s = self.drives().iter().find(|s| !s.closed_loop());
            return Some(fault(
                FaultReason::ArmTimeout,
                s.map_or(NodeCode::Actuator, |s| s.node),
                s.map_or(0.0, |s| f64::from(s.axis_state)),
            ));
        }
        if let Some(since) = self.mismatch_since
            && self.cycle - since >= u64::from(self.limits.iq_mismatch_cycles)
        {
            return Some(fault(
                FaultReason::CurrentMismatch,
                NodeCode::Actuator,
                self.last_iq_a - self.sent_a[0],
            ));
        }
        None
    }

    /// The drives were just enabled: ask them into closed loop and wait for the heartbeats.
    pub fn start_arming(&mut self) {
        self.arming = Arming::Waiting(0);
        self.mismatch_since = None;
        for s in &mut self.drives {
            s.heard_since_arming = false;
        }
    }

    /// The drives were disabled.
    pub fn stop(&mut self) {
        self.arming = Arming::Off;
        self.mismatch_since = None;
    }

    /// Every drive has confirmed closed loop since the arming.
    pub fn confirmed(&self) -> bool {
        self.arming == Arming::Confirmed
    }

    /// Whether this cycle sends Set_Axis_State CLOSED_LOOP again (while unconfirmed, once every
    /// heartbeat period after the first, which the enabling itself sends).
    pub fn resend_closed_loop(&self) -> bool {
        match self.arming {
            Arming::Waiting(n) => n > 0 && n.is_multiple_of(self.limits.heartbeat_cycles.max(1)),
            _ => false,
        }
    }

    /// Whether this cycle asks the drives for Get_Error.
    pub fn poll_errors(&self) -> bool {
        self.cycle
            .is_multiple_of(u64::from(self.limits.get_error_cycles.max(1)))
    }

    /// After an accepted reset (Clear_Errors sent): forget the drives' errors, a foreign command
    /// and an error burst; a bus still off stays off until it reports a restart.
    pub fn reset(&mut self) {
        for s in &mut self.drives {
            s.active_errors = 0;
        }
        self.foreign = None;
        self.error_burst = None;
        self.window_errors = 0;
        self.bus_off_new = false;
    }

    /// The actuator's Get_Iq measurement of this cycle (model amperes), if one came in it.
    pub fn iq_this_cycle_a(&self) -> Option<f64> {
        self.iq_a
    }

    /// Call once at the end of every cycle with the current commanded in it and whether the
    /// drives were active (armed and confirmed, flight, stance).
    pub fn end_cycle(&mut self, u_a: f64, active: bool) {
        if let Some(iq) = self.iq_a.take() {
            self.last_iq_a = iq;
            let tol = self.limits.iq_tolerance_a;
            let off = |u: f64| (iq - u).abs() > tol;
            // The measurement may lag the command by a cycle: it must miss both.
            if !(off(self.sent_a[0]) && off(self.sent_a[1])) {
                self.mismatch_since = None;
            } else if active && self.mismatch_since.is_none() {
                self.mismatch_since = Some(self.cycle);
            }
        }
        if !active {
            self.mismatch_since = None;
        }
        self.sent_a = [u_a, self.sent_a[0]];
        for s in &mut self.drives[..self.n] {
            s.age_cycles = s.age_cycles.saturating_add(1);
        }
        self.arming = match self.arming {
            Arming::Waiting(_)
                if self
                    .drives()
                    .iter()
                    .all(|s| s.heard_since_arming && s.closed_loop()) =>
            {
                Arming::Confirmed
            }
            Arming::Waiting(n) => Arming::Waiting(n.saturating_add(1)),
            a => a,
        };
        self.window_age += 1;
        if self.window_age >= self.limits.error_window_cycles {
            self.window_age = 0;
            self.window_errors = 0;
        }
        self.cycle += 1;
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)
mod tests {
    use super::*;
    use can_driver::cansimple::Decoder;

    const LIMITS: WatchLimits = WatchLimits {
        stale_heartbeat_cycles: 30,
        heartbeat_cycles: 10,
        closed_loop_timeout_cycles: 100,
        get_error_cycles: 100,
        iq_tolerance_a: 3.0,
        iq_mismatch_cycles: 50,
        error_window_cycles: 100,
        error_frames_max: 10,
    };

    struct Bench {
        layout: CanLayout,
        decoder: Decoder,
        w: DriveWatch,
    }

    impl Bench {
        fn new() -> Self {
            let layout = CanLayout::embedded().unwrap();
            Self {
                decoder: Decoder::new(layout.node_map().unwrap()),
                w: DriveWatch::new(&layout, false, LIMITS).unwrap(),
                layout,
            }
        }

        fn feed(&mut self, node: u8, m: Message) {
            let d = self.decoder.decode(&m.encode(node).unwrap()).unwrap();
            self.w.on_decoded(&d);
        }

        fn heartbeat(&mut self, state: u32) {
            let hb = Message::Heartbeat {
                axis_error: 0,
                axis_state: state as u8,
                procedure_result: 0,
                trajectory_done: 0,
            };
            self.feed(self.layout.actuator.node_id, hb);
        }

        fn iq(&mut self, model_a: f64) {
            let u = self.layout.actuator.units().unwrap();
            let measured_a = (model_a / u.model_current_a_from_iq_a(1.0)) as f32;
            let m = Message::Iq {
                setpoint_a: measured_a,
                measured_a,
            };
            self.feed(self.layout.actuator.node_id, m);
        }

        /// Armed and confirmed.
        fn running(&mut self) {
            self.heartbeat(1);
            assert_eq!(self.w.not_ready(), None);
            self.w.start_arming();
            self.w.end_cycle(0.0, false);
            self.heartbeat(8);
            self.w.end_cycle(0.0, false);
            assert!(self.w.confirmed());
        }
    }

    fn reason(f: Option<Fault>) -> Option<FaultReason> {
        f.map(|f| f.reason)
    }

    #[test]
    fn arming_needs_a_heartbeat_and_closed_loop_must_be_confirmed_by_a_later_one() {
        let mut b = Bench::new();
        assert_eq!(reason(b.w.not_ready()), Some(FaultReason::StaleHeartbeat));
        b.heartbeat(8); // closed loop before the arming (a stale state): does not confirm
        assert_eq!(b.w.not_ready(), None);
        b.w.start_arming();
        assert!(!b.w.resend_closed_loop(), "the enabling itself sends it");
        for n in 1..=LIMITS.closed_loop_timeout_cycles {
            b.w.end_cycle(0.0, false);
            assert!(!b.w.confirmed());
            assert_eq!(
                b.w.resend_closed_loop(),
                n % LIMITS.heartbeat_cycles == 0,
                "{n}"
            );
            if n % 10 == 0 {
                b.heartbeat(1); // the drive refuses
            }
            assert_eq!(b.w.check(), None, "{n}");
        }
        b.w.end_cycle(0.0, false);
        let f = b.w.check().unwrap();
        assert_eq!(
            (f.reason, f.node, f.value),
            (FaultReason::ArmTimeout, NodeCode::Actuator, 1.0)
        );
        let mut b = Bench::new();
        b.running();
        assert!(!b.w.resend_closed_loop());
        assert_eq!(b.w.check(), None);
    }

    #[test]
    fn a_drive_leaving_closed_loop_or_going_silent_is_a_fault() {
        let mut b = Bench::new();
        b.running();
        b.heartbeat(1); // someone idled it
        let f = b.w.check().unwrap();
        assert_eq!((f.reason, f.value), (FaultReason::AxisNotClosedLoop, 1.0));
        let mut b = Bench::new();
        b.running();
        for _ in 1..LIMITS.stale_heartbeat_cycles {
            b.w.end_cycle(0.0, true);
            assert_eq!(b.w.check(), None);
        }
        b.w.end_cycle(0.0, true);
        let f = b.w.check().unwrap();
        assert_eq!((f.reason, f.value), (FaultReason::StaleHeartbeat, 31.0));
    }

    #[test]
    fn get_error_bits_are_a_fault_and_refuse_arming_until_reset() {
        let mut b = Bench::new();
        b.running();
        let id = b.layout.actuator.node_id;
        b.feed(
            id,
            Message::Error {
                active_errors: 0x20,
                disarm_reason: 0,
            },
        );
        let f = b.w.check().unwrap();
        assert_eq!((f.reason, f.value), (FaultReason::DriveError, 32.0));
        b.w.stop();
        assert_eq!(reason(b.w.not_ready()), Some(FaultReason::DriveError));
        b.w.reset();
        assert_eq!(b.w.not_ready(), None);
        let mut polls = 0;
        for _ in 0..3 * LIMITS.get_error_cycles {
            polls += u32::from(b.w.poll_errors());
            b.w.end_cycle(0.0, false);
        }
        assert_eq!(polls, 3, "once every get_error_cycles");
    }

    #[test]
    fn the_measured_current_far_from_the_command_for_the_set_time_is_a_fault() {
        let mut b = Bench::new();
        b.running();
        // A one-cycle lag is no mismatch.
        for k in 0..200 {
            let u = if k % 20 < 10 { 0.0 } else { 10.0 };
            b.heartbeat(8);
            b.iq(b.w.sent_a[1]);
            b.w.end_cycle(u, true);
            assert_eq!(b.w.check(), None, "{k}");
        }
        // The motor is gone: 0 A measured against 10 A.
        for k in 0..LIMITS.iq_mismatch_cycles {
            if k % 10 == 0 {
                b.iq(0.0);
                b.heartbeat(8);
            }
            b.w.end_cycle(10.0, true);
            if k + 1 < LIMITS.iq_mismatch_cycles {
                assert_eq!(b.w.check(), None, "{k}");
            }
        }
        let f = b.w.check().unwrap();
        assert_eq!((f.reason, f.value), (FaultReason::CurrentMismatch, -10.0));
        b.w.stop();
        b.w.end_cycle(0.0, false);
        assert_eq!(b.w.mismatch_since, None, "not counted while inactive");
    }

    #[test]
    fn a_command_for_our_drive_we_did_not_send_is_a_foreign_command() {
        let mut b = Bench::new();
        b.running();
        let id = b.layout.actuator.node_id;
        // Encoders' frames and Get_Iq are not commands.
        b.iq(0.0);
        assert_eq!(b.w.check(), None);
        b.feed(id, Message::SetAxisState { state: 1 });
        let f = b.w.check().unwrap();
        assert_eq!(
            (f.reason, f.node, f.value),
            (FaultReason::ForeignCommand, NodeCode::Actuator, 1.0)
        );
        b.w.stop();
        assert_eq!(reason(b.w.not_ready()), Some(FaultReason::ForeignCommand));
        b.w.reset();
        assert_eq!(b.w.not_ready(), None);
        b.feed(id, Message::SetInputTorque { torque_nm: 0.0 });
        assert_eq!(reason(b.w.not_ready()), Some(FaultReason::ForeignCommand));
    }

    #[test]
    fn bus_off_latches_until_a_restart_and_error_bursts_are_a_fault() {
        let mut b = Bench::new();
        b.running();
        b.w.on_bus_off();
        assert_eq!(reason(b.w.check()), Some(FaultReason::BusOff));
        assert_eq!(reason(b.w.take_new_bus_off()), Some(FaultReason::BusOff));
        assert_eq!(b.w.take_new_bus_off(), None, "reported once");
        b.w.reset();
        assert_eq!(
            reason(b.w.not_ready()),
            Some(FaultReason::BusOff),
            "still off"
        );
        b.w.on_bus_error(BusErrorKind::Restarted);
        assert_eq!(b.w.not_ready(), None);
        let mut b = Bench::new();
        b.running();
        let prot = BusErrorKind::Protocol {
            kind: 2,
            location: 0,
        };
        for _ in 0..LIMITS.error_frames_max {
            b.w.on_bus_error(prot);
        }
        assert_eq!(b.w.check(), None, "at the limit");
        for _ in 0..LIMITS.error_window_cycles {
            b.heartbeat(8);
            b.w.end_cycle(0.0, true);
        }
        b.w.on_bus_error(prot);
        assert_eq!(b.w.check(), None, "a new window");
        for _ in 0..LIMITS.error_frames_max {
            b.w.on_bus_error(prot);
        }
        let f = b.w.check().unwrap();
        assert_eq!((f.reason, f.value), (FaultReason::BusErrors, 11.0));
    }
}
