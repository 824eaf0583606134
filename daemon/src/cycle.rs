//! One control cycle: estimator → safety → phase machine → controller → clamp, as one function
//! from the cycle's inputs to (current, state sample, optional event, optional command response).
//!
//! The caller feeds the cycle's received frames with [`Cycle::on_frame`], then calls
//! [`Cycle::step`] once. Nothing here allocates (the plan table is allocated once in `new`), locks,
//! or makes a system call; a test with a counting allocator checks it.
//!
//! # Plans and the fallback
//!
//! The reference time of a plan is the touchdown cycle (the planner plans from the state sample
//! published in that cycle). A plan is applied only in stance and only to the stance it names;
//! one naming another stance, or out of range, is a fault (see [`crate::safety`]). A plan for the
//! current stance that arrives in the following flight, or for the next stance before its
//! touchdown, is ignored and counted (`plans_ignored`). Until a plan is applied the current is
//! zero; if none is applied within `plan_deadline_s` of touchdown (or the planner says `Invalid`),
//! the stance runs on the **fallback**: FF only, at the u_FF of the last plan applied (0 A before
//! any), counted in `plan_fallbacks`; a plan that arrives after that is ignored for that stance,
//! so the current does not switch law mid-stance.
//!
//! # The receding FF
//!
//! With `controller.ff_horizon` receding for the controller kind (config/hopperd.toml), the
//! stance's FF is solved again during the stance: in the cycles `control::receding` schedules
//! (the in-process study's), the state sample carries `REPLAN_DUE` and hopper-planner answers
//! with a plan whose `from_cycle` is that sample's cycle. Such a plan, for the stance in
//! progress and solved from a cycle newer than the plan in force, replaces it, its reference
//! time counted from `from_cycle` (so a plan that arrives a cycle late is followed where it
//! belongs); one no newer is discarded (`replans_stale`); an `Invalid` answer keeps the plan in
//! force (`replans_failed`). The sample's `plan_from_cycle` says which plan is in force.
//!
//! # Lock-step
//!
//! In lock-step the plan of a stance is awaited inside its touchdown cycle, after the state
//! sample went out and before the torque is sent: [`Cycle::take_awaited_plan`] takes it as if
//! it had come with that cycle's inputs and makes the cycle's command again (plan latency 0), so
//! the FF is in effect from the touchdown sample as in `plant_sim::closed_loop`. A receding
//! re-solve is awaited the same way in the cycle that asked for it.
//!
//! # The planar robot
//!
//! [`Cycle::new`] with a planar model config (`config/hopper-2d.toml`) also reads the leg angle
//! θ and the boom's x (estimator), and commands the hip torque: in flight the leg-angle law of
//! eq. (17) with PFL (`control::planar::leg_angle`) — armed in the air too, as the in-process loop
//! places the leg from its first sample — in stance and every other phase 0 (the leg
//! is passive). The stance law is the 1D one on the plan's table, given
//! `PlanarController::leg_state_seen` of the 2D state (the corrected controller of
//! `hopper study 2d --corrected`); the planner plans with the corrected target.
//!
//! # Apex schedule
//!
//! With [`Cycle::set_apex_schedule`] the target of stance n is entry n − 1, set at its touchdown
//! before that cycle's state sample is made (the planner reads it there); the last is held.

use crate::estimator::{Estimate, Estimator, EstimatorError, Plausibility};
use crate::landing::Brake;
use crate::observing::CycleObserver;
use crate::phase::{Fault, PhaseEvent, PhaseInputs, PhaseMachine, Thresholds};
use crate::safety::{Safety, SafetyLimits};
use crate::supervision::{DriveWatch, WatchLimits};
use can_driver::cansimple::{DecodeError, NodeRole};
use can_driver::layout::CanLayout;
use can_driver::{BusErrorKind, CanFrame};
use control::HopperConfig;
use control::controller::{Controller, ControllerError, CurrentCommand, controller_with_loop_for};
use control::current_loop::CommandLag;
use control::efl::Efl;
use control::observer::Fresh;
use control::plan_table::{command_on_table_with, plan_efl};
use control::planar::StanceState2d;
use control::planar::controller::{PlanarController, planar_controller_for};
use control::reach::{ReachBands, ReachError};
use control::receding::RecedingCycles;
use control::stance::StanceState;
use ipc_types::{
    CommandKind, CommandRequest, CommandResponse, CommandStatus, Event, EventKind, FaultReason,
    NodeCode, Phase, Plan, PlanValidity, StateSample, state_flags,
};
use stack_config::DaemonConfig;
use stack_config::daemon::ERROR_FRAME_WINDOW_S;

/// Where the current stance stands with its plan.
#[derive(Debug, Clone, Copy, PartialEq)]
enum PlanState {
    /// Not in stance.
    None,
    /// In stance, no plan yet.
    Waiting,
    /// Following the stored plan.
    Active,
    /// No valid plan in time: FF at this current.
    Fallback { u_a: f64 },
}

/// The counters a cycle keeps (published on hopper/stats by the caller).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CycleCounters {
    pub cycles: u64,
    pub plans_applied: u64,
    pub plan_fallbacks: u64,
    pub plans_ignored: u64,
    /// The receding FF's re-solves: followed, discarded as no newer than the plan in force,
    /// and failed (an `Invalid` answer: the plan in force kept).
    pub replans_applied: u64,
    pub replans_stale: u64,
    pub replans_failed: u64,
    /// Frames the decoder refused.
    pub frames_rejected: u64,
    /// Fault events raised (a `Stop` is one).
    pub faults: u64,
    /// From touchdown to the cycle that first commanded with the stance's plan: the largest, and
    /// the sum over `plans_applied`.
    pub plan_latency_max_s: f64,
    pub plan_latency_sum_s: f64,
    /// The largest residual of the state observer while the drives were enabled, m: how close
    /// the run came to `observer.innovation_max_m`.
    pub observer_residual_max_m: f64,
}

/// One cycle's inputs besides the frames.
#[derive(Debug, Clone, Copy, Default)]
pub struct CycleInputs<'a> {
    /// Release time of this cycle.
    pub t_s: f64,
    pub wakeup_latency_s: f64,
    /// The previous cycle ended after this one's release time.
    pub deadline_missed: bool,
    pub command: Option<&'a CommandRequest>,
    pub plan: Option<&'a Plan>,
}

/// What the caller sends and publishes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleOutput {
    /// The current to command, clamped; exactly 0 unless armed, in flight or in stance.
    pub u_a: f64,
    /// The planar robot's hip torque (leg-angle axis); 0 outside flight and on the 1D robot.
    pub tau_n_m: f64,
    /// Drives in closed-loop control (armed, flight, stance); otherwise they go idle.
    pub drives_enabled: bool,
    /// Send Set_Axis_State CLOSED_LOOP again (armed, a drive has not confirmed it yet).
    pub closed_loop_again: bool,
    /// Ask the drives for Get_Error this cycle.
    pub ask_errors: bool,
    /// A reset was accepted: send Clear_Errors to every node.
    pub clear_errors: bool,
    pub state: StateSample,
    pub event: Option<Event>,
    pub response: Option<CommandResponse>,
}

/// Why a cycle could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CycleError {
    #[error(transparent)]
    Estimator(#[from] EstimatorError),
    #[error("controller: {0}")]
    Controller(#[from] ControllerError),
    #[error("{0}")]
    Supervision(String),
    #[error("the reach map of the believed model: {0}")]
    Reach(#[from] ReachError),
    #[error("[observer]: {0}")]
    Observer(String),
}

/// What one cycle commands, and the state-sample fields that follow from it.
#[derive(Debug, Clone, Copy)]
struct Command {
    current: CurrentCommand,
    tau_n_m: f64,
    drives_enabled: bool,
}

/// The per-cycle state of hopperd.
pub struct Cycle {
    period_s: f64,
    plan_deadline_s: f64,
    estimator: Estimator,
    phase: PhaseMachine,
    safety: Safety,
    watch: DriveWatch,
    /// Why `Arm` would be refused now (the answer's fault), computed each step.
    not_ready: Option<Fault>,
    /// A real bus and no calibration file: `Arm` is refused (NotCalibrated) whatever else holds.
    needs_calibration: bool,
    /// The current law of a landing after `Stop` (crate::landing).
    brake: Brake,
    /// Stances in a row on the fallback, and how many stop the robot.
    fallbacks_in_a_row: u32,
    max_fallback_hops: u32,
    controller: Controller,
    /// The controller's EFL on the parameters the plan in effect was solved with (the plan's
    /// γ, b1, f1: the planner's belief, online-identified or the config's).
    plan_efl: Efl,
    /// The planar robot's controller (its flight law and the stance state it sees).
    planar: Option<PlanarController>,
    apex_target_m: f64,
    /// What apex can follow which (the believed model's), for bounding `SetApex`.
    reach: ReachBands,
    /// The last apex measured and the ground under the last touchdown (world frame).
    last_apex_m: Option<f64>,
    last_ground_m: f64,
    plan: Box<Plan>,
    plan_state: PlanState,
    last_u_ff_a: f64,
    /// The index of the cycle being stepped (the last one stepped, until the next step): what
    /// samples, events and the time since touchdown count in.
    now: u64,
    touchdown_cycle: u64,
    /// The cycle the plan in force starts at: the touchdown's, or a re-solve's `from_cycle`.
    plan_cycle: u64,
    /// The receding FF's schedule, None for the one-shot FF (and on the planar robot).
    receding: Option<RecedingCycles>,
    /// This cycle's sample asks for a re-solve (`REPLAN_DUE`).
    replan_due: bool,
    /// The apex schedule (`--schedule`): target of stance n is entry n − 1, the last one held.
    /// Empty: the target only changes on `SetApex`.
    schedule: Vec<f64>,
    /// The estimate of the last step, for [`Cycle::take_awaited_plan`].
    last_x: Estimate,
    /// The last step reported a touchdown, or asked for a re-solve, and its plan may still be
    /// taken in that cycle (lock-step).
    plan_open: bool,
    /// The state observer (`[observer]`), if enabled, and the current sent in the last cycle
    /// (what its prediction drives with).
    observer: Option<CycleObserver>,
    last_u_a: f64,
    /// The lag model of the currents sent: the drives' current the fifth-order EFL reads when
    /// the observer is off (advanced where the observer is, with the last cycle's command).
    command_lag: CommandLag,
    counters: CycleCounters,
}

impl Cycle {
    /// From the validated configs: the daemon's, the believed model's and the CAN layout. A model
    /// with planar parts (`config/hopper-2d.toml`) makes the planar robot's cycle: the layout must
    /// then have the leg-angle axis and the boom encoder.
    pub fn new(
        cfg: &DaemonConfig,
        model: &HopperConfig,
        layout: &CanLayout,
    ) -> Result<Self, CycleError> {
        let l0_m = model.model.l0_m;
        let planar = planar_controller_for(model, cfg.current_limits())?;
        let mut estimator = match planar {
            None => Estimator::new(layout, l0_m)?,
            Some(_) => Estimator::new_planar(layout, l0_m)?,
        };
        let s = cfg.safety;
        estimator.set_plausibility(Plausibility::from_geometry(
            l0_m,
            model.model.la_max_m,
            model.model.g_m_per_s2,
            (s.y_min_m, s.y_max_m),
        ));
        let watch = DriveWatch::new(layout, planar.is_some(), watch_limits(cfg, layout))
            .map_err(CycleError::Supervision)?;
        Self::build(cfg, model, estimator, watch, planar)
    }

    fn build(
        cfg: &DaemonConfig,
        model: &HopperConfig,
        estimator: Estimator,
        watch: DriveWatch,
        planar: Option<PlanarController>,
    ) -> Result<Self, CycleError> {
        let s = cfg.safety;
        // The planar robot's stance law is PlanarController's, without the current loop (yet).
        let current_loop = cfg.current_loop_for(model);
        let controller = controller_with_loop_for(
            cfg.controller.kind,
            model,
            cfg.current_limits(),
            &current_loop,
        )?;
        let limits = controller.limits();
        let observer = match (&planar, cfg.observer.enabled) {
            (Some(_), true) => {
                return Err(CycleError::Observer(
                    "the state observer is the 1D robot's: set observer.enabled = false for \
                     the planar robot"
                        .into(),
                ));
            }
            _ => CycleObserver::new(&cfg.observer, *controller.efl().model(), cfg.rt.period_s)
                .map_err(CycleError::Observer)?,
        };
        let reach = ReachBands::new(&model.model, limits.u_max_a)?;
        // The planar robot's FF is the corrected one-shot plan (the study re-solves none).
        let receding = match planar {
            None => cfg.controller.receding_cycles(cfg.rt.period_s),
            Some(_) => None,
        };
        Ok(Self {
            period_s: cfg.rt.period_s,
            plan_deadline_s: cfg.controller.plan_deadline_s,
            estimator,
            phase: phase_machine(cfg),
            safety: Safety::new(SafetyLimits {
                stale_encoder_cycles: s.stale_encoder_cycles,
                la_min_m: s.la_min_m,
                la_max_m: s.la_max_m,
                u_min_a: limits.u_min_a,
                u_max_a: limits.u_max_a,
                rejected_estimates_max: s.rejected_estimates_max,
            }),
            watch,
            not_ready: None,
            needs_calibration: false,
            brake: Brake::new(model.model.gamma_n_per_a, limits.u_max_a),
            fallbacks_in_a_row: 0,
            max_fallback_hops: cfg.controller.max_fallback_hops,
            plan_efl: *controller.efl(),
            controller,
            planar,
            apex_target_m: cfg.controller.initial_apex_m,
            reach,
            last_apex_m: None,
            last_ground_m: 0.0,
            plan: Box::new(Plan::zeroed()),
            plan_state: PlanState::None,
            last_u_ff_a: 0.0,
            now: 0,
            touchdown_cycle: 0,
            plan_cycle: 0,
            receding,
            replan_due: false,
            schedule: Vec::new(),
            last_x: Estimate::default(),
            plan_open: false,
            observer,
            last_u_a: 0.0,
            command_lag: CommandLag::new(current_loop.omega_c_rad_per_s),
            counters: CycleCounters::default(),
        })
    }

    /// One received frame of this cycle.
    pub fn on_frame(&mut self, frame: &CanFrame) -> Result<(), DecodeError> {
        match self.estimator.decode(frame) {
            Ok(d) => {
                self.estimator.on_decoded(&d);
                self.watch.on_decoded(&d);
                Ok(())
            }
            Err(e) => {
                self.counters.frames_rejected += 1;
                Err(e)
            }
        }
    }

    /// The bus went off (the controller said so): a fault, also when idle.
    pub fn on_bus_off(&mut self) {
        self.watch.on_bus_off();
    }

    /// An error frame of this cycle (a "restarted" one ends a bus-off).
    pub fn on_bus_error(&mut self, kind: BusErrorKind) {
        self.watch.on_bus_error(kind);
    }

    pub fn counters(&self) -> CycleCounters {
        self.counters
    }

    pub fn phase(&self) -> Phase {
        self.phase.phase()
    }

    pub fn latched_fault(&self) -> Option<Fault> {
        self.phase.fault()
    }

    pub fn apex_target_m(&self) -> f64 {
        self.apex_target_m
    }

    /// Follow an apex schedule as the in-process study does (plant_sim::closed_loop): the stance
    /// that begins with touchdown n (stance id n) aims at `apex_m[n − 1]`, the apex after it;
    /// after the list the last entry is held. The target before the first touchdown is
    /// `apex_m[0]`. Set at touchdown, before that cycle's state sample is made, so the planner
    /// reads the stance's target in the touchdown sample. Allocates (call before the loop).
    /// `hopperd --launch-from-rest`: armed standing still on the foot begins a launch stance
    /// (phase.rs).
    pub fn set_launch_from_rest(&mut self, on: bool) {
        self.phase.set_launch_from_rest(on);
    }

    /// Refuse `Arm` (NotReady, reason NotCalibrated): hopperd on a real bus without a calibration.
    pub fn set_needs_calibration(&mut self, on: bool) {
        self.needs_calibration = on;
    }

    pub fn set_apex_schedule(&mut self, apex_m: &[f64]) {
        self.schedule = apex_m.to_vec();
        if let Some(&first) = apex_m.first() {
            self.apex_target_m = first;
        }
    }

    /// Every encoder has reported since the last step (lock-step's condition for the next one).
    pub fn estimates_fresh(&self) -> bool {
        self.estimator.all_fresh()
    }

    /// Whether the last [`Cycle::step`] awaits a plan in its own cycle (lock-step): it reported
    /// a touchdown, or its sample asked for a receding re-solve (`REPLAN_DUE`).
    pub fn plan_awaited(&self) -> bool {
        self.plan_open
    }

    /// Lock-step: the plan the last [`Cycle::step`] awaits ([`Cycle::plan_awaited`]: the
    /// touchdown's, or the re-solve its sample asked for), received before that cycle's command
    /// was sent. It is taken as if it had come with the cycle's inputs and `out`'s command
    /// (u_a, drives_enabled, the state sample's currents, flags and plan cycle) is made again
    /// from the same estimate, so the plan is in effect from the sample it was solved from, as
    /// in the in-process study. Returns the fault event when the plan is refused (out of range,
    /// another stance): `out.event` keeps the touchdown. When no plan is awaited, or once one
    /// was taken, it does nothing and returns None.
    pub fn take_awaited_plan(&mut self, plan: &Plan, out: &mut CycleOutput) -> Option<Event> {
        if !self.plan_open {
            return None;
        }
        self.plan_open = false;
        let mut fault = None;
        if let Some(f) = self.take_plan(plan).and_then(|f| self.safety.report(f)) {
            fault = self.enter_fault(f);
        }
        let x = self.last_x;
        let command = self.command(&x, None, &mut fault);
        self.write_command(&command, out);
        self.last_u_a = out.u_a;
        fault.map(|e| self.event(e, out.state.t_s))
    }

    /// Into the fault phase with `f` (already reported): the phase event, the plan dropped.
    fn enter_fault(&mut self, f: Fault) -> Option<PhaseEvent> {
        let e = self
            .phase
            .step(&PhaseInputs {
                fault: Some(f),
                ..PhaseInputs::default()
            })
            .event;
        self.plan_state = PlanState::None;
        if e.is_some() {
            self.counters.faults += 1;
        }
        e
    }

    fn drives_enabled(&self) -> bool {
        matches!(
            self.phase.phase(),
            Phase::Armed | Phase::Flight | Phase::Stance
        )
    }

    pub fn step(&mut self, inp: &CycleInputs<'_>) -> CycleOutput {
        self.now = self.counters.cycles;
        self.plan_open = false;
        let x = self.estimator.estimate();
        let input_fault = self.safety.check_inputs(&self.estimator, &x);
        let not_heard = (!self.estimator.all_heard()).then(|| Fault {
            reason: FaultReason::StaleEncoder,
            node: NodeCode::None,
            value: -1.0,
        });
        let uncalibrated = self.needs_calibration.then_some(Fault {
            reason: FaultReason::NotCalibrated,
            node: NodeCode::None,
            value: 0.0,
        });
        self.not_ready = uncalibrated
            .or(input_fault)
            .or(not_heard)
            .or_else(|| self.watch.not_ready());
        let (command, mut response) = self.decode_command(inp.command);
        let enabled_before = self.drives_enabled();
        let new_bus_off = self.watch.take_new_bus_off();
        let mut fault = if enabled_before {
            input_fault.or_else(|| self.watch.check())
        } else {
            None
        };
        if fault.is_none()
            && let Some(plan) = inp.plan
        {
            fault = self.take_plan(plan);
        }
        let reported = fault.and_then(|f| self.safety.report(f));
        // A bus-off is latched in every phase, so that running again needs a reset.
        let latched = match (reported, new_bus_off) {
            (None, Some(f)) if !enabled_before => {
                self.safety.report(f).and_then(|f| self.phase.latch(f))
            }
            _ => None,
        };
        let out = self.phase.step(&PhaseInputs {
            compression_m: x.compression_m,
            y_m: x.y_m,
            dy_m_per_s: x.dy_m_per_s,
            ready: self.not_ready.is_none(),
            closed_loop: self.watch.confirmed(),
            fault: reported,
            command,
        });
        let reset =
            out.response == Some(CommandStatus::Accepted) && command == Some(CommandKind::Reset);
        if reset {
            self.safety.reset();
            self.estimator.clear_axis_errors();
            self.watch.reset();
            if let Some(o) = self.observer.as_mut() {
                o.restart();
            }
        }
        let read = x;
        let (x, diverged) = self.observe(&x);
        self.last_x = x;
        match (enabled_before, self.drives_enabled()) {
            (false, true) => {
                self.watch.start_arming();
                // A new run: the fallback count starts again (after a FallbackLimit, too).
                self.fallbacks_in_a_row = 0;
            }
            (true, false) => self.watch.stop(),
            _ => {}
        }
        let mut event = out.event.or(latched);
        if matches!(event, Some(PhaseEvent::Fault(_))) {
            self.counters.faults += 1;
        }
        self.track_stance(event, &x);
        let cmd = self.command(&x, diverged, &mut event);
        self.replan_due = self.replan_is_due();
        self.plan_open = self.replan_due
            || (event == Some(PhaseEvent::Touchdown) && self.plan_state == PlanState::Waiting);
        if let (Some(r), Some(status)) = (inp.command, out.response) {
            response = Some(self.respond(r.request_id, status));
        }
        let mut out = CycleOutput {
            u_a: 0.0,
            tau_n_m: 0.0,
            drives_enabled: false,
            closed_loop_again: false,
            ask_errors: self.watch.poll_errors(),
            clear_errors: reset,
            state: self.sample(inp, &x, &read),
            event: event.map(|e| self.event(e, inp.t_s)),
            response,
        };
        self.write_command(&cmd, &mut out);
        self.last_u_a = out.u_a;
        out.closed_loop_again = out.drives_enabled && self.watch.resend_closed_loop();
        let active = matches!(self.phase.phase(), Phase::Flight | Phase::Stance)
            || (out.drives_enabled && self.watch.confirmed());
        self.watch.end_cycle(out.u_a, active);
        self.estimator.end_cycle();
        self.counters.cycles += 1;
        out
    }

    /// The receding FF asks for a re-solve in this cycle: in stance on a plan, on the schedule
    /// (not in the touchdown cycle itself, whose plan was solved from this very sample).
    fn replan_is_due(&self) -> bool {
        let Some(r) = self.receding else {
            return false;
        };
        let since_touchdown = self.now - self.touchdown_cycle;
        self.phase.phase() == Phase::Stance
            && !self.phase.landing()
            && self.plan_state == PlanState::Active
            && since_touchdown > 0
            && r.due(
                since_touchdown,
                self.now - self.plan_cycle,
                u64::from(self.plan.n_samples.saturating_sub(1)),
            )
    }

    /// The command tail of a cycle (of [`Cycle::step`], and again of the awaited plan's cycle in
    /// [`Cycle::take_awaited_plan`]): the current for `x` in the phase and plan state as they
    /// now are, checked against the limits (out of them, or with the observer `diverged` by
    /// that residual: the fault is entered, the current is 0 and the fault's event replaces
    /// `event`), the hip torque and the drives' state.
    fn command(
        &mut self,
        x: &Estimate,
        diverged: Option<f64>,
        event: &mut Option<PhaseEvent>,
    ) -> Command {
        let mut current = self.current(x);
        let observer_fault = diverged.filter(|_| self.drives_enabled()).map(|r| Fault {
            reason: FaultReason::ObserverDiverged,
            node: NodeCode::None,
            value: r,
        });
        let fallback_limit = (self.fallbacks_in_a_row >= self.max_fallback_hops
            && self.phase.phase() == Phase::Stance
            && !self.phase.landing())
        .then(|| Fault {
            reason: FaultReason::FallbackLimit,
            node: NodeCode::None,
            value: f64::from(self.fallbacks_in_a_row),
        });
        if let Some(f) = observer_fault
            .or_else(|| self.safety.check_current(current.u_a))
            .or(fallback_limit)
            .and_then(|f| self.safety.report(f))
        {
            *event = self.enter_fault(f);
            current = CurrentCommand::default();
        }
        Command {
            current,
            tau_n_m: self.hip_torque_n_m(x),
            drives_enabled: self.drives_enabled(),
        }
    }

    /// Writes `c` into `out`: what is sent, and the state sample's command fields (phase, current
    /// parts, saturation and plan flags, hip torque); its other flags are kept.
    fn write_command(&self, c: &Command, out: &mut CycleOutput) {
        let cmd = &c.current;
        out.u_a = cmd.u_a;
        out.tau_n_m = c.tau_n_m;
        out.drives_enabled = c.drives_enabled;
        let s = &mut out.state;
        let kept = s.flags
            & (state_flags::ESTIMATE_VALID
                | state_flags::DEADLINE_MISSED
                | state_flags::OBSERVED
                | state_flags::REPLAN_DUE
                | state_flags::IQ_MEASURED);
        s.flags = kept | self.plan_flags(cmd);
        s.phase = self.phase.phase().code();
        s.u_a = cmd.u_a;
        s.u_ff_a = finite_or_zero(cmd.u_ff_a);
        s.u_efl_a = finite_or_zero(cmd.u_efl_a);
        s.tau_n_m = c.tau_n_m;
        s.plan_from_cycle = match self.plan_state {
            PlanState::Active => self.plan_cycle,
            _ => 0,
        };
    }

    /// The phase machine's command, or the response to a command it does not see.
    fn decode_command(
        &mut self,
        req: Option<&CommandRequest>,
    ) -> (Option<CommandKind>, Option<CommandResponse>) {
        let Some(req) = req else {
            return (None, None);
        };
        match req.validate() {
            Err(_) => (
                None,
                Some(self.respond(req.request_id, CommandStatus::Malformed)),
            ),
            Ok(CommandKind::SetApex) => {
                let (lo, hi) = self.apex_band();
                let status = if !self.schedule.is_empty() {
                    CommandStatus::ScheduleRunning
                } else if (lo..=hi).contains(&req.apex_m) {
                    self.apex_target_m = req.apex_m;
                    CommandStatus::Accepted
                } else {
                    CommandStatus::BadArgument
                };
                let r = self.respond(req.request_id, status).with_band(lo, hi);
                (None, Some(r))
            }
            Ok(kind) => (Some(kind), None),
        }
    }

    /// The answer: the phase after the command and the latched fault, or for `NotReady` why the
    /// inputs are not ready.
    /// The apexes the hop after the current one can reach (the believed model's reach map):
    /// from the last apex measured, or before one the target held, over the ground of the last
    /// touchdown (0 before one). [0, 0] (nothing) if it cannot be known.
    pub fn apex_band(&self) -> (f64, f64) {
        let apex = self.last_apex_m.unwrap_or(self.apex_target_m);
        self.reach
            .band(apex, self.last_ground_m)
            .unwrap_or((0.0, 0.0))
    }

    fn respond(&self, request_id: u64, status: CommandStatus) -> CommandResponse {
        let fault = match status {
            CommandStatus::NotReady => self.not_ready,
            _ => self.phase.fault(),
        };
        CommandResponse::new(
            request_id,
            status,
            self.phase.phase(),
            fault.map(|f| f.reason),
        )
    }

    /// Checks and stores a received plan; the fault it causes, if any.
    fn take_plan(&mut self, plan: &Plan) -> Option<Fault> {
        let id = self.phase.stance_id();
        match self.phase.phase() {
            Phase::Stance => {}
            Phase::Flight if plan.stance_id == id || plan.stance_id == id + 1 => {
                self.counters.plans_ignored += 1;
                return None;
            }
            Phase::Flight => return self.safety.check_plan(plan, id).err(),
            _ => {
                self.counters.plans_ignored += 1;
                return None;
            }
        }
        match self.safety.check_plan(plan, id) {
            Err(f) => Some(f),
            Ok(v) if self.plan_state == PlanState::Active && self.receding.is_some() => {
                self.take_replan(plan, v)
            }
            Ok(_) if self.plan_state != PlanState::Waiting => {
                self.counters.plans_ignored += 1;
                None
            }
            Ok(PlanValidity::Invalid) => {
                self.fall_back();
                None
            }
            Ok(_) => {
                if let Err(f) = self.follow_plan_params(plan) {
                    return Some(f);
                }
                *self.plan = *plan;
                self.plan_state = PlanState::Active;
                self.plan_cycle = self.touchdown_cycle;
                self.last_u_ff_a = plan.u_ff_a;
                self.fallbacks_in_a_row = 0;
                let latency_s = self.since_touchdown_s();
                let c = &mut self.counters;
                c.plans_applied += 1;
                c.plan_latency_max_s = c.plan_latency_max_s.max(latency_s);
                c.plan_latency_sum_s += latency_s;
                None
            }
        }
    }

    /// A receding re-solve for the stance in progress (checked by the caller): followed from its
    /// `from_cycle` if that is newer than the plan in force and not in the future, else
    /// discarded; an `Invalid` one keeps the plan in force. Both counted.
    fn take_replan(&mut self, plan: &Plan, validity: PlanValidity) -> Option<Fault> {
        if plan.from_cycle <= self.plan_cycle || plan.from_cycle > self.now {
            self.counters.replans_stale += 1;
            return None;
        }
        if validity == PlanValidity::Invalid {
            self.counters.replans_failed += 1;
            return None;
        }
        if let Err(f) = self.follow_plan_params(plan) {
            return Some(f);
        }
        *self.plan = *plan;
        self.plan_cycle = plan.from_cycle;
        self.last_u_ff_a = plan.u_ff_a;
        self.counters.replans_applied += 1;
        None
    }

    /// The EFL (and the observer's model) on the parameters `plan` was solved with; a plan whose
    /// parameters are not finite or out of their physical bounds is refused (PlanOutOfRange,
    /// the offending value). Allocation-free: the EFL and the smoothed model are plain values.
    fn follow_plan_params(&mut self, plan: &Plan) -> Result<(), Fault> {
        let refused = |value: f64| Fault {
            reason: FaultReason::PlanOutOfRange,
            node: NodeCode::None,
            value,
        };
        let efl = plan_efl(&self.controller, plan).map_err(|e| refused(e.value))?;
        self.plan_efl = efl;
        if let Some(o) = self.observer.as_mut() {
            o.set_model(*efl.model());
        }
        Ok(())
    }

    fn fall_back(&mut self) {
        self.plan_state = PlanState::Fallback {
            u_a: self.last_u_ff_a,
        };
        self.counters.plan_fallbacks += 1;
        self.fallbacks_in_a_row = self.fallbacks_in_a_row.saturating_add(1);
    }

    fn track_stance(&mut self, event: Option<PhaseEvent>, x: &Estimate) {
        match event {
            Some(PhaseEvent::Apex { y_m }) => self.last_apex_m = Some(y_m),
            Some(PhaseEvent::Touchdown) => {
                let ground = x.y_m - x.l_m * x.theta_rad.cos();
                if ground.is_finite() {
                    self.last_ground_m = ground;
                }
                self.plan_state = PlanState::Waiting;
                self.touchdown_cycle = self.now;
                let n = self.phase.stance_id() as usize;
                if let Some(&h) = self
                    .schedule
                    .get(n.saturating_sub(1))
                    .or(self.schedule.last())
                {
                    self.apex_target_m = h;
                }
            }
            Some(PhaseEvent::LiftOff | PhaseEvent::Fault(_)) => self.plan_state = PlanState::None,
            _ => {}
        }
        if self.phase.phase() != Phase::Stance {
            self.plan_state = PlanState::None;
        }
    }

    fn since_touchdown_s(&self) -> f64 {
        (self.now - self.touchdown_cycle) as f64 * self.period_s
    }

    fn current(&mut self, x: &Estimate) -> CurrentCommand {
        let hopping = matches!(self.phase.phase(), Phase::Flight | Phase::Stance);
        if hopping && self.phase.landing() {
            return self.brake.command(x.dla_m_per_s);
        }
        match self.phase.phase() {
            Phase::Idle | Phase::Fault => return CurrentCommand::default(),
            Phase::Armed | Phase::Flight => return self.controller.flight_command(),
            Phase::Stance => {}
        }
        if self.plan_state == PlanState::Waiting
            && self.since_touchdown_s() >= self.plan_deadline_s - 1e-12
        {
            self.fall_back();
        }
        let stance = self.stance_state(x);
        match self.plan_state {
            PlanState::Active => command_on_table_with(
                &self.controller,
                &self.plan_efl,
                &self.plan,
                (self.now - self.plan_cycle) as f64 * self.period_s,
                &stance,
                self.actuator_current_a(),
            ),
            PlanState::Fallback { u_a } => self.controller.fallback_command(u_a),
            PlanState::Waiting | PlanState::None => self.controller.flight_command(),
        }
    }

    /// What the stance law is given: the 1D state, or on the planar robot the 2D state as the
    /// corrected controller sees it.
    fn stance_state(&self, x: &Estimate) -> StanceState {
        match &self.planar {
            None => StanceState {
                la_m: x.la_m,
                l_m: x.l_m,
                dla_m_per_s: x.dla_m_per_s,
                dl_m_per_s: x.dl_m_per_s,
            },
            Some(p) => p.leg_state_seen(&StanceState2d {
                la_m: x.la_m,
                l_m: x.l_m,
                theta_rad: x.theta_rad,
                dla_m_per_s: x.dla_m_per_s,
                dl_m_per_s: x.dl_m_per_s,
                dtheta_rad_per_s: x.dtheta_rad_per_s,
            }),
        }
    }

    /// The estimate the controller and the state sample get: the observer's, if there is one
    /// (in the phase just decided on), and its residual if it diverged.
    fn observe(&mut self, x: &Estimate) -> (Estimate, Option<f64>) {
        let enabled = self.drives_enabled();
        // Not hopping, the rod's compression says: the observer of a robot standing on its foot
        // models it standing, and a launch from rest begins from the stance it has observed.
        let stance = self.phase.on_ground(x.compression_m);
        let complete = self.estimator.all_heard();
        self.command_lag.hold(self.last_u_a, self.period_s);
        let Some(o) = self.observer.as_mut() else {
            return (*x, None);
        };
        let e = &self.estimator;
        let fresh = Fresh {
            la: e.estimated_this_cycle(NodeRole::Actuator),
            l: e.estimated_this_cycle(NodeRole::LegEncoder),
            hip_y: e.estimated_this_cycle(NodeRole::BodyEncoder),
        };
        let ticks = e.estimate_ticks();
        let seen = o.observe(x, ticks, fresh, complete, stance, self.last_u_a);
        if enabled {
            let c = &mut self.counters;
            c.observer_residual_max_m = c.observer_residual_max_m.max(o.residual_m());
        }
        seen
    }

    /// The drives' current as the cycle knows it: the observer's estimate when it runs, else the
    /// lag of the currents sent (docs/model.md §5).
    fn actuator_current_a(&self) -> f64 {
        self.observer
            .as_ref()
            .and_then(CycleObserver::current_a)
            .unwrap_or_else(|| self.command_lag.current_a())
    }

    /// The hip torque: the flight leg-angle law in flight on the planar robot, else 0. Armed in
    /// the air counts as flight: the drives have been told closed loop and the actuator has its
    /// flight command already, and waiting for their heartbeat to confirm it would start the
    /// leg's placement at a cycle the heartbeat's timing decides (in lock-step, wall-clock
    /// heartbeats while hopperd is silent), where the in-process loop places it from its first.
    fn hip_torque_n_m(&self, x: &Estimate) -> f64 {
        let in_the_air = match self.phase.phase() {
            Phase::Flight => true,
            Phase::Armed => !self.phase.on_ground(x.compression_m),
            _ => false,
        };
        match &self.planar {
            Some(p) if in_the_air => {
                p.leg_law()
                    .torque_n_m(x.theta_rad, x.dtheta_rad_per_s, x.dx_m_per_s)
            }
            _ => 0.0,
        }
    }

    /// The cycle's state sample but for the command fields ([`Cycle::write_command`] adds them):
    /// `x` as the controller sees it (the observer's), the positions also as `read`.
    fn sample(&self, inp: &CycleInputs<'_>, x: &Estimate, read: &Estimate) -> StateSample {
        let set = |on: bool, bit: u32| if on { bit } else { 0 };
        let observed = self.observer.as_ref().is_some_and(|o| o.running());
        let flags = set(self.estimator.all_heard(), state_flags::ESTIMATE_VALID)
            | set(inp.deadline_missed, state_flags::DEADLINE_MISSED)
            | set(observed, state_flags::OBSERVED)
            | set(self.replan_due, state_flags::REPLAN_DUE);
        let iq_a = self.watch.iq_this_cycle_a().filter(|i| i.is_finite());
        let flags = flags | set(iq_a.is_some(), state_flags::IQ_MEASURED);
        // A non-finite estimate is published as 0 (the fault event says which node).
        let f = finite_or_zero;
        StateSample {
            cycle: self.now,
            t_s: f(inp.t_s),
            flags,
            stance_id: self.phase.stance_id(),
            la_m: f(x.la_m),
            l_m: f(x.l_m),
            y_m: f(x.y_m),
            dla_m_per_s: f(x.dla_m_per_s),
            dl_m_per_s: f(x.dl_m_per_s),
            dy_m_per_s: f(x.dy_m_per_s),
            wakeup_latency_s: f(inp.wakeup_latency_s),
            apex_target_m: self.apex_target_m,
            theta_rad: f(x.theta_rad),
            dtheta_rad_per_s: f(x.dtheta_rad_per_s),
            x_m: f(x.x_m),
            dx_m_per_s: f(x.dx_m_per_s),
            // The touchdown cycle's command may be replaced after this sample went out
            // (lock-step), but never this current: the observer has advanced already.
            i_est_a: f(self.actuator_current_a()),
            la_read_m: f(read.la_m),
            l_read_m: f(read.l_m),
            // The last cycle's command as sent, after any plan awaited in it (lock-step).
            u_prev_a: f(self.last_u_a),
            // The drive's measured current, for hopper-planner's estimator (flagged).
            iq_a: iq_a.unwrap_or(0.0),
            ..StateSample::zeroed()
        }
    }

    /// The saturation and plan bits of the state flags.
    fn plan_flags(&self, cmd: &CurrentCommand) -> u32 {
        let set = |on: bool, bit: u32| if on { bit } else { 0 };
        set(cmd.saturated, state_flags::SATURATED)
            | set(
                self.plan_state == PlanState::Active,
                state_flags::PLAN_ACTIVE,
            )
            | set(
                matches!(self.plan_state, PlanState::Fallback { .. }),
                state_flags::PLAN_FALLBACK,
            )
    }

    fn event(&self, e: PhaseEvent, t_s: f64) -> Event {
        let id = self.phase.stance_id();
        let c = self.now;
        let t_s = if t_s.is_finite() { t_s } else { 0.0 };
        match e {
            PhaseEvent::Touchdown => Event::new(EventKind::Touchdown, c, t_s, id, 0.0),
            PhaseEvent::LiftOff => Event::new(EventKind::LiftOff, c, t_s, id, 0.0),
            PhaseEvent::Apex { y_m } => Event::new(EventKind::Apex, c, t_s, id, y_m),
            PhaseEvent::Landing => Event::new(EventKind::Landing, c, t_s, id, 0.0),
            PhaseEvent::Fault(f) => {
                let value = if f.value.is_finite() { f.value } else { 0.0 };
                let mut ev = Event::new(EventKind::Fault, c, t_s, id, value);
                ev.reason = f.reason.code();
                ev.node = f.node.code();
                ev
            }
        }
    }
}

/// The phase machine of `cfg`: its thresholds, and the landing `Stop` begins (none for a
/// `safety.landing_timeout_s` of 0).
fn phase_machine(cfg: &DaemonConfig) -> PhaseMachine {
    let mut m = PhaseMachine::new(Thresholds {
        touchdown_compression_m: cfg.phase.touchdown_compression_m,
        liftoff_compression_m: cfg.phase.liftoff_compression_m,
    });
    let timeout_s = cfg.landing_timeout_s();
    let limit = if timeout_s > 0.0 {
        cfg.cycles(timeout_s)
    } else {
        0
    };
    m.set_landing(limit, cfg.rt.period_s);
    m
}

fn finite_or_zero(v: f64) -> f64 {
    if v.is_finite() { v } else { 0.0 }
}

/// The supervisor's limits in cycles, from the daemon config and the CAN layout's heartbeat.
pub fn watch_limits(cfg: &DaemonConfig, layout: &CanLayout) -> WatchLimits {
    let s = &cfg.safety;
    let heartbeat_cycles = cfg.cycles(layout.timing.heartbeat_period_s);
    let window_cycles = cfg.cycles(ERROR_FRAME_WINDOW_S);
    let errors_max = (s.error_frame_rate_max_hz * ERROR_FRAME_WINDOW_S).floor();
    WatchLimits {
        stale_heartbeat_cycles: heartbeat_cycles.saturating_mul(s.stale_heartbeat_periods),
        heartbeat_cycles,
        closed_loop_timeout_cycles: cfg.cycles(s.closed_loop_timeout_s),
        get_error_cycles: cfg.cycles(s.get_error_period_s),
        iq_tolerance_a: s.iq_tolerance_a,
        iq_mismatch_cycles: cfg.cycles(s.iq_mismatch_s),
        error_window_cycles: window_cycles,
        error_frames_max: errors_max.clamp(0.0, f64::from(u32::MAX)) as u32,
    }
}
