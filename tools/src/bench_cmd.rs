//! `hopper bench`: timing of the pieces that must be fast.
//!
//! `hopper bench loop|ipc|can` are in `bench/` (the RT loop's wake-up latency, hopper/state
//! publish → receive, the shm CAN bus); each prints medians and percentiles, `--json` one line.
//!
//! `hopper bench ff` times whole FF solves (coarse scan + refinement + the final stance solution
//! that carries the reference), on the touchdowns and targets of the base apex schedule with seeded
//! terrain, and prints the median and the 99th percentile. Build with `--release` for numbers that
//! mean anything.

use crate::CliError;
use clap::{Args, Subcommand, ValueEnum};
use control::HopperConfig;
use control::ff::{FfPlanner, SearchMethod};
use control::flight::touchdown_from_apex;
use control::stance::StanceState;
use serde_json::json;
use std::hint::black_box;
use std::path::PathBuf;
use std::time::Instant;
use studies::schedule::Schedule;

#[path = "bench/mod.rs"]
mod bench;

#[derive(Args)]
pub struct BenchArgs {
    #[command(subcommand)]
    bench: Bench,
}

#[derive(Subcommand)]
enum Bench {
    /// Time FF solves (search + reference) on the base schedule's touchdowns.
    Ff(FfArgs),
    /// Wake-up latency of hopperd's RT loop primitives (pinned, SCHED_FIFO, 1 kHz grid).
    Loop(bench::rt_loop::LoopArgs),
    /// hopper/state publish → receive latency between two threads (iceoryx2, ipc-types settings).
    Ipc(bench::ipc::IpcArgs),
    /// The shm CAN bus: one-way frame latency (paced 1 kHz and back to back) and throughput.
    Can(bench::can::CanArgs),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum Method {
    /// A guess from the planner's apex table, then secant steps on the exact model (the default).
    Table,
    /// Coarse scan, then regula falsi with the Illinois modification.
    Illinois,
    /// The paper's bisection.
    Bisection,
}

#[derive(Args)]
struct FfArgs {
    /// Number of timed solves (after a warm-up of a tenth as many).
    #[arg(long, default_value_t = 5000)]
    solves: usize,
    /// How the planner refines the bracket.
    #[arg(long, value_enum, default_value_t = Method::Table)]
    method: Method,
    /// Apex schedule (TOML) [default: the built-in copy of config/study-apex.toml].
    #[arg(long, value_name = "FILE")]
    schedule: Option<PathBuf>,
    /// Print a JSON summary as the last line of stdout.
    #[arg(long)]
    json: bool,
}

pub fn run(args: BenchArgs) -> Result<(), CliError> {
    match args.bench {
        Bench::Ff(a) => bench_ff(&a),
        Bench::Loop(a) => bench::rt_loop::run(&a),
        Bench::Ipc(a) => bench::ipc::run(&a),
        Bench::Can(a) => bench::can::run(&a),
    }
}

/// One planning problem: touchdown state, ground, desired apex.
struct Case {
    td: StanceState,
    ground_m: f64,
    h_des_m: f64,
}

/// The schedule's hops on terrain: each falls from the previous target onto its own ground.
fn cases(cfg: &HopperConfig, s: &Schedule) -> Result<Vec<Case>, CliError> {
    let terrain = plant_sim::Terrain::new(cfg.sim.seed, cfg.sim.terrain_amplitude_m)
        .map_err(|e| CliError::Input(format!("terrain: {e}")))?;
    let mut prev = s.initial_apex_m;
    let mut out = Vec::with_capacity(s.apex_m.len());
    for (i, &h) in s.apex_m.iter().enumerate() {
        let ground_m = terrain.ground_m(i);
        let td = touchdown_from_apex(&cfg.model, prev, ground_m)
            .map_err(|e| CliError::Input(format!("schedule hop {i}: {e}")))?;
        out.push(Case {
            td,
            ground_m,
            h_des_m: h,
        });
        prev = h;
    }
    Ok(out)
}

/// The q-quantile (0..=1) of sorted values, nearest rank.
pub(crate) fn quantile(sorted: &[u64], q: f64) -> u64 {
    if sorted.is_empty() {
        return 0;
    }
    let rank = (q * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1]
}

fn bench_ff(a: &FfArgs) -> Result<(), CliError> {
    if !(1..=10_000_000).contains(&a.solves) {
        return Err(CliError::Input(format!(
            "--solves {}: need 1..=10000000",
            a.solves
        )));
    }
    let cfg = HopperConfig::HOPPER_C;
    let s = Schedule::load(
        a.schedule.as_deref(),
        cfg.model.l0_m,
        cfg.sim.terrain_amplitude_m,
    )?;
    let method = match a.method {
        Method::Table => SearchMethod::Table,
        Method::Illinois => SearchMethod::Illinois,
        Method::Bisection => SearchMethod::Bisection,
    };
    let planner = FfPlanner::new(&cfg.model, cfg.limits, method)
        .map_err(|e| CliError::Runtime(format!("FF planner: {e}")))?;
    let cases = cases(&cfg, &s)?;
    let solve = |c: &Case| {
        planner
            .plan(black_box(&c.td), c.ground_m, c.h_des_m)
            .map_err(|e| CliError::Runtime(format!("FF solve: {e}")))
    };
    for c in cases.iter().cycle().take((a.solves / 10).max(1)) {
        black_box(solve(c)?);
    }
    let mut ns = Vec::with_capacity(a.solves);
    let mut stance_solves = 0u64;
    for c in cases.iter().cycle().take(a.solves) {
        let t0 = Instant::now();
        let plan = black_box(solve(c)?);
        ns.push(t0.elapsed().as_nanos() as u64);
        stance_solves += u64::from(plan.solves);
    }
    ns.sort_unstable();
    let (median, p99) = (quantile(&ns, 0.5), quantile(&ns, 0.99));
    let per_plan = stance_solves as f64 / a.solves as f64;
    println!(
        "FF solve ({:?}): {} solves over {} schedule hops, median {:.2} µs, p99 {:.2} µs, max {:.2} µs, {per_plan:.1} stance solutions per plan",
        a.method,
        a.solves,
        cases.len(),
        median as f64 / 1e3,
        p99 as f64 / 1e3,
        ns.last().copied().unwrap_or(0) as f64 / 1e3,
    );
    if cfg!(debug_assertions) {
        eprintln!("note: debug build; use `cargo run --release` for meaningful timings");
    }
    if a.json {
        println!(
            "{}",
            json!({"median_ns": median, "p99_ns": p99, "solves": a.solves})
        );
    }
    Ok(())
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report
mod tests {
    use super::*;

    #[test]
    fn quantile_is_nearest_rank() {
        let v: Vec<u64> = (1..=100).collect();
        assert_eq!(quantile(&v, 0.5), 50);
        assert_eq!(quantile(&v, 0.99), 99);
        assert_eq!(quantile(&v, 1.0), 100);
        assert_eq!(quantile(&[7], 0.99), 7);
    }
}
