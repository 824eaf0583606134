//! `hopper study`: the paper's simulation studies (Section IV and Figs. 3, 5–11).
//!
//! - `reach`: the reachability map of Fig. 3;
//! - `apex`: one controller tracking the base apex schedule on seeded terrain (Figs. 7–8);
//! - `robustness`: the SSE surface over the friction the controller assumes (Figs. 9–11);
//! - `tracking`: EFL tracking a friction-free 6 A reference (Figs. 5–6);
//! - `2d`: the planar hopper hopping forward over the apex schedule, naive or corrected
//!   (Figs. 13–14);
//! - `montecarlo`: robots drawn from a realism profile's ranges, each on the apex schedule
//!   (`--shard K/N` and `montecarlo merge` spread a large sweep over a batch scheduler).
//!
//! The arguments are parsed here and mapped onto the option structs of the `studies` crate, which
//! runs the studies.

use crate::CliError;
use clap::{Args, Subcommand};
use control::controller::ControllerKind;
use control::current_loop::{DEFAULT_EFL_ORDER, DEFAULT_FF_CURRENT_LOOP};
use control::efl::EflOrder;
use control::observer::SHIPPED_PREDICT_AHEAD_S;
use control::planar::controller::EnergyTarget;
use control::receding::{self, FfHorizon, Receding};
use plant_sim::closed_loop::Replan;
use std::path::PathBuf;
use studies::closed_loop::{ObserverGains, ReplanChoice, ScheduleRun};
use studies::{Common, apex, identify, montecarlo, reach, robustness, tracking, twod};

#[derive(Args)]
pub struct StudyArgs {
    #[command(subcommand)]
    study: Study,
}

#[derive(Subcommand)]
enum Study {
    /// Tracking of the base apex schedule by one controller on seeded random terrain (Figs. 7–8).
    Apex(ApexArgs),
    /// SSE over the actuator friction (f1, b1) the controller assumes; the plant keeps the true one (Figs. 9–11).
    Robustness(RobustnessArgs),
    /// FF and FF+EFL learning the actuator's γ, b1, f1 and the leg spring's k online from a wrong
    /// belief: per hop the estimates against the truth and the apex error; `--grid`: from every
    /// cell of the robustness grid, the hops until the apex error stays within 1 % (FF) / 0.5 %
    /// (FF+EFL). With `--json` the last line's `worst_param_error_pct_at_hop_10` is the worst of
    /// f1, b1 and k (each also alone: `worst_friction_…`, `worst_k_error_pct_at_hop_10`).
    Identify(IdentifyArgs),
    /// Reachability map: next apex against current apex, unactuated and at full carriage travel (Fig. 3).
    Reach(ReachArgs),
    /// EFL tracking a reference made without Coulomb friction at 6 A, against FF's constant 6 A (Figs. 5–6).
    Tracking(TrackingArgs),
    /// The planar hopper hopping forward over the apex schedule on rough terrain: naive FF+EFL
    /// (Fig. 13) or corrected by the energy offset of eqs. (18)–(21) (Fig. 14).
    #[command(name = "2d")]
    TwoD(TwoDArgs),
    /// Robots drawn from a realism profile's ranges, each run on the apex schedule: the median,
    /// p95 and worst AE and SSE per controller, a CDF plot, and what the worst robots drew.
    #[command(args_conflicts_with_subcommands = true)]
    Montecarlo(MonteCarloArgs),
}

#[derive(Args)]
pub struct MonteCarloArgs {
    #[command(subcommand)]
    merge: Option<MonteCarloStep>,
    /// How many robots to draw.
    #[arg(long, default_value_t = 200)]
    robots: usize,
    /// One stance controller [default: all three].
    #[arg(long, value_enum)]
    controller: Option<ControllerKind>,
    /// Realism profile the robots are drawn from: a file, or `robot` (the embedded
    /// config/realism/robot.toml) [default: robot].
    #[arg(long, value_name = "FILE|robot")]
    realism: Option<PathBuf>,
    /// Run each robot without the model-based state observer (see `study apex --no-observer`).
    #[arg(long)]
    no_observer: bool,
    #[command(flatten)]
    sink: SinkArgs,
    /// Run each robot without the apex trim (see `study apex --no-trim-apex`).
    #[arg(long)]
    no_trim_apex: bool,
    #[command(flatten)]
    replan: ReplanArgs,
    #[command(flatten)]
    current_loop: CurrentLoopArgs,
    #[command(flatten)]
    observer_gains: ObserverGainsArgs,
    /// Latency compensation: the controller gets the observer's state predicted this far
    /// ahead, ms (the command's latency; 0: off; the default is config/hopperd.toml's,
    /// control::observer::SHIPPED_PREDICT_AHEAD_S: docs/realism.md). Without an observer it
    /// does nothing.
    #[arg(long, value_name = "MS", default_value_t = SHIPPED_PREDICT_AHEAD_S * 1e3, value_parser = parse_predict_ahead_ms)]
    predict_ahead_ms: f64,
    /// Run only shard K of N (robots i with i mod N = K − 1) and write its rows; join the shards
    /// with `hopper study montecarlo merge`. For an array job: one shard per task.
    #[arg(long, value_name = "K/N", value_parser = parse_shard)]
    shard: Option<(usize, usize)>,
    /// Each robot learns γ, b1, f1 and k online from the config's belief (as `study identify`
    /// does), its controller rebuilt on the estimate at every apex [default: off, the belief
    /// fixed].
    #[arg(long)]
    identify: bool,
    #[command(flatten)]
    schedule: ScheduleArgs,
    #[command(flatten)]
    common: CommonArgs,
}

#[derive(Subcommand)]
enum MonteCarloStep {
    /// Join the CSVs of `--shard` runs (files, or folders holding them) into one summary.
    Merge {
        /// The shards' montecarlo-<controller>-shard-K-of-N.csv files, or folders with them.
        #[arg(required = true, value_name = "PATH")]
        inputs: Vec<PathBuf>,
        #[command(flatten)]
        common: CommonArgs,
    },
}

/// `3/8` → (3, 8).
fn parse_shard(s: &str) -> Result<(usize, usize), String> {
    let bad = || format!("shard {s:?}: expected K/N with 1 <= K <= N, e.g. 3/8");
    let (k, n) = s.split_once('/').ok_or_else(bad)?;
    let k: usize = k.trim().parse().map_err(|_| bad())?;
    let n: usize = n.trim().parse().map_err(|_| bad())?;
    if k == 0 || k > n {
        return Err(bad());
    }
    Ok((k, n))
}

/// What every 1D study shares: the model config, where to write, whether to print JSON.
#[derive(Args, Clone)]
pub struct CommonArgs {
    /// Model/controller config (TOML like config/hopper-c.toml); default: the built-in Hopper C values.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Output directory for CSV and PNG files [default: out/study-<name>/].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print a JSON summary as the last line of stdout.
    #[arg(long)]
    pub json: bool,
}

/// `--realism FILE`: the robot's effects beyond the model (a realism profile).
#[derive(Args)]
pub struct RealismArg {
    /// The robot's effects beyond the model: a realism profile file (like
    /// config/realism/robot.toml: the drive's current loop, sensing, timing, the mechanics off
    /// nominal) or `robot` / `ideal`, the embedded copies [default: robot; `ideal` is the paper's
    /// idealised robot, the controller's own model].
    #[arg(long, value_name = "FILE|robot|ideal")]
    pub realism: Option<PathBuf>,
}

/// The two measures for the drive's current loop (docs/model.md §5), each switched alone for the
/// ablation. On a robot without a current loop (`--realism ideal`, or its `[drive]` off) neither
/// changes anything: the controller then believes the current is the command at once.
#[derive(Args, Clone, Copy)]
pub struct CurrentLoopArgs {
    /// The EFL's order: 4 linearises L to L'''' (the paper's, the current acting at once); 5 to
    /// L⁽⁵⁾ with the drive's current as a state (the observer's estimate, else the lag of the
    /// commands sent), the fifth pole at the drive's bandwidth [default: 5; 4 with
    /// `--efl-jounce-ff`, a fourth-order law].
    #[arg(long, value_enum, value_name = "4|5")]
    pub efl_order: Option<EflOrder>,
    /// on: the FF plans on the stance solution with the drive's lagged current
    /// (i = u + (i0 − u)·e^{−ω_c t}, ω_c from config/hopperd.toml's [observer]); off: with the
    /// current stepping to u at touchdown (the paper's).
    #[arg(long, value_name = "on|off", action = clap::ArgAction::Set,
          value_parser = clap::builder::BoolishValueParser::new(),
          default_value = if DEFAULT_FF_CURRENT_LOOP { "on" } else { "off" })]
    pub ff_current_loop: bool,
}

impl CurrentLoopArgs {
    /// `--efl-order`, or the default: the fifth order, but the fourth for the EFL with the
    /// jounce feed-forward (`jounce_ff`), which is a fourth-order law (the fifth refuses it).
    fn efl_order(&self, jounce_ff: bool) -> EflOrder {
        match self.efl_order {
            Some(order) => order,
            None if jounce_ff => EflOrder::Four,
            None => DEFAULT_EFL_ORDER,
        }
    }
}

/// The apex schedule and the terrain a closed-loop study runs on.
#[derive(Args)]
pub struct ScheduleArgs {
    /// Apex schedule (TOML) [default: the built-in copy of config/study-apex.toml; a file in
    /// the current directory is used only when named here].
    #[arg(long, value_name = "FILE")]
    pub schedule: Option<PathBuf>,
    /// Terrain seed [default: the config's sim.seed].
    #[arg(long)]
    pub seed: Option<u64>,
}

/// What a closed-loop run on the apex schedule needs: `study apex` and `study robustness` share it.
#[derive(Args)]
pub struct ScheduleRunArgs {
    /// Stance controller.
    #[arg(long, value_enum)]
    pub controller: ControllerKind,
    #[command(flatten)]
    pub schedule: ScheduleArgs,
    /// Add the L⁗_ref feed-forward term to the EFL law (the paper leaves it out).
    #[arg(long)]
    pub efl_jounce_ff: bool,
    #[command(flatten)]
    pub realism: RealismArg,
    /// Feed the controller the drives' estimates as they come, without the model-based state
    /// observer that hopperd runs ([observer] of config/hopperd.toml) between the readings and
    /// the controller (an ablation; on the `ideal` robot there is none: its readings are its
    /// state).
    #[arg(long)]
    pub no_observer: bool,
    #[command(flatten)]
    pub sink: SinkArgs,
    /// Aim each stance at its target as the model plans it, without the apex trim: the
    /// systematic part of the apexes' misses learned hop to hop and aimed off (an ablation; on
    /// the `ideal` robot nothing is learned: its FF is exact).
    #[arg(long)]
    pub no_trim_apex: bool,
    #[command(flatten)]
    pub replan: ReplanArgs,
    #[command(flatten)]
    pub current_loop: CurrentLoopArgs,
    #[command(flatten)]
    pub observer_gains: ObserverGainsArgs,
    /// Latency compensation: the controller gets the observer's state predicted this far
    /// ahead, ms (the command's latency; 0: off; the default is config/hopperd.toml's,
    /// control::observer::SHIPPED_PREDICT_AHEAD_S: docs/realism.md). Without an observer it
    /// does nothing.
    #[arg(long, value_name = "MS", default_value_t = SHIPPED_PREDICT_AHEAD_S * 1e3, value_parser = parse_predict_ahead_ms)]
    pub predict_ahead_ms: f64,
    #[command(flatten)]
    pub common: CommonArgs,
}

/// Whether the foot's sink into a compliant floor is learned.
#[derive(Args, Clone, Copy)]
pub struct SinkArgs {
    /// Plan each stance on the ground read at touchdown raised by the foot's sink into the floor,
    /// learned from the stances before. The default without the apex trim (its
    /// `--no-trim-apex`); with the trim, which learns the pad's share of each miss itself, the
    /// sink is off unless this asks for it (docs/realism.md). On the
    /// `ideal` robot nothing is learned: its touchdown is detected on the floor itself.
    #[arg(long, conflicts_with = "no_learn_sink")]
    pub learn_sink: bool,
    /// Plan each stance on the ground as read at touchdown, without the learned foot sink.
    #[arg(long)]
    pub no_learn_sink: bool,
}

impl SinkArgs {
    /// The sink asked for: `None` when neither flag says (control::footing::sink_learned).
    pub fn choice(&self) -> Option<bool> {
        match (self.learn_sink, self.no_learn_sink) {
            (true, _) => Some(true),
            (_, true) => Some(false),
            _ => None,
        }
    }
}

/// How the observer's gains are had.
#[derive(Args, Clone, Copy)]
pub struct ObserverGainsArgs {
    /// The observer's gains: `derived`, each encoder's steady-state Kalman gain from the
    /// profile's [sensing] (counts, noise) and the control period; `swept`, the fixed gains
    /// found by a sweep on robot.toml (0.8, 400 /s on every channel), the default, as in
    /// config/hopperd.toml (docs/realism.md, "The observer's gains from the sensors").
    #[arg(long, value_enum)]
    pub observer_gains: Option<GainsKind>,
    /// The derived gains' process noise: the standard deviation of the acceleration the
    /// observer's model misses, m/s² (> 0; alone it means `--observer-gains derived`; default
    /// control::observer_noise::ASSUMED_PROCESS_NOISE_M_PER_S2).
    #[arg(long, value_name = "M_PER_S2", value_parser = parse_process_noise)]
    pub process_noise_m_per_s2: Option<f64>,
}

/// `--observer-gains`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum GainsKind {
    Derived,
    Swept,
}

impl ObserverGainsArgs {
    /// The gains asked for: the shipped ones unless told (a process noise alone means derived).
    pub fn gains(&self) -> ObserverGains {
        let derived = |n| ObserverGains::Derived {
            process_noise_m_per_s2: n,
        };
        let assumed = control::observer_noise::ASSUMED_PROCESS_NOISE_M_PER_S2;
        match (self.observer_gains, self.process_noise_m_per_s2) {
            (Some(GainsKind::Swept), _) => ObserverGains::Swept,
            (Some(GainsKind::Derived), n) => derived(n.unwrap_or(assumed)),
            (None, Some(n)) => derived(n),
            (None, None) => ObserverGains::SHIPPED,
        }
    }
}

/// A process noise in m/s²: finite and > 0.
fn parse_process_noise(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!(
            "{s:?}: expected an acceleration in m/s², finite and > 0"
        )),
    }
}

/// The receding-horizon FF: re-solving the stance's FF from the observed state.
#[derive(Args, Clone, Copy)]
pub struct ReplanArgs {
    /// How the FF plans a stance: `one-shot` (the paper: once, at touchdown), `receding`
    /// (re-solved during the stance from the observed state, so an error at touchdown is
    /// corrected within the stance), or `auto`: receding for the FF alone, one-shot under the
    /// EFL (which corrects within the stance itself; docs/realism.md has the measurements).
    /// The EFL alone always tracks the touchdown plan.
    #[arg(long, value_enum, default_value_t = FfHorizon::Auto)]
    pub ff: FfHorizon,
    /// Receding FF: the first re-solve this long after touchdown, ms (once the foot has settled).
    #[arg(long, value_name = "MS", default_value_t = receding::DEFAULT_AFTER_S * 1e3, value_parser = parse_non_negative_ms)]
    pub replan_after_ms: f64,
    /// Receding FF: a re-solve every this long, ms.
    #[arg(long, value_name = "MS", default_value_t = receding::DEFAULT_EVERY_S * 1e3, value_parser = parse_non_negative_ms)]
    pub replan_every_ms: f64,
    /// Receding FF: no re-solve once the plan leaves less stance than this, ms.
    #[arg(long, value_name = "MS", default_value_t = receding::DEFAULT_UNTIL_REMAINING_S * 1e3, value_parser = parse_non_negative_ms)]
    pub replan_until_ms: f64,
}

impl ReplanArgs {
    /// The receding FF's schedule these give.
    pub fn schedule(&self) -> Receding {
        Receding {
            after_s: self.replan_after_ms * 1e-3,
            every_s: self.replan_every_ms * 1e-3,
            until_remaining_s: self.replan_until_ms * 1e-3,
        }
    }
}

impl From<ReplanArgs> for ReplanChoice {
    fn from(a: ReplanArgs) -> Self {
        let receding = Replan::Receding(a.schedule());
        match a.ff {
            FfHorizon::Auto => ReplanChoice::Auto(receding),
            FfHorizon::OneShot => ReplanChoice::Always(Replan::Off),
            FfHorizon::Receding => ReplanChoice::Always(receding),
        }
    }
}

/// The observer's look-ahead in ms: finite, in [0, 10] (control::observer::PREDICT_AHEAD_MAX_S).
fn parse_predict_ahead_ms(s: &str) -> Result<f64, String> {
    let max_ms = control::observer::PREDICT_AHEAD_MAX_S * 1e3;
    match parse_non_negative_ms(s) {
        Ok(v) if v <= max_ms => Ok(v),
        _ => Err(format!(
            "{s:?}: expected a look-ahead in ms, in [0, {max_ms}]"
        )),
    }
}

/// A duration in ms: finite and ≥ 0.
fn parse_non_negative_ms(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
        _ => Err(format!("{s:?}: expected a duration in ms, finite and >= 0")),
    }
}

#[derive(Args)]
pub struct ApexArgs {
    #[command(flatten)]
    pub run: ScheduleRunArgs,
}

#[derive(Args)]
pub struct RobustnessArgs {
    /// Grid size as <f1 points>x<b1 points>, each at least 2.
    #[arg(long, default_value = "36x31", value_parser = parse_grid)]
    pub grid: (usize, usize),
    #[command(flatten)]
    pub run: ScheduleRunArgs,
}

#[derive(Args)]
pub struct IdentifyArgs {
    /// The starting belief as <f1 N>,<b1 N·s/m> [default: the robustness grid's far corner].
    #[arg(long, value_name = "F1,B1", value_parser = parse_pair, conflicts_with = "grid")]
    pub from: Option<(f64, f64)>,
    /// Start from every cell of a <f1 points>x<b1 points> grid over the robustness range.
    #[arg(long, num_args = 0..=1, default_missing_value = "9x8", value_parser = parse_grid)]
    pub grid: Option<(usize, usize)>,
    /// Start from the identified.toml saved in DIR (the config's values if there is none or it
    /// is refused) and save FF's final estimate there.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["from", "grid"])]
    pub state_dir: Option<PathBuf>,
    #[command(flatten)]
    pub schedule: ScheduleArgs,
    #[command(flatten)]
    pub realism: RealismArg,
    /// Without the state observer hopperd runs (see `study apex --no-observer`).
    #[arg(long)]
    pub no_observer: bool,
    /// Without the apex trim (see `study apex --no-trim-apex`): the robot learning, and the
    /// baseline believing the truth, aim each stance at its target (and learn the foot sink
    /// unless `--no-learn-sink`), as `hopper-planner --identify on --trim-apex off` runs.
    #[arg(long)]
    pub no_trim_apex: bool,
    #[command(flatten)]
    pub sink: SinkArgs,
    /// The EFL's order of FF+EFL (see `study apex --efl-order`) [default: 5].
    #[arg(long, value_enum, value_name = "4|5")]
    pub efl_order: Option<EflOrder>,
    #[command(flatten)]
    pub replan: ReplanArgs,
    #[command(flatten)]
    pub common: CommonArgs,
}

/// "F1,B1": two finite, non-negative numbers.
fn parse_pair(s: &str) -> Result<(f64, f64), String> {
    let bad = || format!("{s:?}: expected <f1 N>,<b1 N·s/m>, e.g. 0.5,15, both finite and >= 0");
    let (a, b) = s.split_once(',').ok_or_else(bad)?;
    let v = |t: &str| {
        t.trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite() && *v >= 0.0)
    };
    Ok((v(a).ok_or_else(bad)?, v(b).ok_or_else(bad)?))
}

#[derive(Args)]
pub struct ReachArgs {
    /// Lowest current apex above the ground, m [default: 0.005].
    #[arg(long, default_value_t = 0.005)]
    pub min_clearance_m: f64,
    /// Highest current apex above the ground, m [default: 0.30].
    #[arg(long, default_value_t = 0.30)]
    pub max_clearance_m: f64,
    /// Number of current apexes.
    #[arg(long, default_value_t = 60)]
    pub points: usize,
    #[command(flatten)]
    pub common: CommonArgs,
}

#[derive(Args)]
pub struct TrackingArgs {
    /// Constant current of the friction-free reference, A.
    #[arg(long, default_value_t = 6.0)]
    pub current_a: f64,
    /// Apex the hop starts from, above the ground, m.
    #[arg(long, default_value_t = 0.10)]
    pub clearance_m: f64,
    #[command(flatten)]
    pub realism: RealismArg,
    /// Add the L⁗_ref feed-forward term to the EFL law.
    #[arg(long)]
    pub efl_jounce_ff: bool,
    #[command(flatten)]
    pub common: CommonArgs,
}

#[derive(Args)]
pub struct TwoDArgs {
    /// The 1D FF target as in 1D: the steady apex offset of Fig. 13.
    #[arg(long, conflicts_with_all = ["corrected", "paper"])]
    pub naive: bool,
    /// The FF target corrected by Ẽθ with the paper's take-off estimates (19)–(20) literally.
    #[arg(long, conflicts_with = "corrected")]
    pub paper: bool,
    /// The FF target corrected by the energy offset Ẽθ of eqs. (18)–(21), evaluated on the plan,
    /// and the EFL aware of the turning leg (Fig. 14; docs/model-2d.md §7) [default].
    #[arg(long)]
    pub corrected: bool,
    /// Planar config (TOML like config/hopper-2d.toml); default: the built-in values of that file.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    #[command(flatten)]
    pub schedule: ScheduleArgs,
    /// Print a JSON summary as the last line of stdout.
    #[arg(long)]
    pub json: bool,
    /// Output directory for CSV and PNG files [default: out/study-2d/].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    #[command(flatten)]
    pub realism: RealismArg,
}

/// `36x31` → (36, 31): f1 points by b1 points.
fn parse_grid(s: &str) -> Result<(usize, usize), String> {
    let bad = || format!("grid {s:?}: expected <f1 points>x<b1 points>, e.g. 36x31, each 2..=500");
    let (a, b) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    let n = |t: &str| {
        t.trim()
            .parse::<usize>()
            .ok()
            .filter(|n| (2..=500).contains(n))
    };
    Ok((n(a).ok_or_else(bad)?, n(b).ok_or_else(bad)?))
}

impl From<CommonArgs> for Common {
    fn from(a: CommonArgs) -> Self {
        Common {
            config: a.config,
            out: a.out,
            json: a.json,
        }
    }
}

impl From<ScheduleRunArgs> for ScheduleRun {
    fn from(a: ScheduleRunArgs) -> Self {
        ScheduleRun {
            controller: a.controller,
            schedule: a.schedule.schedule,
            seed: a.schedule.seed,
            efl_jounce_ff: a.efl_jounce_ff,
            realism: a.realism.realism,
            observer: !a.no_observer,
            observer_gains: a.observer_gains.gains(),
            replan: a.replan.into(),
            learn_sink: a.sink.choice(),
            trim_apex: !a.no_trim_apex,
            efl_order: a.current_loop.efl_order(a.efl_jounce_ff),
            ff_current_loop: a.current_loop.ff_current_loop,
            predict_ahead_s: a.predict_ahead_ms * 1e-3,
            common: a.common.into(),
        }
    }
}

impl TwoDArgs {
    /// `--naive`, `--paper` or `--corrected` (the default); clap refuses two at once.
    fn target(&self) -> EnergyTarget {
        if self.naive {
            EnergyTarget::Naive
        } else if self.paper {
            EnergyTarget::Paper
        } else {
            EnergyTarget::Corrected
        }
    }
}

/// The config and schedule a study reads (None: the built-in one; the outer None: no schedule).
fn inputs(study: &Study) -> (Option<&PathBuf>, &'static str, Option<Option<&PathBuf>>) {
    const HOPPER_C: &str = "config/hopper-c.toml";
    match study {
        Study::Apex(a) => (
            a.run.common.config.as_ref(),
            HOPPER_C,
            Some(a.run.schedule.schedule.as_ref()),
        ),
        Study::Robustness(a) => (
            a.run.common.config.as_ref(),
            HOPPER_C,
            Some(a.run.schedule.schedule.as_ref()),
        ),
        Study::Identify(a) => (
            a.common.config.as_ref(),
            HOPPER_C,
            Some(a.schedule.schedule.as_ref()),
        ),
        Study::Reach(a) => (a.common.config.as_ref(), HOPPER_C, None),
        Study::Tracking(a) => (a.common.config.as_ref(), HOPPER_C, None),
        Study::TwoD(a) => (
            a.config.as_ref(),
            "config/hopper-2d.toml",
            Some(a.schedule.schedule.as_ref()),
        ),
        Study::Montecarlo(a) => (
            a.common.config.as_ref(),
            HOPPER_C,
            Some(a.schedule.schedule.as_ref()),
        ),
    }
}

/// One line on stderr naming the config and schedule the study runs on, so that nothing is
/// picked up unannounced.
fn announce(study: &Study) {
    let (config, built_in, schedule) = inputs(study);
    let config = config.map_or(format!("the built-in {built_in}"), |p| {
        p.display().to_string()
    });
    let schedule = match schedule {
        None => String::new(),
        Some(None) => ", schedule: the built-in config/study-apex.toml".to_string(),
        Some(Some(p)) => format!(", schedule: {}", p.display()),
    };
    eprintln!("hopper study: config: {config}{schedule}");
}

pub fn run(args: StudyArgs) -> Result<(), CliError> {
    if !matches!(&args.study, Study::Montecarlo(a) if a.merge.is_some()) {
        announce(&args.study);
    }
    match args.study {
        Study::Apex(a) => apex::run(&a.run.into()),
        Study::Robustness(a) => robustness::run(&robustness::RobustnessOptions {
            grid: a.grid,
            run: a.run.into(),
        }),
        Study::Identify(a) => identify::run(&identify::IdentifyOptions {
            from: a.from,
            grid: a.grid,
            state_dir: a.state_dir,
            run: ScheduleRun {
                controller: ControllerKind::FfEfl,
                schedule: a.schedule.schedule,
                seed: a.schedule.seed,
                efl_jounce_ff: false,
                realism: a.realism.realism,
                observer: !a.no_observer,
                observer_gains: ObserverGains::SHIPPED,
                replan: a.replan.into(),
                learn_sink: a.sink.choice(),
                trim_apex: !a.no_trim_apex,
                efl_order: a.efl_order.unwrap_or(DEFAULT_EFL_ORDER),
                ff_current_loop: DEFAULT_FF_CURRENT_LOOP,
                predict_ahead_s: SHIPPED_PREDICT_AHEAD_S,
                common: a.common.into(),
            },
        }),
        Study::Reach(a) => reach::run(&reach::ReachOptions {
            min_clearance_m: a.min_clearance_m,
            max_clearance_m: a.max_clearance_m,
            points: a.points,
            common: a.common.into(),
        }),
        Study::Tracking(a) => tracking::run(&tracking::TrackingOptions {
            current_a: a.current_a,
            clearance_m: a.clearance_m,
            efl_jounce_ff: a.efl_jounce_ff,
            realism: a.realism.realism,
            common: a.common.into(),
        }),
        Study::TwoD(a) => twod::run(&twod::TwoDOptions {
            target: a.target(),
            config: a.config,
            schedule: a.schedule.schedule,
            seed: a.schedule.seed,
            json: a.json,
            out: a.out,
            realism: a.realism.realism,
        }),
        Study::Montecarlo(a) => montecarlo_run(a),
    }
    .map_err(CliError::from)
}

fn montecarlo_run(a: MonteCarloArgs) -> Result<(), studies::StudyError> {
    if let Some(MonteCarloStep::Merge { inputs, common }) = a.merge {
        return montecarlo::merge(&montecarlo::MergeOptions {
            inputs,
            common: common.into(),
        });
    }
    montecarlo::run(&montecarlo::MonteCarloOptions {
        robots: a.robots,
        controller: a.controller,
        shard: a.shard,
        identify: a.identify,
        run: ScheduleRun {
            // Replaced by each controller in turn.
            controller: ControllerKind::FfEfl,
            schedule: a.schedule.schedule,
            seed: a.schedule.seed,
            efl_jounce_ff: false,
            realism: a.realism,
            observer: !a.no_observer,
            observer_gains: a.observer_gains.gains(),
            replan: a.replan.into(),
            learn_sink: a.sink.choice(),
            trim_apex: !a.no_trim_apex,
            efl_order: a.current_loop.efl_order(false),
            ff_current_loop: a.current_loop.ff_current_loop,
            predict_ahead_s: a.predict_ahead_ms * 1e-3,
            common: a.common.into(),
        },
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report
mod tests {
    use super::*;

    #[test]
    fn grid_parses_both_counts() {
        assert_eq!(parse_grid("36x31"), Ok((36, 31)));
        assert_eq!(parse_grid("3X4"), Ok((3, 4)));
    }

    #[test]
    fn the_studies_observe_with_hopperds_observer() {
        use stack_config::daemon::ObserverGainsForm;
        use studies::closed_loop::{observer_for, sensor_noise};
        let cfg =
            stack_config::DaemonConfig::from_toml_str(stack_config::DEFAULT_HOPPERD_TOML, "t")
                .unwrap();
        assert!(cfg.observer.enabled);
        // The study on robot.toml runs the observer hopperd runs, gain for gain ...
        let robot = plant_sim::realism::Profile::robot().nominal();
        let period_s = control::HopperConfig::HOPPER_C.sim.control_period_s;
        assert_eq!(cfg.rt.period_s, period_s);
        let study = observer_for(&robot, period_s, Some(ObserverGains::SHIPPED))
            .unwrap()
            .unwrap();
        assert_eq!(cfg.observer.params(cfg.rt.period_s).unwrap(), study);
        // ... because hopperd.toml gives them in the same form: robot.toml's sensors (with the
        // same process noise), or the swept gains.
        let form = cfg.observer.gains_form().unwrap();
        match ObserverGains::SHIPPED {
            ObserverGains::Derived {
                process_noise_m_per_s2,
            } => assert_eq!(
                form,
                ObserverGainsForm::Sensors(sensor_noise(&robot, process_noise_m_per_s2))
            ),
            ObserverGains::Swept => assert_eq!(
                form,
                ObserverGainsForm::Gains(control::observer::ChannelGains::SWEPT)
            ),
        }
        // The sensors form hopperd.toml has commented out (the other one) describes robot.toml's
        // encoders, with the assumed process noise.
        let other: String = stack_config::DEFAULT_HOPPERD_TOML
            .lines()
            .filter(|l| !l.starts_with("position_gain") && !l.starts_with("rate_gain_per_s"))
            .map(|l| {
                let sensor = stack_config::daemon::OBSERVER_SENSOR_KEYS
                    .iter()
                    .any(|k| l.strip_prefix("# ").is_some_and(|l| l.starts_with(k)));
                if sensor { &l[2..] } else { l }
            })
            .collect::<Vec<_>>()
            .join("\n");
        let other = stack_config::DaemonConfig::from_toml_str(&other, "t").unwrap();
        let assumed = control::observer_noise::ASSUMED_PROCESS_NOISE_M_PER_S2;
        assert_eq!(
            other.observer.gains_form().unwrap(),
            ObserverGainsForm::Sensors(sensor_noise(&robot, assumed))
        );
        assert_eq!(
            other.observer.params(period_s).unwrap(),
            observer_for(&robot, period_s, Some(ObserverGains::DERIVED))
                .unwrap()
                .unwrap()
        );
    }

    #[test]
    fn the_observer_gains_options_pick_the_form() {
        let args = |kind, noise| ObserverGainsArgs {
            observer_gains: kind,
            process_noise_m_per_s2: noise,
        };
        assert_eq!(args(None, None).gains(), ObserverGains::SHIPPED);
        assert_eq!(
            args(Some(GainsKind::Swept), Some(3.0)).gains(),
            ObserverGains::Swept
        );
        let derived = |n| ObserverGains::Derived {
            process_noise_m_per_s2: n,
        };
        assert_eq!(args(None, Some(3.0)).gains(), derived(3.0));
        assert_eq!(
            args(Some(GainsKind::Derived), Some(3.0)).gains(),
            derived(3.0)
        );
        assert_eq!(
            args(Some(GainsKind::Derived), None).gains(),
            ObserverGains::DERIVED
        );
        assert!(parse_process_noise("0").is_err());
        assert!(parse_process_noise("-1").is_err());
        assert!(parse_process_noise("nan").is_err());
        assert_eq!(parse_process_noise("2.5"), Ok(2.5));
    }

    #[test]
    fn the_studies_detect_touchdown_with_hopperds_thresholds() {
        use studies::closed_loop::{
            HOPPERD_LIFTOFF_COMPRESSION_M, HOPPERD_TOUCHDOWN_COMPRESSION_M,
        };
        let cfg =
            stack_config::DaemonConfig::from_toml_str(stack_config::DEFAULT_HOPPERD_TOML, "t")
                .unwrap();
        assert_eq!(
            cfg.phase.touchdown_compression_m,
            HOPPERD_TOUCHDOWN_COMPRESSION_M
        );
        assert_eq!(
            cfg.phase.liftoff_compression_m,
            HOPPERD_LIFTOFF_COMPRESSION_M
        );
    }

    #[test]
    fn shards_parse_as_k_of_n() {
        assert_eq!(parse_shard("3/8"), Ok((3, 8)));
        for s in ["0/3", "4/3", "3", "a/b", "-1/3"] {
            assert!(parse_shard(s).is_err(), "{s} accepted");
        }
    }

    #[test]
    fn grid_refuses_bad_shapes() {
        for s in ["36", "1x5", "x3", "3x", "-3x3", "3x3x3", "3x501", "a x b"] {
            assert!(parse_grid(s).is_err(), "{s} accepted");
        }
    }
}
