//! `hopper cmd stop` mid-stance lands the robot (daemon/src/landing.rs), three processes over a
//! shm bus in lock-step on the idealised robot: after the stop the apexes decay, the current
//! stays within the brake's bound, the carriage reaches its home stop slower than unbraked, and
//! the hop never drops into free fall with the drives idle:
//! hopperd stops (zero current, drives idle, `Stopped` latched, its value the landing's seconds)
//! only once the robot stands still on its foot, and the actuator's heartbeat then says idle.
//! The events say so: `Landing` at the stop, then one `Fault` `Stopped`, no `LandingTimeout`.
#![allow(clippy::unwrap_used)]

mod common;

use control::controller::ControllerKind;
use iceoryx2::port::subscriber::Subscriber;
use ipc_types::services::{self, Ipc};
use ipc_types::{CommandKind, CommandRequest, CommandStatus, Event, EventKind, FaultReason};
use ipc_types::{Phase, StateSample};
use launcher::stack::LaunchError;
use launcher::{Stack, StackSpec};
use std::time::{Duration, Instant};

const WAIT: Duration = Duration::from_secs(300);
/// config/hopperd.toml's touchdown threshold and Hopper C's L0.
const TOUCHDOWN_COMPRESSION_M: f64 = 0.002;
const L0_M: f64 = 0.534;
/// daemon::landing::BRAKE_CURRENT_MAX_A: the most the landing's brake asks for.
const BRAKE_CURRENT_MAX_A: f64 = 5.0;

/// Every state sample and event so far.
#[derive(Default)]
struct Seen {
    samples: Vec<StateSample>,
    events: Vec<Event>,
}

struct Watch {
    state: Subscriber<Ipc, StateSample, ()>,
    events: Subscriber<Ipc, Event, ()>,
    seen: Seen,
}

impl Watch {
    fn open(node: &iceoryx2::prelude::Node<Ipc>, prefix: &str) -> Self {
        let state = services::open_state_in(node, Some(prefix))
            .unwrap()
            .subscriber_builder()
            .buffer_size(services::STATE_QUEUE)
            .create()
            .unwrap();
        let events = services::open_events_in(node, Some(prefix))
            .unwrap()
            .subscriber_builder()
            .buffer_size(services::EVENTS_QUEUE)
            .create()
            .unwrap();
        Self {
            state,
            events,
            seen: Seen::default(),
        }
    }

    fn drain(&mut self) {
        while let Some(s) = self.state.receive().unwrap() {
            self.seen.samples.push(*s);
        }
        while let Some(e) = self.events.receive().unwrap() {
            self.seen.events.push(*e);
        }
    }
}

/// Polls the stack and drains the watch until `done` (at most `WAIT`).
fn until(stack: &mut Stack, w: &mut Watch, mut done: impl FnMut(&Seen) -> bool) {
    let end = Instant::now() + WAIT;
    while Instant::now() < end {
        match stack.poll() {
            Ok(()) | Err(LaunchError::Fault { .. }) => {}
            Err(e) => panic!("{e}"),
        }
        w.drain();
        if done(&w.seen) {
            return;
        }
        std::thread::sleep(Duration::from_micros(200));
    }
    panic!("timed out");
}

/// The actuator's (node 1) last heartbeat state and error over `window`.
fn actuator_heartbeat(bus: &str, window: Duration) -> Option<(u8, u32)> {
    use can_driver::cansimple::{Message, decode};
    let mut node = can_driver::open_bus(bus).unwrap();
    let end = Instant::now() + window;
    let mut last = None;
    while Instant::now() < end {
        if let Ok(Some(can_driver::BusEvent::Frame(f))) =
            node.recv_timeout(Duration::from_millis(5))
            && let Ok((
                1,
                Message::Heartbeat {
                    axis_state,
                    axis_error,
                    ..
                },
            )) = decode(&f)
        {
            last = Some((axis_state, axis_error));
        }
    }
    last
}

#[test]
fn stop_mid_stance_lands_the_robot_on_its_foot_then_idles_the_drives() {
    let prefix = common::namespace("landing");
    let bus = common::bus("landing");
    let bins = common::binaries();
    let mut spec = common::study_spec(StackSpec::new(&bus), ControllerKind::FfEfl);
    spec.config = Some(common::tolerant_config("landing", 5, 0.5));
    spec.hopperd_args = vec!["--lockstep-timeout-s".into(), "0.05".into()];
    let node = services::node().unwrap();
    let mut w = Watch::open(&node, &prefix);
    let mut stack = Stack::start(&spec, &bins).unwrap();
    // Mid-stance of the fourth hop, 30 ms after its touchdown, the current on.
    until(&mut stack, &mut w, |s| {
        s.samples
            .last()
            .is_some_and(|x| x.stance_id >= 4 && x.phase == Phase::Stance.code() && x.u_a > 1.0)
            && s.events
                .iter()
                .rev()
                .find(|e| e.kind == EventKind::Touchdown.code())
                .is_some_and(|e| s.samples.last().unwrap().cycle >= e.cycle + 30)
    });
    let stop_cycle = w.seen.samples.last().unwrap().cycle;
    let client = services::open_command_in(&node, Some(&prefix))
        .unwrap()
        .client_builder()
        .create()
        .unwrap();
    let pending = client
        .send_copy(CommandRequest::new(1, CommandKind::Stop, 0.0))
        .unwrap();
    let mut answer = None;
    until(&mut stack, &mut w, |_| {
        answer = answer.or(pending.receive().unwrap().map(|r| *r.payload()));
        answer.is_some()
    });
    assert_eq!(answer.unwrap().status, CommandStatus::Accepted.code());
    until(&mut stack, &mut w, |s| {
        s.events.iter().any(|e| e.kind == EventKind::Fault.code())
    });
    // A few more cycles: it stays down.
    let at = w.seen.samples.last().unwrap().cycle;
    until(&mut stack, &mut w, |s| {
        s.samples.last().is_some_and(|x| x.cycle > at + 500)
    });
    let heartbeat = actuator_heartbeat(&bus, Duration::from_millis(500));
    let report = stack.stop();
    w.drain();
    let (samples, events) = (&w.seen.samples, &w.seen.events);
    // The carriage's speed as it reaches its home stop after the stop (the brake's work).
    let into_stop = samples
        .iter()
        .filter(|s| s.cycle > stop_cycle && s.cycle < stop_cycle + 300 && s.la_m < 0.002)
        .map(|s| -s.dla_m_per_s)
        .fold(0.0f64, f64::max);
    eprintln!("landing: the carriage reached its home stop at {into_stop:.3} m/s after the stop");
    // Measured: 1.19 m/s braked; 1.98 m/s with the drives idled at once (landing_timeout_s = 0).
    assert!(
        into_stop < 1.8,
        "the brake slows the carriage: {into_stop} m/s"
    );

    let landing = events
        .iter()
        .find(|e| e.kind == EventKind::Landing.code())
        .unwrap_or_else(|| panic!("no Landing event: {events:?}"));
    let faults: Vec<_> = events
        .iter()
        .filter(|e| e.kind == EventKind::Fault.code())
        .collect();
    assert_eq!(
        faults.len(),
        1,
        "{faults:?}\n{}",
        common::stderr_of(&report)
    );
    let stopped = faults[0];
    assert_eq!(
        stopped.reason,
        FaultReason::Stopped.code(),
        "not a timeout: {stopped:?}"
    );
    let landing_s = stopped.value;
    let apexes: Vec<f64> = events
        .iter()
        .filter(|e| e.kind == EventKind::Apex.code() && e.cycle > landing.cycle)
        .map(|e| e.value)
        .collect();
    eprintln!(
        "landing: stopped at cycle {} (stance {}), at rest after {landing_s:.3} s, {} apexes after it: {apexes:.4?}",
        landing.cycle,
        landing.stance_id,
        apexes.len()
    );
    assert!(landing_s > 0.2 && landing_s < 15.0, "{landing_s}");
    assert!(
        apexes.windows(2).all(|p| p[1] < p[0]),
        "the apex decays: {apexes:?}"
    );
    let target = samples
        .iter()
        .find(|s| s.cycle == landing.cycle)
        .unwrap()
        .apex_target_m;
    assert!(
        apexes.first().is_none_or(|&h| h < target),
        "{apexes:?} vs {target}"
    );
    // While landing: the brake's current only, the drives armed.
    for s in samples
        .iter()
        .filter(|s| s.cycle > landing.cycle && s.cycle < stopped.cycle)
    {
        assert!(
            (0.0..=BRAKE_CURRENT_MAX_A).contains(&s.u_a),
            "cycle {}: {} A",
            s.cycle,
            s.u_a
        );
        assert_ne!(s.phase, Phase::Fault.code(), "cycle {}", s.cycle);
    }
    // Stopped standing still on its foot, and it stays there with zero current.
    let after: Vec<_> = samples
        .iter()
        .filter(|s| s.cycle >= stopped.cycle)
        .collect();
    assert!(after.len() > 400, "{} samples after the stop", after.len());
    let y_stop = after[0].y_m;
    for s in &after {
        assert_eq!(s.phase, Phase::Fault.code());
        assert_eq!(s.u_a, 0.0);
        assert!(
            L0_M - s.l_m > TOUCHDOWN_COMPRESSION_M,
            "cycle {}: the foot left the ground (L {})",
            s.cycle,
            s.l_m
        );
        assert!(
            s.dy_m_per_s.abs() < 0.02 && (s.y_m - y_stop).abs() < 0.002,
            "cycle {}: the hip moves (y {}, dy {}): no free fall with the drives idle",
            s.cycle,
            s.y_m,
            s.dy_m_per_s
        );
    }
    assert_eq!(
        heartbeat,
        Some((1, 0)),
        "the actuator idle, without error, after the landing"
    );
}
