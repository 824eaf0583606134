//! `hopper study reach`: the reachability map of the paper's Fig. 3, from the analytic stance model.
//!
//! The model (the two bounds, u = 0 and the full-travel current u_top, and the dip of the
//! non-monotone apex map between them) is `control::reach`'s, which hopperd also uses to bound
//! `SetApex`; this module draws it, writes its CSV and prints its table.

use crate::output::{self, Csv};
use crate::plot::{self, Legend, Panel, Series, Style};
use crate::{Common, StudyError};
use control::ModelParams;
pub use control::reach::{ReachModel, ReachPoint};
use serde_json::json;

/// What `reach::run` takes (the messages name the `hopper study reach` flags they come from).
#[derive(Debug, Clone)]
pub struct ReachOptions {
    /// Lowest current apex above the ground, m.
    pub min_clearance_m: f64,
    /// Highest current apex above the ground, m.
    pub max_clearance_m: f64,
    /// Number of current apexes.
    pub points: usize,
    pub common: Common,
}

/// The map over `points` apex clearances evenly spaced in [min, max] above ground 0
/// (control::reach's, its errors as a study's).
pub fn reach_map(
    params: &ModelParams,
    u_max_a: f64,
    clearances_m: &[f64],
) -> Result<Vec<ReachPoint>, StudyError> {
    control::reach::reach_map(params, u_max_a, clearances_m)
        .map_err(|e| StudyError::Runtime(e.to_string()))
}

fn check_args(a: &ReachOptions) -> Result<(), StudyError> {
    let ok = a.min_clearance_m.is_finite()
        && a.max_clearance_m.is_finite()
        && a.min_clearance_m > 0.0
        && a.max_clearance_m > a.min_clearance_m;
    if !ok {
        return Err(StudyError::Input(format!(
            "--min-clearance-m {} / --max-clearance-m {}: need 0 < min < max",
            a.min_clearance_m, a.max_clearance_m
        )));
    }
    if !(2..=10_000).contains(&a.points) {
        return Err(StudyError::Input(format!(
            "--points {}: need 2..=10000",
            a.points
        )));
    }
    Ok(())
}

/// The highest apex clearance of the map the hopper can hold hop after hop: the last one whose
/// upper bound is still at or above itself (the map crosses the diagonal there). If that is the
/// map's last point the true limit lies beyond the range (`sustainable_at_max_clearance`).
pub fn max_sustainable_clearance_m(params: &ModelParams, map: &[ReachPoint]) -> Option<f64> {
    map.iter()
        .filter(|p| p.next_top_m >= p.apex_m)
        .map(|p| p.apex_m - params.l0_m)
        .fold(None, |acc: Option<f64>, c| {
            Some(acc.map_or(c, |a| a.max(c)))
        })
}

/// Draws the map `args` asks for.
pub fn run(args: &ReachOptions) -> Result<(), StudyError> {
    check_args(args)?;
    let cfg = crate::load_config(&args.common)?;
    let dir = output::out_dir(args.common.out.as_deref(), "reach")?;
    let n = args.points;
    let span = args.max_clearance_m - args.min_clearance_m;
    let clearances: Vec<f64> = (0..n)
        .map(|i| args.min_clearance_m + span * i as f64 / (n - 1) as f64)
        .collect();
    let map = reach_map(&cfg.model, cfg.limits.u_max_a, &clearances)?;
    let l0 = cfg.model.l0_m;

    let csv_path = dir.join("reach.csv");
    let mut csv = Csv::new(&[
        "apex_m",
        "clearance_m",
        "next_clearance_u0_m",
        "u_top_a",
        "next_clearance_top_m",
        "next_clearance_min_m",
    ]);
    for p in &map {
        csv.row(&[
            p.apex_m,
            p.apex_m - l0,
            p.next_u0_m - l0,
            p.u_top_a,
            p.next_top_m - l0,
            p.next_min_m - l0,
        ]);
    }
    csv.write(&csv_path)?;
    let png_path = dir.join("reach.png");
    draw(&png_path, &map, l0)?;
    print_table(&map, l0);
    output::report_files(&[csv_path, png_path]);

    if args.common.json {
        let (u_lo, u_hi) = map.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), p| {
            (lo.min(p.u_top_a), hi.max(p.u_top_a))
        });
        output::print_json(&json!({
            "points": map.len(),
            "clearance_min_m": args.min_clearance_m,
            "clearance_max_m": args.max_clearance_m,
            "max_sustainable_clearance_m": max_sustainable_clearance_m(&cfg.model, &map),
            "sustainable_at_max_clearance": map.last().is_some_and(|p| p.next_top_m >= p.apex_m),
            "u_top_min_a": u_lo,
            "u_top_max_a": u_hi,
        }));
    }
    Ok(())
}

fn print_table(map: &[ReachPoint], l0: f64) {
    println!("clearance_m  next_u0_m  next_min_m  next_top_m  u_top_a");
    let step = (map.len() / 15).max(1);
    for p in map.iter().step_by(step) {
        println!(
            "{:11.4}  {:9.4}  {:10.4}  {:10.4}  {:7.3}",
            p.apex_m - l0,
            p.next_u0_m - l0,
            p.next_min_m - l0,
            p.next_top_m - l0,
            p.u_top_a
        );
    }
}

fn draw(path: &std::path::Path, map: &[ReachPoint], l0: f64) -> Result<(), StudyError> {
    let cm = |v: f64| 100.0 * (v - l0);
    let line = |f: &dyn Fn(&ReachPoint) -> f64| map.iter().map(|p| (cm(p.apex_m), f(p))).collect();
    let lo = map.first().map_or(0.0, |p| cm(p.apex_m));
    let hi = map.last().map_or(1.0, |p| cm(p.apex_m));
    let u_top = "u = u_top (carriage just reaches its travel stop)";
    let reach = Panel::new(
        "Reachable next apex (analytic model, flat ground)",
        "current apex above ground (cm)",
        "next apex above ground (cm)",
        vec![
            Series::new(u_top, line(&|p| cm(p.next_top_m)), Style::Line, plot::RED),
            Series::new(
                "u = 0 (no actuation)",
                line(&|p| cm(p.next_u0_m)),
                Style::Line,
                plot::BLUE,
            ),
            Series::new(
                "lowest over u in [0, u_top]",
                line(&|p| cm(p.next_min_m)),
                Style::Dashed,
                plot::CYAN,
            ),
            Series::new(
                "next = current",
                vec![(lo, lo), (hi, hi)],
                Style::Dashed,
                plot::GREY,
            ),
        ],
    )
    .legend_at(Legend::UpperLeft);
    let current = Panel::new(
        "Full-travel current u_top",
        "current apex above ground (cm)",
        "u_top (A)",
        vec![Series::new(
            "u_top",
            line(&|p| p.u_top_a),
            Style::LineDot,
            plot::PURPLE,
        )],
    )
    .legend_at(Legend::LowerRight);
    plot::panels_png(path, "", &[reach, current], (1200, 1100))
        .map_err(|e| output::plot_error(path, e))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report
mod tests {
    use super::*;

    const P: ModelParams = ModelParams::HOPPER_C;

    #[test]
    fn u_top_just_reaches_the_travel_stop() {
        let m = ReachModel::new(&P, 20.0).unwrap();
        let apex = P.l0_m + 0.1;
        let u = m.full_travel_current(apex, 0.0).unwrap();
        if u < 20.0 {
            let below = m.hop(apex, 0.0, u - 1e-6).unwrap().1;
            let above = m.hop(apex, 0.0, u + 1e-6).unwrap().1;
            assert!(
                below < P.la_max_m && above >= P.la_max_m - 1e-12,
                "{below} {above}"
            );
        } else {
            assert!(m.hop(apex, 0.0, 20.0).unwrap().1 < P.la_max_m);
        }
    }

    #[test]
    fn bounds_are_ordered_and_u0_loses_energy() {
        let map = reach_map(&P, 20.0, &[0.02, 0.1, 0.25]).unwrap();
        for p in &map {
            assert!(p.next_min_m <= p.next_u0_m + 1e-12);
            assert!(
                p.next_u0_m < p.apex_m,
                "no actuation must lose height: {p:?}"
            );
            assert!(p.next_top_m > p.next_u0_m, "{p:?}");
        }
    }

    #[test]
    fn analytic_map_agrees_with_the_numeric_plant() {
        let m = ReachModel::new(&P, 20.0).unwrap();
        for (clearance, u) in [(0.03, 0.0), (0.12, 4.0), (0.2, 9.0)] {
            let apex = P.l0_m + clearance;
            let (analytic, _) = m.hop(apex, 0.0, u).unwrap();
            let numeric = plant_sim::hop(&P, apex, 0.0, u).unwrap().next_apex_m;
            assert!(
                (analytic - numeric).abs() < 1e-5,
                "clearance {clearance} u {u}: analytic {analytic} numeric {numeric}"
            );
        }
    }

    /// The base schedule must be trackable: each target lies inside the reachable band from the
    /// previous target (u = 0 curve .. full-travel curve) for the lowest, nominal and highest ground.
    #[test]
    fn base_schedule_targets_are_reachable_from_the_previous_apex() {
        use crate::schedule::{BUILT_IN, Schedule};
        let cfg = control::HopperConfig::HOPPER_C;
        let a = cfg.sim.terrain_amplitude_m;
        let s = Schedule::parse(BUILT_IN, "built-in", P.l0_m, a).unwrap();
        let m = ReachModel::new(&P, cfg.limits.u_max_a).unwrap();
        let margin_m = 0.004;
        let mut prev = s.initial_apex_m;
        for (i, &h) in s.apex_m.iter().enumerate() {
            for g in [-a, 0.0, a] {
                let low = m.hop(prev, g, 0.0).unwrap().0;
                let top = m
                    .hop(prev, g, m.full_travel_current(prev, g).unwrap())
                    .unwrap()
                    .0;
                assert!(
                    low + margin_m <= h && h <= top - margin_m,
                    "hop {i}: {prev} -> {h} on ground {g}: reachable [{low}, {top}]"
                );
            }
            prev = h;
        }
        let clearance = |h: &f64| h - P.l0_m;
        let lo = s.apex_m.iter().map(clearance).fold(f64::INFINITY, f64::min);
        let hi = s.apex_m.iter().map(clearance).fold(0.0, f64::max);
        assert!(
            lo < 0.05 && hi > 0.24,
            "schedule spans only [{lo}, {hi}] m of clearance"
        );
    }
}
