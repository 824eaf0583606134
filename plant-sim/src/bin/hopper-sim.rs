//! hopper-sim: the robot's drives and encoders on a CAN bus, around the numerical plant.
//!
//! Real time (default): every encoder period (1 ms) on an absolute CLOCK_MONOTONIC deadline it
//! takes the frames that arrived, steps the plant and sends the nodes' frames.
//! Lock-step (`--lockstep`): it advances one period for each Set_Input_Torque to the actuator and
//! answers with one set of estimates: deterministic and as fast as the controller.
//!
//! A planar model config (config/hopper-2d.toml: `[leg]` and `[flight]`) runs the planar plant,
//! started at the apex at the flight law's ẋ_r and θ0 as `hopper study 2d` does, and emulates the
//! layout's leg-angle drive and boom encoder too (config/can-2d.toml).
//!
//! Exit codes: 0 after SIGINT/SIGTERM or `--duration-s`, 2 for bad input (arguments, config
//! files), 1 for a failure while running (the bus).

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use can_driver::layout::CanLayout;
use can_driver::{BusEvent, CanBus, open_bus};
use clap::Parser;
use control::HopperConfig;
use plant_sim::Terrain;
use plant_sim::emulator::clock::Deadlines;
use plant_sim::emulator::mounting::{self, MountedNode, OffsetError};
use plant_sim::emulator::{Emulator, EmulatorConfig, EmulatorStats, Injection, Outbox};
use plant_sim::realism::{Profile, RealRobot};
use proc_rt::args::HelperArgs;
use proc_rt::exit::{Failure, exit_code};
use proc_rt::signals;

/// Default starting apex: 6.6 cm of clearance over L0 = 0.534 m on flat ground (assumed).
const DEFAULT_START_APEX_M: f64 = 0.60;
/// Most frames taken from the bus in one real-time tick: a flood cannot stretch a tick beyond
/// its period; what is left waits in the (bounded, loss-counting) receive queue.
const MAX_RX_PER_TICK: usize = 512;
/// Real time: a late loop catches up (steps back to back) so that simulated time stays locked
/// to the wall clock, as the robot's physics would; only this many periods behind (a stall, not
/// jitter) does it give up and restart its deadlines from now.
const RESYNC_AFTER_PERIODS: u64 = 1000;
/// Ticks in a row whose receive failed before the bus is declared broken.
const MAX_FAILING_TICKS: u32 = 1000;

#[derive(Debug, Parser)]
#[command(
    name = "hopper-sim",
    about = "Emulates the hopper's drives and encoders (ODrive CANSimple) on a CAN bus"
)]
struct Args {
    /// Bus: `shm:<name>`, `vcan0`, `can0` (default: bus.spec of the CAN layout).
    #[arg(long)]
    bus: Option<String>,
    /// Model config (TOML, like config/hopper-c.toml, or config/hopper-2d.toml for the planar
    /// plant); default: the embedded Hopper C values.
    #[arg(long)]
    config: Option<PathBuf>,
    /// CAN layout (TOML, like config/can.toml); default: the embedded config/can.toml.
    #[arg(long)]
    can_config: Option<PathBuf>,
    /// Run on the wall clock with absolute 1 ms deadlines (the default).
    #[arg(long, conflicts_with = "lockstep")]
    realtime: bool,
    /// Advance one period per torque command received (deterministic).
    #[arg(long)]
    lockstep: bool,
    /// Terrain seed (default: sim.seed of the model config).
    #[arg(long)]
    seed: Option<u64>,
    /// Ground height per step uniform in ±this (default: sim.terrain_amplitude_m).
    #[arg(long)]
    terrain_amplitude_m: Option<f64>,
    /// Hip height of the starting apex, world frame.
    #[arg(long, default_value_t = DEFAULT_START_APEX_M)]
    start_apex_m: f64,
    /// Start standing at rest on the foot (carriage home, the spring compressed by the body's
    /// weight) instead of at an apex (1D robot only).
    #[arg(long, conflicts_with = "start_apex_m")]
    from_rest: bool,
    /// Stop after this much simulated time (default: run until SIGINT/SIGTERM).
    #[arg(long)]
    duration_s: Option<f64>,
    /// Realism profile at its nominal values: a file like config/realism/robot.toml (the drives'
    /// current loop, their encoders' counts and PLL estimates, the bus's latency and losses, the
    /// mechanics off the model's values), or `robot` / `ideal`, the embedded copies of
    /// config/realism/ [default: robot; `ideal` is the model itself].
    #[arg(long, value_name = "FILE|robot|ideal")]
    realism: Option<PathBuf>,
    /// Inject a fault at a simulated time, `KIND@SECONDS` (repeatable): axis-error, axis-idle,
    /// foreign-idle, motor-lost, heartbeat-stop, estimates-stop, nan-estimate, absurd-estimate, bus-off,
    /// bus-restart, error-frames (plant-sim/src/emulator/inject.rs says what each does).
    #[arg(long, value_name = "KIND@SECONDS")]
    inject: Vec<Injection>,
    /// Emulate a robot whose ROLE (actuator, leg_encoder, body_encoder) encoder reads zero
    /// METRES (model units) away from the CAN layout's offset_m: `ROLE=METRES`, repeatable.
    /// What `hopper calibrate` finds; hopperd and the tools read the layout as written.
    #[arg(long, value_name = "ROLE=METRES")]
    offset_error_m: Vec<OffsetError>,
    /// Emulate a robot whose ROLE counts the other way from the CAN layout's sign (for the
    /// actuator its motor turns the other way too), repeatable.
    #[arg(long, value_name = "ROLE")]
    flip_sign: Vec<MountedNode>,
    // `--stats-json` (the final counters) and `--rt-priority` (real time: the loop under
    // SCHED_FIFO, as hopperd's).
    #[command(flatten)]
    helper: HelperArgs,
}

fn main() -> ExitCode {
    let args: Args = proc_rt::args::parse_allowing_negative_numbers();
    exit_code("hopper-sim", run(&args))
}

/// Everything the loop needs, built from the arguments.
struct Setup {
    emulator: Emulator,
    bus_spec: String,
    layout: CanLayout,
}

fn load_model(path: Option<&Path>) -> Result<HopperConfig, Failure> {
    let Some(path) = path else {
        return Ok(HopperConfig::HOPPER_C);
    };
    let text = std::fs::read_to_string(path).map_err(|e| {
        Failure::Input(format!(
            "{}: cannot read the model config: {e}",
            path.display()
        ))
    })?;
    control::config::parse_config(&text, &path.display().to_string())
        .map_err(|e| Failure::Input(e.to_string()))
}

fn load_layout(path: Option<&Path>) -> Result<CanLayout, Failure> {
    match path {
        Some(p) => CanLayout::load(p),
        None => CanLayout::embedded(),
    }
    .map_err(|e| Failure::Input(e.to_string()))
}

fn setup(args: &Args) -> Result<Setup, Failure> {
    let model = load_model(args.config.as_deref())?;
    let layout = load_layout(args.can_config.as_deref())?;
    if let Some(d) = args.duration_s
        && !(d.is_finite() && d > 0.0)
    {
        return Err(Failure::Input(format!(
            "--duration-s must be finite and > 0, got {d}"
        )));
    }
    let seed = args.seed.unwrap_or(model.sim.seed);
    let amplitude_m = args
        .terrain_amplitude_m
        .unwrap_or(model.sim.terrain_amplitude_m);
    let terrain = Terrain::new(seed, amplitude_m)
        .map_err(|e| Failure::Input(format!("--terrain-amplitude-m: {e}")))?;
    let is_mounted = !(args.offset_error_m.is_empty() && args.flip_sign.is_empty());
    if is_mounted {
        eprintln!(
            "hopper-sim: the robot's encoders are mounted otherwise than the CAN layout says: \
             offset errors {:?}, flipped {:?}",
            args.offset_error_m
                .iter()
                .map(|o| format!("{}={} m", o.node, o.error_m))
                .collect::<Vec<_>>(),
            args.flip_sign.iter().map(|n| n.name()).collect::<Vec<_>>()
        );
    }
    let cfg = EmulatorConfig {
        layout: mounting::mounted(&layout, &args.offset_error_m, &args.flip_sign),
        params: model.model,
        limits: model.limits,
    };
    let bad_plant =
        |e: plant_sim::PlantError| Failure::Input(format!("plant (--config, --start-apex-m): {e}"));
    let mut realism =
        Profile::nominal_at(args.realism.as_deref()).map_err(|e| Failure::Input(e.to_string()))?;
    // A robot started from rest stands on the rigid ground: it takes the profile's other
    // effects, and says so.
    let (rigid, notice) = realism.for_start(args.from_rest);
    if let Some(notice) = notice {
        eprintln!("hopper-sim: {notice}");
    }
    realism = rigid;
    let robot = if args.from_rest {
        RealRobot::at_rest(&model, &realism, terrain)
    } else {
        RealRobot::new(&model, &realism, terrain, args.start_apex_m)
    }
    .map_err(bad_plant)?;
    let mut emulator =
        Emulator::with_robot(robot, &cfg).map_err(|e| Failure::Input(e.to_string()))?;
    emulator.inject(&args.inject);
    let bus_spec = args.bus.clone().unwrap_or_else(|| layout.bus.spec.clone());
    Ok(Setup {
        emulator,
        bus_spec,
        layout,
    })
}

fn run(args: &Args) -> Result<(), Failure> {
    let Setup {
        mut emulator,
        bus_spec,
        layout,
    } = setup(args)?;
    let mut bus = open_bus(&bus_spec).map_err(|e| match e {
        can_driver::BusError::BadSpec { .. } => Failure::Input(format!("--bus: {e}")),
        other => Failure::Runtime(other.to_string()),
    })?;
    signals::install().map_err(Failure::Runtime)?;
    // SCHED_FIFO for this (single-threaded) process, so that a loaded machine does not push
    // the 1 ms ticks around.
    args.helper.enter_fifo()?;
    let planar = emulator.is_planar();
    if !planar && (layout.leg_angle.is_some() || layout.boom_encoder.is_some()) {
        eprintln!(
            "hopper-sim: note: the leg_angle / boom_encoder nodes are configured but not emulated (1D plant)"
        );
    }
    let mode = if args.lockstep {
        "lock-step"
    } else {
        "real time"
    };
    for i in &args.inject {
        eprintln!(
            "hopper-sim: will inject {} at {} s (simulated)",
            i.kind, i.at_s
        );
    }
    eprintln!(
        "hopper-sim: {mode} on {}: actuator node {}, leg encoder {}, body encoder {}{}",
        bus.name(),
        layout.actuator.node_id,
        layout.leg_encoder.node_id,
        layout.body_encoder.node_id,
        match (planar, layout.leg_angle, layout.boom_encoder) {
            (true, Some(a), Some(b)) => format!(
                ", leg angle {}, boom {} (planar plant)",
                a.node_id, b.node_id
            ),
            _ => String::new(),
        }
    );
    let end_ticks = args
        .duration_s
        .map(|d| (d / emulator.dt_s()).round() as u64);
    let outcome = if args.lockstep {
        run_lockstep(&mut emulator, bus.as_mut(), &layout, end_ticks)
    } else {
        run_realtime(&mut emulator, bus.as_mut(), end_ticks)
    };
    emulator.stats_mut().bus_lost_frames = bus.stats().lost_frames;
    report(&emulator.stats(), args.helper.stats_json);
    outcome
}

fn report(stats: &EmulatorStats, json: bool) {
    eprintln!("{}", stats.summary_line());
    if json {
        match serde_json::to_string(stats) {
            Ok(line) => println!("{line}"),
            Err(e) => eprintln!("hopper-sim: cannot format the stats as JSON: {e}"),
        }
    }
}

/// Send a tick's frames; a refused send is counted, never fatal (a real node loses the frame).
fn send_all(emulator: &mut Emulator, bus: &mut dyn CanBus, out: &Outbox) {
    let (mut sent, mut failed) = (0, 0);
    for f in out.frames() {
        match bus.send(f) {
            Ok(()) => sent += 1,
            Err(_) => failed += 1,
        }
    }
    let s = emulator.stats_mut();
    s.tx_frames += sent;
    s.tx_errors += failed;
}

fn done(emulator: &Emulator, end_ticks: Option<u64>) -> bool {
    signals::stop_requested() || end_ticks.is_some_and(|n| emulator.stats().ticks >= n)
}

/// Take what arrived, at most `MAX_RX_PER_TICK` frames. Returns false when the receive failed.
fn drain(emulator: &mut Emulator, bus: &mut dyn CanBus) -> bool {
    for _ in 0..MAX_RX_PER_TICK {
        match bus.try_recv() {
            Ok(Some(event)) => {
                emulator.handle(&event);
            }
            Ok(None) => return true,
            Err(_) => return false,
        }
    }
    true
}

fn run_realtime(
    emulator: &mut Emulator,
    bus: &mut dyn CanBus,
    end_ticks: Option<u64>,
) -> Result<(), Failure> {
    let mut deadlines = Deadlines::start(emulator.dt_s()).map_err(Failure::runtime)?;
    let mut out = Outbox::default();
    let mut failing_ticks = 0u32;
    while !done(emulator, end_ticks) {
        deadlines.wait(&signals::STOP).map_err(Failure::runtime)?;
        if signals::stop_requested() {
            break;
        }
        failing_ticks = if drain(emulator, bus) {
            0
        } else {
            failing_ticks + 1
        };
        if failing_ticks >= MAX_FAILING_TICKS {
            return Err(Failure::Runtime(format!(
                "receiving from {} failed on {MAX_FAILING_TICKS} ticks in a row",
                bus.name()
            )));
        }
        emulator.step(&mut out);
        send_all(emulator, bus, &out);
        deadlines.advance();
        account_deadline(emulator, &mut deadlines)?;
    }
    Ok(())
}

/// A tick whose work ended after the next release is an overrun; far behind, start afresh.
fn account_deadline(emulator: &mut Emulator, deadlines: &mut Deadlines) -> Result<(), Failure> {
    let now = proc_rt::rt::clock::now_ns().map_err(Failure::runtime)?;
    if now <= deadlines.next_ns() {
        return Ok(());
    }
    let stats = emulator.stats_mut();
    stats.deadline_overruns += 1;
    if deadlines.periods_late(now) >= RESYNC_AFTER_PERIODS {
        stats.deadline_resyncs += 1;
        deadlines.resync(now);
    }
    Ok(())
}

/// Lock-step: a torque command is the clock. While the controller is silent the wall clock
/// stands in: heartbeats keep coming every heartbeat period, and after `watchdog_s` the drive
/// trips as a real one would (otherwise a dead controller would leave the axis armed forever).
fn run_lockstep(
    emulator: &mut Emulator,
    bus: &mut dyn CanBus,
    layout: &CanLayout,
    end_ticks: Option<u64>,
) -> Result<(), Failure> {
    let heartbeat = Duration::from_secs_f64(layout.timing.heartbeat_period_s);
    let watchdog = Duration::from_secs_f64(layout.timing.watchdog_s);
    let poll = heartbeat.min(watchdog) / 4;
    let mut out = Outbox::default();
    let mut last_command = Instant::now();
    let mut last_beat = Instant::now();
    while !done(emulator, end_ticks) {
        let event = match bus.recv_timeout(poll) {
            Ok(event) => event,
            // SIGINT/SIGTERM interrupt the wait: that is the end, not a bus failure.
            Err(_) if signals::stop_requested() => break,
            Err(e) => {
                return Err(Failure::Runtime(format!(
                    "receiving from {}: {e}",
                    bus.name()
                )));
            }
        };
        if let Some(event) = event {
            lockstep_event(emulator, bus, &event, &mut out, &mut last_command);
        }
        let silent = last_command.elapsed();
        if silent >= watchdog && emulator.trip_watchdog_now() {
            beat(emulator, bus, &mut out, &mut last_beat);
        }
        if silent >= heartbeat && last_beat.elapsed() >= heartbeat {
            beat(emulator, bus, &mut out, &mut last_beat);
        }
    }
    Ok(())
}

fn lockstep_event(
    emulator: &mut Emulator,
    bus: &mut dyn CanBus,
    event: &BusEvent,
    out: &mut Outbox,
    last_command: &mut Instant,
) {
    let tick = emulator.is_torque_command(event);
    emulator.handle(event);
    if tick {
        *last_command = Instant::now();
        emulator.step(out);
        send_all(emulator, bus, out);
    }
}

fn beat(emulator: &mut Emulator, bus: &mut dyn CanBus, out: &mut Outbox, last_beat: &mut Instant) {
    out.clear();
    emulator.write_heartbeats(out);
    send_all(emulator, bus, out);
    *last_beat = Instant::now();
}
