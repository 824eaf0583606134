//! `hopper study 2d`: the planar hopper of Section V hopping forward over the base apex schedule
//! on the seeded rough terrain of `study apex`: leg angle placed in flight by eq. (17) with PFL,
//! the 1D FF+EFL in stance, the FF target naive (Fig. 13) or corrected by Ẽ_θ (eqs. 18–21,
//! Fig. 14). The 1D FF+EFL on the same schedule and terrain runs alongside as the yardstick.

use crate::StudyError;
use crate::closed_loop::{self, LoopSetup};
use crate::output::{self, Csv};
use crate::plot::{self, Legend, Panel, Series, Style};
use crate::progress::Progress;
use crate::schedule::Schedule;
use control::HopperConfig;
use control::controller::ControllerKind;
use control::planar::controller::{EnergyTarget, PlanarController};
use plant_sim::Terrain;
use plant_sim::closed_loop::{
    HopRecord, LoopSettings, PlanarHop, Replan, RunResult, Sample, run_apex_schedule_traced,
};
use plant_sim::realism::Realism;
use serde_json::json;
use std::path::PathBuf;

/// What `twod::run` takes.
#[derive(Debug, Clone)]
pub struct TwoDOptions {
    /// The FF target: naive (Fig. 13), the paper's take-off estimates, or corrected (Fig. 14).
    pub target: EnergyTarget,
    /// Planar config (TOML like config/hopper-2d.toml); `None`: the built-in values of that file.
    pub config: Option<PathBuf>,
    /// Apex schedule (TOML); `None`: the built-in copy of config/study-apex.toml.
    pub schedule: Option<PathBuf>,
    /// Terrain seed; `None`: the config's sim.seed.
    pub seed: Option<u64>,
    /// Print a JSON summary as the last line of stdout.
    pub json: bool,
    /// Output directory for CSV and PNG files; `None`: out/study-2d/.
    pub out: Option<PathBuf>,
    /// Realism profile: a file like config/realism/robot.toml, or `robot` / `ideal` (the embedded
    /// copies); `None`: `robot`. The leg angle and the boom are read through their
    /// encoders' counts and PLLs too.
    pub realism: Option<PathBuf>,
}

/// A 2D run and its trace (every control sample, thinned for plotting).
pub struct TwoDResult {
    pub target: EnergyTarget,
    pub run: RunResult,
    /// (t, u, τ, θ) every `TRACE_EVERY` samples.
    pub trace: Vec<[f64; 4]>,
    /// AE of the 1D FF+EFL on the same schedule and terrain.
    pub ae_1d_pct: f64,
}

const TRACE_EVERY: usize = 2;

/// The config: a file (a `config/hopper-2d.toml`-like file) or the built-in values.
pub fn load_config(path: Option<&std::path::Path>) -> Result<HopperConfig, StudyError> {
    let Some(path) = path else {
        return Ok(HopperConfig::HOPPER_2D);
    };
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path)
        .map_err(|e| StudyError::Input(format!("cannot read config file {name}: {e}")))?;
    let cfg = control::config::parse_config(&text, &name)
        .map_err(|e| StudyError::Input(e.to_string()))?;
    control::config::require_planar(&cfg, &name).map_err(|e| StudyError::Input(e.to_string()))?;
    Ok(cfg)
}

/// Runs the 2D study and the 1D yardstick (no files written), both on the robot `realism`
/// describes (its floor too).
pub fn simulate(
    cfg: &HopperConfig,
    schedule: &Schedule,
    seed: u64,
    target: EnergyTarget,
    realism: &Realism,
    progress: Option<&Progress>,
) -> Result<TwoDResult, StudyError> {
    let (Some(parts), Some(params)) = (cfg.planar, cfg.planar_params()) else {
        return Err(StudyError::Input(
            "the 2D study needs a planar config".into(),
        ));
    };
    let controller = PlanarController::new(&params, cfg.limits, &cfg.efl, parts.flight, target)
        .map_err(|e| StudyError::Input(format!("controller: {e}")))?;
    let terrain = Terrain::new(seed, cfg.sim.terrain_amplitude_m)
        .map_err(|e| StudyError::Input(format!("terrain: {e}")))?;
    let settings = LoopSettings {
        control_period_s: cfg.sim.control_period_s,
        start_apex_m: schedule.initial_apex_m,
        terrain,
        realism: *realism,
        detection: closed_loop::detection(realism),
        observer: None,
        replan: Replan::Off,
        sink_weight: None,
        apex_trim: None,
    };
    let mut trace = Vec::new();
    let mut n = 0usize;
    let mut hop = 0usize;
    let mut record = |s: &Sample| {
        if n.is_multiple_of(TRACE_EVERY) {
            trace.push([s.state.t_s, s.command.u_a, s.tau_n_m, s.state.theta_rad]);
        }
        n += 1;
        if s.hop > hop {
            hop = s.hop;
            if let Some(p) = progress {
                p.tick();
            }
        }
    };
    let run = run_apex_schedule_traced(cfg, &controller, &schedule.apex_m, &settings, &mut record)
        .map_err(|e| StudyError::Runtime(e.to_string()))?;
    if let Some(p) = progress {
        p.tick();
    }
    let one_d = HopperConfig {
        planar: None,
        ..*cfg
    };
    let setup = LoopSetup {
        realism: *realism,
        ..LoopSetup::exact(one_d, ControllerKind::FfEfl, seed)
    };
    let ae_1d_pct = closed_loop::run(&setup, schedule)?.ae_pct();
    Ok(TwoDResult {
        target,
        run,
        trace,
        ae_1d_pct,
    })
}

/// Runs the 2D study `args` asks for.
pub fn run(args: &TwoDOptions) -> Result<(), StudyError> {
    let cfg = load_config(args.config.as_deref())?;
    let schedule = Schedule::load(
        args.schedule.as_deref(),
        cfg.model.l0_m,
        cfg.sim.terrain_amplitude_m,
    )?;
    let target = args.target;
    let dir = output::out_dir(args.out.as_deref(), "2d")?;
    let progress = Progress::new("2d hops", schedule.apex_m.len());
    let seed = args.seed.unwrap_or(cfg.sim.seed);
    let realism = closed_loop::load_realism(args.realism.as_deref())?;
    let r = simulate(&cfg, &schedule, seed, target, &realism, Some(&progress))?;
    if let Some(hop) = r.run.stalled_at {
        eprintln!(
            "warning: the hopper stopped hopping (or fell) at hop {hop}: the hops from there count as ground + L0"
        );
    }
    let name = target.name();
    let csv_path = dir.join(format!("2d-{name}.csv"));
    hops_csv(&r.run, cfg.model.l0_m).write(&csv_path)?;
    let trace_path = dir.join(format!("2d-{name}-trace.csv"));
    trace_csv(&r).write(&trace_path)?;
    let png_path = dir.join(format!("2d-{name}.png"));
    draw(&png_path, &r, cfg.model.l0_m)?;
    print_table(&r);
    output::report_files(&[csv_path, trace_path, png_path]);
    if args.json {
        let mut summary = json!({
            "mode": name,
            "hops": r.run.hops.len(),
            "ae_pct": r.run.ae_pct(),
            "mean_current_a": r.run.mean_current_a(),
            "mean_forward_speed_m_s": r.run.mean_forward_speed_m_per_s(),
            "mean_error_pct": r.run.mean_error_pct(),
            "ae_1d_ffefl_pct": r.ae_1d_pct,
        });
        output::note_realism(
            &mut summary,
            args.realism.as_deref(),
            Some(r.run.fallbacks()),
        );
        output::print_json(&summary);
    }
    Ok(())
}

/// The planar part of a hop of the 2D run.
fn planar(h: &HopRecord) -> PlanarHop {
    h.planar.unwrap_or_default()
}

fn hops_csv(r: &RunResult, l0_m: f64) -> Csv {
    let extra = [
        "planned_target_m",
        "u_ff_a",
        "mean_current_a",
        "touchdown_theta_rad",
        "takeoff_theta_rad",
        "touchdown_dtheta_rad_per_s",
        "mean_forward_speed_m_per_s",
    ];
    output::hops_csv(&r.hops, extra, |h| {
        debug_assert!(h.clearance_m > 0.0 || l0_m > 0.0);
        let p = planar(h);
        [
            p.planned_target_m,
            h.u_ff_a,
            h.mean_current_a,
            p.touchdown_theta_rad,
            p.takeoff_theta_rad,
            p.touchdown_dtheta_rad_per_s,
            p.mean_forward_speed_m_per_s,
        ]
    })
}

fn trace_csv(r: &TwoDResult) -> Csv {
    let mut csv = Csv::new(&["t_s", "u_a", "tau_n_m", "theta_rad"]);
    for s in &r.trace {
        csv.row(s);
    }
    csv
}

fn print_table(r: &TwoDResult) {
    println!(
        " hop  ground_mm  desired_m  achieved_m  err/clear_%  target_m  td_deg  to_deg  speed_m_s  mean_u_a"
    );
    for (i, h) in r.run.hops.iter().enumerate() {
        let p = planar(h);
        println!(
            "{i:4}  {:9.2}  {:9.4}  {:10.4}  {:11.2}  {:8.4}  {:6.2}  {:6.2}  {:9.3}  {:8.3}",
            1e3 * h.ground_m,
            h.desired_apex_m,
            h.achieved_apex_m,
            100.0 * h.relative_error(),
            p.planned_target_m,
            p.touchdown_theta_rad.to_degrees(),
            p.takeoff_theta_rad.to_degrees(),
            p.mean_forward_speed_m_per_s,
            h.mean_current_a,
        );
    }
    println!(
        "2d {}: {} hops, AE {:.3} % (1D FF+EFL on the same schedule and terrain: {:.3} %), mean error {:+.3} %, mean current {:.3} A, mean forward speed {:.3} m/s",
        r.target.name(),
        r.run.hops.len(),
        r.run.ae_pct(),
        r.ae_1d_pct,
        r.run.mean_error_pct(),
        r.run.mean_current_a(),
        r.run.mean_forward_speed_m_per_s(),
    );
}

fn draw(path: &std::path::Path, r: &TwoDResult, l0_m: f64) -> Result<(), StudyError> {
    let hops = &r.run.hops;
    let per_hop = |f: &dyn Fn(&HopRecord) -> f64| plot::per_hop(hops, f);
    let ground = plot::terrain_steps(hops.iter().map(|h| h.ground_m), l0_m);
    let label = match r.target {
        EnergyTarget::Naive => "2D, naive FF+EFL (Fig. 13)",
        EnergyTarget::Paper => "2D, FF+EFL with the paper's Ẽθ (19)–(20)",
        EnergyTarget::Corrected => "2D, FF+EFL corrected by Ẽθ (Fig. 14)",
    };
    let apex = Panel::new(
        &format!(
            "{label}: AE {} % (1D FF+EFL {} %), mean error {:+.2} %",
            // tick_label, not {:.2}: the 1D AE is ~6e-6 % and printed as 0.00 % otherwise.
            plot::tick_label(r.run.ae_pct()),
            plot::tick_label(r.ae_1d_pct),
            r.run.mean_error_pct()
        ),
        "hop",
        "hip height (m)",
        vec![
            Series::new(
                "desired apex",
                per_hop(&|h| h.desired_apex_m),
                Style::LineDot,
                plot::CYAN,
            ),
            Series::new(
                "achieved apex",
                per_hop(&|h| h.achieved_apex_m),
                Style::Cross,
                plot::RED,
            ),
            Series::new("terrain + L0", ground, Style::Line, plot::GREEN),
        ],
    )
    .legend_at(Legend::UpperRight);
    let errors = Panel::new(
        "Apex error relative to the clearance",
        "hop",
        "(achieved − desired) / clearance (%)",
        vec![Series::new(
            "error",
            per_hop(&|h| 100.0 * h.relative_error()),
            Style::LineDot,
            plot::RED,
        )],
    );
    let angles = Panel::new(
        "Leg angle at touchdown and take-off",
        "hop",
        "θ (deg)",
        vec![
            Series::new(
                "touchdown θ",
                per_hop(&|h| planar(h).touchdown_theta_rad.to_degrees()),
                Style::LineDot,
                plot::BLUE,
            ),
            Series::new(
                "take-off θ",
                per_hop(&|h| planar(h).takeoff_theta_rad.to_degrees()),
                Style::LineDot,
                plot::ORANGE,
            ),
            Series::new(
                "−(take-off θ)",
                per_hop(&|h| -planar(h).takeoff_theta_rad.to_degrees()),
                Style::Dashed,
                plot::GREY,
            ),
        ],
    )
    .legend_at(Legend::LowerRight);
    let current = Panel::new(
        &format!(
            "Series-elastic actuator current (mean over stance {:.2} A)",
            r.run.mean_current_a()
        ),
        "t (s)",
        "u (A)",
        vec![Series::new(
            "u",
            staircase(&r.trace),
            Style::Line,
            plot::PURPLE,
        )],
    );
    plot::panels_png(path, "", &[apex, errors, angles, current], (1400, 1600))
        .map_err(|e| output::plot_error(path, e))
}

/// The held current as a staircase (zero-order hold): exact vertical steps draw cleanly, where a
/// line through the samples would draw near-vertical slivers.
fn staircase(trace: &[[f64; 4]]) -> Vec<(f64, f64)> {
    let mut pts = Vec::with_capacity(2 * trace.len());
    for (i, s) in trace.iter().enumerate() {
        if i > 0 {
            pts.push((s[0], trace[i - 1][1]));
        }
        pts.push((s[0], s[1]));
    }
    pts
}
