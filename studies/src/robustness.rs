//! `hopper study robustness`: the SSE of one controller over the actuator friction (f1, b1) it
//! *assumes*, the plant keeping the true values (the paper's Section IV, Figs. 9–11).
//!
//! Every cell runs the whole base schedule on the same seeded terrain; cells run in parallel
//! (rayon, one worker per core). Besides the grid, two single runs: the true parameters and the
//! paper's linear-friction-only point (f1 = 0, b1 = 7.346 N·s/m), which are generally not on the grid.

use crate::StudyError;
use crate::closed_loop::{self, LoopSetup, ScheduleRun};
use crate::output::{self, Csv};
use crate::plot::{self, Heatmap, Marked};
use crate::progress::Progress;
use crate::schedule::Schedule;
use control::{ModelParams, RobustnessGrid};
use rayon::prelude::*;
use serde_json::json;

/// The paper's example of a model with linear damping only (Fig. 10's red dot).
pub const LINEAR_ONLY_F1_N: f64 = 0.0;
pub const LINEAR_ONLY_B1_N_S_PER_M: f64 = 7.346;

/// One grid cell's outcome. `sse` is NaN when the run failed (`error` says why).
#[derive(Debug, Clone, PartialEq)]
pub struct Cell {
    pub f1_n: f64,
    pub b1_n_s_per_m: f64,
    pub sse: f64,
    pub ae_pct: f64,
    pub error: Option<String>,
    /// The hop at which the hopper stopped hopping, if it did.
    pub stalled_at: Option<usize>,
}

/// `n` evenly spaced values from `lo` to `hi` inclusive (n ≥ 2).
fn axis(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| lo + (hi - lo) * i as f64 / (n - 1) as f64)
        .collect()
}

fn believing(setup: &LoopSetup, f1_n: f64, b1_n_s_per_m: f64) -> LoopSetup {
    LoopSetup {
        believed: ModelParams {
            f1_n,
            b1_n_s_per_m,
            ..setup.cfg.model
        },
        ..*setup
    }
}

/// One run with the controller believing (f1, b1).
pub fn cell(setup: &LoopSetup, schedule: &Schedule, f1_n: f64, b1_n_s_per_m: f64) -> Cell {
    let run = closed_loop::run(&believing(setup, f1_n, b1_n_s_per_m), schedule);
    match run {
        Ok(r) => Cell {
            f1_n,
            b1_n_s_per_m,
            sse: r.sse(),
            ae_pct: r.ae_pct(),
            error: None,
            stalled_at: r.stalled_at,
        },
        Err(e) => Cell {
            f1_n,
            b1_n_s_per_m,
            sse: f64::NAN,
            ae_pct: f64::NAN,
            error: Some(e.to_string()),
            stalled_at: None,
        },
    }
}

/// The whole grid, `f1` major, in parallel, with progress on stderr.
pub fn grid(
    setup: &LoopSetup,
    schedule: &Schedule,
    g: &RobustnessGrid,
    (n_f1, n_b1): (usize, usize),
) -> Vec<Cell> {
    let f1 = axis(g.f1_min_n, g.f1_max_n, n_f1);
    let b1 = axis(g.b1_min_n_s_per_m, g.b1_max_n_s_per_m, n_b1);
    let points: Vec<(f64, f64)> = f1
        .iter()
        .flat_map(|&f| b1.iter().map(move |&b| (f, b)))
        .collect();
    let progress = Progress::new("robustness cells", points.len());
    points
        .par_iter()
        .map(|&(f, b)| {
            let c = cell(setup, schedule, f, b);
            progress.tick();
            c
        })
        .collect()
}

fn check_grid_range(g: &RobustnessGrid) -> Result<(), StudyError> {
    let ok = [
        g.f1_min_n,
        g.f1_max_n,
        g.b1_min_n_s_per_m,
        g.b1_max_n_s_per_m,
    ]
    .iter()
    .all(|v| v.is_finite() && *v >= 0.0)
        && g.f1_max_n > g.f1_min_n
        && g.b1_max_n_s_per_m > g.b1_min_n_s_per_m;
    if ok {
        Ok(())
    } else {
        Err(StudyError::Input(format!(
            "config [robustness]: need 0 <= f1_min_n < f1_max_n and 0 <= b1_min < b1_max, got {g:?}"
        )))
    }
}

/// (min, max) over the cells that ran.
fn sse_range(cells: &[Cell]) -> (f64, f64) {
    cells
        .iter()
        .map(|c| c.sse)
        .filter(|s| s.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), s| {
            (lo.min(s), hi.max(s))
        })
}

/// What `robustness::run` takes: the grid size and the closed-loop run every cell makes.
#[derive(Debug, Clone)]
pub struct RobustnessOptions {
    /// f1 points by b1 points, each at least 2.
    pub grid: (usize, usize),
    pub run: ScheduleRun,
}

/// Runs the robustness study `args` asks for.
pub fn run(args: &RobustnessOptions) -> Result<(), StudyError> {
    let grid_size = args.grid;
    let args = &args.run;
    let cfg = super::load_config(&args.common)?;
    check_grid_range(&cfg.robustness)?;
    let (setup, schedule) = LoopSetup::from_options(args, cfg)?;
    let dir = output::out_dir(args.common.out.as_deref(), "robustness")?;
    let name = args.controller.name();
    let started = std::time::Instant::now();
    let cells = grid(&setup, &schedule, &cfg.robustness, grid_size);
    let true_cell = cell(&setup, &schedule, cfg.model.f1_n, cfg.model.b1_n_s_per_m);
    let linear = cell(
        &setup,
        &schedule,
        LINEAR_ONLY_F1_N,
        LINEAR_ONLY_B1_N_S_PER_M,
    );
    let elapsed_s = started.elapsed().as_secs_f64();

    let failed: Vec<&Cell> = cells.iter().filter(|c| c.error.is_some()).collect();
    if let Some(first) = failed.first() {
        eprintln!(
            "{} of {} cells failed; first at f1 = {} N, b1 = {} N·s/m: {}",
            failed.len(),
            cells.len(),
            first.f1_n,
            first.b1_n_s_per_m,
            first.error.as_deref().unwrap_or("")
        );
    }
    let stalled = cells.iter().filter(|c| c.stalled_at.is_some()).count();
    if stalled > 0 {
        eprintln!(
            "{stalled} of {} cells stopped hopping before the end",
            cells.len()
        );
    }
    let csv_path = dir.join(format!("robustness-{name}.csv"));
    let mut csv = Csv::new(&["f1_n", "b1_n_s_per_m", "sse", "ae_pct"]);
    for c in &cells {
        csv.row(&[c.f1_n, c.b1_n_s_per_m, c.sse, c.ae_pct]);
    }
    csv.write(&csv_path)?;
    let png_path = dir.join(format!("robustness-{name}.png"));
    draw(&png_path, grid_size, &cells, &cfg.model, name)?;

    let (sse_min, sse_max) = sse_range(&cells);
    println!(
        "{name}: {} cells ({}x{} over f1 [{}, {}] N, b1 [{}, {}] N·s/m) in {elapsed_s:.1} s",
        cells.len(),
        grid_size.0,
        grid_size.1,
        cfg.robustness.f1_min_n,
        cfg.robustness.f1_max_n,
        cfg.robustness.b1_min_n_s_per_m,
        cfg.robustness.b1_max_n_s_per_m
    );
    println!("  SSE over the grid: min {sse_min:.4}, max {sse_max:.4}");
    println!(
        "  SSE with the true (f1, b1) = ({}, {}): {:.4} (AE {:.3} %)",
        cfg.model.f1_n, cfg.model.b1_n_s_per_m, true_cell.sse, true_cell.ae_pct
    );
    println!(
        "  SSE with linear friction only (0, {LINEAR_ONLY_B1_N_S_PER_M}): {:.4} (AE {:.3} %)",
        linear.sse, linear.ae_pct
    );
    output::report_files(&[csv_path, png_path]);
    if args.common.json {
        output::print_json(&json!({
            "controller": name,
            "cells": cells.len(),
            "sse_true": true_cell.sse,
            "sse_min": sse_min,
            "sse_max": sse_max,
            "sse_linear_only": linear.sse,
            "failed_cells": failed.len(),
            "stalled_cells": stalled,
            "elapsed_s": elapsed_s,
        }));
    }
    Ok(())
}

fn draw(
    path: &std::path::Path,
    (n_f1, n_b1): (usize, usize),
    cells: &[Cell],
    truth: &ModelParams,
    name: &str,
) -> Result<(), StudyError> {
    let f1: Vec<f64> = cells.iter().step_by(n_b1).map(|c| c.f1_n).collect();
    let b1: Vec<f64> = cells[..n_b1].iter().map(|c| c.b1_n_s_per_m).collect();
    let z: Vec<Vec<f64>> = (0..n_f1)
        .map(|i| {
            cells[i * n_b1..(i + 1) * n_b1]
                .iter()
                .map(|c| c.sse)
                .collect()
        })
        .collect();
    // A surface spanning decades (FF's valley) shows only on a log colour scale.
    let (lo, hi) = sse_range(cells);
    let log_z = lo > 0.0 && hi / lo > 100.0;
    let label = match name {
        "ff" => "FF",
        "efl" => "EFL",
        _ => "FF+EFL",
    };
    let map = Heatmap {
        title: format!("{label}: SSE over the actuator friction the controller assumes"),
        x_label: "assumed Coulomb friction f1 (N)".into(),
        y_label: "assumed viscous friction b1 (N·s/m)".into(),
        z_label: if log_z {
            "SSE (unitless, log scale)"
        } else {
            "SSE (unitless)"
        }
        .into(),
        x: f1,
        y: b1,
        z,
        marks: vec![
            Marked {
                label: format!("true (f1, b1) = ({}, {})", truth.f1_n, truth.b1_n_s_per_m),
                x: truth.f1_n,
                y: truth.b1_n_s_per_m,
                color: plot::RED,
            },
            Marked {
                label: format!("linear only (0, {LINEAR_ONLY_B1_N_S_PER_M})"),
                x: LINEAR_ONLY_F1_N,
                y: LINEAR_ONLY_B1_N_S_PER_M,
                color: plot::ORANGE,
            },
        ],
        log_z,
    };
    plot::heatmap_png(path, &map).map_err(|e| output::plot_error(path, e))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report
mod tests {
    use super::*;

    #[test]
    fn axis_spans_both_ends() {
        assert_eq!(axis(0.0, 30.0, 31)[7], 7.0);
        assert_eq!(*axis(0.0, 1.75, 36).last().unwrap(), 1.75);
    }

    #[test]
    fn sse_range_skips_failed_cells() {
        let c = |sse: f64| Cell {
            f1_n: 0.0,
            b1_n_s_per_m: 0.0,
            sse,
            ae_pct: 0.0,
            error: None,
            stalled_at: None,
        };
        assert_eq!(sse_range(&[c(2.0), c(f64::NAN), c(0.5)]), (0.5, 2.0));
    }

    /// The true parameters must beat a grossly wrong belief for the feed-forward controller.
    #[test]
    fn ff_is_best_near_the_true_friction() {
        let cfg = control::HopperConfig::HOPPER_C;
        let setup = LoopSetup::exact(cfg, control::controller::ControllerKind::Ff, 1);
        let s = Schedule {
            initial_apex_m: 0.634,
            apex_m: vec![0.66, 0.70, 0.68],
        };
        let truth = cell(&setup, &s, cfg.model.f1_n, cfg.model.b1_n_s_per_m);
        let wrong = cell(&setup, &s, 0.0, 30.0);
        assert!(truth.sse < wrong.sse, "{truth:?} {wrong:?}");
    }
}
