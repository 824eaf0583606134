//! Progress of a long parallel study on stderr: cells done / total, elapsed time, ETA.

use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// Shared by the worker threads; prints at most once per `every` and always at the end.
pub struct Progress {
    what: String,
    total: usize,
    done: AtomicUsize,
    start: Instant,
    last_print: Mutex<Instant>,
    every: Duration,
}

impl Progress {
    pub fn new(what: &str, total: usize) -> Self {
        let now = Instant::now();
        Progress {
            what: what.to_string(),
            total,
            done: AtomicUsize::new(0),
            start: now,
            last_print: Mutex::new(now),
            every: Duration::from_millis(1000),
        }
    }

    /// Count one finished item.
    pub fn tick(&self) {
        let done = self.done.fetch_add(1, Ordering::Relaxed) + 1;
        let now = Instant::now();
        let due = match self.last_print.lock() {
            Ok(mut last) if now.duration_since(*last) >= self.every || done == self.total => {
                *last = now;
                true
            }
            _ => false,
        };
        if due {
            eprintln!("{}", self.line(done, now.duration_since(self.start)));
        }
    }

    fn line(&self, done: usize, elapsed: Duration) -> String {
        let el = elapsed.as_secs_f64();
        let eta = if done > 0 {
            el / done as f64 * (self.total - done.min(self.total)) as f64
        } else {
            f64::NAN
        };
        format!(
            "{}: {done}/{} done, {el:.1} s elapsed, ETA {eta:.1} s",
            self.what, self.total
        )
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report
mod tests {
    use super::*;

    #[test]
    fn eta_is_the_remaining_share_of_the_elapsed_time() {
        let p = Progress::new("cells", 10);
        let s = p.line(4, Duration::from_secs(8));
        assert_eq!(s, "cells: 4/10 done, 8.0 s elapsed, ETA 12.0 s");
    }
}
