//! `hopper run`'s summary: the figures of a finished run (hops and AE from the records, the
//! loop's from hopperd's `--stats-json` line, the planner's), as one JSON object and as a line
//! for a person.

use crate::cli_error::CliError;
use launcher::stack::{StackReport, Timing};
use serde_json::{Value, json};

/// The summary's figures: hops and AE from the records, the loop's from hopperd's stats line.
/// `forward_m_per_s` is the planar robot's mean forward speed (None for the 1D robot: no key).
/// Lock-step has no wake-up latency (hopperd waits for the simulator, not the clock) and no plan
/// latency (the touchdown cycle waits for its plan): those are null, not hopperd's zeros.
pub fn figures(
    report: &StackReport,
    want: usize,
    timing: Timing,
    forward_m_per_s: Option<Option<f64>>,
) -> Result<Value, CliError> {
    let d = report.hopperd_stats().ok_or_else(|| {
        CliError::Runtime(format!(
            "hopperd left no --stats-json line; its stderr:\n{}",
            report
                .hopperd
                .as_ref()
                .map_or("(not started)", |c| c.stderr_tail.as_str())
        ))
    })?;
    let n = want.min(report.hops.len());
    let mut v = json!({
        "hops": n,
        "ae_pct": report.ae_pct(n),
        "deadline_misses": d["deadline_misses"],
        "cycles": d["cycles"],
        "wakeup_p50_us": d["wakeup_p50_us"],
        "wakeup_p99_us": d["wakeup_p99_us"],
        "wakeup_max_us": d["wakeup_max_us"],
        "plan_latency_max_ms": d["plan_latency_max_ms"],
        "plan_fallbacks": d["plan_fallbacks"],
        "observer_residual_max_mm": d["observer_residual_max_mm"],
        "controller": report.kind.name(),
    });
    if timing == Timing::Lockstep {
        for key in LOCKSTEP_HAS_NO {
            v[key] = Value::Null;
        }
    }
    if let Some(speed) = forward_m_per_s {
        v["mean_forward_speed_m_s"] = json!(speed);
    }
    // The planner's figures (its --stats-json line), `planner_` in front; null without one.
    let p = report.planner_stats().unwrap_or(Value::Null);
    for key in PLANNER_FIGURES {
        v[format!("planner_{key}")] = p[key].clone();
    }
    Ok(v)
}

/// The planner's figures the summary carries: its plan time (solve, touchdown sample received →
/// plan published, the touchdown's release → published in real time), the online estimator's
/// time per sample and the rebuild on a changed estimate (`--identify on`), its invalid plans.
const PLANNER_FIGURES: [&str; 9] = [
    "solve_p50_us",
    "solve_p99_us",
    "turnaround_p99_us",
    "plan_latency_p50_us",
    "plan_latency_p99_us",
    "identify_p99_us",
    "rebuild_max_us",
    "model_rebuilds",
    "invalid_plans",
];

/// The figures a lock-step run cannot have (see [`figures`]).
const LOCKSTEP_HAS_NO: [&str; 4] = [
    "wakeup_p50_us",
    "wakeup_p99_us",
    "wakeup_max_us",
    "plan_latency_max_ms",
];

/// A figure for a person: the number, or "n/a" where there is none (null).
pub fn show(v: &Value) -> String {
    match v.as_f64() {
        Some(x) => format!("{}", (x * 1000.0).round() / 1000.0),
        None => "n/a".to_string(),
    }
}

/// A figure and its unit, or "n/a" alone.
fn show_in(v: &Value, unit: &str) -> String {
    match v.as_f64() {
        Some(_) => format!("{} {unit}", show(v)),
        None => show(v),
    }
}

pub fn print_summary(report: &StackReport, v: &Value) {
    let p = report.planner_stats().unwrap_or(Value::Null);
    println!(
        "{}: {} hops, AE {:.4} %; hopperd: {} cycles, {} deadline misses, wake-up latency p99 {} \
         max {}, plan latency max {}, {} fallbacks; planner: solve p50 {} p99 {}, \
         touchdown→plan p99 {}, state publish→receive p50 {} p99 {}",
        v["controller"].as_str().unwrap_or(""),
        v["hops"],
        v["ae_pct"].as_f64().unwrap_or(f64::NAN),
        show(&v["cycles"]),
        show(&v["deadline_misses"]),
        show_in(&v["wakeup_p99_us"], "µs"),
        show_in(&v["wakeup_max_us"], "µs"),
        show_in(&v["plan_latency_max_ms"], "ms"),
        show(&v["plan_fallbacks"]),
        show_in(&p["solve_p50_us"], "µs"),
        show_in(&p["solve_p99_us"], "µs"),
        show_in(&p["plan_latency_p99_us"], "µs"),
        show_in(&p["state_latency_p50_us"], "µs"),
        show_in(&p["state_latency_p99_us"], "µs"),
    );
}
