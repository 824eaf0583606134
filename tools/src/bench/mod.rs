//! The benchmarks of `hopper bench loop|ipc|can`, and the summary they share.

pub mod can;
pub mod ipc;
pub mod rt_loop;

use super::quantile;
use serde_json::{Value, json};

/// Nearest-rank percentiles of latencies in ns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Summary {
    pub samples: usize,
    pub p50_us: f64,
    pub p99_us: f64,
    pub p999_us: f64,
    pub max_us: f64,
    pub mean_us: f64,
}

impl Summary {
    /// None for no samples.
    pub fn of(mut ns: Vec<u64>) -> Option<Self> {
        if ns.is_empty() {
            return None;
        }
        ns.sort_unstable();
        let us = |v: u64| v as f64 / 1e3;
        Some(Self {
            samples: ns.len(),
            p50_us: us(quantile(&ns, 0.5)),
            p99_us: us(quantile(&ns, 0.99)),
            p999_us: us(quantile(&ns, 0.999)),
            max_us: us(ns[ns.len() - 1]),
            mean_us: ns.iter().map(|&v| v as f64).sum::<f64>() / ns.len() as f64 / 1e3,
        })
    }

    pub fn line(&self) -> String {
        format!(
            "{} samples: p50 {:.1} µs, p99 {:.1} µs, p99.9 {:.1} µs, max {:.1} µs, mean {:.1} µs",
            self.samples, self.p50_us, self.p99_us, self.p999_us, self.max_us, self.mean_us
        )
    }

    pub fn json(&self) -> Value {
        json!({"samples": self.samples, "p50_us": self.p50_us, "p99_us": self.p99_us,
               "p999_us": self.p999_us, "max_us": self.max_us, "mean_us": self.mean_us})
    }
}

/// CLOCK_MONOTONIC in ns (the clock both ends of a latency read; system-wide).
pub fn now_ns() -> u64 {
    proc_rt::rt::clock::now_ns().unwrap_or(0)
}

/// A debug build's timings mean little.
pub fn warn_debug() {
    if cfg!(debug_assertions) {
        eprintln!("note: debug build; use `cargo run --release` for meaningful timings");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_summary_is_nearest_rank_in_microseconds() {
        let s = Summary::of((1..=1000).map(|i| i * 1000).collect());
        assert_eq!(
            s,
            Some(Summary {
                samples: 1000,
                p50_us: 500.0,
                p99_us: 990.0,
                p999_us: 999.0,
                max_us: 1000.0,
                mean_us: 500.5
            })
        );
        assert_eq!(Summary::of(Vec::new()), None);
    }
}
