//! Wake-up latency of hopperd's loop primitives: a thread under `enter_rt` (pinned, SCHED_FIFO,
//! mlockall, pre-faulted stack) sleeps on a 1 kHz absolute-deadline grid (`Periodic`) for N
//! seconds, recording now − release into the 1 µs histogram. Prints p50/p99/p99.9/max, deadline
//! misses and skipped releases, then one JSON line for scripts (scripts/bench-loop.sh).
//!
//! Usage: loop_latency [--seconds N (60)] [--core C (last allowed)] [--priority P (80)]
//!                     [--period-us U (1000)] [--allow-non-rt] [--no-cpu-latency]
//!
//! Like cyclictest, it holds /dev/cpu_dma_latency at 0 during the run unless `--no-cpu-latency`.

use std::process::ExitCode;
use std::time::Duration;

use daemon::rt::clock::Periodic;
use daemon::rt::histogram::{LatencyHistogram, LatencySummary};
use daemon::rt::setup::{
    RtRequest, allowed_cores, check_rt_rights, enter_rt, request_zero_cpu_latency,
};

const RT_STACK_BYTES: usize = 2 << 20;
const PREFAULT_STACK_BYTES: usize = 256 << 10;

struct Args {
    seconds: u64,
    core: usize,
    priority: u8,
    period_us: u64,
    allow_non_rt: bool,
    zero_cpu_latency: bool,
}

fn parse_args() -> Result<Args, String> {
    let default_core = allowed_cores().and_then(|c| c.last().copied()).unwrap_or(0);
    let mut a = Args {
        seconds: 60,
        core: default_core,
        priority: 80,
        period_us: 1000,
        allow_non_rt: false,
        zero_cpu_latency: true,
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        if flag == "--allow-non-rt" {
            a.allow_non_rt = true;
            continue;
        }
        if flag == "--no-cpu-latency" {
            a.zero_cpu_latency = false;
            continue;
        }
        let value = it.next().ok_or_else(|| format!("{flag} needs a value"))?;
        let bad = |e: std::num::ParseIntError| format!("{flag} {value:?}: {e}");
        match flag.as_str() {
            "--seconds" => a.seconds = value.parse().map_err(bad)?,
            "--core" => a.core = value.parse().map_err(bad)?,
            "--priority" => a.priority = value.parse().map_err(bad)?,
            "--period-us" => a.period_us = value.parse().map_err(bad)?,
            other => return Err(format!("unknown argument {other:?}")),
        }
    }
    if !(1..=86_400).contains(&a.seconds) {
        return Err(format!("--seconds {} must be 1..=86400", a.seconds));
    }
    if !(10..=1_000_000).contains(&a.period_us) {
        return Err(format!("--period-us {} must be 10..=1000000", a.period_us));
    }
    Ok(a)
}

struct Outcome {
    rt: bool,
    hist: LatencyHistogram,
    cycles: u64,
    misses: u64,
    skipped: u64,
}

/// The measured loop; runs on its own thread so RT settings stay off the main thread.
fn run_loop(a: &Args) -> Result<Outcome, String> {
    let req = RtRequest {
        core: a.core,
        priority: a.priority,
        lock_memory: true,
        prefault_stack_bytes: PREFAULT_STACK_BYTES,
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
    let cycles = a.seconds * 1_000_000 / a.period_us;
    for _ in 0..cycles {
        let wake = periodic.wait().map_err(|e| e.to_string())?;
        hist.record(wake.latency_ns);
    }
    // Account the last cycle's end too, so a final overrun is not lost.
    let _ = periodic.end_work_at(daemon::rt::clock::now_ns().map_err(|e| e.to_string())?);
    Ok(Outcome {
        rt,
        hist,
        cycles,
        misses: periodic.deadline_misses(),
        skipped: periodic.skipped_releases(),
    })
}

fn us(ns: u64) -> f64 {
    ns as f64 / 1e3
}

fn report(a: &Args, o: &Outcome, s: &LatencySummary) {
    println!(
        "loop_latency: {} s at {} µs period on core {}, SCHED_FIFO {} ({}, cpu_dma_latency {})",
        a.seconds,
        a.period_us,
        a.core,
        a.priority,
        if o.rt { "RT granted" } else { "NOT RT" },
        if a.zero_cpu_latency { "0" } else { "untouched" }
    );
    println!("  cycles            {}", o.cycles);
    println!(
        "  wake-up latency   min {:.1} µs  p50 {:.1} µs  p99 {:.1} µs  p99.9 {:.1} µs  max {:.1} µs  mean {:.1} µs",
        us(s.min_ns),
        us(s.p50_ns),
        us(s.p99_ns),
        us(s.p999_ns),
        us(s.max_ns),
        us(s.mean_ns)
    );
    println!("  over 1 ms         {}", s.overflow);
    println!(
        "  deadline misses   {}  (skipped releases {})",
        o.misses, o.skipped
    );
    println!(
        "{{\"tool\":\"loop_latency\",\"rt\":{},\"seconds\":{},\"period_us\":{},\"core\":{},\"priority\":{},\"cycles\":{},\"min_us\":{:.1},\"p50_us\":{:.1},\"p99_us\":{:.1},\"p999_us\":{:.1},\"max_us\":{:.1},\"mean_us\":{:.1},\"overflow\":{},\"deadline_misses\":{},\"skipped_releases\":{}}}",
        o.rt,
        a.seconds,
        a.period_us,
        a.core,
        a.priority,
        o.cycles,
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
}

fn main() -> ExitCode {
    let args = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("loop_latency: {e}");
            return ExitCode::from(2);
        }
    };
    // Held open for the whole run; dropping it ends the PM QoS request.
    let _cpu_latency = match (args.zero_cpu_latency, request_zero_cpu_latency()) {
        (false, _) => None,
        (true, Ok(f)) => Some(f),
        (true, Err(e)) => {
            eprintln!("warning: {e}; idle-state exits add to the latency");
            None
        }
    };
    let args = std::sync::Arc::new(args);
    let for_thread = std::sync::Arc::clone(&args);
    let joined = std::thread::Builder::new()
        .name("rt-loop".into())
        .stack_size(RT_STACK_BYTES)
        .spawn(move || run_loop(&for_thread))
        .map_err(|e| e.to_string())
        .and_then(|h| h.join().map_err(|_| "the RT thread panicked".to_string()));
    match joined.and_then(|r| r) {
        Ok(o) => match o.hist.summary() {
            Some(s) => {
                report(&args, &o, &s);
                ExitCode::SUCCESS
            }
            None => {
                eprintln!("loop_latency: no cycle was measured");
                ExitCode::from(1)
            }
        },
        Err(e) => {
            eprintln!("loop_latency: {e}");
            ExitCode::from(1)
        }
    }
}
