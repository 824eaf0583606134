//! `hopper log plot FILE --out fig.png`: a recording drawn like the paper's Figs. 5–7 — the
//! apexes achieved against their targets per hop, the leg length L against the plan's L_ref in
//! each stance, the carriage La against its reference, and the current (u, and its FF part).
//! L_ref is the plan's table at hopperd's time since touchdown (`control::plan_table::sample_at`),
//! drawn only where hopperd followed the plan.

use crate::cli_error::CliError;
use crate::diag::recording;
use crate::diag::timeline::Timeline;
use ipc_types::state_flags;
use std::path::Path;
use studies::plot::{self, Legend, Panel, Series, Style};

pub fn run(file: &Path, out: &Path) -> Result<(), CliError> {
    let rec = recording::read(file).map_err(CliError::Input)?;
    let t = Timeline::from_recording(&rec)
        .map_err(|e| CliError::Runtime(format!("{}: {e}", file.display())))?;
    if t.states.is_empty() {
        return Err(CliError::Runtime(format!(
            "{}: no state sample recorded: nothing to plot",
            file.display()
        )));
    }
    let panels = panels(&t);
    plot::panels_png(
        out,
        &format!("hopper recording {}", file.display()),
        &panels,
        (1400, 1600),
    )
    .map_err(|e| CliError::Runtime(e.to_string()))?;
    println!("wrote {}", out.display());
    Ok(())
}

/// (t, reference L, reference La) of one sample.
type RefPoint = (f64, f64, f64);

/// The reference at each stance sample that ran on a plan, one run per stance.
fn references(t: &Timeline, t0: f64) -> Vec<Vec<RefPoint>> {
    let mut runs: Vec<(u64, Vec<RefPoint>)> = Vec::new();
    for s in &t.states {
        if s.flags & state_flags::PLAN_ACTIVE == 0 {
            continue;
        }
        let Some((plan, from)) = t.plan_in_force(s) else {
            continue;
        };
        let since_s = s.cycle.saturating_sub(from) as f64 * plan.dt_s;
        let r = control::plan_table::sample_at(plan, since_s);
        let point = (s.t_s - t0, r.l_m, r.la_m);
        match runs.last_mut() {
            Some((id, run)) if *id == s.stance_id => run.push(point),
            _ => runs.push((s.stance_id, vec![point])),
        }
    }
    runs.into_iter().map(|(_, r)| r).collect()
}

/// One series per stance (so no line joins two stances); only the first is labelled.
fn per_stance(
    label: &str,
    runs: &[Vec<(f64, f64)>],
    color: plotters::style::RGBColor,
) -> Vec<Series> {
    runs.iter()
        .enumerate()
        .map(|(i, pts)| {
            let l = if i == 0 { label } else { "" };
            Series::new(l, pts.clone(), Style::Dashed, color)
        })
        .collect()
}

fn panels(t: &Timeline) -> Vec<Panel> {
    let t0 = t.states.first().map_or(0.0, |s| s.t_s);
    let series = |f: fn(&ipc_types::StateSample) -> f64| -> Vec<(f64, f64)> {
        t.states.iter().map(|s| (s.t_s - t0, f(s))).collect()
    };
    let apexes = t.apexes();
    let achieved: Vec<(f64, f64)> = apexes.iter().map(|a| (a.0 as f64, a.2)).collect();
    let desired: Vec<(f64, f64)> = apexes.iter().map(|a| (a.0 as f64, a.3)).collect();
    let refs = references(t, t0);
    // The measured coordinate and, one series per stance, the plan's reference for it.
    let with_plan = |name: &str, measured, planned: fn(&RefPoint) -> f64| {
        let runs: Vec<Vec<(f64, f64)>> = refs
            .iter()
            .map(|r| r.iter().map(|p| (p.0, planned(p))).collect())
            .collect();
        let mut s = vec![Series::new(
            &format!("{name} measured"),
            measured,
            Style::Line,
            plot::BLUE,
        )];
        s.extend(per_stance(&format!("{name}_ref (plan)"), &runs, plot::RED));
        s
    };
    let l_series = with_plan("L", series(|s| s.l_m), |p| p.1);
    let la_series = with_plan("La", series(|s| s.la_m), |p| p.2);
    vec![
        Panel::new(
            "Apex height per hop",
            "hop (stance id)",
            "apex y (m)",
            vec![
                Series::new("desired (plan h_des)", desired, Style::LineDot, plot::GREY),
                Series::new("achieved (apex event)", achieved, Style::Cross, plot::RED),
            ],
        )
        .legend_at(Legend::LowerRight),
        Panel::new("Leg length", "t (s)", "L (m)", l_series).legend_at(Legend::LowerRight),
        Panel::new("Carriage position", "t (s)", "La (m)", la_series),
        Panel::new(
            "Current",
            "t (s)",
            "u (A)",
            vec![
                Series::new("u commanded", series(|s| s.u_a), Style::Line, plot::BLUE),
                Series::new("u_ff", series(|s| s.u_ff_a), Style::Dashed, plot::ORANGE),
                Series::new("u_efl", series(|s| s.u_efl_a), Style::Line, plot::GREEN),
            ],
        ),
    ]
}
