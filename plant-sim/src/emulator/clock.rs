//! Real-time pacing: absolute periodic deadlines on CLOCK_MONOTONIC, with hopper-sim's catch-up
//! policy.
//!
//! The wait is proc-rt's `clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, deadline)`, the
//! primitive hopperd uses too. Absolute deadlines do not drift with the work done in a tick, and
//! unlike `std::thread::sleep(deadline - now)` the sleep cannot be stretched by a preemption
//! between reading the clock and going to sleep: the kernel compares against the deadline itself.
//!
//! Unlike hopperd's `Periodic` (which skips the releases it missed), a late simulator runs the
//! missed ticks back to back, so simulated time stays locked to the wall clock as the robot's
//! physics would; the caller gives up ([`Deadlines::resync`]) only when far behind.

use proc_rt::rt::clock::{ClockError, now_ns, sleep_until_ns_or_stop};
use std::sync::atomic::AtomicBool;

const NS_PER_S: u64 = 1_000_000_000;

/// Periodic absolute deadlines.
#[derive(Debug, Clone, Copy)]
pub struct Deadlines {
    next_ns: u64,
    period_ns: u64,
}

impl Deadlines {
    /// The first deadline is one period from now. `period_s` comes from the validated layout.
    pub fn start(period_s: f64) -> Result<Deadlines, ClockError> {
        let period_ns = ((period_s * NS_PER_S as f64).round() as u64).max(1);
        Ok(Deadlines {
            next_ns: now_ns()? + period_ns,
            period_ns,
        })
    }

    pub fn next_ns(&self) -> u64 {
        self.next_ns
    }

    /// Sleep until the current deadline. A signal wakes it early only when `stop` is set (the
    /// caller then ends); any other interruption goes back to sleep.
    pub fn wait(&self, stop: &AtomicBool) -> Result<(), ClockError> {
        sleep_until_ns_or_stop(self.next_ns, stop)
    }

    /// Move to the next deadline.
    pub fn advance(&mut self) {
        self.next_ns += self.period_ns;
    }

    /// Whole periods by which `now_ns` is past the current deadline (0 when not late).
    pub fn periods_late(&self, now_ns: u64) -> u64 {
        now_ns.saturating_sub(self.next_ns) / self.period_ns
    }

    /// Give up catching up: the next deadline is one period from `now_ns`.
    pub fn resync(&mut self, now_ns: u64) {
        self.next_ns = now_ns + self.period_ns;
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report
mod tests {
    use super::*;

    #[test]
    fn deadlines_are_absolute_and_lateness_counts_whole_periods() {
        let mut d = Deadlines {
            next_ns: 10_000_000,
            period_ns: 1_000_000,
        };
        d.advance();
        assert_eq!(d.next_ns(), 11_000_000);
        assert_eq!(d.periods_late(10_500_000), 0);
        assert_eq!(d.periods_late(11_000_000), 0);
        assert_eq!(d.periods_late(13_999_999), 2);
        d.resync(20_000_000);
        assert_eq!(d.next_ns(), 21_000_000);
    }

    #[test]
    fn a_wait_does_not_return_before_its_deadline() {
        let d = Deadlines::start(0.002).unwrap();
        d.wait(&AtomicBool::new(false)).unwrap();
        assert!(now_ns().unwrap() >= d.next_ns());
    }
}
