//! `hopper study montecarlo`: N robots drawn from a realism profile's ranges, each run on the
//! base apex schedule under each controller (which keeps believing the model config, or with
//! `identify` learns γ, b1, f1 and k online from it as `hopper study identify` does); the
//! distribution of AE and SSE per controller, a CDF plot, and what the worst robots drew.
//!
//! Robot i is drawn from its own random stream (the profile's seed, stream i), so a robot is the
//! same whichever shard runs it: `--shard K/N` runs robots i with i mod N = K − 1 and writes
//! their rows; `merge` joins the shards' CSVs into the one summary a single run would print.

use crate::closed_loop::{self, LoopSetup, ScheduleRun};
use crate::output::{self, Csv};
use crate::plot::{self, Legend, Panel, Series, Style};
use crate::progress::Progress;
use crate::schedule::Schedule;
use crate::{Common, StudyError};
use control::controller::ControllerKind;
use plant_sim::realism::Profile;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde_json::json;
use std::path::{Path, PathBuf};

/// What `montecarlo::run` takes.
#[derive(Debug, Clone)]
pub struct MonteCarloOptions {
    pub robots: usize,
    /// One controller, or all three.
    pub controller: Option<ControllerKind>,
    /// `(k, n)`: this is shard k of n (1-based).
    pub shard: Option<(usize, usize)>,
    /// Each robot learns its parameters online from the config's belief
    /// ([`crate::identify::learn`]), its controller rebuilt on the estimate at every apex.
    pub identify: bool,
    /// The schedule, terrain seed and realism profile (`None`: config/realism/robot.toml).
    pub run: ScheduleRun,
}

/// One robot's run under one controller.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotRun {
    pub robot: usize,
    pub ae_pct: f64,
    pub sse: f64,
    pub plan_fallbacks: usize,
    pub stalled: bool,
    /// The value each ranged key drew, in the profile's order.
    pub drawn: Vec<f64>,
}

/// The distribution over the robots of one controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Summary {
    pub robots: usize,
    pub ae_median_pct: f64,
    pub ae_p95_pct: f64,
    pub ae_max_pct: f64,
    pub sse_p95: f64,
}

const KINDS: [ControllerKind; 3] = [
    ControllerKind::Ff,
    ControllerKind::Efl,
    ControllerKind::FfEfl,
];

/// Runs the study `args` asks for.
pub fn run(args: &MonteCarloOptions) -> Result<(), StudyError> {
    check(args)?;
    let cfg = super::load_config(&args.run.common)?;
    let profile = Profile::named(args.run.realism.as_deref())
        .map_err(|e| StudyError::Input(e.to_string()))?;
    let kinds: Vec<ControllerKind> = args.controller.map_or(KINDS.to_vec(), |k| vec![k]);
    let robots: Vec<usize> = (0..args.robots)
        .filter(|i| args.shard.is_none_or(|(k, n)| i % n == k - 1))
        .collect();
    let dir = output::out_dir(args.run.common.out.as_deref(), "montecarlo")?;
    let keys = profile.ranged_keys();
    let started = std::time::Instant::now();
    let progress = Progress::new("montecarlo runs", robots.len() * kinds.len());
    let mut files = Vec::new();
    let mut lines = Vec::new();
    // The schedule and the setup once; each robot brings its own realism, each pass its kind.
    let scheduled = ScheduleRun {
        realism: None,
        ..args.run.clone()
    };
    let (base, schedule) = LoopSetup::from_options(&scheduled, cfg)?;
    for &kind in &kinds {
        let setup = LoopSetup { kind, ..base };
        let runs: Vec<RobotRun> = robots
            .par_iter()
            .map(|&i| {
                let r = robot_run(&setup, &schedule, &profile, i, args.identify);
                progress.tick();
                r
            })
            .collect::<Result<_, _>>()?;
        let csv = dir.join(csv_name(kind, args.shard));
        rows_csv(&keys, &runs).write(&csv)?;
        files.push(csv);
        if args.shard.is_none() {
            files.push(report(&dir, kind, &keys, &runs)?);
        }
        lines.push((kind, summary(&runs)));
    }
    let elapsed_s = started.elapsed().as_secs_f64();
    output::report_files(&files);
    if args.run.common.json {
        for (kind, s) in lines {
            let mut v = summary_json(kind, &s, Some(elapsed_s));
            v["identify"] = json!(args.identify);
            output::print_json(&v);
        }
    }
    Ok(())
}

fn check(args: &MonteCarloOptions) -> Result<(), StudyError> {
    if args.robots == 0 {
        return Err(StudyError::Input("--robots: must be at least 1".into()));
    }
    if let Some((k, n)) = args.shard
        && !(n >= 1 && (1..=n).contains(&k))
    {
        return Err(StudyError::Input(format!(
            "--shard {k}/{n}: must be K/N with 1 <= K <= N"
        )));
    }
    Ok(())
}

/// Robot `i` of `profile` under the setup's controller, learning with `identify`.
fn robot_run(
    setup: &LoopSetup,
    schedule: &Schedule,
    profile: &Profile,
    i: usize,
    identify: bool,
) -> Result<RobotRun, StudyError> {
    let mut rng = ChaCha8Rng::seed_from_u64(profile.seed);
    rng.set_stream(i as u64);
    let drawn = profile.draw(&mut rng, profile.seed.wrapping_add(i as u64));
    let setup = LoopSetup {
        realism: drawn.realism,
        ..*setup
    };
    let r = if identify {
        crate::identify::learn(&setup, schedule, setup.kind, setup.believed)?.result
    } else {
        closed_loop::run(&setup, schedule)?
    };
    Ok(RobotRun {
        robot: i,
        ae_pct: r.ae_pct(),
        sse: r.sse(),
        plan_fallbacks: r.fallbacks(),
        stalled: r.stalled_at.is_some(),
        drawn: drawn.values.iter().map(|(_, v)| *v).collect(),
    })
}

fn csv_name(kind: ControllerKind, shard: Option<(usize, usize)>) -> String {
    match shard {
        Some((k, n)) => format!("montecarlo-{}-shard-{k}-of-{n}.csv", kind.name()),
        None => format!("montecarlo-{}.csv", kind.name()),
    }
}

const COLUMNS: [&str; 5] = ["robot", "ae_pct", "sse", "plan_fallbacks", "stalled"];

fn rows_csv(keys: &[&str], runs: &[RobotRun]) -> Csv {
    let mut csv = Csv::new(&[&COLUMNS[..], keys].concat());
    for r in runs {
        let first = [
            r.robot as f64,
            r.ae_pct,
            r.sse,
            r.plan_fallbacks as f64,
            f64::from(u8::from(r.stalled)),
        ];
        csv.row(&[&first[..], &r.drawn[..]].concat());
    }
    csv
}

/// The value at fraction `q` of the sorted `v` (nearest rank).
fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let rank = (q * sorted.len() as f64).ceil().max(1.0) as usize;
    sorted[rank.min(sorted.len()) - 1]
}

fn sorted(v: impl Iterator<Item = f64>) -> Vec<f64> {
    let mut v: Vec<f64> = v.collect();
    v.sort_by(f64::total_cmp);
    v
}

pub fn summary(runs: &[RobotRun]) -> Summary {
    let ae = sorted(runs.iter().map(|r| r.ae_pct));
    let sse = sorted(runs.iter().map(|r| r.sse));
    Summary {
        robots: runs.len(),
        ae_median_pct: quantile(&ae, 0.5),
        ae_p95_pct: quantile(&ae, 0.95),
        ae_max_pct: ae.last().copied().unwrap_or(f64::NAN),
        sse_p95: quantile(&sse, 0.95),
    }
}

fn summary_json(kind: ControllerKind, s: &Summary, elapsed_s: Option<f64>) -> serde_json::Value {
    let mut v = json!({
        "controller": kind.name(),
        "robots": s.robots,
        "ae_median_pct": s.ae_median_pct,
        "ae_p95_pct": s.ae_p95_pct,
        "ae_max_pct": s.ae_max_pct,
        "sse_p95": s.sse_p95,
    });
    if let Some(e) = elapsed_s {
        v["elapsed_s"] = json!(e);
    }
    v
}

/// Prints one controller's distribution and its worst robots; draws its CDF. The PNG's path.
fn report(
    dir: &Path,
    kind: ControllerKind,
    keys: &[&str],
    runs: &[RobotRun],
) -> Result<PathBuf, StudyError> {
    let s = summary(runs);
    println!(
        "{}: {} robots: AE median {:.3} %, p95 {:.3} %, worst {:.3} %; SSE p95 {:.4}",
        kind.name(),
        s.robots,
        s.ae_median_pct,
        s.ae_p95_pct,
        s.ae_max_pct,
        s.sse_p95
    );
    let fell_back: usize = runs.iter().filter(|r| r.plan_fallbacks > 0).count();
    if fell_back > 0 {
        println!(
            "  {fell_back} robots had stances on the fallback (no plan from the measured state)"
        );
    }
    let mut worst: Vec<&RobotRun> = runs.iter().collect();
    worst.sort_by(|a, b| b.ae_pct.total_cmp(&a.ae_pct));
    for r in worst.iter().take(3) {
        let drew: Vec<String> = keys
            .iter()
            .zip(&r.drawn)
            .map(|(k, v)| format!("{k} = {v:.4}"))
            .collect();
        println!(
            "  robot {} (AE {:.3} %): {}",
            r.robot,
            r.ae_pct,
            drew.join(", ")
        );
    }
    let png = dir.join(format!("montecarlo-{}.png", kind.name()));
    draw_cdf(&png, kind, runs, &s)?;
    Ok(png)
}

fn draw_cdf(
    path: &Path,
    kind: ControllerKind,
    runs: &[RobotRun],
    s: &Summary,
) -> Result<(), StudyError> {
    let ae = sorted(runs.iter().map(|r| r.ae_pct));
    let n = ae.len() as f64;
    let cdf: Vec<(f64, f64)> = ae
        .iter()
        .enumerate()
        .map(|(i, &a)| (a, (i + 1) as f64 / n))
        .collect();
    let p95 = vec![(s.ae_p95_pct, 0.0), (s.ae_p95_pct, 1.0)];
    let panel = Panel::new(
        &format!(
            "{}: AE over {} robots (median {:.3} %, p95 {:.3} %)",
            kind.name(),
            s.robots,
            s.ae_median_pct,
            s.ae_p95_pct
        ),
        "AE (%)",
        "fraction of robots",
        vec![
            Series::new("CDF", cdf, Style::LineDot, plot::RED),
            Series::new("p95", p95, Style::Dashed, plot::GREY),
        ],
    )
    .legend_at(Legend::LowerRight);
    plot::panels_png(path, "", &[panel], (900, 600)).map_err(|e| output::plot_error(path, e))
}

/// What `montecarlo::merge` takes: the shards' CSV files (or folders holding them).
#[derive(Debug, Clone)]
pub struct MergeOptions {
    pub inputs: Vec<PathBuf>,
    pub common: Common,
}

/// Joins shard CSVs (one controller per file name) into the summary and plots of one run.
pub fn merge(args: &MergeOptions) -> Result<(), StudyError> {
    let dir = output::out_dir(args.common.out.as_deref(), "montecarlo")?;
    let mut files = Vec::new();
    for kind in KINDS {
        let shards = shard_files(&args.inputs, kind)?;
        if shards.is_empty() {
            continue;
        }
        let (keys, runs) = read_shards(&shards)?;
        let keys: Vec<&str> = keys.iter().map(String::as_str).collect();
        let csv = dir.join(csv_name(kind, None));
        rows_csv(&keys, &runs).write(&csv)?;
        files.push(csv);
        files.push(report(&dir, kind, &keys, &runs)?);
        if args.common.json {
            output::print_json(&summary_json(kind, &summary(&runs), None));
        }
    }
    if files.is_empty() {
        return Err(StudyError::Input(
            "merge: no montecarlo-<controller>-shard-K-of-N.csv among the inputs".into(),
        ));
    }
    output::report_files(&files);
    Ok(())
}

/// The shard files of `kind` among `inputs` (files, or folders searched one level deep).
fn shard_files(inputs: &[PathBuf], kind: ControllerKind) -> Result<Vec<PathBuf>, StudyError> {
    let prefix = format!("montecarlo-{}-shard-", kind.name());
    let mut out = Vec::new();
    for input in inputs {
        let candidates: Vec<PathBuf> = if input.is_dir() {
            std::fs::read_dir(input)
                .map_err(|e| StudyError::Input(format!("{}: {e}", input.display())))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .collect()
        } else if input.exists() {
            vec![input.clone()]
        } else {
            return Err(StudyError::Input(format!(
                "{}: no such file or folder",
                input.display()
            )));
        };
        out.extend(candidates.into_iter().filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with(&prefix) && n.ends_with(".csv"))
        }));
    }
    out.sort();
    Ok(out)
}

/// The rows of every shard, checked: one header, each robot once, every field a number.
fn read_shards(files: &[PathBuf]) -> Result<(Vec<String>, Vec<RobotRun>), StudyError> {
    let mut header: Option<String> = None;
    let mut runs: Vec<RobotRun> = Vec::new();
    for f in files {
        let name = f.display().to_string();
        let text =
            std::fs::read_to_string(f).map_err(|e| StudyError::Input(format!("{name}: {e}")))?;
        let mut lines = text.lines();
        let head = lines.next().unwrap_or_default().to_string();
        match &header {
            Some(h) if *h != head => {
                return Err(StudyError::Input(format!(
                    "{name}: its columns differ from the other shards'"
                )));
            }
            None if !head.starts_with(&COLUMNS.join(",")) => {
                return Err(StudyError::Input(format!(
                    "{name}: not a montecarlo CSV (header {head:?})"
                )));
            }
            _ => header = Some(head),
        }
        for (n, line) in lines.enumerate() {
            let run = parse_row(line).ok_or_else(|| {
                StudyError::Input(format!("{name}:{}: not a row of numbers: {line:?}", n + 2))
            })?;
            if runs.iter().any(|r| r.robot == run.robot) {
                return Err(StudyError::Input(format!(
                    "{name}: robot {} is in two shards",
                    run.robot
                )));
            }
            runs.push(run);
        }
    }
    runs.sort_by_key(|r| r.robot);
    let keys = header
        .unwrap_or_default()
        .split(',')
        .skip(COLUMNS.len())
        .map(str::to_string)
        .collect();
    Ok((keys, runs))
}

fn parse_row(line: &str) -> Option<RobotRun> {
    let v: Vec<f64> = line
        .split(',')
        .map(|x| x.parse().ok())
        .collect::<Option<_>>()?;
    if v.len() < COLUMNS.len() || v[0] < 0.0 || v[0].fract() != 0.0 {
        return None;
    }
    Some(RobotRun {
        robot: v[0] as usize,
        ae_pct: v[1],
        sse: v[2],
        plan_fallbacks: v[3] as usize,
        stalled: v[4] != 0.0,
        drawn: v[COLUMNS.len()..].to_vec(),
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report
mod tests {
    use super::*;

    fn run_of(robot: usize, ae_pct: f64) -> RobotRun {
        RobotRun {
            robot,
            ae_pct,
            sse: ae_pct / 10.0,
            plan_fallbacks: 0,
            stalled: false,
            drawn: vec![0.9],
        }
    }

    #[test]
    fn the_summary_takes_nearest_rank_percentiles() {
        let runs: Vec<RobotRun> = (0..20).map(|i| run_of(i, (20 - i) as f64)).collect();
        let s = summary(&runs);
        assert_eq!(
            (s.robots, s.ae_median_pct, s.ae_p95_pct, s.ae_max_pct),
            (20, 10.0, 19.0, 20.0)
        );
        assert_eq!(s.sse_p95, 1.9);
    }

    #[test]
    fn shards_merge_back_to_the_rows_and_a_robot_twice_is_refused() {
        let dir = std::env::temp_dir().join(format!("hopper-mc-merge-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let keys = ["drive.screw_efficiency"];
        let a = dir.join("montecarlo-ff-shard-1-of-2.csv");
        let b = dir.join("montecarlo-ff-shard-2-of-2.csv");
        rows_csv(&keys, &[run_of(0, 1.0), run_of(2, 3.0)])
            .write(&a)
            .unwrap();
        rows_csv(&keys, &[run_of(1, 2.0)]).write(&b).unwrap();
        let files = shard_files(std::slice::from_ref(&dir), ControllerKind::Ff).unwrap();
        let (k, runs) = read_shards(&files).unwrap();
        assert_eq!(k, ["drive.screw_efficiency"]);
        assert_eq!(runs, vec![run_of(0, 1.0), run_of(1, 2.0), run_of(2, 3.0)]);
        rows_csv(&keys, &[run_of(2, 3.0)]).write(&b).unwrap();
        let e = read_shards(&files).unwrap_err().to_string();
        assert!(e.contains("robot 2 is in two shards"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
