//! The phase machine: idle, armed, flight, stance, fault. Pure: `step(inputs) → outputs`.
//!
//! - idle → armed on `Arm` when the inputs are ready (every encoder heard, none stale, no axis
//!   error, every drive's heartbeat fresh: see [`crate::supervision`]); `NotReady` otherwise.
//! - armed → flight when the drives have confirmed closed loop and the leg is extended
//!   (compression below the lift-off threshold): the hopper is released in the air; standing on
//!   the ground it stays armed, unless a launch from rest is on
//!   ([`PhaseMachine::set_launch_from_rest`]): then, the drives confirmed, the foot on the ground
//!   and the hip still for [`LAUNCH_AFTER_REST_CYCLES`], armed → stance (stance id + 1,
//!   `Touchdown`), a stance that begins at rest, which the planner plans as a launch.
//! - flight → stance when the compression exceeds the touchdown threshold: stance id + 1,
//!   `Touchdown`. The apex of a flight (dy crosses from > 0 to ≤ 0) is reported once as `Apex`.
//! - stance → flight when the compression falls below the lift-off threshold: `LiftOff`.
//!   The two thresholds differ (hysteresis), so noise at one threshold cannot chatter.
//! - flight/stance: `Stop` begins a controlled landing when one is configured
//!   ([`PhaseMachine::set_landing`], [`crate::landing`]): `Landing`, the phases go on as the robot
//!   hops down; standing in stance and still for [`LAUNCH_AFTER_REST_CYCLES`] it enters fault
//!   `Stopped` (value: the landing's seconds), after the timeout fault `LandingTimeout`. A second
//!   `Stop`, a fault, `Disarm` end it at once.
//! - armed/flight/stance → idle on `Disarm`.
//! - any phase but idle → fault on a fault (reported once, the first reason is kept) and any
//!   phase → fault on `Stop` or a latched fault ([`PhaseMachine::latch`]: a bus-off); fault →
//!   idle only on `Reset`. Faults in idle are not raised: the current is already zero and the
//!   drives idle, and `Arm` is refused while they persist. `Reset` in idle is accepted too (it
//!   clears the drives' latched errors, e.g. a watchdog trip left by a hopperd before this one).
//!
//! A command is handled before the sensor transitions; a cycle whose command changed the phase
//! makes no sensor transition.

use ipc_types::{CommandKind, CommandStatus, FaultReason, NodeCode, Phase};

/// Cycles armed, the foot on the ground and the hip still, before a launch from rest begins
/// (0.2 s at 1 kHz: the person who armed it has stepped back, the estimate has settled).
pub const LAUNCH_AFTER_REST_CYCLES: u32 = 200;
/// |ẏ| below which the hip counts as still (m/s).
pub const REST_SPEED_M_PER_S: f64 = 0.01;

/// A reason to go to the safe state, with what it is about.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fault {
    pub reason: FaultReason,
    pub node: NodeCode,
    /// The offending value (La in m, the axis error code, the silent cycles, …).
    pub value: f64,
}

/// What the phase machine reports for a cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PhaseEvent {
    Touchdown,
    LiftOff,
    /// Hip height at the apex (m, world frame).
    Apex {
        y_m: f64,
    },
    Fault(Fault),
    /// `Stop` began a controlled landing.
    Landing,
}

/// One cycle's inputs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PhaseInputs {
    /// Rod compression L0 − L.
    pub compression_m: f64,
    pub y_m: f64,
    pub dy_m_per_s: f64,
    /// Every encoder heard, none stale, no axis error, the drives' heartbeats fresh.
    pub ready: bool,
    /// Every drive's heartbeat has confirmed closed loop since the arming.
    pub closed_loop: bool,
    /// A newly detected fault (the safety checker reports each once).
    pub fault: Option<Fault>,
    pub command: Option<CommandKind>,
}

/// One cycle's outputs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhaseOutputs {
    pub phase: Phase,
    pub stance_id: u64,
    pub event: Option<PhaseEvent>,
    /// The answer to this cycle's command (None without one, or for `SetApex`, which the
    /// phase machine does not handle).
    pub response: Option<CommandStatus>,
}

/// Compression thresholds with hysteresis (validated by the config).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Thresholds {
    pub touchdown_compression_m: f64,
    pub liftoff_compression_m: f64,
}

#[derive(Debug, Clone)]
pub struct PhaseMachine {
    thresholds: Thresholds,
    phase: Phase,
    stance_id: u64,
    fault: Option<Fault>,
    /// dy of the previous flight cycle (None at the start of a flight).
    prev_dy_m_per_s: Option<f64>,
    apex_reported: bool,
    /// Whether an armed robot standing still launches ([`Self::set_launch_from_rest`]).
    launch_from_rest: bool,
    /// Cycles armed and still so far.
    rest_cycles: u32,
    /// The longest landing in cycles (0: `Stop` stops at once) and the cycle period.
    landing_limit_cycles: u32,
    period_s: f64,
    /// A landing under way: its cycles so far.
    landing: Option<u32>,
}

impl PhaseMachine {
    pub fn new(thresholds: Thresholds) -> Self {
        Self {
            thresholds,
            phase: Phase::Idle,
            stance_id: 0,
            fault: None,
            prev_dy_m_per_s: None,
            apex_reported: false,
            launch_from_rest: false,
            rest_cycles: 0,
            landing_limit_cycles: 0,
            period_s: 0.0,
            landing: None,
        }
    }

    /// `Stop` in flight or stance lands the robot for at most `limit_cycles` cycles of
    /// `period_s` (module docs); 0 (the default): `Stop` stops at once.
    pub fn set_landing(&mut self, limit_cycles: u32, period_s: f64) {
        self.landing_limit_cycles = limit_cycles;
        self.period_s = period_s;
    }

    /// Whether a landing is under way.
    pub fn landing(&self) -> bool {
        self.landing.is_some()
    }

    /// With `on`, armed at rest on the foot begins a launch stance (module docs); off by
    /// default, so that a robot armed standing on the ground stays as it is.
    pub fn set_launch_from_rest(&mut self, on: bool) {
        self.launch_from_rest = on;
    }

    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// Whether the foot is on the ground at rod compression `compression_m`: in stance and in
    /// flight as the phase says; in the other phases (idle, armed, a fault: not hopping) when
    /// the rod is compressed beyond the touchdown threshold.
    pub fn on_ground(&self, compression_m: f64) -> bool {
        match self.phase {
            Phase::Stance => true,
            Phase::Flight => false,
            _ => compression_m > self.thresholds.touchdown_compression_m,
        }
    }

    pub fn stance_id(&self) -> u64 {
        self.stance_id
    }

    /// The latched fault (until reset).
    pub fn fault(&self) -> Option<Fault> {
        self.fault
    }

    pub fn step(&mut self, x: &PhaseInputs) -> PhaseOutputs {
        let mut event = None;
        if let Some(f) = x.fault
            && !matches!(self.phase, Phase::Idle | Phase::Fault)
        {
            event = Some(self.enter_fault(f));
        }
        let before = self.phase;
        let response = x.command.and_then(|c| self.command(c, x.ready, &mut event));
        if event.is_none() && self.phase == before {
            event = self.sense(x);
        }
        // One event a cycle: a landing's end waits for a cycle without another.
        if event.is_none() {
            event = self.land(x);
        } else if let Some(n) = self.landing.as_mut() {
            *n = n.saturating_add(1);
        }
        PhaseOutputs {
            phase: self.phase,
            stance_id: self.stance_id,
            event,
            response,
        }
    }

    fn enter_fault(&mut self, f: Fault) -> PhaseEvent {
        self.phase = Phase::Fault;
        self.fault = Some(f);
        self.landing = None;
        PhaseEvent::Fault(f)
    }

    /// Into the fault phase from any phase but fault, idle included (as `Stop` does): for what
    /// must be reset even when nothing was running (a bus-off). The event, or None if already
    /// in fault.
    pub fn latch(&mut self, f: Fault) -> Option<PhaseEvent> {
        (self.phase != Phase::Fault).then(|| self.enter_fault(f))
    }

    fn command(
        &mut self,
        c: CommandKind,
        ready: bool,
        event: &mut Option<PhaseEvent>,
    ) -> Option<CommandStatus> {
        use CommandStatus::{Accepted, NotReady, WrongPhase};
        let status = match (c, self.phase) {
            (CommandKind::SetApex, _) => return None,
            (CommandKind::Stop, Phase::Fault) => Accepted,
            (CommandKind::Stop, Phase::Flight | Phase::Stance)
                if self.landing.is_none() && self.landing_limit_cycles > 0 =>
            {
                self.landing = Some(0);
                self.rest_cycles = 0;
                *event = Some(PhaseEvent::Landing);
                Accepted
            }
            (CommandKind::Stop, _) => {
                let stop = Fault {
                    reason: FaultReason::Stopped,
                    node: NodeCode::None,
                    value: 0.0,
                };
                *event = Some(self.enter_fault(stop));
                Accepted
            }
            (CommandKind::Arm, Phase::Idle) if ready => {
                self.phase = Phase::Armed;
                self.rest_cycles = 0;
                Accepted
            }
            (CommandKind::Arm, Phase::Idle) => NotReady,
            (CommandKind::Disarm, Phase::Idle) => Accepted,
            (CommandKind::Disarm, Phase::Armed | Phase::Flight | Phase::Stance) => {
                self.phase = Phase::Idle;
                self.landing = None;
                Accepted
            }
            (CommandKind::Reset, Phase::Fault) => {
                self.phase = Phase::Idle;
                self.fault = None;
                Accepted
            }
            (CommandKind::Reset, Phase::Idle) => Accepted,
            _ => WrongPhase,
        };
        Some(status)
    }

    fn sense(&mut self, x: &PhaseInputs) -> Option<PhaseEvent> {
        let t = self.thresholds;
        match self.phase {
            Phase::Armed if x.closed_loop && x.compression_m < t.liftoff_compression_m => {
                self.start_flight();
                None
            }
            Phase::Armed => self.launch(x),
            Phase::Flight if x.compression_m > t.touchdown_compression_m => {
                self.phase = Phase::Stance;
                self.stance_id += 1;
                Some(PhaseEvent::Touchdown)
            }
            Phase::Flight => self.apex(x),
            Phase::Stance if x.compression_m < t.liftoff_compression_m => {
                self.start_flight();
                Some(PhaseEvent::LiftOff)
            }
            _ => None,
        }
    }

    /// Armed on the ground: a launch stance once still long enough, when launches are on.
    fn launch(&mut self, x: &PhaseInputs) -> Option<PhaseEvent> {
        let still = self.launch_from_rest
            && x.closed_loop
            && x.compression_m > self.thresholds.touchdown_compression_m
            && x.dy_m_per_s.abs() < REST_SPEED_M_PER_S;
        self.rest_cycles = if still { self.rest_cycles + 1 } else { 0 };
        if self.rest_cycles < LAUNCH_AFTER_REST_CYCLES {
            return None;
        }
        self.rest_cycles = 0;
        self.phase = Phase::Stance;
        self.stance_id += 1;
        Some(PhaseEvent::Touchdown)
    }

    /// A landing's progress: at rest in stance long enough, `Stopped`; past its limit,
    /// `LandingTimeout`. The event (which may wait a cycle for another event to go out).
    fn land(&mut self, x: &PhaseInputs) -> Option<PhaseEvent> {
        let cycles = self.landing.as_mut()?;
        *cycles = cycles.saturating_add(1);
        let n = *cycles;
        let still = self.phase == Phase::Stance && x.dy_m_per_s.abs() < REST_SPEED_M_PER_S;
        self.rest_cycles = if still { self.rest_cycles + 1 } else { 0 };
        let (reason, value) = if self.rest_cycles >= LAUNCH_AFTER_REST_CYCLES {
            (FaultReason::Stopped, f64::from(n) * self.period_s)
        } else if n >= self.landing_limit_cycles {
            let limit_s = f64::from(self.landing_limit_cycles) * self.period_s;
            (FaultReason::LandingTimeout, limit_s)
        } else {
            return None;
        };
        self.rest_cycles = 0;
        Some(self.enter_fault(Fault {
            reason,
            node: NodeCode::None,
            value,
        }))
    }

    fn start_flight(&mut self) {
        self.phase = Phase::Flight;
        self.prev_dy_m_per_s = None;
        self.apex_reported = false;
    }

    fn apex(&mut self, x: &PhaseInputs) -> Option<PhaseEvent> {
        let prev = self.prev_dy_m_per_s.replace(x.dy_m_per_s);
        let crossed = prev.is_some_and(|p| p > 0.0) && x.dy_m_per_s <= 0.0;
        if crossed && !self.apex_reported {
            self.apex_reported = true;
            return Some(PhaseEvent::Apex { y_m: x.y_m });
        }
        None
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)
mod tests {
    use super::*;

    const T: Thresholds = Thresholds {
        touchdown_compression_m: 0.002,
        liftoff_compression_m: 0.0005,
    };

    fn input(compression_m: f64) -> PhaseInputs {
        PhaseInputs {
            compression_m,
            ready: true,
            closed_loop: true,
            ..PhaseInputs::default()
        }
    }

    fn cmd(c: CommandKind) -> PhaseInputs {
        PhaseInputs {
            command: Some(c),
            ..input(0.0)
        }
    }

    fn fault(reason: FaultReason) -> Fault {
        Fault {
            reason,
            node: NodeCode::Actuator,
            value: 1.0,
        }
    }

    /// Armed and in flight.
    /// Stance (compression 0.01 m) with the hip at `dy_m_per_s`.
    fn standing(dy_m_per_s: f64) -> PhaseInputs {
        PhaseInputs {
            dy_m_per_s,
            ..input(0.01)
        }
    }

    #[test]
    fn on_the_ground_is_the_phase_when_hopping_and_the_compression_otherwise() {
        let idle = PhaseMachine::new(T);
        assert!(
            !idle.on_ground(0.001),
            "idle, below the touchdown threshold"
        );
        assert!(idle.on_ground(0.01), "idle, standing on the foot");
        let mut m = flying();
        assert!(
            !m.on_ground(0.01),
            "flight is flight, whatever one reading says"
        );
        m.step(&input(0.003));
        assert_eq!(m.phase(), Phase::Stance);
        assert!(m.on_ground(0.0), "stance until lift-off is detected");
    }

    #[test]
    fn stop_mid_hop_lands_then_stops_once_at_rest_on_the_foot() {
        let mut m = flying();
        m.set_landing(1000, 0.001);
        m.step(&input(0.01));
        assert_eq!(m.phase(), Phase::Stance);
        let out = m.step(&PhaseInputs {
            command: Some(CommandKind::Stop),
            ..standing(-0.5)
        });
        assert_eq!(out.event, Some(PhaseEvent::Landing));
        assert_eq!(out.phase, Phase::Stance, "the hop goes on, landing");
        assert!(m.landing());
        // Lift-off and touchdown as it hops down: not at rest in flight.
        assert_eq!(m.step(&input(0.0)).event, Some(PhaseEvent::LiftOff));
        for _ in 0..300 {
            assert_eq!(m.step(&input(0.0)).phase, Phase::Flight);
        }
        assert_eq!(m.step(&standing(-0.3)).event, Some(PhaseEvent::Touchdown));
        // Standing, still: stopped after LAUNCH_AFTER_REST_CYCLES, its value the seconds.
        let mut last = None;
        for _ in 0..LAUNCH_AFTER_REST_CYCLES {
            last = m.step(&standing(0.001)).event;
        }
        let Some(PhaseEvent::Fault(f)) = last else {
            panic!("{last:?}")
        };
        assert_eq!(f.reason, FaultReason::Stopped);
        assert!((f.value - 0.503).abs() < 1e-9, "{}", f.value);
        assert_eq!(m.phase(), Phase::Fault);
        assert!(!m.landing());
    }

    #[test]
    fn a_landing_is_bounded_and_a_fault_a_second_stop_or_no_landing_stop_at_once() {
        let stop = PhaseInputs {
            command: Some(CommandKind::Stop),
            ..input(0.0)
        };
        // Hanging in flight forever: the timeout stops it.
        let mut m = flying();
        m.set_landing(50, 0.001);
        m.step(&stop);
        let events: Vec<_> = (0..50).filter_map(|_| m.step(&input(0.0)).event).collect();
        let [PhaseEvent::Fault(f)] = events[..] else {
            panic!("{events:?}")
        };
        assert_eq!(f.reason, FaultReason::LandingTimeout);
        assert!((f.value - 0.05).abs() < 1e-12);
        // A fault while landing: at once.
        let mut m = flying();
        m.set_landing(1000, 0.001);
        m.step(&stop);
        let out = m.step(&PhaseInputs {
            fault: Some(fault(FaultReason::AxisError)),
            ..input(0.0)
        });
        assert_eq!(out.phase, Phase::Fault);
        assert!(!m.landing());
        // A second stop: at once.
        let mut m = flying();
        m.set_landing(1000, 0.001);
        m.step(&stop);
        let Some(PhaseEvent::Fault(f)) = m.step(&stop).event else {
            panic!()
        };
        assert_eq!(f.reason, FaultReason::Stopped);
        // No landing configured: at once, as before.
        let mut m = flying();
        let out = m.step(&stop);
        assert_eq!(out.phase, Phase::Fault);
    }

    fn flying() -> PhaseMachine {
        let mut m = PhaseMachine::new(T);
        assert_eq!(
            m.step(&cmd(CommandKind::Arm)).response,
            Some(CommandStatus::Accepted)
        );
        assert_eq!(
            m.phase(),
            Phase::Armed,
            "the arming cycle makes no sensor transition"
        );
        assert_eq!(m.step(&input(0.0)).phase, Phase::Flight);
        m
    }

    #[test]
    fn arming_needs_ready_inputs_and_the_idle_phase() {
        let mut m = PhaseMachine::new(T);
        let not_ready = PhaseInputs {
            ready: false,
            ..cmd(CommandKind::Arm)
        };
        assert_eq!(m.step(&not_ready).response, Some(CommandStatus::NotReady));
        assert_eq!(m.phase(), Phase::Idle);
        let mut m = flying();
        assert_eq!(
            m.step(&cmd(CommandKind::Arm)).response,
            Some(CommandStatus::WrongPhase)
        );
    }

    #[test]
    fn armed_waits_for_the_drives_to_confirm_closed_loop() {
        let mut m = PhaseMachine::new(T);
        m.step(&cmd(CommandKind::Arm));
        let unconfirmed = PhaseInputs {
            closed_loop: false,
            ..input(0.0)
        };
        for _ in 0..3 {
            assert_eq!(m.step(&unconfirmed).phase, Phase::Armed);
        }
        assert_eq!(m.step(&input(0.0)).phase, Phase::Flight);
    }

    #[test]
    fn a_latched_fault_enters_the_fault_phase_from_idle_too() {
        let mut m = PhaseMachine::new(T);
        let f = fault(FaultReason::BusOff);
        assert_eq!(m.latch(f), Some(PhaseEvent::Fault(f)));
        assert_eq!((m.phase(), m.fault()), (Phase::Fault, Some(f)));
        assert_eq!(m.latch(f), None, "once");
        assert_eq!(
            m.step(&cmd(CommandKind::Reset)).response,
            Some(CommandStatus::Accepted)
        );
        assert_eq!(m.phase(), Phase::Idle);
    }

    #[test]
    fn armed_at_rest_stays_armed_unless_a_launch_is_on_then_launches_once_still() {
        let rest = input(0.0138); // Hopper C's static compression
        let mut off = PhaseMachine::new(T);
        off.step(&cmd(CommandKind::Arm));
        for _ in 0..2 * LAUNCH_AFTER_REST_CYCLES {
            assert_eq!(
                off.step(&rest).phase,
                Phase::Armed,
                "launch is off by default"
            );
        }
        let mut m = PhaseMachine::new(T);
        m.set_launch_from_rest(true);
        m.step(&cmd(CommandKind::Arm));
        for _ in 1..LAUNCH_AFTER_REST_CYCLES {
            assert_eq!(m.step(&rest).event, None);
        }
        // A moving hip restarts the count.
        let moving = PhaseInputs {
            dy_m_per_s: 0.05,
            ..rest
        };
        assert_eq!(m.step(&moving).phase, Phase::Armed);
        for _ in 1..LAUNCH_AFTER_REST_CYCLES {
            assert_eq!(m.step(&rest).phase, Phase::Armed);
        }
        let out = m.step(&rest);
        assert_eq!((out.phase, out.stance_id), (Phase::Stance, 1));
        assert_eq!(out.event, Some(PhaseEvent::Touchdown));
        assert_eq!(m.step(&input(0.0001)).event, Some(PhaseEvent::LiftOff));
    }

    #[test]
    fn armed_on_the_ground_waits_for_the_leg_to_extend() {
        let mut m = PhaseMachine::new(T);
        m.step(&cmd(CommandKind::Arm));
        assert_eq!(m.step(&input(0.01)).phase, Phase::Armed);
        assert_eq!(
            m.step(&input(0.001)).phase,
            Phase::Armed,
            "between thresholds"
        );
        assert_eq!(m.step(&input(0.0001)).phase, Phase::Flight);
    }

    #[test]
    fn touchdown_and_liftoff_use_hysteresis_and_number_the_stances() {
        let mut m = flying();
        assert_eq!(
            m.step(&input(0.0019)).event,
            None,
            "below the touchdown threshold"
        );
        let o = m.step(&input(0.0021));
        assert_eq!(
            (o.phase, o.event, o.stance_id),
            (Phase::Stance, Some(PhaseEvent::Touchdown), 1)
        );
        assert_eq!(
            m.step(&input(0.001)).phase,
            Phase::Stance,
            "between thresholds stays in stance"
        );
        let o = m.step(&input(0.0004));
        assert_eq!(
            (o.phase, o.event, o.stance_id),
            (Phase::Flight, Some(PhaseEvent::LiftOff), 1)
        );
        assert_eq!(
            m.step(&input(0.001)).phase,
            Phase::Flight,
            "between thresholds stays in flight"
        );
        assert_eq!(m.step(&input(0.003)).stance_id, 2);
    }

    #[test]
    fn the_apex_is_reported_once_per_flight_where_dy_turns() {
        let mut m = flying();
        let at = |dy: f64, y: f64| PhaseInputs {
            dy_m_per_s: dy,
            y_m: y,
            ..input(0.0)
        };
        assert_eq!(m.step(&at(0.2, 0.70)).event, None);
        assert_eq!(m.step(&at(0.01, 0.71)).event, None);
        assert_eq!(
            m.step(&at(-0.01, 0.712)).event,
            Some(PhaseEvent::Apex { y_m: 0.712 })
        );
        assert_eq!(
            m.step(&at(0.01, 0.712)).event,
            None,
            "jitter about the apex"
        );
        assert_eq!(m.step(&at(-0.02, 0.711)).event, None, "once per flight");
        m.step(&input(0.01));
        m.step(&input(0.0));
        m.step(&at(0.1, 0.6));
        assert!(
            matches!(m.step(&at(-0.1, 0.61)).event, Some(PhaseEvent::Apex { .. })),
            "next flight"
        );
    }

    #[test]
    fn a_fault_is_reported_once_latched_and_cleared_only_by_reset() {
        for phase_setup in [0, 1, 2] {
            let mut m = flying();
            if phase_setup == 1 {
                m.step(&input(0.01)); // stance
            }
            if phase_setup == 2 {
                m = PhaseMachine::new(T);
                m.step(&cmd(CommandKind::Arm));
                m.step(&input(0.01)); // armed on the ground
            }
            let f = fault(FaultReason::LaOutOfLimits);
            let o = m.step(&PhaseInputs {
                fault: Some(f),
                ..input(0.0)
            });
            assert_eq!(
                (o.phase, o.event),
                (Phase::Fault, Some(PhaseEvent::Fault(f)))
            );
            let other = fault(FaultReason::StaleEncoder);
            let o = m.step(&PhaseInputs {
                fault: Some(other),
                ..input(0.01)
            });
            assert_eq!(
                (o.phase, o.event),
                (Phase::Fault, None),
                "latched, reported once"
            );
            assert_eq!(m.fault(), Some(f), "the first reason is kept");
            for c in [CommandKind::Arm, CommandKind::Disarm] {
                assert_eq!(m.step(&cmd(c)).response, Some(CommandStatus::WrongPhase));
            }
            assert_eq!(
                m.step(&cmd(CommandKind::Reset)).response,
                Some(CommandStatus::Accepted)
            );
            assert_eq!((m.phase(), m.fault()), (Phase::Idle, None));
        }
    }

    #[test]
    fn faults_in_idle_are_not_raised_and_reset_in_idle_only_clears_the_drives() {
        let mut m = PhaseMachine::new(T);
        let o = m.step(&PhaseInputs {
            fault: Some(fault(FaultReason::NonFinite)),
            ..input(0.0)
        });
        assert_eq!((o.phase, o.event), (Phase::Idle, None));
        let o = m.step(&cmd(CommandKind::Reset));
        assert_eq!(
            (o.response, o.phase),
            (Some(CommandStatus::Accepted), Phase::Idle)
        );
        let mut m = flying();
        assert_eq!(
            m.step(&cmd(CommandKind::Reset)).response,
            Some(CommandStatus::WrongPhase)
        );
        let mut m = PhaseMachine::new(T);
        assert_eq!(
            m.step(&cmd(CommandKind::Disarm)).response,
            Some(CommandStatus::Accepted)
        );
    }

    #[test]
    fn disarm_returns_to_idle_and_stop_latches_from_any_phase() {
        let mut m = flying();
        m.step(&input(0.01));
        assert_eq!(m.step(&cmd(CommandKind::Disarm)).phase, Phase::Idle);
        for mut m in [PhaseMachine::new(T), flying()] {
            let o = m.step(&cmd(CommandKind::Stop));
            assert_eq!(o.phase, Phase::Fault);
            assert!(matches!(
                o.event,
                Some(PhaseEvent::Fault(Fault {
                    reason: FaultReason::Stopped,
                    ..
                }))
            ));
            assert_eq!(
                m.step(&cmd(CommandKind::Stop)).event,
                None,
                "already stopped"
            );
        }
        let mut m = flying();
        assert_eq!(
            m.step(&cmd(CommandKind::SetApex)).response,
            None,
            "not the phase machine's"
        );
    }

    #[test]
    fn a_command_that_changes_the_phase_suppresses_that_cycles_sensor_transition() {
        let mut m = flying();
        let o = m.step(&PhaseInputs {
            command: Some(CommandKind::Disarm),
            ..input(0.01)
        });
        assert_eq!((o.phase, o.event, o.stance_id), (Phase::Idle, None, 0));
    }
}
