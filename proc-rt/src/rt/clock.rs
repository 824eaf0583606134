//! Absolute-deadline timing on CLOCK_MONOTONIC. The loop sleeps with
//! `clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)` to release times on a fixed grid
//! `first_release + k·period`, so sleep overshoot never accumulates into drift.
//!
//! Catch-up policy: when a cycle's work ends after the next release (a deadline miss), the loop
//! does not run the missed releases back to back. It counts one miss, skips every release that is
//! already in the past (counting them in `skipped_releases`) and waits for the first release still
//! ahead, so the grid's phase is kept and the next cycle gets a full period. Nothing here
//! allocates or prints; the only system calls are `clock_gettime` and `clock_nanosleep`.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// Nanoseconds in a second.
const NS_PER_S: u64 = 1_000_000_000;

/// Failure of the monotonic clock (never expected on Linux; reported, not panicked on).
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ClockError {
    #[error("clock_gettime(CLOCK_MONOTONIC) failed: errno {0}")]
    Read(i32),
    #[error("clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME) failed: errno {0}")]
    Sleep(i32),
    #[error("period must be between 1 µs and 1 s, got {0} ns")]
    BadPeriod(u64),
}

/// Current CLOCK_MONOTONIC time in nanoseconds.
#[inline]
pub fn now_ns() -> Result<u64, ClockError> {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec for the duration of the call.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    if rc != 0 {
        return Err(ClockError::Read(
            std::io::Error::last_os_error().raw_os_error().unwrap_or(0),
        ));
    }
    // CLOCK_MONOTONIC is never negative, so the casts keep the value.
    Ok(ts.tv_sec as u64 * NS_PER_S + ts.tv_nsec as u64)
}

/// Sleeps until CLOCK_MONOTONIC reaches `deadline_ns` (returns at once if it already has).
/// A signal interrupting the sleep (EINTR) restarts it towards the same absolute deadline.
pub fn sleep_until_ns(deadline_ns: u64) -> Result<(), ClockError> {
    sleep_until_ns_or_stop(deadline_ns, &NEVER)
}

/// A stop flag nobody sets: [`sleep_until_ns`] never returns before its deadline.
static NEVER: AtomicBool = AtomicBool::new(false);

/// [`sleep_until_ns`] that a signal ends early when `stop` is set (the flag of
/// [`crate::signals`]: SIGTERM then ends a long sleep at once); any other interruption sleeps on.
pub fn sleep_until_ns_or_stop(deadline_ns: u64, stop: &AtomicBool) -> Result<(), ClockError> {
    let ts = libc::timespec {
        tv_sec: (deadline_ns / NS_PER_S) as libc::time_t,
        tv_nsec: (deadline_ns % NS_PER_S) as libc::c_long,
    };
    loop {
        // SAFETY: `ts` is a valid timespec; the remainder pointer may be null with TIMER_ABSTIME.
        let rc = unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                std::ptr::null_mut(),
            )
        };
        // clock_nanosleep returns the error number itself rather than setting errno.
        match rc {
            0 => return Ok(()),
            libc::EINTR if stop.load(Ordering::Relaxed) => return Ok(()),
            libc::EINTR => continue,
            e => return Err(ClockError::Sleep(e)),
        }
    }
}

/// What one wake-up of [`Periodic::wait`] saw.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Wake {
    /// The release time the loop slept to.
    pub release_ns: u64,
    /// When the thread actually ran again.
    pub woke_ns: u64,
    /// `woke_ns − release_ns`, the wake-up latency (0 if the clock read earlier, which it cannot).
    pub latency_ns: u64,
    /// Whether the previous cycle's work ended after this cycle's nominal release (a miss).
    pub previous_missed: bool,
}

/// A fixed-period release grid with deadline-miss accounting (see the module doc for the
/// catch-up policy).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Periodic {
    period_ns: u64,
    next_ns: u64,
    in_cycle: bool,
    cycles: u64,
    misses: u64,
    skipped_releases: u64,
}

impl Periodic {
    /// A grid whose first release is one period from now.
    pub fn new(period: Duration) -> Result<Self, ClockError> {
        let period_ns = u64::try_from(period.as_nanos()).unwrap_or(u64::MAX);
        let now = now_ns()?;
        Self::starting_at(period_ns, now.saturating_add(period_ns))
    }

    /// A grid with the given period whose first release is `first_release_ns`.
    pub fn starting_at(period_ns: u64, first_release_ns: u64) -> Result<Self, ClockError> {
        if !(1_000..=NS_PER_S).contains(&period_ns) {
            return Err(ClockError::BadPeriod(period_ns));
        }
        Ok(Self {
            period_ns,
            next_ns: first_release_ns,
            in_cycle: false,
            cycles: 0,
            misses: 0,
            skipped_releases: 0,
        })
    }

    /// Ends the running cycle (if any) at the current time, sleeps to the next release and returns
    /// the wake-up. Call it at the top of every cycle: the time of the call is the end of the
    /// previous cycle's work.
    pub fn wait(&mut self) -> Result<Wake, ClockError> {
        let previous_missed = if self.in_cycle {
            self.end_work_at(now_ns()?)
        } else {
            false
        };
        sleep_until_ns(self.next_ns)?;
        let woke_ns = now_ns()?;
        self.in_cycle = true;
        self.cycles += 1;
        Ok(Wake {
            release_ns: self.next_ns,
            woke_ns,
            latency_ns: woke_ns.saturating_sub(self.next_ns),
            previous_missed,
        })
    }

    /// Accounts the end of a cycle's work at `work_end_ns`: moves the release to the next grid
    /// point and, if the work ended after it, counts a miss and skips the releases already past.
    /// Returns whether it was a miss. Pure (no clock read), so the policy is testable.
    pub fn end_work_at(&mut self, work_end_ns: u64) -> bool {
        self.in_cycle = false;
        let next = self.next_ns.saturating_add(self.period_ns);
        if work_end_ns <= next {
            self.next_ns = next;
            return false;
        }
        // Releases next, next+P, … up to work_end are already past: skip them all and wait for
        // the first one strictly after the end of the work.
        let behind = (work_end_ns - next) / self.period_ns + 1;
        self.skipped_releases += behind;
        self.misses += 1;
        self.next_ns = next.saturating_add(behind.saturating_mul(self.period_ns));
        true
    }

    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    /// The release the next [`Periodic::wait`] sleeps to (valid after the running cycle ended).
    pub fn next_release_ns(&self) -> u64 {
        self.next_ns
    }

    /// Wake-ups so far.
    pub fn cycles(&self) -> u64 {
        self.cycles
    }

    /// Cycles whose work ended after the next release.
    pub fn deadline_misses(&self) -> u64 {
        self.misses
    }

    /// Releases skipped by the catch-up policy (each is a period in which no cycle ran).
    pub fn skipped_releases(&self) -> u64 {
        self.skipped_releases
    }
}
