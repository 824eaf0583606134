//! systemd integration: READY=1 once the RT loop runs, then WATCHDOG=1 every half watchdog
//! interval *only while the loop's cycle counter advances*, from a thread of its own. A stalled
//! loop (a wedged bus wait, a livelock) therefore stops the pings and systemd restarts the
//! service (`WatchdogSec=`, `Restart=on-failure`). Nothing happens without `NOTIFY_SOCKET`.

use crate::service::outlet::Shared;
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
/// hopperd's RT loop implements it on [`Shared`]; a loop with nothing else to share (the
/// planner's) uses a [`Heartbeat`].
pub trait Liveness: Send + Sync {
    /// The loop is running (READY=1 may be sent).
    fn started(&self) -> bool;
    /// Iterations so far (must move between two pings).
    fn progress(&self) -> u64;
    /// The loop is over (STOPPING=1, the thread ends).
    fn finished(&self) -> bool;
}

impl Liveness for Shared {
    fn started(&self) -> bool {
        self.started.load(Ordering::Acquire)
    }
    fn progress(&self) -> u64 {
        self.cycles.load(Ordering::Relaxed)
    }
    fn finished(&self) -> bool {
        self.rt_done.load(Ordering::Acquire)
    }
}

/// A [`Liveness`] of its own: [`start`](Self::start) once the loop runs, [`beat`](Self::beat)
/// every round, [`finish`](Self::finish) at the end.
#[derive(Debug, Default)]
pub struct Heartbeat {
    started: AtomicBool,
    rounds: AtomicU64,
    finished: AtomicBool,
}

impl Heartbeat {
    pub fn start(&self) {
        self.started.store(true, Ordering::Release);
    }
    pub fn beat(&self) {
        self.rounds.fetch_add(1, Ordering::Relaxed);
    }
    pub fn finish(&self) {
        self.finished.store(true, Ordering::Release);
    }
}

impl Liveness for Heartbeat {
    fn started(&self) -> bool {
        self.started.load(Ordering::Acquire)
    }
    fn progress(&self) -> u64 {
        self.rounds.load(Ordering::Relaxed)
    }
    fn finished(&self) -> bool {
        self.finished.load(Ordering::Acquire)
    }
}

/// Starts the notifier thread when systemd (or a test) gave a `NOTIFY_SOCKET`; pings every
/// half `WATCHDOG_USEC`.
pub fn spawn<L: Liveness + 'static>(live: Arc<L>) -> Option<JoinHandle<()>> {
    std::env::var_os("NOTIFY_SOCKET")?;
    let interval = sd_notify::watchdog_enabled().map(|d| d / 2);
    std::thread::Builder::new()
        .name("watchdog".into())
        .spawn(move || run(live.as_ref(), interval))
        .ok()
}

fn run(live: &dyn Liveness, interval: Option<Duration>) {
    while !live.started() {
        if live.finished() {
            return;
        }
        std::thread::sleep(LOOK);
    }
    let _ = sd_notify::notify(&[NotifyState::Ready]);
    let interval = interval.filter(|d| !d.is_zero()).unwrap_or(LOOK);
    let mut last = live.progress();
    while !live.finished() {
        std::thread::sleep(interval);
        let now = live.progress();
        if advanced(last, now) && sd_notify::watchdog_enabled().is_some() {
            let _ = sd_notify::notify(&[NotifyState::Watchdog]);
        }
        last = now;
    }
    let _ = sd_notify::notify(&[NotifyState::Stopping]);
}
