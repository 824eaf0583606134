//! `hopper bench loop`: the wake-up latency of hopperd's loop primitives: a thread under
//! `enter_rt` (pinned, SCHED_FIFO, mlockall, pre-faulted stack) sleeps on an absolute-deadline
//! grid (`Periodic`), recording now − release into the 1 µs histogram of `proc_rt::rt`. Like
//! cyclictest, it holds /dev/cpu_dma_latency at 0 during the run unless `--no-cpu-latency`.
//! Without RT rights it refuses and names them, unless `--allow-non-rt`. (hopperd's real loop
//! next to cyclictest is `daemon/scripts/bench-loop.sh`.)

use super::warn_debug;
use crate::cli_error::CliError;
use clap::Args;
use proc_rt::rt::clock::Periodic;
use proc_rt::rt::histogram::{LatencyHistogram, LatencySummary};
use proc_rt::rt::setup::{
    RtRequest, allowed_cores, check_rt_rights, enter_rt, request_zero_cpu_latency,
};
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
    /// Leave /dev/cpu_dma_latency alone (idle-state exits then add to the latency).
    #[arg(long)]
    no_cpu_latency: bool,
    /// One JSON line.
    #[arg(long)]
    json: bool,
}

struct Outcome {
    rt: bool,
    hist: LatencyHistogram,
    misses: u64,
    skipped: u64,
}

/// The measured loop; runs on its own thread so RT settings stay off the main thread.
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
    // Account the last cycle's end too, so a final overrun is not lost.
    let _ = periodic.end_work_at(proc_rt::rt::clock::now_ns().map_err(|e| e.to_string())?);
    Ok(Outcome {
        rt,
        hist,
        misses: periodic.deadline_misses(),
        skipped: periodic.skipped_releases(),
    })
}

/// The PM QoS request, held open for the whole run (dropping it ends the request).
fn zero_cpu_latency(a: &LoopArgs) -> Option<std::fs::File> {
    if a.no_cpu_latency {
        return None;
    }
    request_zero_cpu_latency()
        .map_err(|e| eprintln!("warning: {e}; idle-state exits add to the latency"))
        .ok()
}

fn report(a: &LoopArgs, core: usize, o: &Outcome, s: &LatencySummary) {
    let us = |ns: u64| ns as f64 / 1e3;
    println!(
        "loop wake-up latency, {} s at {} µs on core {core}, SCHED_FIFO {} ({}, cpu_dma_latency {}): {} cycles: min {:.1} µs, p50 {:.1} µs, p99 {:.1} µs, p99.9 {:.1} µs, max {:.1} µs, mean {:.1} µs; over 1 ms {}; deadline misses {} (skipped releases {})",
        a.seconds,
        a.period_us,
        a.priority,
        if o.rt { "RT granted" } else { "NOT RT" },
        if a.no_cpu_latency { "untouched" } else { "0" },
        s.count,
        us(s.min_ns),
        us(s.p50_ns),
        us(s.p99_ns),
        us(s.p999_ns),
        us(s.max_ns),
        us(s.mean_ns),
        s.overflow,
        o.misses,
        o.skipped
    );
    if a.json {
        println!(
            "{}",
            json!({"bench": "loop", "rt": o.rt, "seconds": a.seconds, "period_us": a.period_us,
                   "core": core, "priority": a.priority, "samples": s.count,
                   "min_us": us(s.min_ns), "p50_us": us(s.p50_ns), "p99_us": us(s.p99_ns),
                   "p999_us": us(s.p999_ns), "max_us": us(s.max_ns), "mean_us": us(s.mean_ns),
                   "overflow": s.overflow, "deadline_misses": o.misses,
                   "skipped_releases": o.skipped})
        );
    }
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
    let _cpu_latency = zero_cpu_latency(a);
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
    report(a, core, &o, &s);
    Ok(())
}
