//! The loop body of hopperd's RT thread and its two clocks.
//!
//! Each cycle: take at most [`MAX_RX_PER_CYCLE`] bus events into the estimator, one command
//! request (from the I/O thread's ring; `--arm` makes one itself), one plan (iceoryx2 receive,
//! allocation-free), [`Cycle::step`], then the drive frames (sent directly on SocketCAN, handed
//! to the I/O thread on shm), the state sample, the event and the response into the rings, and
//! every second the stats. No allocation, no lock, no print after warm-up.
//!
//! - **Real time** ([`Loop::run_realtime`]): absolute deadlines on CLOCK_MONOTONIC
//!   ([`Periodic`]); t_s is the release time; wake-up latency, compute time, misses accounted.
//! - **Lock-step** ([`Loop::run_lockstep`]): t_s = cycle × period. After the frames are sent the
//!   loop waits (up to the wall timeout) for one fresh estimate of every node; in a touchdown
//!   cycle, or one whose sample asks for a receding re-solve, it first publishes the state (and
//!   the touchdown), waits for the plan solved from that sample and takes it with
//!   [`Cycle::take_awaited_plan`] before sending, so the plan is in effect from the sample it
//!   was solved from (as in plant_sim::closed_loop). No deadline misses by construction.

use crate::cycle::{Cycle, CycleInputs, CycleOutput};
use crate::service::accounting::{Accounting, CyclePart};
use crate::service::drives::{DriveCommand, Drives, Outgoing};
use crate::service::outlet::{Notice, RtSide};
use can_driver::{BusEvent, CanBus};
use iceoryx2::port::subscriber::Subscriber;
use ipc_types::services::Ipc;
use ipc_types::{CommandKind, CommandRequest, Phase, Plan, Stats};
use proc_rt::rt::clock::{ClockError, Periodic, Wake, now_ns};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Bus events taken per cycle at most: a flood cannot stretch a cycle; the rest waits in the
/// bounded, loss-counting receive queue.
pub const MAX_RX_PER_CYCLE: usize = 64;
/// The request id of the `--arm` command hopperd makes itself (its response is not published).
pub const AUTO_ARM_REQUEST_ID: u64 = u64::MAX;
/// Lock-step: poll interval for the plan of a touchdown cycle.
const PLAN_POLL: Duration = Duration::from_micros(50);

/// Why the loop stopped other than by a signal.
#[derive(Debug, thiserror::Error)]
pub enum LoopError {
    #[error("clock: {0}")]
    Clock(#[from] ClockError),
}

/// Times the parts of a real-time cycle into [`Accounting::parts`]; off in lock-step.
struct PartClock {
    last_ns: u64,
    on: bool,
}

impl PartClock {
    fn off() -> Self {
        Self {
            last_ns: 0,
            on: false,
        }
    }

    fn starting_at(ns: u64) -> Self {
        Self {
            last_ns: ns,
            on: true,
        }
    }

    /// Counts the time since the last mark as `part` (a clock read that fails is skipped).
    fn mark(&mut self, acc: &mut Accounting, part: CyclePart) {
        if !self.on {
            return;
        }
        if let Ok(now) = now_ns() {
            acc.part_ns(part, now.saturating_sub(self.last_ns));
            self.last_ns = now;
        }
    }
}

/// The RT thread's state.
pub struct Loop {
    pub cycle: Cycle,
    drives: Drives,
    bus: Box<dyn CanBus>,
    plans: Subscriber<Ipc, Plan, ()>,
    out: RtSide,
    pub acc: Accounting,
    period_s: f64,
    auto_arm: bool,
    stats: Box<Stats>,
    cycles_per_stats: u64,
    lockstep_timeout: Duration,
    plan_timeout: Duration,
}

/// What the loop is built from.
pub struct LoopParts {
    pub cycle: Cycle,
    pub drives: Drives,
    pub bus: Box<dyn CanBus>,
    pub plans: Subscriber<Ipc, Plan, ()>,
    pub out: RtSide,
    pub period_s: f64,
    pub auto_arm: bool,
    pub lockstep_timeout: Duration,
    /// Lock-step: longest wall-clock wait for a touchdown's plan. hopper-sim's lock-step drive
    /// trips its watchdog after `timing.watchdog_s` of wall time without a torque command, so
    /// this must stay below it.
    pub plan_timeout: Duration,
}

impl Loop {
    pub fn new(p: LoopParts) -> Self {
        let cycles_per_stats = (1.0 / p.period_s).round().max(1.0) as u64;
        Self {
            cycle: p.cycle,
            drives: p.drives,
            bus: p.bus,
            plans: p.plans,
            out: p.out,
            acc: Accounting::new(),
            period_s: p.period_s,
            auto_arm: p.auto_arm,
            stats: Box::new(Stats::zeroed()),
            cycles_per_stats,
            lockstep_timeout: p.lockstep_timeout,
            plan_timeout: p.plan_timeout,
        }
    }

    pub fn bus_stats(&self) -> can_driver::BusStats {
        self.bus.stats()
    }

    pub fn dropped(&self) -> u64 {
        self.out.dropped
    }

    fn on_bus_event(&mut self, ev: &BusEvent) {
        match ev {
            // Refusals are counted by the cycle (frames_rejected).
            BusEvent::Frame(f) => {
                let _ = self.cycle.on_frame(f);
            }
            // Nothing queued before the bus-off may go out after it.
            BusEvent::BusOff { .. } => {
                self.out.drop_queued_frames();
                self.cycle.on_bus_off();
            }
            BusEvent::Error { kind, .. } => self.cycle.on_bus_error(*kind),
        }
    }

    /// Takes what the bus holds, at most [`MAX_RX_PER_CYCLE`] events.
    pub fn drain_bus(&mut self) {
        for _ in 0..MAX_RX_PER_CYCLE {
            match self.bus.try_recv() {
                Ok(Some(ev)) => self.on_bus_event(&ev),
                Ok(None) => return,
                Err(_) => {
                    self.acc.rx_errors += 1;
                    return;
                }
            }
        }
    }

    fn command(&mut self) -> Option<CommandRequest> {
        if let Some(c) = self.out.command() {
            if let Err(e) = c.validate() {
                self.out.notice(Notice::CommandRefused(e));
            }
            return Some(c);
        }
        let phase = self.cycle.phase();
        if self.auto_arm && phase != Phase::Idle {
            self.auto_arm = false;
        }
        (self.auto_arm && phase == Phase::Idle).then_some(CommandRequest::new(
            AUTO_ARM_REQUEST_ID,
            CommandKind::Arm,
            0.0,
        ))
    }

    /// Drain, command, plan, step: the cycle's decision (nothing sent yet).
    pub fn step(&mut self, t_s: f64, latency_s: f64, missed: bool) -> CycleOutput {
        self.step_timed(t_s, latency_s, missed, &mut PartClock::off())
    }

    fn step_timed(
        &mut self,
        t_s: f64,
        latency_s: f64,
        missed: bool,
        parts: &mut PartClock,
    ) -> CycleOutput {
        self.drain_bus();
        parts.mark(&mut self.acc, CyclePart::Drain);
        let command = self.command();
        let sample = self.plans.receive().ok().flatten();
        if let Some(p) = &sample
            && let Err(e) = p.validate()
        {
            self.out.notice(Notice::PlanRefused(e));
        }
        let plan: Option<&Plan> = sample.as_deref();
        parts.mark(&mut self.acc, CyclePart::Plan);
        let out = self.cycle.step(&CycleInputs {
            t_s,
            wakeup_latency_s: latency_s,
            deadline_missed: missed,
            command: command.as_ref(),
            plan,
        });
        parts.mark(&mut self.acc, CyclePart::Step);
        out
    }

    fn send(&mut self, frames: &Outgoing) {
        for f in frames.frames() {
            let ok = if self.out.relays_frames() {
                self.out.send_frame(*f)
            } else {
                self.bus.send(f).is_ok()
            };
            if ok {
                self.acc.tx_frames += 1;
            } else {
                self.acc.tx_errors += 1;
            }
        }
    }

    /// Sends the cycle's frames and queues its samples; `published` when the state and the
    /// event already went out (lock-step touchdown).
    pub fn act(&mut self, out: &CycleOutput, extra: Option<ipc_types::Event>, published: bool) {
        self.act_timed(out, extra, published, &mut PartClock::off());
    }

    fn act_timed(
        &mut self,
        out: &CycleOutput,
        extra: Option<ipc_types::Event>,
        published: bool,
        parts: &mut PartClock,
    ) {
        let frames = self.drives.cycle(&DriveCommand::of(out));
        self.send(&frames);
        if !published {
            self.publish(out);
        }
        if let Some(e) = extra {
            self.out.event(e);
        }
        if let Some(r) = out.response
            && r.request_id != AUTO_ARM_REQUEST_ID
        {
            self.out.response(r);
        }
        let c = self.cycle.counters();
        if c.cycles.is_multiple_of(self.cycles_per_stats) {
            self.push_stats(out.state.t_s);
        }
        parts.mark(&mut self.acc, CyclePart::Send);
        self.out.flush();
        parts.mark(&mut self.acc, CyclePart::Flush);
    }

    fn publish(&mut self, out: &CycleOutput) {
        self.out.state(out.state);
        if let Some(e) = out.event {
            self.out.event(e);
        }
    }

    fn push_stats(&mut self, t_s: f64) {
        let c = self.cycle.counters();
        let bus = self.bus.stats();
        let dropped = self.out.dropped;
        self.acc.fill_stats(&mut self.stats, t_s, &c, &bus, dropped);
        self.out.stats(&self.stats);
    }

    /// Zero current and the drives idle, then the last stats; the I/O thread is told to finish.
    pub fn shut_down(&mut self, t_s: f64) {
        let frames = self.drives.safe();
        self.send(&frames);
        self.push_stats(t_s);
        self.out.finish();
    }

    /// Real time on absolute deadlines until `stop` or `max_cycles`.
    pub fn run_realtime(
        &mut self,
        stop: &AtomicBool,
        max_cycles: Option<u64>,
    ) -> Result<(), LoopError> {
        let mut clock = Periodic::new(Duration::from_secs_f64(self.period_s))?;
        let mut t_s = 0.0;
        self.out.started();
        loop {
            let wake = clock.wait()?;
            if stop.load(Ordering::Relaxed)
                || max_cycles.is_some_and(|n| self.cycle.counters().cycles >= n)
            {
                break;
            }
            t_s = self.realtime_cycle(&wake, &clock)?;
            self.out.cycle_done();
        }
        self.shut_down(t_s);
        Ok(())
    }

    /// One real-time cycle after `clock.wait()` returned `wake`; returns its t_s.
    pub fn realtime_cycle(&mut self, wake: &Wake, clock: &Periodic) -> Result<f64, LoopError> {
        self.acc.deadline_misses = clock.deadline_misses();
        self.acc.skipped_releases = clock.skipped_releases();
        self.acc.wake.record(wake.latency_ns);
        let t_s = wake.release_ns as f64 * 1e-9;
        let mut parts = PartClock::starting_at(wake.woke_ns);
        let out = self.step_timed(
            t_s,
            wake.latency_ns as f64 * 1e-9,
            wake.previous_missed,
            &mut parts,
        );
        self.act_timed(&out, None, false, &mut parts);
        let end = now_ns()?;
        self.acc.compute_ns(end.saturating_sub(wake.woke_ns));
        Ok(t_s)
    }

    /// Lock-step until `stop` or `max_cycles`.
    pub fn run_lockstep(
        &mut self,
        stop: &AtomicBool,
        max_cycles: Option<u64>,
    ) -> Result<(), LoopError> {
        let mut t_s = 0.0;
        self.out.started();
        loop {
            if stop.load(Ordering::Relaxed)
                || max_cycles.is_some_and(|n| self.cycle.counters().cycles >= n)
            {
                break;
            }
            let start = now_ns()?;
            t_s = self.cycle.counters().cycles as f64 * self.period_s;
            let mut out = self.step(t_s, 0.0, false);
            let awaited = self.cycle.plan_awaited();
            let mut extra = None;
            let mut waited_ns = 0;
            if awaited {
                self.publish(&out);
                self.out.flush();
                let w0 = now_ns()?;
                extra = self.await_plan(&mut out, stop);
                waited_ns = now_ns()?.saturating_sub(w0);
            }
            self.act(&out, extra, awaited);
            self.out.cycle_done();
            // Compute time is the cycle's own work, not the wait for the planner.
            let busy_ns = now_ns()?.saturating_sub(start).saturating_sub(waited_ns);
            self.acc.compute_ns(busy_ns);
            self.await_estimates(stop);
        }
        self.shut_down(t_s);
        Ok(())
    }

    /// Lock-step: the plan this cycle awaits (its stance's, solved from this cycle's sample for
    /// a re-solve), within the wall timeout.
    fn await_plan(&mut self, out: &mut CycleOutput, stop: &AtomicBool) -> Option<ipc_types::Event> {
        let deadline = Instant::now() + self.plan_timeout;
        let id = out.state.stance_id;
        let replan = out.state.flags & ipc_types::state_flags::REPLAN_DUE != 0;
        while Instant::now() < deadline && !stop.load(Ordering::Relaxed) {
            match self.plans.receive() {
                Ok(Some(sample)) => {
                    if let Err(e) = sample.validate() {
                        self.out.notice(Notice::PlanRefused(e));
                    } else if sample.stance_id < id
                        || (replan && sample.from_cycle < out.state.cycle)
                    {
                        continue; // a late plan of an earlier stance or cycle: not this one's
                    }
                    return self.cycle.take_awaited_plan(&sample, out);
                }
                _ => std::thread::sleep(PLAN_POLL),
            }
        }
        self.acc.lockstep_timeouts += 1;
        None
    }

    /// Lock-step: wait until every node has sent a fresh estimate (or the wall timeout).
    fn await_estimates(&mut self, stop: &AtomicBool) {
        let deadline = Instant::now() + self.lockstep_timeout;
        while !self.cycle.estimates_fresh() {
            let Some(left) = deadline.checked_duration_since(Instant::now()) else {
                self.acc.lockstep_timeouts += 1;
                return;
            };
            if stop.load(Ordering::Relaxed) {
                return;
            }
            // Short waits so a signal is noticed soon.
            match self.bus.recv_timeout(left.min(Duration::from_millis(20))) {
                Ok(Some(ev)) => self.on_bus_event(&ev),
                Ok(None) => {}
                Err(_) => self.acc.rx_errors += 1,
            }
        }
    }
}
