//! `shm:<name>`: a CAN bus among processes on one machine, over iceoryx2 publish-subscribe.
//!
//! Every node has one publisher and one subscriber on the service `hopper/can/<name>/frames`, so
//! every node sees every frame; a node drops its own frames by the sender id each record carries.
//! Queues are bounded (`QUEUE_FRAMES` per subscriber, up to `MAX_QUEUE_FRAMES` for a node that
//! asks) with iceoryx2's safe overflow: a slow reader
//! loses its oldest frames and the sender never blocks, as on a real bus where a node that does
//! not read its mailbox in time loses frames. Each sender numbers its frames; a receiver that sees
//! a gap in a sender's numbers adds the gap to `lost_frames`, so no loss goes uncounted.
//! A second (event) service `hopper/can/<name>/wake` lets `recv_timeout` sleep instead of poll.

use crate::bus::{BusError, BusEvent, BusStats, CanBus, classify, remaining};
use crate::frame::{CAN_MAX_LEN, CanFrame};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use std::fmt::Debug;
use std::time::{Duration, Instant};

type Ipc = ipc_threadsafe::Service;

/// Most nodes on one shm bus (iceoryx2 sizes its shared memory for this many ports).
pub const MAX_NODES: usize = 16;
/// Frames a node's receive queue holds before the oldest is overwritten (≈ 64 ms of a 1 kHz,
/// 4-frame cycle).
pub const QUEUE_FRAMES: usize = 256;
/// The longest receive queue a node may ask for ([`ShmBus::open_with_queue`]): a recorder beside
/// a lock-step run, which goes ≈ 13× real time at 5 frames a cycle, fills 256 frames in 4 ms,
/// less than one time slice of a loaded 2-core machine; 4096 hold ≈ 60 ms of it. iceoryx2 sizes
/// every publisher's shared memory for this queue length in each subscriber.
pub const MAX_QUEUE_FRAMES: usize = 4096;
/// Senders whose sequence numbers a node remembers (nodes come and go over a bus's life).
const PEER_SLOTS: usize = 2 * MAX_NODES;
/// How long a node that has just sent stays on the bus when closed, so that the other nodes'
/// subscribers attach to its publisher before it goes: iceoryx2 0.10 drops samples of a publisher
/// that vanished before a subscriber ever connected to it (iceoryx2 issue #39).
pub const DEFAULT_LINGER: Duration = Duration::from_millis(100);

/// Hides iceoryx2's warnings (e.g. "no config file was loaded", which is expected here) unless
/// `IOX2_LOG_LEVEL` asks for them. Process-wide: for command-line tools, not for libraries.
pub fn quiet_iceoryx2_logs() {
    set_log_level_from_env_or(LogLevel::Error);
}

/// One frame as it lies in shared memory.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("hopper_can_WireFrameV1")]
pub struct WireFrame {
    /// Random id of the sending node, to drop one's own frames and to number per sender.
    sender: u64,
    /// The sender's frame number, +1 per frame.
    seq: u64,
    /// Linux `can_id` word (id and EFF/RTR/ERR flags).
    id_word: u32,
    len: u8,
    _pad: [u8; 3],
    data: [u8; CAN_MAX_LEN],
}

/// The next expected sequence number of each sender heard so far.
#[derive(Debug, Clone, Copy, Default)]
struct PeerSlot {
    sender: u64,
    next_seq: u64,
    last_heard: u64,
}

/// Fixed-size table so receive never allocates; the least recently heard sender is evicted.
#[derive(Debug)]
struct PeerTable {
    slots: [PeerSlot; PEER_SLOTS],
    clock: u64,
}

impl PeerTable {
    fn new() -> Self {
        Self {
            slots: [PeerSlot::default(); PEER_SLOTS],
            clock: 0,
        }
    }

    /// Records frame `seq` of `sender`; returns how many of its frames were skipped before it.
    fn account(&mut self, sender: u64, seq: u64) -> u64 {
        self.clock += 1;
        let clock = self.clock;
        if let Some(slot) = self
            .slots
            .iter_mut()
            .find(|s| s.sender == sender && s.last_heard != 0)
        {
            let lost = seq.saturating_sub(slot.next_seq);
            slot.next_seq = slot.next_seq.max(seq + 1);
            slot.last_heard = clock;
            return lost;
        }
        // First frame heard from this sender: what it sent before we joined is not a loss.
        let oldest = self
            .slots
            .iter_mut()
            .min_by_key(|s| s.last_heard)
            .expect("PEER_SLOTS > 0");
        *oldest = PeerSlot {
            sender,
            next_seq: seq + 1,
            last_heard: clock,
        };
        0
    }
}

/// A node on a shared-memory CAN bus.
pub struct ShmBus {
    label: String,
    sender_id: u64,
    /// Another node of this process whose frames this one drops as its own ([`ShmBus::pair`]).
    sibling_id: Option<u64>,
    next_seq: u64,
    peers: PeerTable,
    stats: BusStats,
    last_send: Option<Instant>,
    linger: Duration,
    // Ports before the node: fields drop in order, and ports must go before their node.
    publisher: Publisher<Ipc, WireFrame, ()>,
    subscriber: Subscriber<Ipc, WireFrame, ()>,
    notifier: Notifier<Ipc>,
    listener: Listener<Ipc>,
    _node: Node<Ipc>,
}

fn shm_err(name: &str, op: &'static str, e: &dyn Debug) -> BusError {
    BusError::Shm {
        name: name.to_string(),
        op,
        detail: format!("{e:?}"),
    }
}

impl ShmBus {
    /// Joins (creating if needed) the bus `name` as a new node with a receive queue of
    /// [`QUEUE_FRAMES`].
    pub fn open(name: &str) -> Result<Self, BusError> {
        Self::open_with_queue(name, QUEUE_FRAMES)
    }

    /// As [`ShmBus::open`] with a receive queue of `queue_frames` (1..=[`MAX_QUEUE_FRAMES`]),
    /// for a listener that must not lose frames while it is not scheduled (a recorder).
    pub fn open_with_queue(name: &str, queue_frames: usize) -> Result<Self, BusError> {
        if !(1..=MAX_QUEUE_FRAMES).contains(&queue_frames) {
            return Err(BusError::Shm {
                name: name.to_string(),
                op: "sizing the receive queue",
                detail: format!("{queue_frames} frames is not in 1..={MAX_QUEUE_FRAMES}"),
            });
        }
        let node = NodeBuilder::new()
            // Leave SIGINT/SIGTERM to the application; dead nodes are cleaned up below instead.
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Ipc>()
            .map_err(|e| shm_err(name, "creating the iceoryx2 node", &e))?;
        // A process killed while on the bus leaves its ports behind; free them for us. (iceoryx2
        // also does this on node creation by default; a config file may turn that off.)
        node.try_cleanup_dead_nodes();
        let frames_name = service_name(name, "frames")?;
        let wake_name = service_name(name, "wake")?;
        let frames = node
            .service_builder(&frames_name)
            .publish_subscribe::<WireFrame>()
            .max_publishers(MAX_NODES)
            .max_subscribers(MAX_NODES)
            .max_nodes(MAX_NODES)
            .subscriber_max_buffer_size(MAX_QUEUE_FRAMES)
            .history_size(0)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| shm_err(name, "opening the frame service", &e))?;
        let wake = node
            .service_builder(&wake_name)
            .event()
            .max_notifiers(MAX_NODES)
            .max_listeners(MAX_NODES)
            .max_nodes(MAX_NODES)
            .open_or_create()
            .map_err(|e| shm_err(name, "opening the wake-up service", &e))?;
        let publisher = frames
            .publisher_builder()
            .create()
            .map_err(|e| shm_err(name, "creating the publisher", &e))?;
        let subscriber = frames
            .subscriber_builder()
            .buffer_size(queue_frames)
            .create()
            .map_err(|e| shm_err(name, "creating the subscriber", &e))?;
        let notifier = wake
            .notifier_builder()
            .create()
            .map_err(|e| shm_err(name, "creating the notifier", &e))?;
        let listener = wake
            .listener_builder()
            .create()
            .map_err(|e| shm_err(name, "creating the listener", &e))?;
        // Wake the other nodes so their subscribers attach to our new publisher right away.
        let _ = notifier.notify();
        Ok(Self {
            label: format!("shm:{name}"),
            sender_id: new_sender_id(),
            sibling_id: None,
            next_seq: 0,
            peers: PeerTable::new(),
            stats: BusStats::default(),
            last_send: None,
            linger: DEFAULT_LINGER,
            publisher,
            subscriber,
            notifier,
            listener,
            _node: node,
        })
    }

    /// Two nodes of one station on the bus `name`, each of which drops the other's frames as its
    /// own: one receives, the other sends (hopperd's RT thread and its I/O thread), and neither
    /// sees the station's own commands come back, as on SocketCAN, where a socket does not
    /// receive what it sent. So a command for our drives that is received was sent by someone
    /// else.
    pub fn pair(name: &str) -> Result<(ShmBus, ShmBus), BusError> {
        let mut a = ShmBus::open(name)?;
        let mut b = ShmBus::open(name)?;
        a.sibling_id = Some(b.sender_id);
        b.sibling_id = Some(a.sender_id);
        Ok((a, b))
    }

    /// How long to stay on the bus after the last send when closed (default [`DEFAULT_LINGER`]).
    pub fn set_linger(&mut self, linger: Duration) {
        self.linger = linger;
    }

    fn err(&self, op: &'static str, e: &dyn Debug) -> BusError {
        BusError::Shm {
            name: self.label.clone(),
            op,
            detail: format!("{e:?}"),
        }
    }

    /// One record from another node turned into an event, with the counters updated.
    fn accept(&mut self, w: &WireFrame) -> Option<BusEvent> {
        self.stats.lost_frames += self.peers.account(w.sender, w.seq);
        let Ok(frame) = CanFrame::from_raw(w.id_word, usize::from(w.len), &w.data) else {
            self.stats.malformed += 1;
            return None;
        };
        let event = classify(frame);
        self.stats.count_received(&event);
        Some(event)
    }
}

fn service_name(bus: &str, what: &str) -> Result<ServiceName, BusError> {
    let s = format!("hopper/can/{bus}/{what}");
    ServiceName::new(&s).map_err(|e| shm_err(bus, "naming the service", &e))
}

/// A sender id that differs between processes and between nodes of one process.
fn new_sender_id() -> u64 {
    use std::sync::atomic::{AtomicU64, Ordering};
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64);
    let mixed = splitmix64(
        u64::from(std::process::id()) << 32
            ^ nanos
            ^ splitmix64(COUNTER.fetch_add(1, Ordering::Relaxed)),
    );
    mixed.max(1)
}

fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl CanBus for ShmBus {
    fn send(&mut self, frame: &CanFrame) -> Result<(), BusError> {
        let wire = WireFrame {
            sender: self.sender_id,
            seq: self.next_seq,
            id_word: frame.id_word(),
            len: frame.len() as u8,
            _pad: [0; 3],
            data: *frame.raw_data(),
        };
        let sample = self
            .publisher
            .loan_uninit()
            .map_err(|e| self.err("loaning a sample", &e))?;
        sample
            .write_payload(wire)
            .send()
            .map_err(|e| self.err("sending", &e))?;
        self.next_seq += 1;
        self.stats.tx_frames += 1;
        self.last_send = Some(Instant::now());
        // The wake-up is only a hint (receivers also poll before sleeping), so a failed notify
        // loses no frame.
        let _ = self.notifier.notify();
        Ok(())
    }

    fn try_recv(&mut self) -> Result<Option<BusEvent>, BusError> {
        loop {
            let wire = match self.subscriber.receive() {
                Ok(Some(sample)) => *sample,
                Ok(None) => return Ok(None),
                Err(e) => return Err(self.err("receiving", &e)),
            };
            if wire.sender == self.sender_id || Some(wire.sender) == self.sibling_id {
                continue;
            }
            if let Some(event) = self.accept(&wire) {
                return Ok(Some(event));
            }
        }
    }

    fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<BusEvent>, BusError> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(event) = self.try_recv()? {
                return Ok(Some(event));
            }
            let Some(left) = remaining(deadline) else {
                return Ok(None);
            };
            self.listener
                .timed_wait(|_| {}, left)
                .map_err(|e| self.err("waiting for a wake-up", &e))?;
        }
    }

    fn stats(&self) -> BusStats {
        self.stats
    }

    fn name(&self) -> &str {
        &self.label
    }
}

impl Drop for ShmBus {
    fn drop(&mut self) {
        let Some(last) = self.last_send else {
            return;
        };
        if let Some(left) = self.linger.checked_sub(last.elapsed()) {
            std::thread::sleep(left);
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)
mod tests {
    use super::*;

    #[test]
    fn gaps_in_a_senders_numbers_count_as_lost() {
        let mut t = PeerTable::new();
        assert_eq!(t.account(7, 100), 0, "joining late is not a loss");
        assert_eq!(t.account(7, 101), 0);
        assert_eq!(t.account(7, 105), 3);
        assert_eq!(t.account(9, 0), 0);
        assert_eq!(t.account(9, 2), 1);
        assert_eq!(t.account(7, 106), 0);
    }

    #[test]
    fn the_table_evicts_the_least_recently_heard_sender() {
        let mut t = PeerTable::new();
        for s in 1..=PEER_SLOTS as u64 {
            t.account(s, 0);
        }
        t.account(1, 1); // sender 1 heard again: sender 2 is now the oldest
        t.account(1000, 0); // evicts sender 2
        assert_eq!(t.account(1, 3), 1, "sender 1 still tracked");
        assert_eq!(
            t.account(2, 5),
            0,
            "sender 2 was forgotten, so it counts as new"
        );
    }

    #[test]
    fn sender_ids_differ() {
        let a = new_sender_id();
        let b = new_sender_id();
        assert_ne!(a, b);
        assert_ne!(a, 0);
    }
}
