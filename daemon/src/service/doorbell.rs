//! Waking the I/O thread from the RT thread without a lock: a futex word.
//!
//! `ring` bumps the word and calls `FUTEX_WAKE` (a system call, no allocation, no lock the RT
//! thread could block on); `wait` sleeps in `FUTEX_WAIT` only while the word still holds the
//! value read before the caller checked its queues, so a ring between the check and the sleep
//! is never lost.

use std::sync::atomic::{AtomicU32, Ordering};
use std::time::Duration;

#[derive(Debug, Default)]
pub struct Doorbell {
    word: AtomicU32,
}

impl Doorbell {
    pub const fn new() -> Self {
        Self {
            word: AtomicU32::new(0),
        }
    }

    /// The value to pass to [`Doorbell::wait`]: read it *before* looking for work.
    pub fn ticket(&self) -> u32 {
        self.word.load(Ordering::Acquire)
    }

    /// Wakes the waiter (if any).
    pub fn ring(&self) {
        self.word.fetch_add(1, Ordering::Release);
        // SAFETY: FUTEX_WAKE on a valid, aligned u32 that lives as long as `self`.
        unsafe {
            libc::syscall(
                libc::SYS_futex,
                self.word.as_ptr(),
                libc::FUTEX_WAKE | libc::FUTEX_PRIVATE_FLAG,
                1,
            );
        }
    }

    /// Sleeps until rung after `ticket` was read, or for at most `timeout`.
    pub fn wait(&self, ticket: u32, timeout: Duration) {
        let ts = libc::timespec {
            tv_sec: timeout.as_secs() as libc::time_t,
            tv_nsec: libc::c_long::from(timeout.subsec_nanos() as i32),
        };
        // SAFETY: FUTEX_WAIT on a valid u32 with a valid relative timeout; it returns at once
        // (EAGAIN) if the word no longer equals `ticket`.
        unsafe {
            libc::syscall(
                libc::SYS_futex,
                self.word.as_ptr(),
                libc::FUTEX_WAIT | libc::FUTEX_PRIVATE_FLAG,
                ticket,
                &ts as *const libc::timespec,
            );
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)
mod tests {
    use super::*;
    use std::sync::Arc;
    use std::time::Instant;

    #[test]
    fn a_ring_after_the_ticket_is_not_lost_and_a_ring_wakes_a_sleeper() {
        let bell = Doorbell::new();
        let t = bell.ticket();
        bell.ring();
        let start = Instant::now();
        bell.wait(t, Duration::from_secs(5));
        assert!(
            start.elapsed() < Duration::from_secs(1),
            "the earlier ring was lost"
        );

        let bell = Arc::new(Doorbell::new());
        let b = bell.clone();
        let t = bell.ticket();
        let ringer = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(50));
            b.ring();
        });
        let start = Instant::now();
        bell.wait(t, Duration::from_secs(5));
        assert!(
            start.elapsed() < Duration::from_secs(2),
            "the ring did not wake the sleeper"
        );
        ringer.join().unwrap();
    }
}
