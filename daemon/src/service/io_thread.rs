//! The I/O thread: everything of hopperd's per-cycle output that iceoryx2 would allocate for.
//!
//! It sleeps on the doorbell (or 1 ms, to poll for command requests), then empties the rings in
//! order of urgency: CAN frames (shm bus only), state samples, events (each followed by a
//! notification on hopper/events/wake), command responses, stats, notices. Command requests
//! go the other way. It runs SCHED_FIFO one priority below the RT thread on the same core when
//! the RT setup succeeded, so it runs as soon as the RT cycle sleeps and never preempts it.

use crate::service::outlet::{IoSide, Notice};
use can_driver::CanBus;
use iceoryx2::active_request::ActiveRequest;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::server::Server;
use iceoryx2::prelude::*;
use ipc_types::services::{self, Ipc, ServiceError};
use ipc_types::{
    CommandRequest, CommandResponse, Event, EventKind, FaultReason, NodeCode, StateSample, Stats,
};
use std::time::Duration;

/// Longest sleep between looks at the command server.
const POLL: Duration = Duration::from_millis(1);
/// Requests awaiting their response; more are dropped (the client sees no answer).
const MAX_PENDING: usize = 32;

type Request = ActiveRequest<Ipc, CommandRequest, (), CommandResponse, ()>;

/// Requests handed to the RT thread, awaiting its response. Each gets an id of the I/O thread's
/// own (two clients may choose the same `request_id`); the client's id is restored in the answer.
#[derive(Default)]
struct Pending {
    next_id: u64,
    waiting: Vec<(u64, u64, Request)>,
}

impl Pending {
    /// The id under which the RT thread sees the request.
    fn add(&mut self, client_id: u64, q: Request) -> u64 {
        self.next_id += 1;
        self.waiting.push((self.next_id, client_id, q));
        self.next_id
    }

    fn take(&mut self, id: u64) -> Option<(u64, Request)> {
        let i = self.waiting.iter().position(|(own, _, _)| *own == id)?;
        let (_, client_id, q) = self.waiting.swap_remove(i);
        Some((client_id, q))
    }
}

/// The I/O thread's iceoryx2 ports (and, for shm, the bus node it sends on).
pub struct IoPorts {
    state: Publisher<Ipc, StateSample, ()>,
    events: Publisher<Ipc, Event, ()>,
    wake: Notifier<Ipc>,
    stats: Publisher<Ipc, Stats, ()>,
    server: Server<Ipc, CommandRequest, (), CommandResponse, ()>,
    tx_bus: Option<Box<dyn CanBus>>,
    // Ports before the node: fields drop in order.
    _node: Node<Ipc>,
}

fn port_err(service: &str, op: &'static str, e: &dyn std::fmt::Debug) -> ServiceError {
    ServiceError {
        service: services::name(service),
        op,
        detail: format!("{e:?}"),
    }
}

impl IoPorts {
    /// The ports under `prefix` (see ipc_types::services; hopperd passes the environment's).
    pub fn open(
        tx_bus: Option<Box<dyn CanBus>>,
        prefix: Option<&str>,
    ) -> Result<Self, ServiceError> {
        let node = services::node()?;
        let state = services::open_state_in(&node, prefix)?
            .publisher_builder()
            .create()
            .map_err(|e| port_err(services::STATE, "creating the publisher", &e))?;
        let events = services::open_events_in(&node, prefix)?
            .publisher_builder()
            .create()
            .map_err(|e| port_err(services::EVENTS, "creating the publisher", &e))?;
        let wake = services::open_events_wake_in(&node, prefix)?
            .notifier_builder()
            .create()
            .map_err(|e| port_err(services::EVENTS_WAKE, "creating the notifier", &e))?;
        let stats = services::open_stats_in(&node, prefix)?
            .publisher_builder()
            .create()
            .map_err(|e| port_err(services::STATS, "creating the publisher", &e))?;
        let server = services::open_command_in(&node, prefix)?
            .server_builder()
            .create()
            .map_err(|e| port_err(services::COMMAND, "creating the server", &e))?;
        Ok(Self {
            state,
            events,
            wake,
            stats,
            server,
            tx_bus,
            _node: node,
        })
    }
}

/// What the I/O thread counted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct IoReport {
    pub frames_sent: u64,
    pub frame_send_errors: u64,
    /// Frames queued before a bus-off, not sent.
    pub frames_dropped: u64,
    pub publish_errors: u64,
    pub requests: u64,
}

/// Runs until the RT loop has finished and every ring is empty.
pub fn run(mut ports: IoPorts, mut side: IoSide) -> IoReport {
    let mut pending = Pending::default();
    let mut report = IoReport::default();
    loop {
        let ticket = side.shared.bell.ticket();
        let done = side.shared.live.finished();
        let busy = pump(&mut ports, &mut side, &mut pending, &mut report);
        if done && !busy {
            return report;
        }
        if !busy {
            side.shared.bell.wait(ticket, POLL);
        }
    }
}

/// One pass over every ring; whether anything was done.
fn pump(p: &mut IoPorts, s: &mut IoSide, pending: &mut Pending, r: &mut IoReport) -> bool {
    let mut busy = false;
    while let (Some(Ok(q)), Some(bus)) = (s.frames.as_mut().map(|r| r.pop()), &mut p.tx_bus) {
        busy = true;
        if !s.current(&q) {
            r.frames_dropped += 1;
            continue;
        }
        match bus.send(&q.frame) {
            Ok(()) => r.frames_sent += 1,
            Err(_) => r.frame_send_errors += 1,
        }
    }
    while let Ok(x) = s.state.pop() {
        busy = true;
        if p.state.send_copy(x).is_err() {
            r.publish_errors += 1;
        }
    }
    while let Ok(e) = s.events.pop() {
        busy = true;
        say_fault(&e);
        if p.events.send_copy(e).is_err() {
            r.publish_errors += 1;
        }
        let _ = p
            .wake
            .notify_with_custom_event_id(services::EVENT_PUBLISHED);
    }
    while let Ok(resp) = s.responses.pop() {
        busy = true;
        if let Some((client_id, q)) = pending.take(resp.request_id) {
            let answer = CommandResponse {
                request_id: client_id,
                ..resp
            };
            if q.send_copy(answer).is_err() {
                r.publish_errors += 1;
            }
        }
    }
    while let Ok(x) = s.stats.pop() {
        busy = true;
        if p.stats.send_copy(x).is_err() {
            r.publish_errors += 1;
        }
    }
    while let Ok(n) = s.notices.pop() {
        busy = true;
        say(&n);
    }
    busy | take_requests(p, s, pending, r)
}

fn take_requests(p: &IoPorts, s: &mut IoSide, pending: &mut Pending, r: &mut IoReport) -> bool {
    let mut busy = false;
    while let Ok(Some(q)) = p.server.receive() {
        busy = true;
        r.requests += 1;
        if pending.waiting.len() >= MAX_PENDING || s.commands.slots() == 0 {
            // Dropping the request tells the client it will get no answer.
            continue;
        }
        let mut req = *q.payload();
        let client_id = req.request_id;
        req.request_id = pending.add(client_id, q);
        let _ = s.commands.push(req);
    }
    busy
}

fn say(n: &Notice) {
    match n {
        Notice::PlanRefused(e) => eprintln!("hopperd: refused a plan on hopper/plan: {e}"),
        Notice::CommandRefused(e) => {
            eprintln!("hopperd: refused a command on hopper/command (answered Malformed): {e}")
        }
    }
}

/// A fault is said once on stderr, as it is published once on hopper/events.
fn say_fault(e: &Event) {
    if e.kind != EventKind::Fault.code() {
        return;
    }
    let reason = FaultReason::from_code(e.reason)
        .map_or_else(|_| format!("code {}", e.reason), |r| format!("{r:?}"));
    let node = NodeCode::from_code(e.node)
        .map_or_else(|_| format!("code {}", e.node), |n| format!("{n:?}"));
    eprintln!(
        "hopperd: FAULT {reason} (node {node}, value {}) at cycle {}: zero current, drives idle, \
         latched until `hopper cmd reset`",
        e.value, e.cycle
    );
}
