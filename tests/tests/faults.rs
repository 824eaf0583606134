//! The fault campaign (issue 15): each fault injected into a running stack (hopper-sim,
//! hopper-planner and hopperd through the launcher, lock-step, each case on a bus and an IPC
//! namespace of its own, the cases in parallel), and per fault: the cycles from the injection to
//! the fault (the cycle hopperd's current is zero and its drives idle), or that hopping rides
//! through; no panic in any process; no process left behind; no state sample lost by the
//! watcher; the fault event published once. With `--nocapture` each case prints one row of the
//! table in README.md ("Faults on a running stack").
//!
//! Faults injected by hopper-sim (`--inject KIND@SECONDS`, plant-sim/src/emulator/inject.rs) act
//! at a simulated time, which in lock-step is hopperd's cycle: the injection cycle is exact.
//! Faults from outside (signals, frames another node writes, a second controller) are measured
//! from the last state sample seen before them.
#![allow(clippy::unwrap_used)]

mod common;

use control::controller::ControllerKind;
use iceoryx2::port::subscriber::Subscriber;
use ipc_types::services::{self, Ipc};
use ipc_types::{CommandKind, CommandRequest, CommandStatus, Event, EventKind, FaultReason};
use ipc_types::{Phase, StateSample};
use launcher::stack::LaunchError;
use launcher::{Stack, StackReport, StackSpec};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The simulated time faults are injected at: the second flight of the study schedule.
const INJECT_AT_S: f64 = 0.6;
/// Control period (config/hopperd.toml).
const PERIOD_S: f64 = 0.001;
const WAIT: Duration = Duration::from_secs(120);

/// What the watcher has taken: every state sample and event, and the cycles missing between
/// consecutive samples.
#[derive(Default)]
struct Seen {
    samples: Vec<StateSample>,
    events: Vec<Event>,
    lost: u64,
}

/// hopperd's state samples and events in the stack's namespace, each kept, taken by a thread of
/// its own that only drains (the test's thread starts processes and waits: the subscriber's 1024
/// samples are ≈ 80 ms of lock-step).
struct Watch {
    seen: Arc<Mutex<Seen>>,
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

fn drain(
    state: &Subscriber<Ipc, StateSample, ()>,
    events: &Subscriber<Ipc, Event, ()>,
    seen: &Mutex<Seen>,
) {
    let mut got = Vec::new();
    while let Some(s) = state.receive().unwrap() {
        got.push(*s);
    }
    let mut evs = Vec::new();
    while let Some(e) = events.receive().unwrap() {
        evs.push(*e);
    }
    let mut seen = seen.lock().unwrap();
    for s in got {
        if let Some(last) = seen.samples.last() {
            seen.lost += s.cycle.saturating_sub(last.cycle + 1);
        }
        seen.samples.push(s);
    }
    seen.events.extend(evs);
}

impl Watch {
    fn open(prefix: &str) -> Self {
        let seen = Arc::new(Mutex::new(Seen::default()));
        let stop = Arc::new(AtomicBool::new(false));
        let (ready_tx, ready_rx) = std::sync::mpsc::channel();
        let (p, s2, st) = (prefix.to_string(), seen.clone(), stop.clone());
        let thread = std::thread::spawn(move || {
            let node = services::node().unwrap();
            let state = services::open_state_in(&node, Some(&p))
                .unwrap()
                .subscriber_builder()
                .buffer_size(services::STATE_QUEUE)
                .create()
                .unwrap();
            let events = services::open_events_in(&node, Some(&p))
                .unwrap()
                .subscriber_builder()
                .buffer_size(services::EVENTS_QUEUE)
                .create()
                .unwrap();
            ready_tx.send(()).unwrap();
            while !st.load(Ordering::Relaxed) {
                drain(&state, &events, &s2);
                std::thread::sleep(Duration::from_micros(200));
            }
            drain(&state, &events, &s2);
        });
        ready_rx.recv().unwrap();
        Self {
            seen,
            stop,
            thread: Some(thread),
        }
    }

    /// Stops the thread (after a last drain); what it saw stays.
    fn close(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            t.join().unwrap();
        }
    }

    fn seen(&self) -> std::sync::MutexGuard<'_, Seen> {
        self.seen.lock().unwrap()
    }

    fn last_cycle(&self) -> u64 {
        self.seen().samples.last().map_or(0, |s| s.cycle)
    }

    fn last_sample(&self) -> Option<StateSample> {
        self.seen().samples.last().copied()
    }

    fn lost(&self) -> u64 {
        self.seen().lost
    }

    fn faults(&self) -> Vec<Event> {
        self.seen()
            .events
            .iter()
            .filter(|e| e.kind == EventKind::Fault.code())
            .copied()
            .collect()
    }
}

impl Drop for Watch {
    fn drop(&mut self) {
        self.close();
    }
}

/// One case's stack and what it watches.
struct Run {
    name: &'static str,
    prefix: String,
    bus: String,
    stack: Stack,
    watch: Watch,
    /// Whether the samples must all arrive (a second controller on the lock-step bus clocks
    /// hopper-sim as well, and hopperd then cycles faster than any watcher can take).
    all_samples: bool,
}

/// How a case's stack differs from the study's lock-step run.
#[derive(Default)]
struct Setup {
    inject: Option<&'static str>,
    /// Run without the apex schedule (the target only changes on SetApex).
    no_schedule: bool,
}

impl Run {
    fn start(name: &'static str, setup: Setup) -> Run {
        let prefix = format!("faults-{name}-{}", std::process::id());
        let bus = format!("shm:{prefix}");
        let bins = common::binaries();
        let mut spec = common::study_spec(StackSpec::new(&bus), ControllerKind::FfEfl);
        if setup.no_schedule {
            spec.schedule = None;
        }
        // The drive watchdog at 0.5 s of wall time: lock-step stands still while a process waits
        // (the robot's 50 ms would trip on this VM's stalls). hopperd waits 50 ms for estimates.
        spec.config = Some(common::tolerant_config(&prefix, 5, 0.5));
        spec.hopperd_args = vec!["--lockstep-timeout-s".into(), "0.05".into()];
        spec.ipc_prefix = Some(prefix.clone());
        if let Some(i) = setup.inject {
            spec.sim_args = vec!["--inject".into(), i.to_string()];
        }
        let watch = Watch::open(&prefix);
        let stack = Stack::start(&spec, &bins).unwrap_or_else(|e| panic!("{name}: {e}"));
        Run {
            name,
            prefix,
            bus,
            stack,
            watch,
            all_samples: true,
        }
    }

    /// Polls the stack and the watch until `done` (at most `timeout`); the stack's fault ends the
    /// wait too (it is what most cases wait for). Whether `done` held.
    fn until(&mut self, timeout: Duration, mut done: impl FnMut(&Run) -> bool) -> bool {
        let end = Instant::now() + timeout;
        while Instant::now() < end {
            let polled = self.stack.poll();
            if done(self) {
                return true;
            }
            match polled {
                Ok(()) | Err(LaunchError::Fault { .. }) => {}
                Err(e) => panic!("{}: {e}", self.name),
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        false
    }

    fn hops(&self) -> usize {
        self.stack.hops().len()
    }

    fn wait_hops(&mut self, n: usize) {
        assert!(
            self.until(WAIT, |r| r.hops() >= n),
            "{}: no {n} hops",
            self.name
        );
    }

    /// Waits for the fault; returns its event.
    fn wait_fault(&mut self) -> Event {
        assert!(
            self.until(WAIT, |r| !r.watch.faults().is_empty()),
            "{}: no fault",
            self.name
        );
        // A few more cycles, to see that the current stays zero and no second fault comes.
        let at = self.watch.last_cycle();
        self.until(Duration::from_secs(5), |r| r.watch.last_cycle() > at + 20);
        self.watch.faults()[0]
    }

    /// Stops the stack and checks what every case must leave: no panic, no process of the stack
    /// left, no state sample lost, at most one fault event.
    fn finish(self) -> StackReport {
        self.finish_watched().0
    }

    /// [`Run::finish`], keeping what was watched.
    fn finish_watched(mut self) -> (StackReport, Watch) {
        let report = self.stack.stop();
        self.watch.close();
        let children: Vec<_> = [&report.hopperd, &report.planner, &report.sim]
            .into_iter()
            .flatten()
            .chain(&report.old_planners)
            .chain(&report.killed)
            .collect();
        for c in &children {
            assert!(
                !c.stderr_tail.contains("panicked"),
                "{}: {} panicked:\n{}",
                self.name,
                c.name,
                c.stderr_tail
            );
            assert!(
                c.status.is_some(),
                "{}: {} was not reaped",
                self.name,
                c.name
            );
        }
        let left: Vec<String> = left_behind(&self.prefix)
            .iter()
            .map(|pid| {
                let cmd = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
                format!(
                    "{pid}: {}",
                    String::from_utf8_lossy(&cmd).replace('\0', " ")
                )
            })
            .collect();
        assert!(left.is_empty(), "{}: processes left: {left:?}", self.name);
        if self.all_samples {
            assert_eq!(self.watch.lost(), 0, "{}: state samples lost", self.name);
        }
        assert!(
            self.watch.faults().len() <= 1,
            "{}: {:?}",
            self.name,
            self.watch.faults()
        );
        (report, self.watch)
    }
}

/// Processes still running with the stack's HOPPER_IPC_PREFIX in their environment.
fn left_behind(prefix: &str) -> Vec<u32> {
    let needle = format!("{}={prefix}", services::PREFIX_ENV);
    let Ok(dir) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    dir.flatten()
        .filter_map(|e| e.file_name().to_str()?.parse::<u32>().ok())
        .filter(|pid| *pid != std::process::id())
        .filter(|pid| {
            std::fs::read(format!("/proc/{pid}/environ"))
                .is_ok_and(|env| env.split(|b| *b == 0).any(|kv| kv == needle.as_bytes()))
        })
        .collect()
}

/// Checks the fault and prints the campaign's row: reason, cycles from `injected` to the fault,
/// and that the fault cycle's sample and every later one has zero current and the fault phase.
fn row(run: &Run, fault: &Event, want: FaultReason, injected: u64, bound: u64) -> u64 {
    row_of(run.name, &run.watch, fault, want, injected, bound)
}

fn row_of(
    name: &str,
    watch: &Watch,
    fault: &Event,
    want: FaultReason,
    injected: u64,
    bound: u64,
) -> u64 {
    let reason = FaultReason::from_code(fault.reason).unwrap();
    assert_eq!(reason, want, "{name}");
    assert!(
        fault.cycle >= injected,
        "{name}: fault before the injection"
    );
    let cycles = fault.cycle - injected;
    for s in watch
        .seen()
        .samples
        .iter()
        .filter(|s| s.cycle >= fault.cycle)
    {
        assert_eq!(s.u_a, 0.0, "{name}: current at cycle {}", s.cycle);
        assert_eq!(s.phase, Phase::Fault.code(), "{name}: cycle {}", s.cycle);
    }
    eprintln!(
        "CAMPAIGN | {name} | {reason:?} | {cycles} cycles (bound {bound}) | current 0 from the fault cycle |"
    );
    assert!(cycles <= bound, "{name}: {cycles} cycles, bound {bound}");
    cycles
}

/// The cycle hopper-sim's tick `tick` answered: lock-step advances one tick per torque command,
/// and hopper-sim may miss hopperd's first commands while iceoryx2 connects the two; hopperd's
/// last command (its shutdown's zero torque) is one tick more than its cycles.
fn cycle_of_tick(report: &StackReport, tick: u64) -> u64 {
    let cycles = report.hopperd_stats().unwrap()["cycles"].as_u64().unwrap();
    let ticks = report.sim_stats().unwrap()["ticks"].as_u64().unwrap();
    tick + (cycles + 1).saturating_sub(ticks)
}

/// A fault hopper-sim injects at INJECT_AT_S (a tick, so a cycle: see [`cycle_of_tick`]).
fn injected(name: &'static str, kind: &'static str, want: FaultReason, bound: u64) {
    injected_any(name, kind, &[want], bound);
}

/// [`injected`] where the first of `wants` to see the fault may report it.
fn injected_any(name: &'static str, kind: &'static str, wants: &[FaultReason], bound: u64) {
    let inject = Box::leak(format!("{kind}@{INJECT_AT_S}").into_boxed_str());
    let mut run = Run::start(
        name,
        Setup {
            inject: Some(inject),
            ..Setup::default()
        },
    );
    let fault = run.wait_fault();
    let (report, watch) = run.finish_watched();
    let reason = FaultReason::from_code(fault.reason).unwrap();
    assert!(
        wants.contains(&reason),
        "{name}: {reason:?}, not one of {wants:?}"
    );
    let at = cycle_of_tick(&report, (INJECT_AT_S / PERIOD_S).round() as u64);
    row_of(name, &watch, &fault, reason, at, bound);
}

// --- the drive (finding 1) ----------------------------------------------------------------

/// The drive latches an error: its next heartbeat (every 10 ms) reports it, or Get_Error's poll
/// does if it comes first.
#[test]
fn error_heartbeat() {
    let wants = [FaultReason::AxisError, FaultReason::DriveError];
    injected_any("error-heartbeat", "axis-error", &wants, 12);
}

/// The drive idles by itself (no frame on the bus says so): its heartbeat does.
#[test]
fn drive_idles_itself() {
    injected(
        "drive-idles",
        "axis-idle",
        FaultReason::AxisNotClosedLoop,
        12,
    );
}

/// The motor is lost, the heartbeat still says all is well: Get_Error (every 100 ms) says not.
#[test]
fn motor_lost_behind_a_healthy_heartbeat() {
    // Whichever sees it first: Get_Error's poll or the current far from the command in stance.
    let wants = [FaultReason::DriveError, FaultReason::CurrentMismatch];
    injected_any("motor-lost", "motor-lost", &wants, 102);
}

/// The drives' heartbeats stop: older than 3 periods (30 ms) is a fault.
#[test]
fn heartbeat_stops() {
    injected(
        "heartbeat-stop",
        "heartbeat-stop",
        FaultReason::StaleHeartbeat,
        42,
    );
}

/// A foreign Set_Axis_State IDLE (027#01000000) on the bus while hopping, the drive obeying it
/// (hopper-sim puts it on the bus at a simulated time, so its cycle is known).
#[test]
fn foreign_set_axis_state_idle() {
    injected(
        "foreign-idle",
        "foreign-idle",
        FaultReason::ForeignCommand,
        2,
    );
}

// --- the bus (finding 2) --------------------------------------------------------------------

#[test]
fn bus_off() {
    injected("bus-off", "bus-off", FaultReason::BusOff, 2);
}

/// A protocol error frame every cycle: more than 10 in a 0.1 s window (up to 21 cycles when the
/// burst straddles two windows).
#[test]
fn error_frame_burst() {
    injected("error-frames", "error-frames", FaultReason::BusErrors, 22);
}

/// The encoders fall silent (a stalled bus): stale after 5 cycles (lock-step waits 50 ms each).
#[test]
fn bus_stall() {
    injected("bus-stall", "estimates-stop", FaultReason::StaleEncoder, 7);
}

/// Garbage on the bus (unknown nodes, extended and remote frames, wrong lengths, NaNs, commands
/// to encoders) while hopping: hopping rides through. (A valid command to our drive would be a
/// foreign command: the foreign-IDLE case.)
#[test]
fn random_frame_flood_rides_through() {
    let mut run = Run::start("flood", Setup::default());
    run.wait_hops(2);
    let mut flooder = can_driver::open_bus(&run.bus).unwrap();
    let hops = run.hops();
    let (mut sent, mut x) = (0u64, 0x9E37_79B9u32);
    let end = Instant::now() + Duration::from_secs(2);
    while Instant::now() < end {
        for _ in 0..20 {
            x ^= x << 13;
            x ^= x >> 17;
            x ^= x << 5;
            let data = x.to_le_bytes();
            let f = match x % 5 {
                0 => can_driver::CanFrame::new(0x3E << 5 | (x >> 8) & 0x1F, &data).unwrap(),
                1 => can_driver::CanFrame::new_extended(x & 0x1FFF_FFFF, &data).unwrap(),
                2 => can_driver::CanFrame::new_remote(x & 0x7FF, false, 4).unwrap(),
                3 => can_driver::CanFrame::new(1 << 5 | 0x0E, &data[..3]).unwrap(),
                _ => can_driver::CanFrame::new(2 << 5 | 0x0E, &data).unwrap(),
            };
            flooder.send(&f).unwrap();
            sent += 1;
        }
        run.until(Duration::from_millis(1), |_| false);
    }
    assert!(
        run.until(WAIT, |r| r.hops() >= hops + 3),
        "flood: hopping stopped"
    );
    assert!(run.watch.faults().is_empty(), "{:?}", run.watch.faults());
    eprintln!(
        "CAMPAIGN | flood | none | rides through: {sent} garbage frames in 2 s, hops {hops} → {} |",
        run.hops()
    );
    run.finish();
}

// --- one controller (finding 3) -------------------------------------------------------------

/// A second hopperd on the same bus is refused at start, naming the first; the first hops on.
/// One started past the lock (another lock directory) is a foreign commander to the first.
#[test]
fn a_second_controller() {
    let mut run = Run::start("second", Setup::default());
    run.wait_hops(2);
    let bins = common::binaries();
    let mut second = std::process::Command::new(&bins.hopperd)
        .args(["--bus", &run.bus, "--lockstep", "--arm", "--allow-non-rt"])
        .env(services::PREFIX_ENV, format!("{}-2", run.prefix))
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Watching on while it starts and refuses (the watch must not lose samples).
    run.until(WAIT, |_| second.try_wait().unwrap().is_some());
    let second = second.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&second.stderr);
    assert_eq!(second.status.code(), Some(1), "{err}");
    let first = run.stack.pids()[2].unwrap();
    assert!(err.contains(&format!("hopperd pid {first}")), "{err}");
    let hops = run.hops();
    assert!(run.until(WAIT, |r| r.hops() >= hops + 2));
    assert!(run.watch.faults().is_empty());
    eprintln!(
        "CAMPAIGN | second controller (locked) | none | refused at start, exit 1, holder named; the first rides through |"
    );
    assert_eq!(
        run.watch.lost(),
        0,
        "state samples lost before the second controller"
    );
    // From here two controllers clock the lock-step hopper-sim (the rogue at 1 kHz of wall
    // time): the first cycles as fast as the frames come, faster than the watch takes samples.
    run.all_samples = false;
    let dir = std::env::temp_dir().join(format!("{}-otherlocks", run.prefix));
    let mut rogue = std::process::Command::new(&bins.hopperd)
        .args(["--bus", &run.bus, "--allow-non-rt"])
        .env(services::PREFIX_ENV, format!("{}-3", run.prefix))
        .env("HOPPER_LOCK_DIR", &dir)
        .env("IOX2_LOG_LEVEL", "Error")
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let at = run.watch.last_cycle();
    let fault = run.wait_fault();
    // SAFETY: kill with the pid of our own child.
    unsafe { libc::kill(rogue.id() as i32, libc::SIGTERM) };
    let _ = rogue.wait();
    // Its first frames come once it has opened the bus: the cycles from its start say little.
    row(&run, &fault, FaultReason::ForeignCommand, at, u64::MAX);
    eprintln!(
        "CAMPAIGN | second controller (past the lock) | ForeignCommand | at its first torque frame |"
    );
    run.finish();
}

// --- commands (finding 4) -------------------------------------------------------------------

/// `cmd apex 5`, `1000` and `0.3` are refused with the band; hopping rides through on its target.
#[test]
fn unbounded_apex_is_refused() {
    let mut run = Run::start(
        "apex",
        Setup {
            no_schedule: true,
            ..Setup::default()
        },
    );
    run.wait_hops(2);
    let node = services::node().unwrap();
    let client = services::open_command_in(&node, Some(&run.prefix))
        .unwrap()
        .client_builder()
        .create()
        .unwrap();
    for h in [5.0, 1000.0, 0.3] {
        let pending = client
            .send_copy(CommandRequest::new(7, CommandKind::SetApex, h))
            .unwrap();
        let mut answer = None;
        run.until(Duration::from_secs(10), |_| {
            answer = answer.or(pending.receive().unwrap().map(|r| *r.payload()));
            answer.is_some()
        });
        let r = answer.unwrap_or_else(|| panic!("no answer to apex {h}"));
        assert_eq!(r.status, CommandStatus::BadArgument.code(), "apex {h}");
        assert!(r.band_min_m > 0.55 && r.band_max_m < 0.9, "{r:?}");
        eprintln!(
            "CAMPAIGN | apex {h} | refused (BadArgument) | band {:.3} … {:.3} m |",
            r.band_min_m, r.band_max_m
        );
    }
    let hops = run.hops();
    assert!(run.until(WAIT, |r| r.hops() >= hops + 2));
    let target = run.watch.last_sample().unwrap().apex_target_m;
    assert_eq!(target, 0.634, "the target stays the config's");
    assert!(run.watch.faults().is_empty());
    run.finish();
}

// --- the planner (finding 5) ----------------------------------------------------------------

/// The planner is killed: the stances run on the fallback, hopping rides through (fewer than
/// `controller.max_fallback_hops` = 10 in a row).
#[test]
fn planner_sigkill_rides_through() {
    let mut run = Run::start("planner-kill", Setup::default());
    run.wait_hops(2);
    run.stack.kill_planner().unwrap();
    let hops = run.hops();
    assert!(run.until(WAIT, |r| r.hops() >= hops + 3));
    assert!(run.watch.faults().is_empty(), "{:?}", run.watch.faults());
    let fallbacks = run.stack.hops()[hops..]
        .iter()
        .filter(|h| h.record.fallback)
        .count();
    assert!(fallbacks >= 2, "{fallbacks}");
    eprintln!(
        "CAMPAIGN | planner SIGKILL | none | rides through on the fallback ({fallbacks} fallback hops) |"
    );
    run.finish();
}

/// The planner hangs (SIGSTOP): after 10 fallback stances in a row, a controlled stop.
#[test]
fn planner_sigstop_is_a_bounded_fallback() {
    let mut run = Run::start("planner-stop", Setup::default());
    run.wait_hops(2);
    assert!(run.stack.signal("hopper-planner", libc::SIGSTOP));
    let at = run.watch.last_cycle();
    let fault = run.wait_fault();
    assert_eq!(fault.value, 10.0, "the 10th fallback stance in a row");
    let cycles = row(&run, &fault, FaultReason::FallbackLimit, at, u64::MAX);
    eprintln!(
        "CAMPAIGN | planner SIGSTOP | FallbackLimit | after 10 fallback hops ({cycles} cycles) |"
    );
    run.stack.signal("hopper-planner", libc::SIGCONT);
    run.finish();
}

// --- estimates (finding 6) ------------------------------------------------------------------

#[test]
fn nan_estimates() {
    injected(
        "nan-estimate",
        "nan-estimate",
        FaultReason::ImplausibleEstimate,
        5,
    );
}

#[test]
fn absurd_estimates() {
    injected(
        "absurd-estimate",
        "absurd-estimate",
        FaultReason::ImplausibleEstimate,
        5,
    );
}

// --- processes ------------------------------------------------------------------------------

/// hopper-sim killed: no estimates, stale after 5 cycles.
#[test]
fn sim_sigkill() {
    let mut run = Run::start("sim-kill", Setup::default());
    run.wait_hops(2);
    assert!(run.stack.kill_child("hopper-sim"));
    // Counted from the cycle hopperd is in once the simulator is gone (reaped).
    let at = run.watch.last_cycle();
    let fault = run.wait_fault();
    row(&run, &fault, FaultReason::StaleEncoder, at, 7);
    run.finish();
}

/// hopper-sim stopped (SIGSTOP), then continued.
#[test]
fn sim_sigstop() {
    let mut run = Run::start("sim-stop", Setup::default());
    run.wait_hops(2);
    assert!(run.stack.signal("hopper-sim", libc::SIGSTOP));
    // The signal lands a little later (lock-step makes ≈ 13 cycles a ms): counted from a cycle
    // after it, when hopperd waits for estimates that do not come (50 ms each).
    std::thread::sleep(Duration::from_millis(20));
    let at = run.watch.last_cycle();
    let fault = run.wait_fault();
    run.stack.signal("hopper-sim", libc::SIGCONT);
    row(&run, &fault, FaultReason::StaleEncoder, at, 7);
    run.finish();
}

/// hopperd killed, or stopped: the drive's watchdog (0.5 s here, 50 ms on the robot) idles it.
/// Continued after the trip, hopperd finds the drive's watchdog error: a fault.
#[test]
fn hopperd_sigkill_and_sigstop() {
    for stop in [false, true] {
        let name = if stop { "hopperd-stop" } else { "hopperd-kill" };
        let mut run = Run::start(name, Setup::default());
        run.wait_hops(2);
        let t = Instant::now();
        if stop {
            assert!(run.stack.signal("hopperd", libc::SIGSTOP));
        } else {
            assert!(run.stack.kill_child("hopperd"));
        }
        std::thread::sleep(Duration::from_millis(800));
        if stop {
            run.stack.signal("hopperd", libc::SIGCONT);
            let fault = run.wait_fault();
            assert_eq!(
                FaultReason::from_code(fault.reason).unwrap(),
                FaultReason::AxisError
            );
            assert_eq!(fault.value, 2048.0, "the watchdog's 0x800");
        }
        let report = run.finish();
        let sim = report.sim_stats().unwrap();
        assert_eq!(sim["watchdog_trips"], 1, "{name}: {sim}");
        eprintln!(
            "CAMPAIGN | {name} | drive watchdog{} | the drive idles after 0.5 s of silence ({:.1?} waited) |",
            if stop {
                ", then AxisError when continued"
            } else {
                ""
            },
            t.elapsed()
        );
    }
}
