//! `hopper study identify`: the controller starts from a wrong belief of the actuator's friction
//! and learns γ, b1, f1 and the leg spring's k online (`control::identify`), the closed loop
//! rebuilding its FF, EFL and observer on the estimate at every apex. Per hop: the estimates against the truth and the apex
//! error; with `--grid`, from every cell of the robustness grid, how many hops until the apex
//! error stays within its bound. Both FF and FF+EFL run, each against the same controller
//! believing the true parameters (the best identification can reach on this robot).

use crate::StudyError;
use crate::closed_loop::{self, LoopSetup, ScheduleRun};
use crate::output::{self, Csv};
use crate::plot::{self, Legend, Panel, Series, Style};
use crate::progress::Progress;
use crate::schedule::Schedule;
use control::ModelParams;
use control::apex_trim::TrimParams;
use control::controller::ControllerKind;
use control::identify::{Estimate, Estimator, EstimatorParams};
use plant_sim::closed_loop::{RunResult, run_apex_schedule_identifying};
use plant_sim::realism::Realism;
use rayon::prelude::*;
use serde_json::json;

/// The apex-error bounds of issue 14: FF within 1 %, FF+EFL within 0.5 % of the clearance.
pub const FF_BOUND_PCT: f64 = 1.0;
pub const FFEFL_BOUND_PCT: f64 = 0.5;
/// The hop (1-based) after which the parameter error is reported.
pub const PARAM_HOP: usize = 10;

/// What `identify::run` takes.
#[derive(Debug, Clone)]
pub struct IdentifyOptions {
    /// The starting belief (f1 N, b1 N·s/m); `None`: the robustness grid's far corner.
    pub from: Option<(f64, f64)>,
    /// Start from every cell of an `(f1 points, b1 points)` grid over the robustness range.
    pub grid: Option<(usize, usize)>,
    /// A state directory: start from the identified.toml saved there (the config's values if
    /// there is none or it is refused), and save FF's final estimate there.
    pub state_dir: Option<std::path::PathBuf>,
    /// The closed loop (its `controller` is not used: FF and FF+EFL both run).
    pub run: ScheduleRun,
}

/// The parameters the robot really has: the config's friction (the profile's kinetic level),
/// its γ times the drive's force ratio, its k times the plant's spring ratio.
pub fn truth(cfg: &ModelParams, realism: &Realism) -> ModelParams {
    let ratio = if realism.drive.enabled {
        realism.drive.force_ratio()
    } else {
        1.0
    };
    let k_ratio = if realism.plant.enabled {
        realism.plant.spring_k_ratio
    } else {
        1.0
    };
    ModelParams {
        gamma_n_per_a: cfg.gamma_n_per_a * ratio,
        k_n_per_m: cfg.k_n_per_m * k_ratio,
        ..*cfg
    }
}

/// One identifying run's outcome.
#[derive(Debug, Clone)]
pub struct Learned {
    pub result: RunResult,
    /// The estimate after each hop.
    pub estimates: Vec<Estimate>,
    pub rebuild_failures: usize,
}

impl Learned {
    /// Stalled, resets of the estimator, or a controller that could not be rebuilt.
    pub fn diverged(&self) -> bool {
        self.result.stalled_at.is_some()
            || self.rebuild_failures > 0
            || self.estimates.last().is_some_and(|e| e.resets > 0)
    }
}

/// The 1-based hop from which every later hop's |apex error| stays within `bound_pct` of its
/// clearance; `None` if the last hop is outside it.
pub fn hop_within(r: &RunResult, bound_pct: f64) -> Option<usize> {
    let within = |i: usize| 100.0 * r.hops[i].relative_error().abs() <= bound_pct;
    let n = r.hops.len();
    let mut first = n;
    while first > 0 && within(first - 1) {
        first -= 1;
    }
    (first < n).then_some(first + 1)
}

/// The hops from which the bounds apply: FF from hop 11, FF+EFL from hop 6.
pub const FF_FROM_HOP: usize = 11;
pub const FFEFL_FROM_HOP: usize = 6;

/// Mean |apex error| / clearance (percent) over the hops from `from_hop` (1-based) on.
pub fn ae_from_pct(r: &RunResult, from_hop: usize) -> f64 {
    let tail = r.hops.get(from_hop.saturating_sub(1)..).unwrap_or(&[]);
    if tail.is_empty() {
        return f64::NAN;
    }
    100.0 * tail.iter().map(|h| h.relative_error().abs()).sum::<f64>() / tail.len() as f64
}

/// What the same controllers reach believing the truth, without learning.
#[derive(Debug, Clone)]
pub struct Baseline {
    pub ff: RunResult,
    pub ffefl: RunResult,
}

/// The worst relative error of f1 and b1 (percent) in `e` against `truth`.
pub fn friction_error_pct(e: &Estimate, truth: &ModelParams) -> f64 {
    let f1 = (e.f1_n - truth.f1_n).abs() / truth.f1_n;
    let b1 = (e.b1_n_s_per_m - truth.b1_n_s_per_m).abs() / truth.b1_n_s_per_m;
    100.0 * f1.max(b1)
}

/// The relative error of k (percent) in `e` against `truth`.
pub fn k_error_pct(e: &Estimate, truth: &ModelParams) -> f64 {
    100.0 * (e.k_n_per_m - truth.k_n_per_m).abs() / truth.k_n_per_m
}

/// The worst relative error of f1, b1 and k (percent): the parameter error.
pub fn param_error_pct(e: &Estimate, truth: &ModelParams) -> f64 {
    friction_error_pct(e, truth).max(k_error_pct(e, truth))
}

fn believing(setup: &LoopSetup, kind: ControllerKind, believed: ModelParams) -> LoopSetup {
    LoopSetup {
        kind,
        believed,
        ..*setup
    }
}

/// The estimator's settings on this robot: the positions as old as the drives' estimates.
pub fn estimator_params(realism: &Realism) -> EstimatorParams {
    let age_s = if realism.sensing.enabled {
        realism.sensing.estimate_age_s
    } else {
        0.0
    };
    EstimatorParams {
        position_age_s: age_s,
        ..EstimatorParams::DEFAULT
    }
}

/// One run of `kind` from the belief `believed`, learning.
pub fn learn(
    setup: &LoopSetup,
    schedule: &Schedule,
    kind: ControllerKind,
    believed: ModelParams,
) -> Result<Learned, StudyError> {
    let cfg = &setup.cfg;
    let controller = setup.controller(kind, &believed)?;
    let estimator = Estimator::new(
        &believed,
        estimator_params(&setup.realism),
        cfg.sim.control_period_s,
    )
    .map_err(|e| StudyError::Input(e.to_string()))?;
    // The loop of `kind` (its FF horizon: the receding FF is the FF alone's), with the apex
    // trim if the setup has one: it learns what the apexes miss by on the model as it is at each
    // hop, and with its forgetting (the shorter memory of `TrimParams::identifying`) it follows
    // the estimate as that settles (measured on the grid, docs/realism.md: FF's worst AE from
    // hop 11 3.17 → 0.373 %).
    let learning = LoopSetup {
        apex_trim: setup.apex_trim.map(TrimParams::identifying),
        ..believing(setup, kind, believed)
    };
    let settings = closed_loop::loop_settings(&learning, schedule)?;
    let run =
        run_apex_schedule_identifying(cfg, &controller, estimator, &schedule.apex_m, &settings)
            .map_err(|e| StudyError::Runtime(e.to_string()))?;
    Ok(Learned {
        result: run.result,
        estimates: run.estimates,
        rebuild_failures: run.rebuild_failures,
    })
}

/// One start cell: FF and FF+EFL learning from (f1, b1).
#[derive(Debug, Clone)]
pub struct CellOutcome {
    pub f1_n: f64,
    pub b1_n_s_per_m: f64,
    pub ff: Result<Learned, String>,
    pub ffefl: Result<Learned, String>,
}

impl CellOutcome {
    fn diverged(&self) -> bool {
        [&self.ff, &self.ffefl]
            .iter()
            .any(|r| r.as_ref().map_or(true, Learned::diverged))
    }
}

fn start_belief(setup: &LoopSetup, f1_n: f64, b1_n_s_per_m: f64) -> ModelParams {
    ModelParams {
        f1_n,
        b1_n_s_per_m,
        ..setup.cfg.model
    }
}

fn cell(setup: &LoopSetup, schedule: &Schedule, f1_n: f64, b1_n_s_per_m: f64) -> CellOutcome {
    cell_from(setup, schedule, start_belief(setup, f1_n, b1_n_s_per_m))
}

fn cell_from(setup: &LoopSetup, schedule: &Schedule, b: ModelParams) -> CellOutcome {
    let go = |k| learn(setup, schedule, k, b).map_err(|e| e.to_string());
    CellOutcome {
        f1_n: b.f1_n,
        b1_n_s_per_m: b.b1_n_s_per_m,
        ff: go(ControllerKind::Ff),
        ffefl: go(ControllerKind::FfEfl),
    }
}

/// The belief saved in `dir` (the config's if there is no file or it is refused, saying why).
fn saved_belief(dir: &std::path::Path, config: &ModelParams) -> Result<ModelParams, StudyError> {
    let path = dir.join(control::identified::FILE_NAME);
    let name = path.display().to_string();
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => Some(t),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
        Err(e) => return Err(StudyError::Input(format!("cannot read {name}: {e}"))),
    };
    let (belief, refused) = control::identified::starting_belief(config, text.as_deref(), &name);
    match (&refused, &text) {
        (Some(why), _) => eprintln!("{why}; starting from the config's values"),
        (None, None) => eprintln!("no {name}: starting from the config's values"),
        (None, Some(_)) => eprintln!(
            "starting from {name}: γ {} N/A, b1 {} N·s/m, f1 {} N, k {} N/m",
            belief.gamma_n_per_a, belief.b1_n_s_per_m, belief.f1_n, belief.k_n_per_m
        ),
    }
    Ok(belief)
}

/// `e` saved as `dir`/identified.toml.
fn save(dir: &std::path::Path, e: &Estimate) -> Result<std::path::PathBuf, StudyError> {
    let now_s = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64());
    let path = dir.join(control::identified::FILE_NAME);
    let text = control::identified::Identified::from_estimate(e, now_s).to_toml();
    std::fs::create_dir_all(dir)
        .and_then(|()| std::fs::write(&path, text))
        .map_err(|err| StudyError::Runtime(format!("cannot write {}: {err}", path.display())))?;
    Ok(path)
}

/// `n` evenly spaced values from `lo` to `hi` inclusive (n ≥ 2).
fn axis(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| lo + (hi - lo) * i as f64 / (n - 1) as f64)
        .collect()
}

/// Runs the identification study `args` asks for.
pub fn run(args: &IdentifyOptions) -> Result<(), StudyError> {
    let cfg = super::load_config(&args.run.common)?;
    let (setup, schedule) = LoopSetup::from_options(&args.run, cfg)?;
    let truth = truth(&cfg.model, &setup.realism);
    let dir = output::out_dir(args.run.common.out.as_deref(), "identify")?;
    let baseline = |k| {
        closed_loop::run(&believing(&setup, k, truth), &schedule)
            .map_err(|e| StudyError::Runtime(format!("baseline {}: {e}", k.name())))
    };
    let base = Baseline {
        ff: baseline(ControllerKind::Ff)?,
        ffefl: baseline(ControllerKind::FfEfl)?,
    };
    print_baseline(&base.ff, &base.ffefl, &truth);
    match args.grid {
        Some(size) => run_grid(args, &setup, &schedule, &truth, size, &dir, &base),
        None => run_single(args, &setup, &schedule, &truth, &dir, &base),
    }
}

fn print_baseline(ff: &RunResult, ffefl: &RunResult, truth: &ModelParams) {
    println!(
        "baseline (believing the truth: γ {:.2} N/A, b1 {:.3} N·s/m, f1 {:.3} N, not identifying): \
         FF AE {:.2} % ({:.2} % from hop {FF_FROM_HOP}, within {FF_BOUND_PCT} % from hop {}), \
         FF+EFL AE {:.2} % ({:.2} % from hop {FFEFL_FROM_HOP}, within {FFEFL_BOUND_PCT} % from \
         hop {})",
        truth.gamma_n_per_a,
        truth.b1_n_s_per_m,
        truth.f1_n,
        ff.ae_pct(),
        ae_from_pct(ff, FF_FROM_HOP),
        show_hop(hop_within(ff, FF_BOUND_PCT)),
        ffefl.ae_pct(),
        ae_from_pct(ffefl, FFEFL_FROM_HOP),
        show_hop(hop_within(ffefl, FFEFL_BOUND_PCT)),
    );
}

fn show_hop(h: Option<usize>) -> String {
    h.map_or("never".into(), |h| h.to_string())
}

fn run_single(
    args: &IdentifyOptions,
    setup: &LoopSetup,
    schedule: &Schedule,
    truth: &ModelParams,
    dir: &std::path::Path,
    base: &Baseline,
) -> Result<(), StudyError> {
    let g = &setup.cfg.robustness;
    let c = match &args.state_dir {
        Some(dir) => cell_from(setup, schedule, saved_belief(dir, &setup.cfg.model)?),
        None => {
            let (f1, b1) = args.from.unwrap_or((g.f1_max_n, g.b1_max_n_s_per_m));
            cell(setup, schedule, f1, b1)
        }
    };
    let (f1, b1) = (c.f1_n, c.b1_n_s_per_m);
    let ff = c.ff.map_err(StudyError::Runtime)?;
    let ffefl = c.ffefl.map_err(StudyError::Runtime)?;
    if let (Some(dir), Some(last)) = (&args.state_dir, ff.estimates.last()) {
        let path = save(dir, last)?;
        eprintln!("saved FF's final estimate to {}", path.display());
    }
    let csv_path = dir.join("identify.csv");
    hops_csv(&ff, &ffefl).write(&csv_path)?;
    let png_path = dir.join("identify.png");
    draw(&png_path, &ff, &ffefl, truth, (f1, b1))?;
    print_table(&ff, &ffefl, truth);
    output::report_files(&[csv_path, png_path]);
    if args.run.common.json {
        let cells = [CellOutcome {
            f1_n: f1,
            b1_n_s_per_m: b1,
            ff: Ok(ff),
            ffefl: Ok(ffefl),
        }];
        output::print_json(&summary(&cells, truth, args, base));
    }
    Ok(())
}

fn run_grid(
    args: &IdentifyOptions,
    setup: &LoopSetup,
    schedule: &Schedule,
    truth: &ModelParams,
    (n_f1, n_b1): (usize, usize),
    dir: &std::path::Path,
    base: &Baseline,
) -> Result<(), StudyError> {
    if n_f1 < 2 || n_b1 < 2 {
        return Err(StudyError::Input(format!(
            "--grid needs at least 2x2 points, got {n_f1}x{n_b1}"
        )));
    }
    let g = &setup.cfg.robustness;
    let points: Vec<(f64, f64)> = axis(g.f1_min_n, g.f1_max_n, n_f1)
        .into_iter()
        .flat_map(|f| {
            axis(g.b1_min_n_s_per_m, g.b1_max_n_s_per_m, n_b1)
                .into_iter()
                .map(move |b| (f, b))
        })
        .collect();
    let started = std::time::Instant::now();
    let progress = Progress::new("identify cells", points.len());
    let cells: Vec<CellOutcome> = points
        .par_iter()
        .map(|&(f, b)| {
            let c = cell(setup, schedule, f, b);
            progress.tick();
            c
        })
        .collect();
    let elapsed_s = started.elapsed().as_secs_f64();
    let csv_path = dir.join("identify-grid.csv");
    grid_csv(&cells, truth).write(&csv_path)?;
    print_grid(&cells, truth, elapsed_s);
    output::report_files(&[csv_path]);
    if args.run.common.json {
        let mut s = summary(&cells, truth, args, base);
        s["elapsed_s"] = json!(elapsed_s);
        output::print_json(&s);
    }
    Ok(())
}

/// Per cell: hops until FF within 1 %, FF+EFL within 0.5 %, parameter errors at hop 10
/// (`NaN` where a run failed or never got within).
fn grid_csv(cells: &[CellOutcome], truth: &ModelParams) -> Csv {
    let mut csv = Csv::new(&[
        "f1_start_n",
        "b1_start_n_s_per_m",
        "ff_hop_within_1pct",
        "ffefl_hop_within_0p5pct",
        "ff_ae_pct",
        "ffefl_ae_pct",
        "ff_friction_error_pct_hop10",
        "ffefl_friction_error_pct_hop10",
        "ff_k_error_pct_hop10",
        "ffefl_k_error_pct_hop10",
        "diverged",
    ]);
    for c in cells {
        let hop = |r: &Result<Learned, String>, b| {
            r.as_ref()
                .ok()
                .and_then(|l| hop_within(&l.result, b))
                .map_or(f64::NAN, |h| h as f64)
        };
        let ae = |r: &Result<Learned, String>| r.as_ref().map_or(f64::NAN, |l| l.result.ae_pct());
        let at_hop = |r: &Result<Learned, String>, f: fn(&Estimate, &ModelParams) -> f64| {
            r.as_ref()
                .ok()
                .and_then(|l| l.estimates.get(PARAM_HOP - 1))
                .map_or(f64::NAN, |e| f(e, truth))
        };
        let perr = |r| at_hop(r, friction_error_pct);
        let kerr = |r| at_hop(r, k_error_pct);
        csv.row(&[
            c.f1_n,
            c.b1_n_s_per_m,
            hop(&c.ff, FF_BOUND_PCT),
            hop(&c.ffefl, FFEFL_BOUND_PCT),
            ae(&c.ff),
            ae(&c.ffefl),
            perr(&c.ff),
            perr(&c.ffefl),
            kerr(&c.ff),
            kerr(&c.ffefl),
            f64::from(u8::from(c.diverged())),
        ]);
    }
    csv
}

/// Worst over the cells of the hop from which a controller stays within its bound: `None`
/// (JSON null) if some cell never does.
fn worst_hop(cells: &[CellOutcome], ff: bool) -> Option<usize> {
    let mut worst = 0;
    for c in cells {
        let (r, bound) = if ff {
            (&c.ff, FF_BOUND_PCT)
        } else {
            (&c.ffefl, FFEFL_BOUND_PCT)
        };
        let h = r.as_ref().ok().and_then(|l| hop_within(&l.result, bound))?;
        worst = worst.max(h);
    }
    Some(worst)
}

/// The runs of `kind` (`None`: both) over the cells.
fn runs(
    cells: &[CellOutcome],
    kind: Option<ControllerKind>,
) -> impl Iterator<Item = &Result<Learned, String>> {
    cells.iter().flat_map(move |c| {
        let ff = kind != Some(ControllerKind::FfEfl);
        let ffefl = kind != Some(ControllerKind::Ff);
        [ff.then_some(&c.ff), ffefl.then_some(&c.ffefl)]
            .into_iter()
            .flatten()
    })
}

/// Worst over the runs of `kind` (`None`: both) of `error` at hop 10 (a failed run: infinite).
fn worst_at_hop(
    cells: &[CellOutcome],
    truth: &ModelParams,
    kind: Option<ControllerKind>,
    error: fn(&Estimate, &ModelParams) -> f64,
) -> f64 {
    runs(cells, kind)
        .map(|r| {
            r.as_ref()
                .ok()
                .and_then(|l| l.estimates.get(PARAM_HOP - 1))
                .map_or(f64::INFINITY, |e| error(e, truth))
        })
        .fold(0.0, f64::max)
}

/// Worst parameter error (f1, b1 or k) at hop 10, percent.
fn worst_param_error(
    cells: &[CellOutcome],
    truth: &ModelParams,
    kind: Option<ControllerKind>,
) -> f64 {
    worst_at_hop(cells, truth, kind, param_error_pct)
}

/// Worst γ error (either controller) at hop 10, percent.
fn worst_gamma_error(cells: &[CellOutcome], truth: &ModelParams) -> f64 {
    worst_at_hop(cells, truth, None, |e, t| {
        100.0 * (e.gamma_n_per_a - t.gamma_n_per_a).abs() / t.gamma_n_per_a
    })
}

fn worst_ae(cells: &[CellOutcome], ff: bool) -> f64 {
    cells
        .iter()
        .map(|c| if ff { &c.ff } else { &c.ffefl })
        .map(|r| r.as_ref().map_or(f64::INFINITY, |l| l.result.ae_pct()))
        .fold(0.0, f64::max)
}

/// Worst over the cells of the AE from the hop on (FF 11, FF+EFL 6).
fn worst_ae_from(cells: &[CellOutcome], ff: bool) -> f64 {
    let from = if ff { FF_FROM_HOP } else { FFEFL_FROM_HOP };
    cells
        .iter()
        .map(|c| if ff { &c.ff } else { &c.ffefl })
        .map(|r| {
            r.as_ref()
                .map_or(f64::INFINITY, |l| ae_from_pct(&l.result, from))
        })
        .fold(0.0, f64::max)
}

fn summary(
    cells: &[CellOutcome],
    truth: &ModelParams,
    args: &IdentifyOptions,
    base: &Baseline,
) -> serde_json::Value {
    let mut s = json!({
        "cells": cells.len(),
        "diverged_cells": cells.iter().filter(|c| c.diverged()).count(),
        "ff_worst_hop_within_1pct": worst_hop(cells, true),
        "ffefl_worst_hop_within_0p5pct": worst_hop(cells, false),
        "worst_param_error_pct_at_hop_10": finite_or_null(worst_param_error(cells, truth, None)),
        "worst_gamma_error_pct_at_hop_10": finite_or_null(worst_gamma_error(cells, truth)),
        "worst_friction_error_pct_at_hop_10":
            finite_or_null(worst_at_hop(cells, truth, None, friction_error_pct)),
        "worst_k_error_pct_at_hop_10":
            finite_or_null(worst_at_hop(cells, truth, None, k_error_pct)),
        "ff_worst_ae_pct": finite_or_null(worst_ae(cells, true)),
        "ffefl_worst_ae_pct": finite_or_null(worst_ae(cells, false)),
        "ff_worst_ae_from_hop_11_pct": finite_or_null(worst_ae_from(cells, true)),
        "ffefl_worst_ae_from_hop_6_pct": finite_or_null(worst_ae_from(cells, false)),
        "baseline_ff_ae_from_hop_11_pct": finite_or_null(ae_from_pct(&base.ff, FF_FROM_HOP)),
        "baseline_ffefl_ae_from_hop_6_pct":
            finite_or_null(ae_from_pct(&base.ffefl, FFEFL_FROM_HOP)),
        "ff_worst_param_error_pct_at_hop_10":
            finite_or_null(worst_param_error(cells, truth, Some(ControllerKind::Ff))),
        "ffefl_worst_param_error_pct_at_hop_10":
            finite_or_null(worst_param_error(cells, truth, Some(ControllerKind::FfEfl))),
        "observer": args.run.observer,
    });
    output::note_realism(&mut s, args.run.realism.as_deref(), None);
    s
}

fn finite_or_null(v: f64) -> serde_json::Value {
    if v.is_finite() { json!(v) } else { json!(null) }
}

fn print_grid(cells: &[CellOutcome], truth: &ModelParams, elapsed_s: f64) {
    println!(
        "{} start cells in {elapsed_s:.1} s: {} diverged",
        cells.len(),
        cells.iter().filter(|c| c.diverged()).count()
    );
    println!(
        "  FF: within {FF_BOUND_PCT} % from hop {} at worst (AE worst {:.2} %); FF+EFL: within \
         {FFEFL_BOUND_PCT} % from hop {} at worst (AE worst {:.2} %)",
        show_hop(worst_hop(cells, true)),
        worst_ae(cells, true),
        show_hop(worst_hop(cells, false)),
        worst_ae(cells, false),
    );
    println!(
        "  AE from hop {FF_FROM_HOP} (FF) / {FFEFL_FROM_HOP} (FF+EFL) on, worst cell: {:.2} % / {:.2} %",
        worst_ae_from(cells, true),
        worst_ae_from(cells, false)
    );
    println!(
        "  at hop {PARAM_HOP}: f1/b1 worst error {:.1} %, k worst error {:.2} %, γ worst error \
         {:.1} %",
        worst_at_hop(cells, truth, None, friction_error_pct),
        worst_at_hop(cells, truth, None, k_error_pct),
        worst_gamma_error(cells, truth)
    );
}

fn hops_csv(ff: &Learned, ffefl: &Learned) -> Csv {
    let mut csv = Csv::new(&[
        "hop",
        "ff_error_pct",
        "ff_gamma_n_per_a",
        "ff_b1_n_s_per_m",
        "ff_f1_n",
        "ff_k_n_per_m",
        "ffefl_error_pct",
        "ffefl_gamma_n_per_a",
        "ffefl_b1_n_s_per_m",
        "ffefl_f1_n",
        "ffefl_k_n_per_m",
    ]);
    for (i, (a, b)) in ff.result.hops.iter().zip(&ffefl.result.hops).enumerate() {
        // A hop past the last estimate (the run stalled before its apex) repeats the last one;
        // a run that stalled before any has no estimate columns (NaN), not a panic.
        let at = |l: &Learned| l.estimates.get(i).or(l.estimates.last()).copied();
        let ([a0, a1, a2, a3, a4], [b0, b1, b2, b3, b4]) =
            (hop_columns(a, at(ff)), hop_columns(b, at(ffefl)));
        csv.row(&[(i + 1) as f64, a0, a1, a2, a3, a4, b0, b1, b2, b3, b4]);
    }
    csv
}

/// One controller's columns of a hop in the table and the CSV: the apex error (% of the
/// clearance), then the estimate after the hop (γ, b1, f1, k; NaN without one).
fn hop_columns(hop: &plant_sim::closed_loop::HopRecord, e: Option<Estimate>) -> [f64; 5] {
    let [gamma, b1, f1, k] = e.map_or([f64::NAN; 4], |e| e.theta());
    [100.0 * hop.relative_error(), gamma, b1, f1, k]
}

fn print_table(ff: &Learned, ffefl: &Learned, truth: &ModelParams) {
    println!(
        " hop   FF err%  γ N/A   b1      f1      k N/m   | FF+EFL err%  γ N/A   b1      f1      k N/m   \
         (truth γ {:.2}, b1 {:.3}, f1 {:.3}, k {:.1})",
        truth.gamma_n_per_a, truth.b1_n_s_per_m, truth.f1_n, truth.k_n_per_m
    );
    for (i, (a, b)) in ff.result.hops.iter().zip(&ffefl.result.hops).enumerate() {
        let (Some(ea), Some(eb)) = (ff.estimates.get(i), ffefl.estimates.get(i)) else {
            continue;
        };
        let ([a0, a1, a2, a3, a4], [b0, b1, b2, b3, b4]) =
            (hop_columns(a, Some(*ea)), hop_columns(b, Some(*eb)));
        println!(
            "{:4}  {a0:8.2}  {a1:6.2}  {a2:6.3}  {a3:6.3}  {a4:7.1} | {b0:10.2}  {b1:6.2}  \
             {b2:6.3}  {b3:6.3}  {b4:7.1}",
            i + 1
        );
    }
    for (name, l, bound) in [("FF", ff, FF_BOUND_PCT), ("FF+EFL", ffefl, FFEFL_BOUND_PCT)] {
        let e = l.estimates.last();
        println!(
            "{name}: AE {:.2} %, within {bound} % from hop {}; estimator: {} windows ({} refused{}), \
             {} samples used, {} skipped, {} resets{}",
            l.result.ae_pct(),
            show_hop(hop_within(&l.result, bound)),
            e.map_or(0, |e| e.windows),
            e.map_or(0, |e| e.windows_refused),
            e.and_then(|e| e.last_refused)
                .map_or(String::new(), |r| format!(", the last as {r}")),
            e.map_or(0, |e| e.samples_used),
            e.map_or(0, |e| e.samples_skipped),
            e.map_or(0, |e| e.resets),
            e.and_then(|e| e.last_reset)
                .map_or(String::new(), |r| format!(" (last: {r})")),
        );
    }
}

fn draw(
    path: &std::path::Path,
    ff: &Learned,
    ffefl: &Learned,
    truth: &ModelParams,
    (f1, b1): (f64, f64),
) -> Result<(), StudyError> {
    let est = |l: &Learned, f: fn(&Estimate, &ModelParams) -> f64| {
        plot::per_hop(&l.estimates, |e| f(e, truth))
    };
    let rel_f1: fn(&Estimate, &ModelParams) -> f64 = |e, t| e.f1_n / t.f1_n;
    let rel_b1: fn(&Estimate, &ModelParams) -> f64 = |e, t| e.b1_n_s_per_m / t.b1_n_s_per_m;
    let rel_g: fn(&Estimate, &ModelParams) -> f64 = |e, t| e.gamma_n_per_a / t.gamma_n_per_a;
    let rel_k: fn(&Estimate, &ModelParams) -> f64 = |e, t| e.k_n_per_m / t.k_n_per_m;
    let n = ff.estimates.len().max(1) as f64;
    let params = Panel::new(
        &format!("Estimates over the truth, from f1 = {f1} N, b1 = {b1} N·s/m"),
        "hop",
        "estimate / truth",
        vec![
            Series::new("f1 (FF)", est(ff, rel_f1), Style::LineDot, plot::RED),
            Series::new("b1 (FF)", est(ff, rel_b1), Style::LineDot, plot::ORANGE),
            Series::new("γ (FF)", est(ff, rel_g), Style::LineDot, plot::CYAN),
            Series::new("k (FF)", est(ff, rel_k), Style::LineDot, plot::BLUE),
            Series::new("f1 (FF+EFL)", est(ffefl, rel_f1), Style::Cross, plot::RED),
            Series::new(
                "b1 (FF+EFL)",
                est(ffefl, rel_b1),
                Style::Cross,
                plot::ORANGE,
            ),
            Series::new("γ (FF+EFL)", est(ffefl, rel_g), Style::Cross, plot::CYAN),
            Series::new("k (FF+EFL)", est(ffefl, rel_k), Style::Cross, plot::BLUE),
            Series::new(
                "truth",
                vec![(0.0, 1.0), (n, 1.0)],
                Style::Line,
                plot::GREEN,
            ),
        ],
    )
    .legend_at(Legend::UpperRight);
    let err = |l: &Learned| plot::per_hop(&l.result.hops, |h| 100.0 * h.relative_error());
    let errors = Panel::new(
        "Apex error relative to the clearance",
        "hop",
        "(achieved − desired) / clearance (%)",
        vec![
            Series::new("FF", err(ff), Style::LineDot, plot::RED),
            Series::new("FF+EFL", err(ffefl), Style::LineDot, plot::CYAN),
        ],
    )
    .legend_at(Legend::UpperRight);
    plot::panels_png(path, "", &[params, errors], (1200, 1000))
        .map_err(|e| output::plot_error(path, e))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report
mod tests {
    use super::*;
    use plant_sim::closed_loop::HopRecord;

    fn result(errors_pct: &[f64]) -> RunResult {
        let hops = errors_pct
            .iter()
            .map(|e| HopRecord {
                desired_apex_m: 0.7,
                achieved_apex_m: 0.7 + 0.1 * e / 100.0,
                clearance_m: 0.1,
                ground_m: 0.0,
                u_ff_a: 0.0,
                predicted_apex_m: 0.0,
                reach: control::ff::Reach::Reached,
                mean_current_a: 0.0,
                max_current_a: 0.0,
                saturated_samples: 0,
                stance_samples: 0,
                fallback: false,
                planar: None,
            })
            .collect();
        RunResult {
            kind: ControllerKind::Ff,
            hops,
            stalled_at: None,
        }
    }

    /// A run that stalled before any estimate (hops recorded, none adopted) writes its hops with
    /// NaN estimates; one with fewer estimates than hops repeats the last.
    #[test]
    fn the_hop_table_takes_runs_with_missing_estimates() {
        let learned = |estimates: Vec<Estimate>| Learned {
            result: result(&[1.0, 2.0]),
            estimates,
            rebuild_failures: 0,
        };
        let cfg = control::HopperConfig::HOPPER_C;
        let e = *Estimator::new(&cfg.model, EstimatorParams::DEFAULT, 1e-3)
            .unwrap()
            .estimate();
        let path = std::env::temp_dir().join(format!("identify-hops-{}.csv", std::process::id()));
        hops_csv(&learned(Vec::new()), &learned(vec![e]))
            .write(&path)
            .unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        std::fs::remove_file(&path).unwrap();
        let rows: Vec<Vec<&str>> = text
            .lines()
            .skip(1)
            .map(|l| l.split(',').collect())
            .collect();
        assert_eq!(rows.len(), 2, "{text}");
        for row in &rows {
            assert!(row[2..6].iter().all(|v| *v == "NaN"), "{text}");
            assert_eq!(row[7], e.gamma_n_per_a.to_string(), "{text}");
        }
    }

    #[test]
    fn hop_within_is_the_first_hop_of_the_last_run_inside() {
        assert_eq!(
            hop_within(&result(&[5.0, 0.5, 2.0, 0.5, -0.9]), 1.0),
            Some(4)
        );
        assert_eq!(hop_within(&result(&[0.1, 0.2]), 1.0), Some(1));
        assert_eq!(hop_within(&result(&[0.1, 3.0]), 1.0), None);
    }

    /// On the idealised robot, FF from a wrong friction learns it, and its apexes come within
    /// 1 % where the same start without learning stays off.
    #[test]
    fn ff_learns_the_friction_on_the_ideal_robot() {
        let cfg = control::HopperConfig::HOPPER_C;
        let setup = LoopSetup::exact(cfg, ControllerKind::Ff, 1);
        let schedule = Schedule::load(None, cfg.model.l0_m, cfg.sim.terrain_amplitude_m).unwrap();
        let wrong = start_belief(&setup, 0.5, 15.0);
        let learned = learn(&setup, &schedule, ControllerKind::Ff, wrong).unwrap();
        assert!(!learned.diverged());
        let last = learned.estimates.last().unwrap();
        assert!(friction_error_pct(last, &cfg.model) < 5.0, "{last:?}");
        let fixed =
            closed_loop::run(&believing(&setup, ControllerKind::Ff, wrong), &schedule).unwrap();
        let (with, without) = (
            ae_from_pct(&learned.result, FF_FROM_HOP),
            ae_from_pct(&fixed, FF_FROM_HOP),
        );
        assert!(
            with < FF_BOUND_PCT && without > 2.0 * FF_BOUND_PCT,
            "{with} {without}"
        );
    }

    /// The study's run of FF+EFL on the embedded robot.toml, trimmed or not.
    fn robot_run(trim_apex: bool) -> ScheduleRun {
        use crate::Common;
        use crate::closed_loop::ReplanChoice;
        use control::receding::Receding;
        use plant_sim::closed_loop::Replan;
        ScheduleRun {
            controller: ControllerKind::FfEfl,
            schedule: None,
            seed: None,
            efl_jounce_ff: false,
            realism: None,
            observer: true,
            observer_gains: crate::closed_loop::ObserverGains::Swept,
            replan: ReplanChoice::Auto(Replan::Receding(Receding::default())),
            learn_sink: None,
            trim_apex,
            efl_order: control::efl::EflOrder::Five,
            ff_current_loop: false,
            predict_ahead_s: control::observer::SHIPPED_PREDICT_AHEAD_S,
            common: Common {
                config: None,
                out: None,
                json: false,
            },
        }
    }

    /// On robot.toml, FF from a wrong friction: identifying with the apex trim beside it (the
    /// default), its AE from hop 11 is within the 1 %; identifying alone
    /// (`--no-trim-apex`) it is not (measured 0.28 % against 3.12 %: the pad, the current loop
    /// and the sensing the model lacks are what is left, and only the trim takes them out).
    #[test]
    fn on_the_robot_the_trim_beside_identification_brings_ff_within_1_pct() {
        let cfg = control::HopperConfig::HOPPER_C;
        let ae = |trim| {
            let (setup, schedule) = LoopSetup::from_options(&robot_run(trim), cfg).unwrap();
            assert_eq!(setup.apex_trim.is_some(), trim);
            let wrong = start_belief(&setup, 0.5, 15.0);
            let learned = learn(&setup, &schedule, ControllerKind::Ff, wrong).unwrap();
            assert!(!learned.diverged(), "{:?}", learned.estimates.last());
            ae_from_pct(&learned.result, FF_FROM_HOP)
        };
        let (trimmed, alone) = (ae(true), ae(false));
        assert!(
            trimmed < FF_BOUND_PCT && alone > 2.0 * FF_BOUND_PCT,
            "trimmed {trimmed} %, alone {alone} %"
        );
    }

    /// robot.toml with its leg spring 5 % softer than the config says (the Monte Carlo study's
    /// worst parameter): FF+EFL learning k with the rest brings its apex error down, against the
    /// same robot believing the config.
    #[test]
    fn a_soft_spring_is_learned_and_ffefl_s_apex_error_comes_down() {
        let cfg = control::HopperConfig::HOPPER_C;
        // Untrimmed: the test is of what learning k does (the trim takes out much of a wrong
        // spring's miss itself).
        let run = robot_run(false);
        let (mut setup, schedule) = LoopSetup::from_options(&run, cfg).unwrap();
        assert!(setup.realism.plant.enabled);
        setup.realism.plant.spring_k_ratio = 0.95;
        let truth = truth(&cfg.model, &setup.realism);
        assert_eq!(truth.k_n_per_m, 0.95 * cfg.model.k_n_per_m);
        let learned = learn(&setup, &schedule, ControllerKind::FfEfl, cfg.model).unwrap();
        assert!(!learned.diverged(), "{:?}", learned.estimates.last());
        // Within 2.5 % of the truth by hop 10 from 5 % off (FF+EFL's estimate is biased by
        // 1–2 % under the fifth-order EFL: docs/model.md §4).
        let k_err = k_error_pct(&learned.estimates[PARAM_HOP - 1], &truth);
        assert!(k_err < 2.5, "k error at hop {PARAM_HOP}: {k_err} %");
        let fixed = closed_loop::run(&setup, &schedule).unwrap();
        let (with, without) = (
            ae_from_pct(&learned.result, FFEFL_FROM_HOP),
            ae_from_pct(&fixed, FFEFL_FROM_HOP),
        );
        eprintln!("FF+EFL AE from hop {FFEFL_FROM_HOP}: learning {with} %, not {without} %");
        assert!(with < 0.5 * without, "learning {with} %, not {without} %");
    }

    #[test]
    fn the_truth_has_the_drive_s_force_ratio() {
        let p = ModelParams::HOPPER_C;
        let robot = crate::closed_loop::load_realism(None).unwrap();
        let t = truth(&p, &robot);
        assert!((t.gamma_n_per_a / p.gamma_n_per_a - robot.drive.force_ratio()).abs() < 1e-12);
        assert!(robot.drive.force_ratio() < 1.0);
        assert_eq!(truth(&p, &Realism::IDEAL), p);
    }
}
