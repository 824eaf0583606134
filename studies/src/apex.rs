//! `hopper study apex`: one controller tracking the base apex schedule on seeded random terrain
//! (the paper's Figs. 7–8), with the metrics of docs/hopper-model.md §5.

use crate::StudyError;
use crate::closed_loop::{self, LoopSetup, RunResult, ScheduleRun};
use crate::output::{self, Csv};
use crate::plot::{self, Legend, Panel, Series, Style};
use serde_json::json;

/// Runs the apex study `args` asks for.
pub fn run(args: &ScheduleRun) -> Result<(), StudyError> {
    let cfg = super::load_config(&args.common)?;
    let (setup, schedule) = LoopSetup::from_options(args, cfg)?;
    let dir = output::out_dir(args.common.out.as_deref(), "apex")?;
    let result = closed_loop::run(&setup, &schedule)?;
    let name = args.controller.name();
    if let Some(hop) = result.stalled_at {
        eprintln!(
            "warning: the hopper stopped hopping at hop {hop}; later hops count as ground + L0"
        );
    }

    let csv_path = dir.join(format!("apex-{name}.csv"));
    hops_csv(&result).write(&csv_path)?;
    let png_path = dir.join(format!("apex-{name}.png"));
    draw(&png_path, &result, name, cfg.model.l0_m)?;
    print_table(&result, name);
    output::report_files(&[csv_path, png_path]);
    if result.fallbacks() > 0 {
        eprintln!(
            "{} of {} stances ran on the fallback (no plan from the measured state)",
            result.fallbacks(),
            result.hops.len()
        );
    }
    if args.common.json {
        let mut summary = json!({
            "controller": name,
            "hops": result.hops.len(),
            "ae_pct": result.ae_pct(),
            "sse": result.sse(),
            "mean_current_a": result.mean_current_a(),
            "max_current_a": result.max_current_a(),
        });
        output::note_realism(
            &mut summary,
            args.realism.as_deref(),
            Some(result.fallbacks()),
        );
        output::print_json(&summary);
    }
    Ok(())
}

fn hops_csv(r: &RunResult) -> Csv {
    let extra = ["error_m", "u_ff_a", "mean_current_a", "max_current_a"];
    output::hops_csv(&r.hops, extra, |h| {
        [
            h.achieved_apex_m - h.desired_apex_m,
            h.u_ff_a,
            h.mean_current_a,
            h.max_current_a,
        ]
    })
}

fn print_table(r: &RunResult, name: &str) {
    println!(" hop  ground_mm  desired_m  achieved_m  error_mm  err/clear_%  u_ff_a  mean_u_a");
    for (i, h) in r.hops.iter().enumerate() {
        println!(
            "{i:4}  {:9.2}  {:9.4}  {:10.4}  {:8.2}  {:11.2}  {:6.3}  {:8.3}",
            1e3 * h.ground_m,
            h.desired_apex_m,
            h.achieved_apex_m,
            1e3 * (h.achieved_apex_m - h.desired_apex_m),
            100.0 * (h.achieved_apex_m - h.desired_apex_m) / h.clearance_m,
            h.u_ff_a,
            h.mean_current_a
        );
    }
    println!(
        "{name}: {} hops, AE {} %, SSE {}, mean current {:.3} A, max current {:.3} A",
        r.hops.len(),
        short(r.ae_pct()),
        short(r.sse()),
        r.mean_current_a(),
        r.max_current_a()
    );
}

/// A metric for a title: 3 decimals, or scientific notation when that would print 0.
fn short(v: f64) -> String {
    if v != 0.0 && v.abs() < 1e-3 {
        format!("{v:.1e}")
    } else {
        format!("{v:.3}")
    }
}

fn draw(path: &std::path::Path, r: &RunResult, name: &str, l0_m: f64) -> Result<(), StudyError> {
    let desired = plot::per_hop(&r.hops, |h| h.desired_apex_m);
    let achieved = plot::per_hop(&r.hops, |h| h.achieved_apex_m);
    // The terrain under each stance, raised by L0: the hip height at touchdown, as in Figs. 7–8.
    let ground = plot::terrain_steps(r.hops.iter().map(|h| h.ground_m), l0_m);
    let label = match name {
        "ff" => "FF",
        "efl" => "EFL",
        _ => "FF+EFL",
    };
    let apex = Panel::new(
        &format!(
            "{label}: apex tracking on ±1 cm terrain (AE {} %, SSE {})",
            short(r.ae_pct()),
            short(r.sse())
        ),
        "hop",
        "hip height (m)",
        vec![
            Series::new("desired apex", desired, Style::LineDot, plot::CYAN),
            Series::new("achieved apex", achieved, Style::Cross, plot::RED),
            Series::new("terrain + L0", ground, Style::Line, plot::GREEN),
        ],
    )
    .legend_at(Legend::UpperRight);
    let err = plot::per_hop(&r.hops, |h| {
        100.0 * (h.achieved_apex_m - h.desired_apex_m) / h.clearance_m
    });
    let errors = Panel::new(
        "Apex error relative to the clearance",
        "hop",
        "(achieved − desired) / clearance (%)",
        vec![Series::new("error", err, Style::LineDot, plot::RED)],
    );
    plot::panels_png(path, "", &[apex, errors], (1200, 1000))
        .map_err(|e| output::plot_error(path, e))
}
