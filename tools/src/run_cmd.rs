//! `hopper run`: start hopper-sim, hopper-planner and hopperd, hop N times, print a summary.
//!
//! The stack is the launcher crate's: three child processes in their own process groups with
//! PR_SET_PDEATHSIG, so none outlives this command even when it is killed; Ctrl-C (SIGINT) or
//! SIGTERM stops them in order (hopperd first: zero current, drives idle) and prints what was
//! made so far. The hops are the launcher's records (plan + apex event joined by stance id) and
//! AE is the in-process study's metric (docs/hopper-model.md §5).
//!
//! Defaults make `cargo run --release -p tools --bin hopper -- run` work on a fresh clone with
//! nothing installed: the shm bus `shm:hopper-run-<pid>` (no kernel CAN), lock-step (no
//! real-time rights needed, deterministic: the study's hops exactly), FF+EFL, 30 hops of the
//! study schedule (config/study-apex.toml, embedded) from its start apex on the config's seeded
//! terrain. `--config` takes a hopperd config (used as it is) or a model config (the embedded
//! hopperd and CAN configs with that model: `--config config/hopper-2d.toml` runs the planar
//! robot, which hops forward; the summary then gives its mean forward speed). Without
//! `--config` or with a model config, runs against the simulator use the embedded configs with
//! the simulated drive watchdog at 0.5 s instead of 50 ms (lock-step stands still while hopperd is
//! silent, but the watchdog runs on the wall clock: a loaded machine's stall of 50 ms would trip
//! it) and, in real time, an encoder staleness of 50 cycles instead of 5 (a stall is then seen in
//! the wake-up latency and deadline misses instead of ending the run); on a real bus the configs
//! are used as they are. A real bus is any SocketCAN interface the kernel does not call vcan
//! (launcher::arming): no simulator, no `--allow-non-rt`, the drives checked first and armed
//! only with `--arm` or `arm` typed at the terminal (run/robot.rs). Run from cargo (`CARGO` is set), it first runs
//! `cargo build -p plant-sim -p daemon -p planner --bins` in the same profile so the three
//! executables exist and are current (≈ 1 s when they are); otherwise it looks for them
//! (launcher::binaries) and, when they are missing, says which command builds them.

use crate::cli_error::CliError;
use clap::Args;
use control::HopperConfig;
use control::controller::ControllerKind;
use control::efl::EflOrder;
use control::receding::FfHorizon;
use launcher::arming::{Arming, BusKind};
use launcher::binaries::{BUILD_COMMAND, Binaries};
use launcher::config::{ModelText, write_relaxed_config_with_model};
use launcher::hops::{Hop, ae_pct};
use launcher::stack::{LaunchError, Progress, Stack, StackReport, StackSpec, Timing};
use proc_rt::signals;
use serde_json::json;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use studies::schedule::{BUILT_IN, Schedule};

#[path = "run/from_rest.rs"]
mod from_rest;
#[path = "run/robot.rs"]
mod robot;
#[path = "run/summary.rs"]
mod summary;
use summary::{figures, print_summary, show};

#[derive(Debug, Args)]
pub struct RunArgs {
    /// Bus: `shm:<name>` (default `shm:hopper-run-<pid>`), a vcan interface (the simulator on
    /// SocketCAN), or a real CAN interface (any the kernel does not call vcan: the robot; no
    /// simulator, real time only, the drives checked first and armed only with --arm or a
    /// confirmation typed at the terminal).
    #[arg(long)]
    pub bus: Option<String>,
    /// On a real bus: arm the drives once they passed the hw check, without asking. Without it
    /// hopper run asks at a terminal, and refuses when there is none.
    #[arg(long)]
    pub arm: bool,
    /// A hopperd config (config/hopperd.toml, config/hopperd-2d.toml: used as it is, the
    /// simulator takes the model and CAN files it names) or a model config (config/hopper-c.toml,
    /// config/hopper-2d.toml: run on the embedded hopperd and CAN configs, the planar layout for
    /// a planar model); default: the embedded configs.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Stance controller.
    #[arg(long, value_enum, default_value_t = ControllerKind::FfEfl)]
    pub controller: ControllerKind,
    /// Hops to make before stopping.
    #[arg(long, default_value_t = 30, value_parser = clap::value_parser!(u32).range(1..=10_000))]
    pub hops: u32,
    /// The simulator on the wall clock at 1 kHz (hopperd real time, SCHED_FIFO when allowed).
    #[arg(long, conflicts_with = "lockstep")]
    pub realtime: bool,
    /// The simulator advances one period per command of hopperd (the default on shm and vcan).
    #[arg(long)]
    pub lockstep: bool,
    /// Apex schedule (the format of config/study-apex.toml); default: the study's, embedded.
    #[arg(long, conflicts_with = "no_schedule")]
    pub schedule: Option<PathBuf>,
    /// No schedule: hopperd holds its config's controller.initial_apex_m (the simulator starts
    /// there) and `hopper cmd apex H` changes the target.
    #[arg(long)]
    pub no_schedule: bool,
    /// Start from standstill: the simulated robot stands at rest on its foot, and hopperd,
    /// armed and still, begins a launch stance planned from the resting state
    /// (`hopperd --launch-from-rest`); hops count from the first flight.
    #[arg(long)]
    pub from_rest: bool,
    /// Terrain seed of the simulator (default: the model config's sim.seed).
    #[arg(long)]
    pub seed: Option<u64>,
    /// The simulated robot's realism profile, checked here and given to hopper-sim: a file like
    /// config/realism/robot.toml (current loop, encoder counts and PLL, bus latency and losses,
    /// mechanics off nominal) or `robot` / `ideal`, the embedded copies [default: robot; `ideal`
    /// is the model itself, the paper's idealised robot]. Not on a real bus (the robot is real).
    #[arg(long, value_name = "FILE|robot|ideal")]
    pub realism: Option<PathBuf>,
    /// hopperd without its state observer: the controller and the planner get the drives'
    /// estimates as they come (an ablation; on the `ideal` robot it is off anyway, its readings
    /// are its state).
    #[arg(long)]
    pub no_observer: bool,
    /// hopper-planner with the learned foot sink even beside the apex trim (by default it is
    /// learned only where the trim is off, `--no-trim-apex`; the trim learns
    /// the pad's share of each miss itself).
    #[arg(long, conflicts_with = "no_learn_sink")]
    pub learn_sink: bool,
    /// hopper-planner without the learned foot sink: each stance planned on the ground its
    /// touchdown sample reads (an ablation; on the `ideal` robot it is off anyway, its touchdown
    /// is seen on the floor itself).
    #[arg(long)]
    pub no_learn_sink: bool,
    /// hopper-planner without the apex trim: each stance aimed at hopperd's target as the model
    /// plans it (an ablation; on the `ideal` robot it is off anyway, the FF is exact there).
    #[arg(long)]
    pub no_trim_apex: bool,
    /// How the FF plans a stance (hopperd's `controller.ff_horizon`): `one-shot` (the paper:
    /// at touchdown), `receding` (hopper-planner solves it again during the stance from the
    /// state hopperd observes), or `auto`: receding for the FF alone, one-shot under the EFL
    /// [default: hopperd.toml's, auto; on the `ideal` robot one-shot, as the study has it].
    #[arg(long, value_enum, value_name = "auto|one-shot|receding")]
    pub ff: Option<FfHorizon>,
    /// hopperd's EFL order: 5 (with the drives' current loop, docs/model.md §5) or 4 (the
    /// paper's) [default: the config's controller.efl_order, 5; 4 on a simulated robot whose
    /// drives have no current loop, as `ideal`].
    #[arg(long, value_enum, value_name = "4|5")]
    pub efl_order: Option<EflOrder>,
    /// hopper-planner's online identification of the actuator (γ, b1, f1 from hopper/state): on,
    /// each stance is planned, and followed by hopperd's EFL, on the estimate at the last apex;
    /// the estimate is published on hopper/model (`hopper tap` shows it).
    #[arg(long, value_enum, default_value_t = OnOff::Off, value_name = "on|off")]
    pub identify: OnOff,
    /// The planner's starting belief of γ, b1 and f1: an identified.toml (the format `hopper
    /// model show-identified` reads), e.g. a wrong friction to watch --identify on converge.
    /// Checked here, then copied into the run's own state directory (the file is not changed).
    /// Default: the model config's values.
    #[arg(long, value_name = "FILE", conflicts_with = "state_dir")]
    pub model_file: Option<PathBuf>,
    /// The planner's state directory: its identified.toml is the starting belief (when valid)
    /// and the estimate is saved there (with --identify on). Default: none.
    #[arg(long, value_name = "DIR")]
    pub state_dir: Option<PathBuf>,
    /// Give up when the hops are not made within this many seconds (default: 60 + 2 per hop).
    #[arg(long)]
    pub timeout_s: Option<f64>,
    /// Do not build the executables first, even when run from cargo.
    #[arg(long)]
    pub no_build: bool,
    /// Print the summary's figures as one JSON object on the last line.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum OnOff {
    On,
    Off,
}

/// hopper-planner's arguments for `--identify`, `--model-file` and `--state-dir`; a model file
/// is checked (a clear error naming it and the key) and copied into `scratch`'s state directory.
fn planner_args(
    args: &RunArgs,
    model: &control::ModelParams,
    scratch: &Path,
) -> Result<Vec<String>, CliError> {
    let on_off = if args.identify == OnOff::On {
        "on"
    } else {
        "off"
    };
    let mut out = vec!["--identify".to_string(), on_off.to_string()];
    let dir = match (&args.model_file, &args.state_dir) {
        (Some(file), _) => {
            let shown = file.display().to_string();
            let text = std::fs::read_to_string(file)
                .map_err(|e| CliError::Input(format!("--model-file {shown}: {e}")))?;
            control::identified::Identified::parse(
                &text,
                &shown,
                &control::identify::EstimatorParams::DEFAULT.bounds_for(model),
            )
            .map_err(|e| CliError::Input(format!("--model-file: {e}")))?;
            let dir = scratch.join("planner-state");
            std::fs::create_dir_all(&dir)
                .and_then(|_| std::fs::write(dir.join(control::identified::FILE_NAME), text))
                .map_err(|e| CliError::Runtime(format!("copying --model-file: {e}")))?;
            Some(dir)
        }
        (None, Some(dir)) => Some(dir.clone()),
        (None, None) => None,
    };
    if let Some(d) = dir {
        out.extend(["--state-dir".to_string(), d.display().to_string()]);
    }
    Ok(out)
}

/// Against the simulator on the embedded configs: the simulated drives' watchdog and, in real
/// time, the encoder staleness in cycles; and the robot's (config/can.toml, config/hopperd.toml).
const SIM_WATCHDOG_S: f64 = 0.5;
const SIM_STALE_CYCLES: u32 = 50;
const ROBOT_WATCHDOG_S: f64 = 0.05;
const ROBOT_STALE_CYCLES: u32 = 5;

/// What `--config` named.
enum Chosen {
    /// No `--config`: the embedded configs (Hopper C).
    Embedded,
    /// A hopperd config, used as it is (with the model and CAN files it names).
    Daemon(PathBuf),
    /// A model file (config/hopper-c.toml, config/hopper-2d.toml): run on the embedded hopperd
    /// and CAN configs with this model, as without `--config` (the planar CAN layout for a
    /// planar model).
    Model(String),
}

/// The `--config` file and the model it comes to.
struct Configs {
    chosen: Chosen,
    model: HopperConfig,
}

impl Configs {
    fn read(path: Option<&Path>) -> Result<Self, CliError> {
        let Some(path) = path else {
            return Ok(Self {
                chosen: Chosen::Embedded,
                model: HopperConfig::HOPPER_C,
            });
        };
        let text = std::fs::read_to_string(path)
            .map_err(|e| CliError::Input(format!("--config {}: {e}", path.display())))?;
        if is_model_config(&text) {
            let model = control::config::parse_config(&text, &path.display().to_string())
                .map_err(|e| CliError::Input(e.to_string()))?;
            return Ok(Self {
                chosen: Chosen::Model(text),
                model,
            });
        }
        let stack = stack_config::load(Some(path)).map_err(|e| match e {
            stack_config::LoadError::Daemon(e) => CliError::Input(format!(
                "{e}\n(--config takes a hopperd config, like config/hopperd.toml, or a model \
                     config with [model], like config/hopper-c.toml)"
            )),
            e => CliError::Input(e.to_string()),
        })?;
        let model = stack.model;
        Ok(Self {
            chosen: Chosen::Daemon(path.to_path_buf()),
            model,
        })
    }

    /// hopperd's config for the stack: the one given, or one written to `scratch`.
    fn daemon_config(
        &self,
        scratch: &Path,
        timing: Timing,
        on_robot: bool,
    ) -> Result<Option<PathBuf>, CliError> {
        let (stale_cycles, watchdog_s) = match (on_robot, timing) {
            // The robot: its own limits, untouched.
            (true, _) => (ROBOT_STALE_CYCLES, ROBOT_WATCHDOG_S),
            // Lock-step stands still while hopperd is silent, but hopper-sim's drive watchdog
            // runs on the wall clock (50 ms): a loaded machine's stall would trip it.
            (false, Timing::Lockstep) => (ROBOT_STALE_CYCLES, SIM_WATCHDOG_S),
            // Real time against the simulator: a stall of a few ms is reported (wake-up
            // latency, deadline misses), not made a stale-encoder fault that ends the run.
            (false, Timing::Realtime) => (SIM_STALE_CYCLES, SIM_WATCHDOG_S),
        };
        let written = match &self.chosen {
            Chosen::Daemon(path) => return Ok(Some(path.clone())),
            Chosen::Embedded if on_robot => return Ok(None),
            Chosen::Embedded => {
                launcher::config::write_relaxed_config(scratch, stale_cycles, watchdog_s)
            }
            Chosen::Model(text) => {
                let model = ModelText {
                    toml: text,
                    planar: self.model.planar.is_some(),
                };
                write_relaxed_config_with_model(scratch, stale_cycles, watchdog_s, model)
            }
        };
        written
            .map(Some)
            .map_err(|e| CliError::Runtime(format!("cannot write the simulation config: {e}")))
    }
}

/// A model config has `[model]` and no `[rt]` (hopperd's configs have `[rt]` and name a model
/// file); anything else is read as a hopperd config, whose errors then say what is wrong.
fn is_model_config(text: &str) -> bool {
    text.parse::<toml::Table>()
        .is_ok_and(|t| t.contains_key("model") && !t.contains_key("rt"))
}

/// The schedule file for hopperd and the schedule: the one given, or the embedded study
/// schedule written to `scratch`.
fn schedule(
    args: &RunArgs,
    model: &HopperConfig,
    scratch: &Path,
) -> Result<(PathBuf, Schedule), CliError> {
    let (l0, terrain) = (model.model.l0_m, model.sim.terrain_amplitude_m);
    if let Some(p) = &args.schedule {
        let s = Schedule::load(Some(p), l0, terrain)?;
        return Ok((p.clone(), s));
    }
    let s = Schedule::parse(BUILT_IN, "the embedded config/study-apex.toml", l0, terrain)?;
    let path = scratch.join("study-apex.toml");
    std::fs::write(&path, BUILT_IN)
        .map_err(|e| CliError::Runtime(format!("cannot write {}: {e}", path.display())))?;
    Ok((path, s))
}

fn timing(args: &RunArgs, on_robot: bool) -> Result<Timing, CliError> {
    if on_robot && args.lockstep {
        return Err(CliError::Input(
            "--lockstep needs the simulator, which is never started on a real bus: use --realtime"
                .into(),
        ));
    }
    Ok(if args.realtime || on_robot {
        Timing::Realtime
    } else {
        Timing::Lockstep
    })
}

/// The stack to start, the model it runs (for the summary), the schedule's targets and what
/// the kernel says the bus is.
struct RunPlan {
    spec: StackSpec,
    model: HopperConfig,
    targets_m: Vec<f64>,
    bus_kind: BusKind,
}

fn spec(args: &RunArgs, scratch: &Path) -> Result<RunPlan, CliError> {
    let bus = args
        .bus
        .clone()
        .unwrap_or_else(|| format!("shm:hopper-run-{}", std::process::id()));
    // Asked of the kernel, never read from the name (launcher::arming).
    let bus_kind =
        launcher::arming::kernel_bus_kind(&bus).map_err(|e| CliError::Input(e.to_string()))?;
    let on_robot = bus_kind.is_real();
    match &bus_kind {
        BusKind::Real { why } if !args.arm && !robot::at_terminal() => {
            return Err(robot::no_intent(&bus, why));
        }
        BusKind::SharedMemory | BusKind::Virtual if args.arm => {
            return Err(CliError::Input(format!(
                "--arm is for a real bus; on {bus} (simulated) hopperd arms itself"
            )));
        }
        _ => {}
    }
    let kind = args.controller;
    let configs = Configs::read(args.config.as_deref())?;
    let model = configs.model;
    let timing = timing(args, on_robot)?;
    let mut spec = match timing {
        Timing::Realtime => StackSpec::realtime(&bus),
        Timing::Lockstep => StackSpec::new(&bus),
    };
    spec.controller = Some(kind);
    spec.config = configs.daemon_config(scratch, timing, on_robot)?;
    let (schedule, mut targets_m, start_apex_m) = if args.no_schedule {
        let held = stack_config::load(spec.config.as_deref())
            .map_err(|e| CliError::Input(e.to_string()))?
            .daemon
            .controller
            .initial_apex_m;
        (None, vec![held], held)
    } else {
        let (path, sched) = schedule(args, &model, scratch)?;
        (Some(path), sched.apex_m, sched.initial_apex_m)
    };
    let schedule = if args.from_rest {
        let (path, all) = from_rest::schedule(&model, &targets_m, scratch)?;
        targets_m = all;
        Some(path)
    } else {
        schedule
    };
    spec.schedule = schedule;
    spec.start_apex_m = Some(start_apex_m);
    spec.from_rest = args.from_rest;
    spec.seed = Some(args.seed.unwrap_or(model.sim.seed));
    spec.start_sim = !on_robot;
    // On a real bus hopperd keeps its real-time checks and starts disarmed until a person
    // says otherwise (robot::operator_arming).
    spec.allow_non_rt = !on_robot;
    if on_robot {
        spec.arming = Arming::Off;
    }
    spec.realism = realism(args, on_robot)?;
    spec.observer = observer(args, &spec);
    spec.learn_sink = learn_sink(args, &spec);
    spec.trim_apex = trim_apex(args, &spec);
    spec.ff_horizon = ff_horizon(args, &spec);
    spec.efl_order = efl_order(args, &spec);
    spec.planner_args = planner_args(args, &model.model, scratch)?;
    targets_m.truncate(args.hops as usize);
    Ok(RunPlan {
        spec,
        model: configs.model,
        targets_m,
        bus_kind,
    })
}

/// On a real bus: the interface and the drives checked, then a person's intent to arm
/// (run/robot.rs); elsewhere nothing to do.
fn arm_on_real_bus(args: &RunArgs, plan: &mut RunPlan) -> Result<(), CliError> {
    let BusKind::Real { why } = &plan.bus_kind else {
        return Ok(());
    };
    let run = robot::RealRun {
        bus: &plan.spec.bus,
        why,
        config: plan.spec.config.as_deref(),
        hops: args.hops as usize,
        targets_m: &plan.targets_m,
    };
    plan.spec.arming = robot::check_and_ask(&run, args.arm)?;
    Ok(())
}

/// Which robot the run drives: the simulated one with its realism profile (one started from rest
/// on the rigid ground, said), or the real one.
fn robot_line(spec: &StackSpec) -> String {
    if !spec.start_sim {
        return "the real robot".into();
    }
    let profile = spec
        .realism
        .as_deref()
        .map_or(plant_sim::realism::DEFAULT_PROFILE.into(), |p| {
            p.display().to_string()
        });
    // hopper-sim's own choice (its stderr is not shown): the rigid ground under a robot started
    // from rest.
    let notice = plant_sim::realism::Profile::nominal_at(spec.realism.as_deref())
        .ok()
        .and_then(|r| r.for_start(spec.from_rest).1);
    let ground = notice.map_or(String::new(), |n| format!(" ({n})"));
    format!("simulated robot, realism profile {profile}{ground}")
}

/// hopperd's observer: off with `--no-observer` and on the idealised simulated robot (whose
/// readings are its state, as the in-process study has it), else hopperd.toml's.
fn observer(args: &RunArgs, spec: &StackSpec) -> Option<bool> {
    (args.no_observer || simulates_ideal(spec)).then_some(false)
}

/// The planner's learned foot sink: off with `--no-learn-sink` and on the idealised simulated
/// robot (as the in-process study has it), on with `--learn-sink`, else the planner's default
/// (auto: learned where its apex trim is off).
fn learn_sink(args: &RunArgs, spec: &StackSpec) -> Option<bool> {
    if args.no_learn_sink || simulates_ideal(spec) {
        Some(false)
    } else {
        args.learn_sink.then_some(true)
    }
}

/// The planner's apex trim: off with `--no-trim-apex` and on the idealised simulated robot (as
/// the in-process study has it), else the planner's default (on).
fn trim_apex(args: &RunArgs, spec: &StackSpec) -> Option<bool> {
    (args.no_trim_apex || simulates_ideal(spec)).then_some(false)
}

/// hopperd's FF horizon: `--ff`, else one-shot on the idealised simulated robot (the paper's
/// FF, as `hopper study --ff auto` has it there), else hopperd.toml's.
fn ff_horizon(args: &RunArgs, spec: &StackSpec) -> Option<FfHorizon> {
    args.ff
        .or_else(|| simulates_ideal(spec).then_some(FfHorizon::OneShot))
}

/// hopperd's EFL order: `--efl-order`, else the fourth on a simulated robot whose drives have
/// no current loop (the idealised one: as the in-process study, whose controller then believes
/// no lag), else hopperd.toml's.
fn efl_order(args: &RunArgs, spec: &StackSpec) -> Option<EflOrder> {
    let no_loop = spec.start_sim
        && plant_sim::realism::Profile::nominal_at(spec.realism.as_deref())
            .is_ok_and(|r| !r.drive.enabled);
    args.efl_order.or(no_loop.then_some(EflOrder::Four))
}

/// The stack runs the simulator on the idealised robot.
fn simulates_ideal(spec: &StackSpec) -> bool {
    spec.start_sim
        && plant_sim::realism::Profile::nominal_at(spec.realism.as_deref())
            .is_ok_and(|r| r.is_ideal())
}

/// `--realism`, read and checked before anything starts (hopper-sim reads it again).
fn realism(args: &RunArgs, on_robot: bool) -> Result<Option<PathBuf>, CliError> {
    let Some(path) = &args.realism else {
        return Ok(None);
    };
    if on_robot {
        return Err(CliError::Input(
            "--realism: a realism profile is for the simulated robot; a real bus has the real one"
                .into(),
        ));
    }
    plant_sim::realism::Profile::named(Some(path)).map_err(|e| CliError::Input(e.to_string()))?;
    Ok(Some(path.clone()))
}

/// The executables: built first when run from cargo (unless --no-build), else found.
fn binaries(no_build: bool) -> Result<Binaries, CliError> {
    if !no_build && std::env::var_os("CARGO").is_some() {
        let release = !cfg!(debug_assertions);
        eprintln!(
            "hopper run: building the stack: {BUILD_COMMAND}{}",
            if release { " --release" } else { "" }
        );
        return Binaries::build(release).map_err(|e| CliError::Runtime(e.to_string()));
    }
    Binaries::find().map_err(|e| CliError::Runtime(e.to_string()))
}

/// One line of where the run stands.
fn progress_line(p: &Progress<'_>) -> String {
    let last = p.hops.last().map_or(String::new(), |h| {
        format!(
            "  apex {:.4} m (target {:.4})",
            h.record.achieved_apex_m, h.record.desired_apex_m
        )
    });
    let stats = p.stats.map_or(String::new(), |s| {
        format!(
            "  cycles {}  deadline misses {}",
            s.cycles, s.deadline_misses
        )
    });
    format!(
        "hop {}/{}{last}  AE {:.4} %{stats}  {:.1} s",
        p.hops.len(),
        p.want,
        ae_pct(p.hops),
        p.elapsed.as_secs_f64()
    )
}

enum Ending {
    Done,
    Interrupted,
    Failed(LaunchError),
}

/// Polls until the hops are made, the time is up, something fails, or a signal comes.
fn hop(stack: &mut Stack, want: usize, timeout: Duration) -> Ending {
    let tty = std::io::stderr().is_terminal();
    let every = if tty {
        Duration::from_millis(250)
    } else {
        Duration::from_secs(5)
    };
    let start = Instant::now();
    let mut next = start + every;
    loop {
        if signals::stop_requested() {
            return Ending::Interrupted;
        }
        let polled = stack.poll();
        say_warnings(stack, tty);
        if let Err(e) = polled {
            return Ending::Failed(e);
        }
        let done = stack.hops().len() >= want;
        if done || Instant::now() >= next {
            next += every;
            let line = progress_line(&Progress {
                hops: stack.hops(),
                want,
                stats: stack.stats(),
                elapsed: start.elapsed(),
            });
            if tty {
                eprint!("\r\x1b[2K{line}");
                if done {
                    eprintln!();
                }
            } else {
                eprintln!("{line}");
            }
        }
        if done {
            return Ending::Done;
        }
        if start.elapsed() >= timeout {
            return Ending::Failed(LaunchError::Timeout {
                got: stack.hops().len(),
                want,
                timeout,
            });
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// A stack that refused its input (a config error of the launcher or of a child, which exited
/// with 2) is bad input, exit 2; anything else a failure while running, exit 1.
fn launch_error(e: LaunchError) -> CliError {
    if e.is_input() {
        CliError::Input(e.to_string())
    } else {
        CliError::Runtime(e.to_string())
    }
}

/// hopperd's warnings (running without real-time setup, …) in this command's own output: they
/// would otherwise stay in hopperd's stderr, which nobody sees.
fn say_warnings(stack: &mut Stack, tty: bool) {
    let lines = stack.new_warnings();
    if lines.is_empty() {
        return;
    }
    if tty {
        eprint!("\r\x1b[2K");
    }
    for l in lines {
        eprintln!("hopper run: {l}");
    }
}

/// Says which child did not stop on SIGTERM, or stopped with a failure.
fn say_unclean_stops(report: &StackReport) {
    for c in [&report.hopperd, &report.planner, &report.sim]
        .into_iter()
        .flatten()
    {
        if c.killed {
            eprintln!(
                "hopper run: {} did not stop on SIGTERM within {:?} and was killed",
                c.name,
                launcher::stack::STOP_GRACE
            );
        } else if let Some(status) = c.status.filter(|s| !s.success()) {
            eprintln!("hopper run: {} exited with {status}", c.name);
        }
    }
}

fn print_table(hops: &[Hop]) {
    println!(" hop  stance  ground_mm  desired_m  achieved_m  error_mm  err/clear_%  u_ff_a  plan");
    for (i, h) in hops.iter().enumerate() {
        let r = &h.record;
        let plan = match (h.planned, h.record.fallback) {
            (_, true) => "fallback",
            (true, false) => "yes",
            (false, false) => "none",
        };
        println!(
            "{:4}  {:6}  {:9.2}  {:9.4}  {:10.4}  {:8.2}  {:11.3}  {:6.3}  {plan}",
            i + 1,
            h.stance_id,
            1e3 * r.ground_m,
            r.desired_apex_m,
            r.achieved_apex_m,
            1e3 * (r.achieved_apex_m - r.desired_apex_m),
            100.0 * r.relative_error(),
            r.u_ff_a,
        );
    }
}

pub fn run(args: RunArgs) -> Result<(), CliError> {
    launcher::quiet_ipc_logs();
    let scratch = std::env::temp_dir().join(format!("hopper-run-{}", std::process::id()));
    std::fs::create_dir_all(&scratch)
        .map_err(|e| CliError::Runtime(format!("cannot create {}: {e}", scratch.display())))?;
    let result = run_in(&args, &scratch);
    let _ = std::fs::remove_dir_all(&scratch);
    result
}

fn run_in(args: &RunArgs, scratch: &Path) -> Result<(), CliError> {
    let mut plan = spec(args, scratch)?;
    let want = args.hops as usize;
    let timeout = match args.timeout_s {
        Some(t) if t.is_finite() && t > 0.0 && t < 1e7 => Duration::from_secs_f64(t),
        Some(t) => {
            return Err(CliError::Input(format!(
                "--timeout-s must be > 0 s and finite, got {t}"
            )));
        }
        None => Duration::from_secs_f64(60.0 + 2.0 * want as f64),
    };
    let bins = binaries(args.no_build)?;
    arm_on_real_bus(args, &mut plan)?;
    let RunPlan { spec, model, .. } = plan;
    signals::install().map_err(CliError::Runtime)?;
    eprintln!(
        "hopper run: {} on {}, {} hops, controller {}, {}",
        match spec.timing {
            Timing::Lockstep => "lock-step",
            Timing::Realtime => "real time",
        },
        spec.bus,
        want,
        args.controller,
        robot_line(&spec)
    );
    let mut stack = Stack::start(&spec, &bins).map_err(launch_error)?;
    let ending = hop(&mut stack, want, timeout);
    let forward = model.planar.map(|p| {
        (
            stack.collector().forward_speed_m_per_s(),
            p.flight.xdot_ref_m_per_s,
        )
    });
    let report = stack.stop();
    say_unclean_stops(&report);
    print_table(&report.hops[..want.min(report.hops.len())]);
    let figures = figures(&report, want, spec.timing, forward.map(|f| f.0));
    if let Ok(v) = &figures {
        print_summary(&report, v);
        if let Some((speed, xdot_ref)) = forward {
            println!(
                "forward: mean hip speed {} m/s from the first touchdown (reference ẋ_r {xdot_ref} m/s)",
                show(&json!(speed))
            );
        }
    }
    match ending {
        Ending::Done => {}
        Ending::Interrupted => {
            return Err(CliError::Runtime(
                "interrupted; the stack was stopped".into(),
            ));
        }
        Ending::Failed(e) => return Err(launch_error(e)),
    }
    let v = figures?;
    if args.json {
        println!("{v}");
    }
    Ok(())
}
