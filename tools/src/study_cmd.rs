//! `hopper study`: the paper's simulation studies (Section IV and Figs. 3, 5–11).
//!
//! - `reach`: the reachability map of Fig. 3;
//! - `apex`: one controller tracking the base apex schedule on seeded terrain (Figs. 7–8);
//! - `robustness`: the SSE surface over the friction the controller assumes (Figs. 9–11);
//! - `tracking`: EFL tracking a friction-free 6 A reference (Figs. 5–6).
//!
//! The arguments are parsed and checked here; the studies themselves live in `crate::study`.

use crate::CliError;
use crate::study;
use clap::{Args, Subcommand, ValueEnum};
use std::path::PathBuf;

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
    /// Reachability map: next apex against current apex, unactuated and at full carriage travel (Fig. 3).
    Reach(ReachArgs),
    /// EFL tracking a reference made without Coulomb friction at 6 A, against FF's constant 6 A (Figs. 5–6).
    Tracking(TrackingArgs),
    /// The planar hopper hopping forward over the apex schedule on rough terrain: naive FF+EFL
    /// (Fig. 13) or corrected by the energy offset of eqs. (18)–(21) (Fig. 14).
    #[command(name = "2d")]
    TwoD(TwoDArgs),
}

/// The controllers of MODEL.md §4.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ControllerName {
    /// Feed-forward constant current (eqs. 9–11).
    Ff,
    /// Extended Feedback Linearization (eqs. 12–15).
    Efl,
    /// FF + EFL (eq. 16).
    Ffefl,
}

impl ControllerName {
    pub fn as_str(self) -> &'static str {
        match self {
            ControllerName::Ff => "ff",
            ControllerName::Efl => "efl",
            ControllerName::Ffefl => "ffefl",
        }
    }
}

/// What every study shares: the model config and where to write.
#[derive(Args, Clone)]
pub struct CommonArgs {
    /// Model/controller config (TOML like config/hopper-c.toml); default: the built-in Hopper C values.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Output directory for CSV and PNG files [default: out/study-<name>/].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// What a closed-loop run on the apex schedule needs: `study apex` and `study robustness` share it.
#[derive(Args)]
pub struct ScheduleRunArgs {
    #[arg(long, value_enum)]
    pub controller: ControllerName,
    /// Apex schedule (TOML) [default: config/study-apex.toml if present, else the built-in copy].
    #[arg(long, value_name = "FILE")]
    pub schedule: Option<PathBuf>,
    /// Terrain seed [default: the config's sim.seed].
    #[arg(long)]
    pub seed: Option<u64>,
    /// Add the L⁗_ref feed-forward term to the EFL law (the paper leaves it out).
    #[arg(long)]
    pub efl_jounce_ff: bool,
    /// Print a JSON summary as the last line of stdout.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub common: CommonArgs,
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
    /// Print a JSON summary as the last line of stdout.
    #[arg(long)]
    pub json: bool,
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
    /// Add the L⁗_ref feed-forward term to the EFL law.
    #[arg(long)]
    pub efl_jounce_ff: bool,
    /// Print a JSON summary as the last line of stdout.
    #[arg(long)]
    pub json: bool,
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
    /// Apex schedule (TOML) [default: config/study-apex.toml if present, else the built-in copy].
    #[arg(long, value_name = "FILE")]
    pub schedule: Option<PathBuf>,
    /// Terrain seed [default: the config's sim.seed].
    #[arg(long)]
    pub seed: Option<u64>,
    /// Print a JSON summary as the last line of stdout.
    #[arg(long)]
    pub json: bool,
    /// Output directory for CSV and PNG files [default: out/study-2d/].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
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

pub fn run(args: StudyArgs) -> Result<(), CliError> {
    match args.study {
        Study::Apex(a) => study::apex::run(&a),
        Study::Robustness(a) => study::robustness::run(&a),
        Study::Reach(a) => study::reach::run(&a),
        Study::Tracking(a) => study::tracking::run(&a),
        Study::TwoD(a) => study::twod::run(&a),
    }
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
    fn grid_refuses_bad_shapes() {
        for s in ["36", "1x5", "x3", "3x", "-3x3", "3x3x3", "3x501", "a x b"] {
            assert!(parse_grid(s).is_err(), "{s} accepted");
        }
    }
}
