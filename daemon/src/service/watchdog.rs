//! systemd integration: READY=1 once the RT loop runs, then WATCHDOG=1 every half watchdog
//! interval *only while the loop's cycle counter advances*, from a thread of its own. A stalled
//! loop (a wedged bus wait, a livelock) therefore stops the pings and systemd restarts the
//! service (`WatchdogSec=`, `Restart=on-failure`). Nothing happens without `NOTIFY_SOCKET`.

use crate::service::outlet::Shared;
use sd_notify::NotifyState;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::thread::JoinHandle;
use std::time::Duration;

/// How often the thread looks at the loop before READY=1 and when no watchdog is configured.
const LOOK: Duration = Duration::from_millis(10);

/// Whether a ping is due: the counter moved since the last look.
pub fn advanced(last: u64, now: u64) -> bool {
    now != last
}

/// Starts the notifier thread when systemd (or a test) gave a `NOTIFY_SOCKET`.
pub fn spawn(shared: Arc<Shared>) -> Option<JoinHandle<()>> {
    std::env::var_os("NOTIFY_SOCKET")?;
    let interval = sd_notify::watchdog_enabled().map(|d| d / 2);
    std::thread::Builder::new()
        .name("hopperd-watchdog".into())
        .spawn(move || run(&shared, interval))
        .ok()
}

fn done(s: &Shared) -> bool {
    s.rt_done.load(Ordering::Acquire)
}

fn run(shared: &Shared, interval: Option<Duration>) {
    while !shared.started.load(Ordering::Acquire) {
        if done(shared) {
            return;
        }
        std::thread::sleep(LOOK);
    }
    let _ = sd_notify::notify(&[NotifyState::Ready]);
    let Some(interval) = interval.filter(|d| !d.is_zero()) else {
        return;
    };
    let mut last = shared.cycles.load(Ordering::Relaxed);
    while !done(shared) {
        std::thread::sleep(interval);
        let now = shared.cycles.load(Ordering::Relaxed);
        if advanced(last, now) {
            let _ = sd_notify::notify(&[NotifyState::Watchdog]);
        }
        last = now;
    }
    let _ = sd_notify::notify(&[NotifyState::Stopping]);
}
