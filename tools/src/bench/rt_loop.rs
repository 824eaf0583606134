//! `hopper bench loop`: the wake-up latency of hopperd's loop primitives, as
//! `daemon/examples/loop_latency.rs` and `scripts/bench-loop.sh` measure it: a thread under
//! `enter_rt` (pinned, SCHED_FIFO, mlockall, pre-faulted stack) sleeps on an absolute-deadline
//! grid (`Periodic`), recording now − release into the 1 µs histogram of `daemon::rt`.
//! Without RT rights it refuses and names them, unless `--allow-non-rt`.

use super::warn_debug;
use crate::cli_error::CliError;
use clap::Args;
use daemon::rt::clock::Periodic;
use daemon::rt::histogram::LatencyHistogram;
use daemon::rt::setup::{RtRequest, allowed_cores, check_rt_rights, enter_rt};
use serde_json::json;
use std::time::Duration;

#[derive(Debug, Clone, Args)]
pub struct LoopArgs {
    /// Length of the run.
    #[arg(long, default_value_t = 10)]
    seconds: u64,
    /// Core to pin to [default: the last allowed one].
    #[arg(long)]
    core: Option<usize>,
    /// SCHED_FIFO priority.
    #[arg(long, default_value_t = 80)]
    priority: u8,
    #[arg(long, default_value_t = 1000)]
    period_us: u64,
    /// Run without RT rights (figures are then not representative).
    #[arg(long)]
    allow_non_rt: bool,
    /// One JSON line.
    #[arg(long)]
    json: bool,
}

struct Outcome {
    rt: bool,
    hist: LatencyHistogram,
    misses: u64,
}

fn measure(a: &LoopArgs, core: usize) -> Result<Outcome, String> {
    let req = RtRequest {
        core,
        priority: a.priority,
        lock_memory: true,
        prefault_stack_bytes: 256 << 10,
    };
    let rt = match enter_rt(&req) {
        Ok(_) => true,
        Err(e) if a.allow_non_rt => {
            eprintln!("warning: running without RT ({e}); figures are not representative");
            false
        }
        Err(e) => return Err(format!("{e}\n{}", check_rt_rights(&req))),
    };
    let mut hist = LatencyHistogram::new();
    let mut periodic =
        Periodic::new(Duration::from_micros(a.period_us)).map_err(|e| e.to_string())?;
    for _ in 0..a.seconds * 1_000_000 / a.period_us {
        let wake = periodic.wait().map_err(|e| e.to_string())?;
        hist.record(wake.latency_ns);
    }
    Ok(Outcome {
        rt,
        hist,
        misses: periodic.deadline_misses(),
    })
}

pub fn run(a: &LoopArgs) -> Result<(), CliError> {
    if !(1..=86_400).contains(&a.seconds) || !(10..=1_000_000).contains(&a.period_us) {
        return Err(CliError::Input(
            "--seconds must be 1..=86400 and --period-us 10..=1000000".into(),
        ));
    }
    let core = a
        .core
        .or_else(|| allowed_cores().and_then(|c| c.last().copied()))
        .unwrap_or(0);
    warn_debug();
    let a2 = a.clone();
    let o = std::thread::Builder::new()
        .name("bench-loop".into())
        .stack_size(2 << 20)
        .spawn(move || measure(&a2, core))
        .map_err(|e| CliError::Runtime(e.to_string()))?
        .join()
        .map_err(|_| CliError::Runtime("the RT thread panicked".into()))?
        .map_err(CliError::Runtime)?;
    let s = o
        .hist
        .summary()
        .ok_or_else(|| CliError::Runtime("no cycle measured".into()))?;
    let us = |ns: u64| ns as f64 / 1e3;
    println!(
        "loop wake-up latency, {} s at {} µs on core {core}, SCHED_FIFO {} ({}): {} cycles: p50 {:.1} µs, p99 {:.1} µs, p99.9 {:.1} µs, max {:.1} µs; over 1 ms {}; deadline misses {}",
        a.seconds,
        a.period_us,
        a.priority,
        if o.rt { "RT granted" } else { "NOT RT" },
        s.count,
        us(s.p50_ns),
        us(s.p99_ns),
        us(s.p999_ns),
        us(s.max_ns),
        s.overflow,
        o.misses
    );
    if a.json {
        println!(
            "{}",
            json!({"bench": "loop", "rt": o.rt, "seconds": a.seconds, "core": core,
                   "samples": s.count, "p50_us": us(s.p50_ns), "p99_us": us(s.p99_ns),
                   "p999_us": us(s.p999_ns), "max_us": us(s.max_ns), "overflow": s.overflow,
                   "deadline_misses": o.misses})
        );
    }
    Ok(())
}
