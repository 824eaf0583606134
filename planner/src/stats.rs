//! What the planner counts and reports with `--stats-json`.
//!
//! Times are histograms of proc_rt::rt::histogram (1 µs bins to 1 ms, exact max above), so
//! recording never allocates and the percentiles follow the daemon's convention (nearest rank,
//! upper bin edge).

use proc_rt::rt::histogram::LatencyHistogram;
use serde_json::{Value, json};

/// A release time `t_s` is taken for CLOCK_MONOTONIC (a real-time run) when it lies this close
/// before now; a lock-step run's simulated time (cycle × period from 0) is far from the machine's
/// uptime and gives no latency.
pub const REAL_TIME_WINDOW_S: f64 = 1.0;

/// now − t_s in ns, if `t_s` is a CLOCK_MONOTONIC release time (see [`REAL_TIME_WINDOW_S`]).
pub fn since_release_ns(now_ns: u64, t_s: f64) -> Option<u64> {
    let age_s = now_ns as f64 * 1e-9 - t_s;
    (0.0..REAL_TIME_WINDOW_S)
        .contains(&age_s)
        .then_some((age_s * 1e9) as u64)
}

/// Counters of one planner run.
#[derive(Debug, Clone, Default)]
pub struct PlannerStats {
    /// Plans published (valid or not).
    pub plans: u64,
    /// Of those, `Invalid` (the planner could not plan).
    pub invalid_plans: u64,
    /// Valid plans whose target was out of reach (TooHigh / TooLow).
    pub unreachable_plans: u64,
    /// Of the plans, receding re-solves (answers to samples marked `REPLAN_DUE`), and those
    /// that could not be made (published `Invalid`: hopperd keeps the plan in force).
    pub replans: u64,
    pub replan_failures: u64,
    /// Samples marked `REPLAN_DUE` for a stance without a valid plan here (not answered).
    pub replans_unplanned: u64,
    /// State samples and events received and refused by `validate`.
    pub rejected_samples: u64,
    pub state_samples: u64,
    pub events: u64,
    /// Times hopperd was seen restarting (cycle counter going back).
    pub hopperd_restarts: u64,
    /// FF solve + table fill.
    pub solve: LatencyHistogram,
    /// One state sample through the online estimator (`--identify on`).
    pub identify: LatencyHistogram,
    /// Rebuilding the stance planner on a changed estimate (at an apex).
    pub rebuild: LatencyHistogram,
    pub model_rebuilds: u64,
    /// Estimates the planner could not be built on (it kept the last belief).
    pub model_rebuild_failures: u64,
    /// Times the estimator went back to the config's values.
    pub model_resets: u64,
    /// The learned foot sink (m; None: not learned) and the stances folded into it / refused.
    pub foot_sink_m: Option<f64>,
    pub foot_sink_stances: u64,
    pub foot_sink_refused: u64,
    /// The apex trim's fit [θ0 m, θ1, θ2, θ3 √m] (None: not learned) and the hops learned from /
    /// refused.
    pub apex_trim: Option<[f64; 4]>,
    pub apex_trim_hops: u64,
    pub apex_trim_refused: u64,
    /// now − t_s of the newest state sample when hopperd's notification woke the planner (real
    /// time only): release → publish → receive.
    pub state_latency: LatencyHistogram,
    /// The planning sample's release time t_s (the touchdown's, or a re-solve's) → plan
    /// published (real time only).
    pub plan_latency: LatencyHistogram,
    /// Touchdown sample received → plan published (any clock).
    pub turnaround: LatencyHistogram,
}

fn us(ns: Option<u64>) -> Value {
    match ns {
        Some(ns) => json!(ns as f64 / 1000.0),
        None => Value::Null,
    }
}

fn summary(prefix: &str, h: &LatencyHistogram, out: &mut serde_json::Map<String, Value>) {
    out.insert(format!("{prefix}_samples"), json!(h.count()));
    out.insert(format!("{prefix}_p50_us"), us(h.percentile_ns(0.5)));
    out.insert(format!("{prefix}_p99_us"), us(h.percentile_ns(0.99)));
    out.insert(format!("{prefix}_max_us"), us(h.max_ns()));
}

impl PlannerStats {
    /// The `--stats-json` object (times in µs; null where nothing was measured).
    pub fn to_json(&self) -> Value {
        let mut m = serde_json::Map::new();
        m.insert("plans".into(), json!(self.plans));
        m.insert("invalid_plans".into(), json!(self.invalid_plans));
        m.insert("unreachable_plans".into(), json!(self.unreachable_plans));
        m.insert("replans".into(), json!(self.replans));
        m.insert("replan_failures".into(), json!(self.replan_failures));
        m.insert("replans_unplanned".into(), json!(self.replans_unplanned));
        m.insert("rejected_samples".into(), json!(self.rejected_samples));
        m.insert("state_samples".into(), json!(self.state_samples));
        m.insert("events".into(), json!(self.events));
        m.insert("hopperd_restarts".into(), json!(self.hopperd_restarts));
        m.insert("model_rebuilds".into(), json!(self.model_rebuilds));
        m.insert(
            "model_rebuild_failures".into(),
            json!(self.model_rebuild_failures),
        );
        m.insert("model_resets".into(), json!(self.model_resets));
        m.insert(
            "foot_sink_mm".into(),
            json!(self.foot_sink_m.map(|v| v * 1e3)),
        );
        m.insert("foot_sink_stances".into(), json!(self.foot_sink_stances));
        m.insert("foot_sink_refused".into(), json!(self.foot_sink_refused));
        m.insert(
            "apex_trim_bias_mm".into(),
            json!(self.apex_trim.map(|t| t[0] * 1e3)),
        );
        m.insert(
            "apex_trim_slopes".into(),
            json!(self.apex_trim.map(|t| [t[1], t[2]])),
        );
        m.insert(
            "apex_trim_speed_sqrt_m".into(),
            json!(self.apex_trim.map(|t| t[3])),
        );
        m.insert("apex_trim_hops".into(), json!(self.apex_trim_hops));
        m.insert("apex_trim_refused".into(), json!(self.apex_trim_refused));
        summary("solve", &self.solve, &mut m);
        summary("identify", &self.identify, &mut m);
        summary("rebuild", &self.rebuild, &mut m);
        summary("state_latency", &self.state_latency, &mut m);
        summary("plan_latency", &self.plan_latency, &mut m);
        summary("turnaround", &self.turnaround, &mut m);
        Value::Object(m)
    }

    /// One line for a person (stderr).
    pub fn summary_line(&self) -> String {
        let p = |h: &LatencyHistogram, q: f64| {
            h.percentile_ns(q)
                .map_or("-".to_string(), |ns| format!("{:.1}", ns as f64 * 1e-3))
        };
        format!(
            "hopper-planner: {} plans ({} invalid, {} unreachable, {} receding re-solves), {} samples \
             refused; solve p50 {} µs p99 {} µs; touchdown→plan p99 {} µs; state latency p99 {} µs",
            self.plans,
            self.invalid_plans,
            self.unreachable_plans,
            self.replans,
            self.rejected_samples,
            p(&self.solve, 0.5),
            p(&self.solve, 0.99),
            p(&self.plan_latency, 0.99),
            p(&self.state_latency, 0.99),
        )
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn release_times_far_from_now_give_no_latency() {
        let now_ns = 5_000_000_000_000; // 5000 s of uptime
        assert_eq!(since_release_ns(now_ns, 4_999.999_9), Some(100_000));
        assert_eq!(since_release_ns(now_ns, 12.0), None, "lock-step time");
        assert_eq!(since_release_ns(now_ns, 5001.0), None, "in the future");
    }

    #[test]
    fn the_json_has_every_key_and_nulls_where_nothing_was_measured() {
        let mut s = PlannerStats {
            plans: 3,
            invalid_plans: 1,
            ..PlannerStats::default()
        };
        s.solve.record(12_000);
        s.solve.record(8_000);
        let v = s.to_json();
        assert_eq!(v["plans"], 3);
        assert_eq!(v["invalid_plans"], 1);
        assert_eq!(v["solve_samples"], 2);
        assert_eq!(v["solve_max_us"], 12.0);
        assert_eq!(v["solve_p50_us"], 9.0, "upper edge of the 8 µs bin");
        assert!(v["plan_latency_p99_us"].is_null());
        assert!(v["state_latency_p50_us"].is_null());
        assert!(v["foot_sink_mm"].is_null(), "not learned");
        assert_eq!(v["foot_sink_stances"], 0);
        assert_eq!(v["replans"], 0);
    }
}
