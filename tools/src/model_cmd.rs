//! `hopper model`: one stance of the model, solved analytically (`control::stance`, the planner's
//! solver) or numerically (`plant-sim`, the plant), as a readable summary, a JSON line, or a CSV
//! trajectory.

use crate::CliError;
use crate::config_load;
use clap::{Args, Subcommand, ValueEnum};
use control::HopperConfig;
use control::stance::{StanceModel, StanceSolution, StanceState};
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};

#[derive(Args)]
pub struct ModelArgs {
    #[command(subcommand)]
    command: ModelCommand,
}

#[derive(Subcommand)]
enum ModelCommand {
    /// Solve one stance: fall from an apex, hold a constant current through stance, fly to the next apex.
    Stance(StanceArgs),
    /// Write one stance trajectory (t, La, L, dLa, dL, mode) to a CSV file.
    Trajectory(TrajectoryArgs),
    /// Print the identified actuator parameters saved in the state directory (identified.toml:
    /// γ, b1, f1, their deviations) and their age.
    ShowIdentified(ShowIdentifiedArgs),
}

#[derive(Args)]
pub struct ShowIdentifiedArgs {
    #[command(flatten)]
    pub state: StateDirArg,
    /// Model config whose k the spring rate's bounds are taken around (±20 %); default: the
    /// embedded config/hopper-c.toml.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Print one JSON line instead.
    #[arg(long)]
    json: bool,
}

/// `--state-dir DIR`: where the identified parameters are kept.
#[derive(Args, Clone)]
pub struct StateDirArg {
    /// Directory of identified.toml [default: $STATE_DIRECTORY (systemd's StateDirectory=),
    /// else /var/lib/hopper].
    #[arg(long = "state-dir", value_name = "DIR")]
    pub dir: Option<PathBuf>,
}

impl StateDirArg {
    /// The directory: the option, systemd's `$STATE_DIRECTORY`, or /var/lib/hopper.
    pub fn resolve(&self) -> PathBuf {
        self.dir.clone().unwrap_or_else(|| {
            std::env::var_os("STATE_DIRECTORY")
                .map(PathBuf::from)
                .unwrap_or_else(|| PathBuf::from("/var/lib/hopper"))
        })
    }

    /// The identified-parameters file in it.
    pub fn file(&self) -> PathBuf {
        self.resolve().join(control::identified::FILE_NAME)
    }
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Solver {
    /// The closed-form piecewise solution of control::stance (what the planner uses).
    Analytic,
    /// The plant simulator's numerical hybrid integration (plant-sim).
    Numeric,
}

impl Solver {
    fn name(self) -> &'static str {
        match self {
            Solver::Analytic => "analytic",
            Solver::Numeric => "numeric",
        }
    }
}

/// What defines one hop: where it falls from, onto what, with which current, by which solver.
#[derive(Args)]
struct HopArgs {
    /// Apex height before the stance: hip height in the world frame, metres.
    #[arg(
        long = "apex",
        visible_alias = "apex-m",
        value_name = "M",
        default_value_t = 0.65,
        allow_negative_numbers = true
    )]
    apex_m: f64,
    /// Constant actuator current held through stance, amperes (within the config's [u_min_a, u_max_a]).
    #[arg(
        long = "current",
        visible_alias = "current-a",
        value_name = "A",
        default_value_t = 6.0,
        allow_negative_numbers = true
    )]
    current_a: f64,
    /// Ground height under the stance, world frame, metres.
    #[arg(
        long = "ground",
        visible_alias = "ground-m",
        value_name = "M",
        default_value_t = 0.0,
        allow_negative_numbers = true
    )]
    ground_m: f64,
    /// Which solver computes the stance.
    #[arg(long, value_enum, default_value_t = Solver::Analytic)]
    solver: Solver,
    /// Config file (TOML, SI units); default: the embedded config/hopper-c.toml.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
}

#[derive(Args)]
struct StanceArgs {
    #[command(flatten)]
    hop: HopArgs,
    /// Also print the result as one JSON object on the last line.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct TrajectoryArgs {
    #[command(flatten)]
    hop: HopArgs,
    /// CSV file to write: t_s,la_m,l_m,dla_m_per_s,dl_m_per_s,mode.
    #[arg(long, value_name = "FILE")]
    csv: PathBuf,
    /// Sample period of the trajectory, seconds (the lift-off instant is always the last row).
    #[arg(
        long = "dt-s",
        value_name = "S",
        default_value_t = 0.0005,
        allow_negative_numbers = true
    )]
    dt_s: f64,
}

/// Finest CSV sample period: finer would only make huge files (a stance lasts ~0.3 s).
const MIN_DT_S: f64 = 1e-6;

pub fn run(args: ModelArgs) -> Result<(), CliError> {
    match args.command {
        ModelCommand::Stance(a) => run_stance(&a),
        ModelCommand::Trajectory(a) => run_trajectory(&a),
        ModelCommand::ShowIdentified(a) => show_identified(&a),
    }
}

fn now_unix_s() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

fn show_identified(a: &ShowIdentifiedArgs) -> Result<(), CliError> {
    use control::identified::Identified;
    let path = a.state.file();
    let name = path.display().to_string();
    let text = std::fs::read_to_string(&path).map_err(|e| {
        CliError::Input(format!(
            "no identified parameters at {name}: {e} (the config's values are the belief)"
        ))
    })?;
    let cfg = config_load::load(a.config.as_deref())?;
    let bounds = control::identify::EstimatorParams::DEFAULT.bounds_for(&cfg.model);
    let id = Identified::parse(&text, &name, &bounds)
        .map_err(|e| CliError::Input(format!("{e}; the config's values are used instead")))?;
    let age_s = id.age_s(now_unix_s());
    if a.json {
        let v = serde_json::json!({
            "file": name,
            "gamma_n_per_a": id.gamma_n_per_a,
            "b1_n_s_per_m": id.b1_n_s_per_m,
            "f1_n": id.f1_n,
            "k_n_per_m": id.k_n_per_m,
            "gamma_std_n_per_a": id.gamma_std_n_per_a,
            "b1_std_n_s_per_m": id.b1_std_n_s_per_m,
            "f1_std_n": id.f1_std_n,
            "k_std_n_per_m": id.k_std_n_per_m,
            "windows": id.windows,
            "age_s": age_s,
        });
        println!("{v}");
        return Ok(());
    }
    println!(
        "identified parameters ({name}, saved {} ago):",
        age_text(age_s)
    );
    println!(
        "  gamma_n_per_a = {:.4} ± {:.4}",
        id.gamma_n_per_a, id.gamma_std_n_per_a
    );
    println!(
        "  b1_n_s_per_m  = {:.4} ± {:.4}",
        id.b1_n_s_per_m, id.b1_std_n_s_per_m
    );
    println!("  f1_n          = {:.4} ± {:.4}", id.f1_n, id.f1_std_n);
    match (id.k_n_per_m, id.k_std_n_per_m) {
        (Some(k), Some(std)) => println!("  k_n_per_m     = {k:.2} ± {std:.2}"),
        _ => println!(
            "  k_n_per_m     not identified (format 1): the config's {}",
            cfg.model.k_n_per_m
        ),
    }
    println!("  from {} excited windows", id.windows);
    Ok(())
}

/// An age as the largest whole unit: "42 s", "3 min", "5 h", "2 d".
fn age_text(age_s: f64) -> String {
    if age_s < 0.0 {
        return format!("{:.0} s in the future", -age_s);
    }
    match age_s {
        a if a < 120.0 => format!("{a:.0} s"),
        a if a < 7200.0 => format!("{:.0} min", a / 60.0),
        a if a < 172_800.0 => format!("{:.0} h", a / 3600.0),
        a => format!("{:.0} d", a / 86_400.0),
    }
}

/// One piece of a stance as the summary shows it.
struct PieceRow {
    mode: &'static str,
    /// [start, end] from touchdown (the analytic solver knows them; the numeric one reports modes only).
    span_s: Option<(f64, f64)>,
    end: Option<String>,
}

/// A solved stance, whichever solver produced it.
struct Outcome {
    solver: Solver,
    touchdown_dl_m_per_s: f64,
    liftoff_velocity_m_s: f64,
    stance_time_s: f64,
    next_apex_m: f64,
    la_max_m: f64,
    pieces: Vec<PieceRow>,
}

fn run_stance(a: &StanceArgs) -> Result<(), CliError> {
    let cfg = config_load::load(a.hop.config.as_deref())?;
    check_hop(&a.hop, &cfg)?;
    let outcome = solve(&a.hop, &cfg)?;
    print!("{}", summary(&a.hop, &cfg, &outcome));
    if a.json {
        println!("{}", json_line(&a.hop, &outcome));
    }
    Ok(())
}

fn run_trajectory(a: &TrajectoryArgs) -> Result<(), CliError> {
    let cfg = config_load::load(a.hop.config.as_deref())?;
    check_hop(&a.hop, &cfg)?;
    check_dt(a.dt_s)?;
    let rows = match a.hop.solver {
        Solver::Analytic => analytic_rows(&a.hop, &cfg, a.dt_s)?,
        Solver::Numeric => numeric_rows(&a.hop, &cfg, a.dt_s)?,
    };
    write_csv(&a.csv, &rows)?;
    println!(
        "wrote {} rows ({} solver, apex {} m, current {} A, dt {} s) to {}",
        rows.len(),
        a.hop.solver.name(),
        a.hop.apex_m,
        a.hop.current_a,
        a.dt_s,
        a.csv.display()
    );
    Ok(())
}

/// Validates the hop's numbers against each other and the config; every refusal says what to pass.
fn check_hop(h: &HopArgs, cfg: &HopperConfig) -> Result<(), CliError> {
    for (flag, v) in [
        ("--apex", h.apex_m),
        ("--current", h.current_a),
        ("--ground", h.ground_m),
    ] {
        if !v.is_finite() {
            return Err(CliError::Input(format!(
                "{flag} must be a finite number, got {v}"
            )));
        }
    }
    let min_apex_m = h.ground_m + cfg.model.l0_m;
    if h.apex_m <= min_apex_m {
        return Err(CliError::Input(format!(
            "--apex {} m is not above ground + L0 = {} + {} = {min_apex_m} m: the foot would never leave the ground; pass --apex above {min_apex_m}",
            h.apex_m, h.ground_m, cfg.model.l0_m
        )));
    }
    let (lo, hi) = (cfg.limits.u_min_a, cfg.limits.u_max_a);
    if !(lo..=hi).contains(&h.current_a) {
        return Err(CliError::Input(format!(
            "--current {} A is outside the config's current limits [limits.u_min_a, limits.u_max_a] = [{lo}, {hi}] A",
            h.current_a
        )));
    }
    Ok(())
}

fn check_dt(dt_s: f64) -> Result<(), CliError> {
    if dt_s.is_finite() && dt_s >= MIN_DT_S {
        Ok(())
    } else {
        Err(CliError::Input(format!(
            "--dt-s must be a finite number >= {MIN_DT_S} s, got {dt_s}"
        )))
    }
}

fn solve(h: &HopArgs, cfg: &HopperConfig) -> Result<Outcome, CliError> {
    match h.solver {
        Solver::Analytic => {
            let (td, sol) = analytic(h, cfg)?;
            Ok(analytic_outcome(h, &td, &sol))
        }
        Solver::Numeric => numeric_outcome(h, cfg),
    }
}

/// The touchdown state and the analytic stance from it.
fn analytic(h: &HopArgs, cfg: &HopperConfig) -> Result<(StanceState, StanceSolution), CliError> {
    let p = &cfg.model;
    let td = control::flight::touchdown_from_apex(p, h.apex_m, h.ground_m)
        .map_err(|e| CliError::Input(e.to_string()))?;
    let model =
        StanceModel::new(p).map_err(|e| CliError::Input(format!("the config's model: {e}")))?;
    let sol = model
        .solve(&td, h.current_a)
        .map_err(|e| CliError::Runtime(format!("analytic stance solve failed: {e}")))?;
    Ok((td, sol))
}

fn analytic_outcome(h: &HopArgs, td: &StanceState, sol: &StanceSolution) -> Outcome {
    let pieces = sol
        .pieces()
        .iter()
        .map(|p| PieceRow {
            mode: p.mode.label(),
            span_s: Some((p.t_start_s, p.t_end_s)),
            end: Some(format!("{:?}", p.end())),
        })
        .collect();
    Outcome {
        solver: Solver::Analytic,
        touchdown_dl_m_per_s: td.dl_m_per_s,
        liftoff_velocity_m_s: sol.liftoff_velocity_m_s(),
        stance_time_s: sol.stance_time_s(),
        next_apex_m: sol.next_apex_m(h.ground_m),
        la_max_m: sol.la_max_m(),
        pieces,
    }
}

fn numeric_hop(h: &HopArgs, cfg: &HopperConfig) -> Result<plant_sim::HopResult, CliError> {
    plant_sim::hop(&cfg.model, h.apex_m, h.ground_m, h.current_a).map_err(|e| match e {
        plant_sim::PlantError::InvalidParam { .. } | plant_sim::PlantError::InvalidInput { .. } => {
            CliError::Input(e.to_string())
        }
        _ => CliError::Runtime(format!("numeric stance failed: {e}")),
    })
}

fn numeric_outcome(h: &HopArgs, cfg: &HopperConfig) -> Result<Outcome, CliError> {
    let r = numeric_hop(h, cfg)?;
    let pieces = r
        .stance
        .mode_sequence
        .iter()
        .map(|&mode| PieceRow {
            mode,
            span_s: None,
            end: None,
        })
        .collect();
    Ok(Outcome {
        solver: Solver::Numeric,
        touchdown_dl_m_per_s: r.touchdown[3],
        liftoff_velocity_m_s: r.liftoff_velocity_m_s,
        stance_time_s: r.stance_time_s,
        next_apex_m: r.next_apex_m,
        la_max_m: r.la_max_m,
        pieces,
    })
}

/// The human-readable report: parameters in use with units, then the stance.
fn summary(h: &HopArgs, cfg: &HopperConfig, o: &Outcome) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "hopper model stance: {} solver", o.solver.name());
    let _ = writeln!(
        s,
        "config: {}",
        config_load::source_name(h.config.as_deref())
    );
    for section in ["model", "limits"] {
        for spec in control::config::KEYS
            .iter()
            .filter(|k| k.section == section)
        {
            let dotted = spec.dotted();
            let _ = writeln!(
                s,
                "  {dotted:<24} = {:<8} {:<6} {}",
                (spec.get)(cfg).unwrap_or(f64::NAN),
                spec.unit,
                spec.meaning
            );
        }
    }
    let _ = writeln!(
        s,
        "apex {} m, ground {} m, current {} A",
        h.apex_m, h.ground_m, h.current_a
    );
    let _ = writeln!(
        s,
        "touchdown velocity      {:>12.6} m/s",
        o.touchdown_dl_m_per_s
    );
    let _ = writeln!(
        s,
        "{} {}:",
        o.pieces.len(),
        if o.solver == Solver::Analytic {
            "pieces"
        } else {
            "modes traversed"
        }
    );
    for (i, p) in o.pieces.iter().enumerate() {
        let span = p
            .span_s
            .map_or(String::new(), |(a, b)| format!("t = {a:.6} .. {b:.6} s"));
        let end = p
            .end
            .as_deref()
            .map_or(String::new(), |e| format!("ends by {e}"));
        let _ = writeln!(s, "  {:>2}  {:<16} {span:<28} {end}", i + 1, p.mode);
    }
    let _ = writeln!(
        s,
        "lift-off velocity       {:>12.6} m/s",
        o.liftoff_velocity_m_s
    );
    let _ = writeln!(s, "stance time             {:>12.6} s", o.stance_time_s);
    let _ = writeln!(s, "next apex               {:>12.6} m", o.next_apex_m);
    let _ = writeln!(
        s,
        "La max                  {:>12.6} m (travel stop {} m)",
        o.la_max_m, cfg.model.la_max_m
    );
    s
}

fn json_line(h: &HopArgs, o: &Outcome) -> String {
    serde_json::json!({
        "solver": o.solver.name(),
        "apex_in_m": h.apex_m,
        "ground_m": h.ground_m,
        "current_a": h.current_a,
        "touchdown_velocity_m_s": o.touchdown_dl_m_per_s,
        "liftoff_velocity_m_s": o.liftoff_velocity_m_s,
        "stance_time_s": o.stance_time_s,
        "next_apex_m": o.next_apex_m,
        "la_max_m": o.la_max_m,
        "pieces": o.pieces.len(),
    })
    .to_string()
}

/// One CSV row: t_s, la_m, l_m, dla_m_per_s, dl_m_per_s, mode.
struct Row {
    t_s: f64,
    x: [f64; 4],
    mode: &'static str,
}

/// Sample times 0, dt, 2dt, … strictly before the end, then the end itself.
fn sample_times(end_s: f64, dt_s: f64) -> Vec<f64> {
    let n = (end_s / dt_s).ceil() as usize;
    let mut t: Vec<f64> = (0..n)
        .map(|i| i as f64 * dt_s)
        .filter(|&t| t < end_s)
        .collect();
    t.push(end_s);
    t
}

fn analytic_rows(h: &HopArgs, cfg: &HopperConfig, dt_s: f64) -> Result<Vec<Row>, CliError> {
    let (_, sol) = analytic(h, cfg)?;
    let rows = sample_times(sol.stance_time_s(), dt_s)
        .into_iter()
        .map(|t_s| {
            let x = sol.state_at(t_s);
            Row {
                t_s,
                x: [x.la_m, x.l_m, x.dla_m_per_s, x.dl_m_per_s],
                mode: sol.mode_at(t_s).label(),
            }
        })
        .collect();
    Ok(rows)
}

fn numeric_rows(h: &HopArgs, cfg: &HopperConfig, dt_s: f64) -> Result<Vec<Row>, CliError> {
    // The fall is integrated too, so the numeric trajectory shares no code with the analytic one.
    let touchdown = numeric_hop(h, cfg)?.touchdown;
    let st = plant_sim::simulate_stance(&cfg.model, touchdown, h.current_a, Some(dt_s))
        .map_err(|e| CliError::Runtime(format!("numeric stance failed: {e}")))?;
    let rows = st
        .samples
        .iter()
        .map(|s| Row {
            t_s: s.t_s,
            x: s.x,
            mode: s.mode,
        })
        .collect();
    Ok(rows)
}

fn write_csv(path: &Path, rows: &[Row]) -> Result<(), CliError> {
    let name = path.display();
    let file = std::fs::File::create(path)
        .map_err(|e| CliError::Input(format!("cannot create CSV file {name}: {e}")))?;
    let mut w = std::io::BufWriter::new(file);
    let io = |e: std::io::Error| CliError::Runtime(format!("writing {name}: {e}"));
    writeln!(w, "t_s,la_m,l_m,dla_m_per_s,dl_m_per_s,mode").map_err(io)?;
    for r in rows {
        let [la, l, dla, dl] = r.x;
        writeln!(w, "{},{la},{l},{dla},{dl},{}", r.t_s, r.mode).map_err(io)?;
    }
    w.flush().map_err(io)
}
