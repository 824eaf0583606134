//! `hopper study tracking`: the experiment of the paper's Figs. 5–6.
//!
//! The reference is the analytic stance of an *equivalent* system with the Coulomb friction removed
//! (f1 = f2 = 0, viscous terms kept) under a constant 6 A step, from the touchdown after falling from
//! the given apex. The EFL (believing the true parameters) tracks it on the numeric plant (true
//! parameters, stick–slip friction), sampled every control period with zero-order hold. For
//! comparison, the FF strategy on the same plant holds the constant 6 A through stance.

use crate::output::{self, Csv};
use crate::plot::{self, Legend, Panel, Series, Style};
use crate::{Common, StudyError};
use control::efl::{Efl, EflState, LegReference};
use control::flight::touchdown_from_apex;
use control::stance::{StanceModel, StanceSolution};
use control::{HopperConfig, ModelParams};
use plant_sim::realism::{RealRobot, Realism};
use plant_sim::{Phase, PlantEvent, Terrain};
use serde_json::json;
use std::path::PathBuf;

/// What `tracking::run` takes (the messages name the `hopper study tracking` flags).
#[derive(Debug, Clone)]
pub struct TrackingOptions {
    /// Constant current of the friction-free reference, A.
    pub current_a: f64,
    /// Apex the hop starts from, above the ground, m.
    pub clearance_m: f64,
    /// Add the L⁗_ref feed-forward term to the EFL law.
    pub efl_jounce_ff: bool,
    /// Realism profile: a file like config/realism/robot.toml, or `robot` / `ideal` (the embedded
    /// copies); `None`: `robot` ([`plant_sim::realism::DEFAULT_PROFILE`]).
    pub realism: Option<PathBuf>,
    pub common: Common,
}

/// A stance longer than this (from the start apex) means something went wrong.
const MAX_RUN_S: f64 = 10.0;

/// One control sample during stance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Time since touchdown.
    pub t_s: f64,
    pub l_m: f64,
    pub l_ref_m: f64,
    pub u_a: f64,
}

/// A stance run on the plant, sampled at the controller's period.
#[derive(Debug, Clone, PartialEq)]
pub struct StanceRun {
    pub samples: Vec<Sample>,
    pub next_apex_m: f64,
}

impl StanceRun {
    pub fn mean_current_a(&self) -> f64 {
        let n = self.samples.len().max(1) as f64;
        self.samples.iter().map(|s| s.u_a).sum::<f64>() / n
    }

    pub fn max_current_a(&self) -> f64 {
        self.samples.iter().map(|s| s.u_a).fold(0.0, f64::max)
    }

    /// Root-mean-square of L − L_ref over the samples.
    pub fn rms_error_m(&self) -> f64 {
        let n = self.samples.len().max(1) as f64;
        (self
            .samples
            .iter()
            .map(|s| (s.l_m - s.l_ref_m).powi(2))
            .sum::<f64>()
            / n)
            .sqrt()
    }
}

/// The friction-free reference: the analytic stance without Coulomb terms at `u_a`.
pub fn reference(p: &ModelParams, apex_m: f64, u_a: f64) -> Result<StanceSolution, StudyError> {
    let smooth = ModelParams {
        f1_n: 0.0,
        f2_n: 0.0,
        ..*p
    };
    let model = StanceModel::new(&smooth).map_err(|e| StudyError::Input(format!("model: {e}")))?;
    let td = touchdown_from_apex(&smooth, apex_m, 0.0)
        .map_err(|e| StudyError::Input(format!("apex: {e}")))?;
    model
        .solve(&td, u_a)
        .map_err(|e| StudyError::Runtime(format!("reference stance: {e}")))
}

/// What commands the current during stance.
enum StanceLaw<'a> {
    Efl(&'a Efl),
    Constant(f64),
}

/// Falls from `apex_m` onto flat ground and runs one stance under `law`, to the next apex.
fn run_stance(
    cfg: &HopperConfig,
    apex_m: f64,
    reference: &StanceSolution,
    law: StanceLaw,
    realism: &Realism,
) -> Result<StanceRun, StudyError> {
    let plant_err = |e: plant_sim::PlantError| StudyError::Runtime(format!("plant: {e}"));
    let mut plant = RealRobot::new(cfg, realism, Terrain::flat(), apex_m).map_err(plant_err)?;
    let dt = cfg.sim.control_period_s;
    let (u_min, u_max) = (cfg.limits.u_min_a, cfg.limits.u_max_a);
    let mut touchdown_s: Option<f64> = None;
    let mut samples = Vec::new();
    while plant.state().t_s < MAX_RUN_S {
        let x = plant.state();
        let u = match touchdown_s {
            Some(t0) if x.phase == Phase::Stance => {
                let r = LegReference {
                    derivatives: reference.leg_derivatives_at(x.t_s - t0),
                };
                let u = match law {
                    StanceLaw::Efl(efl) => efl.command(&efl_state(&plant.measured()), &r),
                    StanceLaw::Constant(u) => u,
                };
                let u = if u.is_finite() {
                    u.clamp(u_min, u_max)
                } else {
                    u_min
                };
                samples.push(Sample {
                    t_s: x.t_s - t0,
                    l_m: x.l_m,
                    l_ref_m: r.derivatives[0],
                    u_a: u,
                });
                u
            }
            _ => 0.0,
        };
        let report = plant.advance(u, 0.0, dt);
        if let Some(e) = report.rejected {
            return Err(plant_err(e));
        }
        for ev in report.events() {
            match ev {
                PlantEvent::Touchdown { t_s, .. } => touchdown_s = Some(t_s),
                PlantEvent::Apex { height_m, .. } if touchdown_s.is_some() => {
                    return Ok(StanceRun {
                        samples,
                        next_apex_m: height_m,
                    });
                }
                _ => {}
            }
        }
    }
    Err(StudyError::Runtime(format!(
        "no apex after the stance within {MAX_RUN_S} s"
    )))
}

fn efl_state(x: &plant_sim::PlantState) -> EflState {
    EflState {
        la_m: x.la_m,
        l_m: x.l_m,
        dla_m_per_s: x.dla_m_per_s,
        dl_m_per_s: x.dl_m_per_s,
    }
}

/// The EFL run and the constant-current (FF) run on the same plant and reference, the plant with
/// `realism`'s effects around it (the EFL reads the measured state).
pub fn tracking(
    cfg: &HopperConfig,
    apex_m: f64,
    current_a: f64,
    jounce_ff: bool,
    realism: &Realism,
) -> Result<(StanceSolution, StanceRun, StanceRun), StudyError> {
    let reference = reference(&cfg.model, apex_m, current_a)?;
    let efl = Efl::new(&cfg.model, &cfg.efl, jounce_ff)
        .map_err(|e| StudyError::Input(format!("EFL: {e}")))?;
    let efl_run = run_stance(cfg, apex_m, &reference, StanceLaw::Efl(&efl), realism)?;
    let ff_run = run_stance(
        cfg,
        apex_m,
        &reference,
        StanceLaw::Constant(current_a),
        realism,
    )?;
    Ok((reference, efl_run, ff_run))
}

fn check_args(a: &TrackingOptions, cfg: &HopperConfig) -> Result<(), StudyError> {
    let (lo, hi) = (cfg.limits.u_min_a, cfg.limits.u_max_a);
    if !(a.current_a.is_finite() && a.current_a >= lo && a.current_a <= hi) {
        return Err(StudyError::Input(format!(
            "--current-a {}: must lie in the current limits [{lo}, {hi}] A",
            a.current_a
        )));
    }
    if !(a.clearance_m.is_finite() && a.clearance_m > 0.0 && a.clearance_m <= 2.0) {
        return Err(StudyError::Input(format!(
            "--clearance-m {}: must be in (0, 2] m",
            a.clearance_m
        )));
    }
    Ok(())
}

/// Runs the tracking experiment `args` asks for.
pub fn run(args: &TrackingOptions) -> Result<(), StudyError> {
    let cfg = crate::load_config(&args.common)?;
    check_args(args, &cfg)?;
    let dir = output::out_dir(args.common.out.as_deref(), "tracking")?;
    let apex_m = cfg.model.l0_m + args.clearance_m;
    let realism = crate::closed_loop::load_realism(args.realism.as_deref())?;
    let (reference, efl, ff) =
        tracking(&cfg, apex_m, args.current_a, args.efl_jounce_ff, &realism)?;

    let csv_path = dir.join("tracking.csv");
    let mut csv = Csv::new(&["t_s", "l_ref_m", "l_efl_m", "u_efl_a", "l_ff_m", "u_ff_a"]);
    for (i, s) in efl.samples.iter().enumerate() {
        let f = ff.samples.get(i);
        csv.row(&[
            s.t_s,
            s.l_ref_m,
            s.l_m,
            s.u_a,
            f.map_or(f64::NAN, |f| f.l_m),
            f.map_or(f64::NAN, |f| f.u_a),
        ]);
    }
    csv.write(&csv_path)?;
    let png_path = dir.join("tracking.png");
    draw(&png_path, &reference, &efl, &ff, args.current_a)?;
    output::report_files(&[csv_path, png_path]);

    let ref_apex = reference.next_apex_m(0.0);
    println!(
        "reference: friction-free stance at {} A, next apex {:.4} m",
        args.current_a, ref_apex
    );
    println!("controller  mean_current_a  max_current_a  rms_error_mm  next_apex_m");
    for (name, r) in [("EFL", &efl), ("FF", &ff)] {
        println!(
            "{name:<10}  {:14.3}  {:13.3}  {:12.3}  {:11.4}",
            r.mean_current_a(),
            r.max_current_a(),
            1e3 * r.rms_error_m(),
            r.next_apex_m
        );
    }
    if args.common.json {
        let mut summary = json!({
            "ff_current_a": args.current_a,
            "efl_mean_current_a": efl.mean_current_a(),
            "efl_max_current_a": efl.max_current_a(),
            "efl_rms_error_m": efl.rms_error_m(),
            "ff_rms_error_m": ff.rms_error_m(),
            "reference_next_apex_m": ref_apex,
            "efl_next_apex_m": efl.next_apex_m,
            "ff_next_apex_m": ff.next_apex_m,
        });
        output::note_realism(&mut summary, args.realism.as_deref(), None);
        output::print_json(&summary);
    }
    Ok(())
}

fn draw(
    path: &std::path::Path,
    reference: &StanceSolution,
    efl: &StanceRun,
    ff: &StanceRun,
    current_a: f64,
) -> Result<(), StudyError> {
    let ms = |t: f64| 1e3 * t;
    let t_end = reference.stance_time_s();
    let fine: Vec<(f64, f64)> = (0..=400)
        .map(|i| {
            let t = t_end * i as f64 / 400.0;
            (ms(t), 1e3 * reference.state_at(t).l_m)
        })
        .collect();
    let leg = |r: &StanceRun| r.samples.iter().map(|s| (ms(s.t_s), 1e3 * s.l_m)).collect();
    let err = |r: &StanceRun| {
        r.samples
            .iter()
            .map(|s| (ms(s.t_s), 1e3 * (s.l_m - s.l_ref_m)))
            .collect()
    };
    let cur = |r: &StanceRun| r.samples.iter().map(|s| (ms(s.t_s), s.u_a)).collect();
    let ff_name = format!("FF {current_a} A");
    let legs = Panel::new(
        "Leg length in stance: EFL tracking a reference made without Coulomb friction",
        "time since touchdown (ms)",
        "L (mm)",
        vec![
            Series::new("L_ref (friction-free model)", fine, Style::Line, plot::CYAN),
            Series::new("L with EFL", leg(efl), Style::Dashed, plot::RED),
            Series::new(
                &format!("L with {ff_name}"),
                leg(ff),
                Style::Dashed,
                plot::GREEN,
            ),
        ],
    )
    .legend_at(Legend::LowerLeft);
    let errors = Panel::new(
        "Tracking error",
        "time since touchdown (ms)",
        "L − L_ref (mm)",
        vec![
            Series::new("EFL", err(efl), Style::Line, plot::RED),
            Series::new(&ff_name, err(ff), Style::Line, plot::GREEN),
        ],
    )
    .legend_at(Legend::UpperLeft);
    let mean = efl.mean_current_a();
    let span = efl.samples.last().map_or(1.0, |s| ms(s.t_s));
    // Dots every ~10 ms: the mean lies within a few hundredths of an ampere of FF's constant
    // current, so a second plain or dashed line there could not be told from it.
    let mean_line: Vec<(f64, f64)> = (0..=15)
        .map(|i| (span * f64::from(i) / 15.0, mean))
        .collect();
    let currents = Panel::new(
        &format!("Current: EFL mean {mean:.2} A against FF's constant {current_a} A"),
        "time since touchdown (ms)",
        "u (A)",
        vec![
            Series::new(&ff_name, cur(ff), Style::Line, plot::GREEN),
            Series::new("EFL", cur(efl), Style::Line, plot::RED),
            Series::new(
                &format!("EFL mean {mean:.2} A"),
                mean_line,
                Style::LineDot,
                plot::PURPLE,
            ),
        ],
    );
    plot::panels_png(path, "", &[legs, errors, currents], (1200, 1300))
        .map_err(|e| output::plot_error(path, e))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report
mod tests {
    use super::*;

    /// With the jounce feed-forward the EFL follows the friction-free reference more closely than
    /// the constant current that made it, and lands nearer the reference's apex.
    #[test]
    fn efl_with_jounce_ff_tracks_better_than_the_constant_current() {
        let cfg = HopperConfig::HOPPER_C;
        let apex = cfg.model.l0_m + 0.1;
        let (reference, efl, ff) = tracking(&cfg, apex, 6.0, true, &Realism::IDEAL).unwrap();
        assert!(efl.samples.len() > 50);
        assert!(ff.samples.iter().all(|s| s.u_a == 6.0));
        assert!(
            efl.rms_error_m() < ff.rms_error_m(),
            "{} {}",
            efl.rms_error_m(),
            ff.rms_error_m()
        );
        let target = reference.next_apex_m(0.0);
        assert!((efl.next_apex_m - target).abs() < (ff.next_apex_m - target).abs());
    }
}
