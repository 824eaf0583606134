//! What the loop counts: wake-up latency and compute time histograms (1 µs bins to 1 ms plus
//! overflow), deadline misses, CAN counters and the cycle's plan counters; turned into
//! `ipc_types::Stats` for hopper/stats every second and into the `--stats-json` line at exit.
//! Recording and building `Stats` allocate nothing; the JSON line (exit only) does.

use crate::cycle::CycleCounters;
use can_driver::BusStats;
use ipc_types::{LATENCY_BINS, Stats};
use proc_rt::rt::histogram::LatencyHistogram;

/// The parts of a real-time cycle timed separately (see [`Accounting::part_ns`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CyclePart {
    /// Bus receives into the estimator.
    Drain,
    /// The command ring and the plan subscriber.
    Plan,
    /// `Cycle::step`.
    Step,
    /// The drive frames and the samples into the rings.
    Send,
    /// Waking the I/O thread.
    Flush,
}

impl CyclePart {
    pub const ALL: [CyclePart; 5] = [
        CyclePart::Drain,
        CyclePart::Plan,
        CyclePart::Step,
        CyclePart::Send,
        CyclePart::Flush,
    ];

    pub fn name(self) -> &'static str {
        match self {
            CyclePart::Drain => "drain",
            CyclePart::Plan => "plan",
            CyclePart::Step => "step",
            CyclePart::Send => "send",
            CyclePart::Flush => "flush",
        }
    }
}

/// Counters of the loop besides the cycle's own.
#[derive(Debug, Clone, Default)]
pub struct Accounting {
    pub wake: LatencyHistogram,
    pub compute: LatencyHistogram,
    pub compute_last_ns: u64,
    /// Real-time cycles only: the compute time split by [`CyclePart`] (index = `part as usize`).
    pub parts: [LatencyHistogram; 5],
    pub deadline_misses: u64,
    pub skipped_releases: u64,
    /// Frames the RT thread could not send (bus refused or the relay ring was full).
    pub tx_errors: u64,
    /// Frames sent (directly or handed to the relay).
    pub tx_frames: u64,
    pub rx_errors: u64,
    /// Lock-step waits for the nodes or the plan that ended on the timeout.
    pub lockstep_timeouts: u64,
    pub rt: bool,
}

impl Accounting {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn compute_ns(&mut self, ns: u64) {
        self.compute.record(ns);
        self.compute_last_ns = ns;
    }

    /// Counts `ns` for one part of a real-time cycle.
    pub fn part_ns(&mut self, part: CyclePart, ns: u64) {
        self.parts[part as usize].record(ns);
    }

    /// The hopper/stats sample at `t_s` (no allocation; `out` is reused).
    pub fn fill_stats(
        &self,
        out: &mut Stats,
        t_s: f64,
        c: &CycleCounters,
        bus: &BusStats,
        dropped: u64,
    ) {
        let s_of = |ns: u64| ns as f64 * 1e-9;
        out.t_s = t_s;
        out.cycles = c.cycles;
        out.deadline_misses = self.deadline_misses;
        for (i, b) in out.latency_bins.iter_mut().enumerate().take(LATENCY_BINS) {
            *b = self.wake.bin(i).unwrap_or(0);
        }
        out.latency_overflow = self.wake.overflow();
        out.latency_max_s = s_of(self.wake.max_ns().unwrap_or(0));
        out.compute_last_s = s_of(self.compute_last_ns);
        out.compute_max_s = s_of(self.compute.max_ns().unwrap_or(0));
        out.compute_sum_s = self
            .compute
            .summary()
            .map_or(0.0, |m| s_of(m.mean_ns) * m.count as f64);
        out.can_rx_frames = bus.rx_frames;
        out.can_tx_frames = self.tx_frames;
        out.can_error_frames = bus.error_frames + self.rx_errors + self.tx_errors;
        out.can_lost_frames = bus.lost_frames;
        out.can_rejected_frames = c.frames_rejected;
        out.plans_applied = c.plans_applied;
        out.plan_fallbacks = c.plan_fallbacks;
        out.plans_ignored = c.plans_ignored;
        out.replans_applied = c.replans_applied;
        out.replans_stale = c.replans_stale;
        out.replans_failed = c.replans_failed;
        out.plan_latency_max_s = c.plan_latency_max_s;
        out.plan_latency_sum_s = c.plan_latency_sum_s;
        out.faults = c.faults;
        out.skipped_releases = self.skipped_releases;
        out.publish_dropped = dropped;
    }

    /// The `--stats-json` line (COMMON.md's fields and more).
    pub fn json(&self, c: &CycleCounters, bus: &BusStats, dropped: u64) -> String {
        let us = |ns: Option<u64>| ns.map_or(0.0, |v| v as f64 / 1e3);
        let w = self.wake.summary();
        let k = self.compute.summary();
        let part = |q: Option<f64>| {
            let m: serde_json::Map<String, serde_json::Value> = CyclePart::ALL
                .iter()
                .filter_map(|p| {
                    let h = &self.parts[*p as usize];
                    let ns = match q {
                        Some(q) => h.percentile_ns(q)?,
                        None => h.summary()?.mean_ns,
                    };
                    Some((p.name().to_string(), serde_json::json!(ns as f64 / 1e3)))
                })
                .collect();
            serde_json::Value::Object(m)
        };
        let mean_ms = if c.plans_applied > 0 {
            c.plan_latency_sum_s / c.plans_applied as f64 * 1e3
        } else {
            0.0
        };
        serde_json::json!({
            "cycles": c.cycles,
            "deadline_misses": self.deadline_misses,
            "skipped_releases": self.skipped_releases,
            "wakeup_p50_us": us(w.map(|s| s.p50_ns)),
            "wakeup_p99_us": us(w.map(|s| s.p99_ns)),
            "wakeup_p999_us": us(w.map(|s| s.p999_ns)),
            "wakeup_max_us": us(w.map(|s| s.max_ns)),
            "wakeup_over_1ms": self.wake.overflow(),
            "compute_p50_us": us(k.map(|s| s.p50_ns)),
            "compute_p99_us": us(k.map(|s| s.p99_ns)),
            "compute_p999_us": us(k.map(|s| s.p999_ns)),
            "compute_max_us": us(k.map(|s| s.max_ns)),
            "compute_phase_mean_us": part(None),
            "compute_phase_p50_us": part(Some(0.5)),
            "compute_phase_p99_us": part(Some(0.99)),
            "compute_phase_p999_us": part(Some(0.999)),
            "plans_applied": c.plans_applied,
            "plan_fallbacks": c.plan_fallbacks,
            "plans_ignored": c.plans_ignored,
            "replans_applied": c.replans_applied,
            "replans_stale": c.replans_stale,
            "replans_failed": c.replans_failed,
            "plan_latency_max_ms": c.plan_latency_max_s * 1e3,
            "plan_latency_mean_ms": mean_ms,
            "faults": c.faults,
            "observer_residual_max_mm": c.observer_residual_max_m * 1e3,
            "can_rx_frames": bus.rx_frames,
            "can_tx_frames": self.tx_frames,
            "can_tx_errors": self.tx_errors,
            "can_rx_errors": self.rx_errors,
            "can_error_frames": bus.error_frames,
            "can_lost_frames": bus.lost_frames,
            "can_rejected_frames": c.frames_rejected,
            "lockstep_timeouts": self.lockstep_timeouts,
            "publish_dropped": dropped,
            "rt": self.rt,
        })
        .to_string()
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)
mod tests {
    use super::*;

    #[test]
    fn each_part_of_the_cycle_is_reported_under_its_own_name() {
        let mut acc = Accounting::new();
        for _ in 0..10 {
            acc.part_ns(CyclePart::Drain, 4_200);
            acc.part_ns(CyclePart::Flush, 700);
        }
        let line = acc.json(&CycleCounters::default(), &BusStats::default(), 0);
        let v: serde_json::Value = serde_json::from_str(&line).unwrap();
        let p99 = &v["compute_phase_p99_us"];
        assert_eq!(p99["drain"], 4.2, "{line}");
        assert_eq!(p99["flush"], 0.7, "{line}");
        assert!(p99.get("step").is_none(), "a part never timed: {line}");
        assert_eq!(v["compute_phase_mean_us"]["drain"], 4.2, "{line}");
    }
}
