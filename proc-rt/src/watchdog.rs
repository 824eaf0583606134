//! systemd integration: READY=1 once the RT loop runs, then WATCHDOG=1 every half watchdog
//! interval *only while the loop's cycle counter advances*, from a thread of its own. A stalled
//! loop (a wedged bus wait, a livelock) therefore stops the pings and systemd restarts the
//! service (`WatchdogSec=`, `Restart=on-failure`). Nothing happens without `NOTIFY_SOCKET`.

use sd_notify::NotifyState;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

/// How often the thread looks at the loop before READY=1 and when no watchdog is configured.
const LOOK: Duration = Duration::from_millis(10);

/// Whether a ping is due: the counter moved since the last look.
pub fn advanced(last: u64, now: u64) -> bool {
    now != last
}

/// What the notifier thread watches: a loop that has started, counts its iterations and ends.
/// Set by the loop's thread, read by the notifier (atomics only: the RT thread may beat it).
#[derive(Debug, Default)]
pub struct Heartbeat {
    started: AtomicBool,
    rounds: AtomicU64,
    finished: AtomicBool,
}

impl Heartbeat {
    /// The loop is running (READY=1 may be sent).
    pub fn start(&self) {
        self.started.store(true, Ordering::Release);
    }
    /// One more iteration (must happen between two pings).
    #[inline]
    pub fn beat(&self) {
        self.rounds.fetch_add(1, Ordering::Relaxed);
    }
    /// The loop is over (STOPPING=1, the notifier ends).
    pub fn finish(&self) {
        self.finished.store(true, Ordering::Release);
    }
    pub fn started(&self) -> bool {
        self.started.load(Ordering::Acquire)
    }
    pub fn rounds(&self) -> u64 {
        self.rounds.load(Ordering::Relaxed)
    }
    pub fn finished(&self) -> bool {
        self.finished.load(Ordering::Acquire)
    }
}

/// Whatever holds the loop's [`Heartbeat`]: hopperd shares it with its I/O thread inside a larger
/// struct; the planner's loop has nothing else to share and gives the heartbeat itself.
pub trait Liveness: Send + Sync {
    fn heartbeat(&self) -> &Heartbeat;
}

impl Liveness for Heartbeat {
    fn heartbeat(&self) -> &Heartbeat {
        self
    }
}

/// Starts the notifier thread when systemd (or a test) gave a `NOTIFY_SOCKET`; pings every
/// half `WATCHDOG_USEC`.
pub fn spawn<L: Liveness + 'static>(live: Arc<L>) -> Option<JoinHandle<()>> {
    std::env::var_os("NOTIFY_SOCKET")?;
    let interval = sd_notify::watchdog_enabled().map(|d| d / 2);
    std::thread::Builder::new()
        .name("watchdog".into())
        .spawn(move || run(live.heartbeat(), interval))
        .ok()
}

fn run(live: &Heartbeat, interval: Option<Duration>) {
    while !live.started() {
        if live.finished() {
            return;
        }
        std::thread::sleep(LOOK);
    }
    let _ = sd_notify::notify(&[NotifyState::Ready]);
    let interval = interval.filter(|d| !d.is_zero()).unwrap_or(LOOK);
    let mut last = live.rounds();
    while !live.finished() {
        std::thread::sleep(interval);
        let now = live.rounds();
        if advanced(last, now) && sd_notify::watchdog_enabled().is_some() {
            let _ = sd_notify::notify(&[NotifyState::Watchdog]);
        }
        last = now;
    }
    let _ = sd_notify::notify(&[NotifyState::Stopping]);
}
