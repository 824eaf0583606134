//! The RT thread's link to the I/O thread: preallocated wait-free SPSC rings (rtrb) and a futex
//! doorbell. iceoryx2 0.10 allocates a small block (an `Rc`/`Arc` of the sample's shared state)
//! for every sample it loans, on every publish path (`loan_uninit`, `send_copy`, responses), so
//! the RT thread publishes nothing itself: it pushes copies into these rings (a move into a
//! preallocated slot) and rings the doorbell; the I/O thread does the iceoryx2 calls. Receiving
//! (plans) does not allocate and stays on the RT thread.

use crate::service::doorbell::Doorbell;
use can_driver::CanFrame;
use ipc_types::{CommandRequest, CommandResponse, Event, PayloadError, StateSample, Stats};
use proc_rt::watchdog::{Heartbeat, Liveness};
use rtrb::{Consumer, Producer, RingBuffer};
use std::sync::Arc;
use std::sync::atomic::{AtomicU32, Ordering};

/// 2 s of state samples at 1 kHz: the I/O thread may be late by that much before one is lost.
pub const STATE_RING: usize = 2048;
pub const EVENT_RING: usize = 256;
pub const RESPONSE_RING: usize = 32;
pub const COMMAND_RING: usize = 32;
pub const STATS_RING: usize = 2;
pub const NOTICE_RING: usize = 64;
/// Frames the RT thread may queue for the bus in one burst (a cycle sends 1–4).
pub const FRAME_RING: usize = 256;

/// Something the RT thread cannot print itself; the I/O thread says it on stderr.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Notice {
    /// A received plan failed its checks (layout version, codes, values).
    PlanRefused(PayloadError),
    /// A command request failed its checks (answered `Malformed`).
    CommandRefused(PayloadError),
}

/// State both threads (and the watchdog) read without locks.
#[derive(Debug, Default)]
pub struct Shared {
    pub bell: Doorbell,
    /// The RT loop's start, completed cycles and end: the systemd watchdog checks that the
    /// cycles advance; once finished (its last frames queued) the I/O thread drains and exits.
    pub live: Heartbeat,
    /// Frames queued with an older epoch are dropped, not sent (a bus-off: frames queued before
    /// it must not go out after it).
    pub frame_epoch: AtomicU32,
}

/// A frame for the I/O thread's bus, with the epoch it was queued in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct QueuedFrame {
    pub epoch: u32,
    pub frame: CanFrame,
}

impl IoSide {
    /// Whether `q` may still be sent (it was queued in the current epoch).
    pub fn current(&self, q: &QueuedFrame) -> bool {
        q.epoch == self.shared.frame_epoch.load(Ordering::Acquire)
    }
}

impl Liveness for Shared {
    fn heartbeat(&self) -> &Heartbeat {
        &self.live
    }
}

impl Shared {
    pub fn new() -> Arc<Self> {
        Arc::new(Self::default())
    }
}

/// The RT thread's ends.
pub struct RtSide {
    shared: Arc<Shared>,
    state: Producer<StateSample>,
    events: Producer<Event>,
    responses: Producer<CommandResponse>,
    stats: Producer<Stats>,
    notices: Producer<Notice>,
    /// `Some` when the bus is sent to by the I/O thread (shm: its publisher allocates).
    frames: Option<Producer<QueuedFrame>>,
    epoch: u32,
    commands: Consumer<CommandRequest>,
    /// Items that found their ring full (never blocks, never allocates).
    pub dropped: u64,
}

/// The I/O thread's ends.
pub struct IoSide {
    pub shared: Arc<Shared>,
    pub state: Consumer<StateSample>,
    pub events: Consumer<Event>,
    pub responses: Consumer<CommandResponse>,
    pub stats: Consumer<Stats>,
    pub notices: Consumer<Notice>,
    pub frames: Option<Consumer<QueuedFrame>>,
    pub commands: Producer<CommandRequest>,
}

/// All rings, allocated now; `relay_frames` adds the frame ring.
pub fn rings(shared: &Arc<Shared>, relay_frames: bool) -> (RtSide, IoSide) {
    let (sp, sc) = RingBuffer::new(STATE_RING);
    let (ep, ec) = RingBuffer::new(EVENT_RING);
    let (rp, rc) = RingBuffer::new(RESPONSE_RING);
    let (tp, tc) = RingBuffer::new(STATS_RING);
    let (np, nc) = RingBuffer::new(NOTICE_RING);
    let (cp, cc) = RingBuffer::new(COMMAND_RING);
    let (fp, fc) = if relay_frames {
        let (p, c) = RingBuffer::new(FRAME_RING);
        (Some(p), Some(c))
    } else {
        (None, None)
    };
    (
        RtSide {
            shared: shared.clone(),
            state: sp,
            events: ep,
            responses: rp,
            stats: tp,
            notices: np,
            frames: fp,
            epoch: 0,
            commands: cc,
            dropped: 0,
        },
        IoSide {
            shared: shared.clone(),
            state: sc,
            events: ec,
            responses: rc,
            stats: tc,
            notices: nc,
            frames: fc,
            commands: cp,
        },
    )
}

fn push<T>(ring: &mut Producer<T>, v: T, dropped: &mut u64) {
    if ring.push(v).is_err() {
        *dropped += 1;
    }
}

impl RtSide {
    pub fn relays_frames(&self) -> bool {
        self.frames.is_some()
    }

    /// Queues a frame for the I/O thread's bus; false if the ring is full (or there is none).
    pub fn send_frame(&mut self, frame: CanFrame) -> bool {
        let epoch = self.epoch;
        match &mut self.frames {
            Some(ring) => ring.push(QueuedFrame { epoch, frame }).is_ok(),
            None => false,
        }
    }

    /// The frames queued so far are not to be sent (the bus went off).
    pub fn drop_queued_frames(&mut self) {
        self.epoch = self.epoch.wrapping_add(1);
        self.shared.frame_epoch.store(self.epoch, Ordering::Release);
    }

    pub fn state(&mut self, s: StateSample) {
        push(&mut self.state, s, &mut self.dropped);
    }

    pub fn event(&mut self, e: Event) {
        push(&mut self.events, e, &mut self.dropped);
    }

    pub fn response(&mut self, r: CommandResponse) {
        push(&mut self.responses, r, &mut self.dropped);
    }

    pub fn stats(&mut self, s: &Stats) {
        push(&mut self.stats, *s, &mut self.dropped);
    }

    pub fn notice(&mut self, n: Notice) {
        push(&mut self.notices, n, &mut self.dropped);
    }

    /// The next command request, if one came.
    pub fn command(&mut self) -> Option<CommandRequest> {
        self.commands.pop().ok()
    }

    /// Wakes the I/O thread for what was queued.
    pub fn flush(&self) {
        self.shared.bell.ring();
    }

    /// The loop is running (systemd may be told READY=1).
    pub fn started(&self) {
        self.shared.live.start();
    }

    /// Counts a completed cycle for the watchdog.
    pub fn cycle_done(&self) {
        self.shared.live.beat();
    }

    /// The loop is over: the I/O thread sends what is queued and exits.
    pub fn finish(&self) {
        self.shared.live.finish();
        self.shared.bell.ring();
    }
}
