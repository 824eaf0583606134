//! `hopper calibrate`: find the encoders' zeros and directions on the robot standing at rest on
//! its foot, and write them to the calibration file hopperd loads (`files.calibration`).
//! [`procedure`] has the steps and the arithmetic, [`link`] the bus side.
//!
//! It moves the robot: the actuator is armed at a low, bounded current for ≈ 4–8 s. On a real bus
//! it asks first (type `calibrate`), or takes `--yes`. It refuses a robot that is not at rest, a
//! drive that reports an error or is not idle, another controller on the bus (and takes
//! hopperd's bus lock, so that neither starts while the other runs), and leaves the drive idle
//! on every path out. Exit 0 written, 1 refused or failed (nothing written), 2 bad input.

use crate::cli_error::CliError;
use can_driver::calibration::{Calibration, NodeCalibration, TakenSection, utc_date};
use can_driver::layout::CanLayout;
use clap::Args;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};

#[path = "calibrate/link.rs"]
pub mod link;
#[path = "calibrate/procedure.rs"]
pub mod procedure;

use procedure::{Geometry, MAX_CURRENT_A, Result3};

#[derive(Debug, Args)]
pub struct CalibrateArgs {
    /// Bus: `can0`, `vcan0`, `shm:<name>` (default: bus.spec of the hopperd config).
    #[arg(long)]
    bus: Option<String>,
    /// A hopperd config (config/hopperd.toml): its CAN layout names the nodes and leads, its
    /// `files.calibration` is where the result goes; default: the embedded configs.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Where to write the calibration (default: the config's files.calibration).
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
    /// The actuator current of the direction move, in amperes: enough to lift the body by the
    /// leg's static compression (≈ 1.7 A on Hopper C), at most 5 A and the configs' limits.
    #[arg(long, default_value_t = 2.5)]
    current_a: f64,
    /// The floor's height in the world frame, metres: the hip then reads ground + L0 with the leg
    /// fully extended on the floor.
    #[arg(long, default_value_t = 0.0)]
    ground_m: f64,
    /// On a real bus, move without asking (the robot standing on its foot, free to rise 2 cm).
    #[arg(long)]
    yes: bool,
    /// Print one JSON object of the result instead of the table.
    #[arg(long)]
    json: bool,
}

/// The checked inputs.
struct Plan {
    layout: CanLayout,
    bus: String,
    out: PathBuf,
    geometry: Geometry,
    torque_nm: f64,
    real: bool,
}

pub fn run(args: CalibrateArgs) -> Result<(), CliError> {
    launcher::quiet_ipc_logs();
    let plan = plan(&args)?;
    if plan.real && !args.yes {
        confirm(&plan)?;
    }
    let _lock = bus_lock(&plan.bus)?;
    proc_rt::signals::install().map_err(CliError::Runtime)?;
    let bus = can_driver::open_bus(&plan.bus).map_err(|e| CliError::Runtime(e.to_string()))?;
    let mut link = link::Link::new(bus, &plan.layout);
    // Progress on stderr (the result, table or JSON, on stdout).
    let mut say = |line: &str| eprintln!("hopper calibrate: {line}");
    say(&format!(
        "on {}: actuator node {}, leg encoder {}, body encoder {}; the robot must stand still on its foot",
        plan.bus,
        plan.layout.actuator.node_id,
        plan.layout.leg_encoder.node_id,
        plan.layout.body_encoder.node_id
    ));
    let outcome = calibrate(&mut link, &plan, &mut say);
    // Whatever happened: the drive idle, confirmed, before anything else.
    let idle = if link.is_armed() {
        link.disarm()
    } else {
        Ok(())
    };
    let result = outcome.map_err(|e| CliError::Runtime(format!("calibration refused: {e}")))?;
    idle.map_err(|e| CliError::Runtime(format!("disarming: {e}")))?;
    say("5/5 the actuator is idle");
    write(&plan, &args, &result)
}

/// Steps 1–4; arms only once the robot is found at rest.
fn calibrate(
    link: &mut link::Link,
    plan: &Plan,
    say: &mut dyn FnMut(&str),
) -> Result<(Result3, f64), String> {
    let rest = procedure::check_at_rest(link, &plan.geometry, say)?;
    link.arm()?;
    let seen = procedure::measure(link, &plan.geometry, plan.torque_nm, rest, say)?;
    Ok((procedure::solve(&seen, &plan.geometry)?, seen.torque_sense))
}

fn plan(args: &CalibrateArgs) -> Result<Plan, CliError> {
    let input = |e: &dyn std::fmt::Display| CliError::Input(e.to_string());
    let s = stack_config::load_uncalibrated(args.config.as_deref()).map_err(|e| input(&e))?;
    if s.model.planar.is_some() {
        return Err(CliError::Input(
            "hopper calibrate is built for the 1D robot (actuator, leg and body encoders); the \
             planar robot's leg-angle axis and boom are set by hand in can-2d.toml"
                .into(),
        ));
    }
    let bus = args.bus.clone().unwrap_or(s.daemon.bus.spec.clone());
    let kind = can_driver::bus_kind::kernel_bus_kind(&bus).map_err(|e| input(&e))?;
    let limit_a = MAX_CURRENT_A
        .min(s.daemon.safety.u_max_a)
        .min(s.model.limits.u_max_a);
    if !(args.current_a.is_finite() && args.current_a > 0.0 && args.current_a <= limit_a) {
        return Err(CliError::Input(format!(
            "--current-a must be > 0 and at most {limit_a} A (5 A, safety.u_max_a and the model's \
             limits.u_max_a), got {}",
            args.current_a
        )));
    }
    if !args.ground_m.is_finite() {
        return Err(CliError::Input(format!(
            "--ground-m must be finite, got {}",
            args.ground_m
        )));
    }
    let out = out_path(args, &s)?;
    Ok(Plan {
        geometry: Geometry::of(
            &s.can,
            s.model.model.l0_m,
            args.ground_m,
            s.model.model.gamma_n_per_a,
        ),
        torque_nm: s.can.actuator.torque_constant_nm_per_a * args.current_a,
        layout: s.can,
        bus,
        out,
        real: kind.is_real(),
    })
}

fn out_path(args: &CalibrateArgs, s: &stack_config::StackConfig) -> Result<PathBuf, CliError> {
    if let Some(p) = &args.out {
        return Ok(p.clone());
    }
    match (&s.paths, &s.daemon.files.calibration) {
        (Some(paths), Some(_)) => Ok(paths.calibration.clone().unwrap_or_default()),
        _ => Err(CliError::Input(
            "--out FILE: where to write the calibration (the config names no files.calibration)"
                .into(),
        )),
    }
}

/// A real robot moves: a person types `calibrate` after seeing what will happen.
fn confirm(plan: &Plan) -> Result<(), CliError> {
    if !std::io::stdin().is_terminal() {
        return Err(CliError::Input(format!(
            "{} is a real bus and the calibration moves the robot: run it at a terminal, or pass --yes",
            plan.bus
        )));
    }
    eprintln!(
        "hopper calibrate on {}: arms the actuator (node {}) at up to {:.3} N·m for ≈ 4–8 s; the \
         carriage leaves its home stop and the robot rises ≈ 2 cm on its foot.\n\
         Stand the robot on its foot, hands and tools clear, the emergency stop at hand.\n\
         Type `calibrate` to go on:",
        plan.bus, plan.layout.actuator.node_id, plan.torque_nm
    );
    let mut line = String::new();
    std::io::stdin()
        .read_line(&mut line)
        .map_err(|e| CliError::Runtime(format!("reading the confirmation: {e}")))?;
    if line.trim() == "calibrate" {
        Ok(())
    } else {
        Err(CliError::Runtime("not confirmed: nothing was sent".into()))
    }
}

/// hopperd's lock on the bus: one of the two at a time.
fn bus_lock(bus: &str) -> Result<proc_rt::lock::HolderLock, CliError> {
    let holder = format!("hopper calibrate pid {} on bus {bus}", std::process::id());
    proc_rt::lock::HolderLock::acquire(
        &proc_rt::lock::lock_dir(),
        &format!("bus-{bus}"),
        &format!("the bus {bus}"),
        &holder,
    )
    .map_err(|e| CliError::Runtime(format!("{e}; stop hopperd before calibrating")))
}

fn calibration(plan: &Plan, args: &CalibrateArgs, r: &Result3) -> Calibration {
    let unix_s = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let l = &plan.layout;
    let ids = [
        l.actuator.node_id,
        l.leg_encoder.node_id,
        l.body_encoder.node_id,
    ];
    let node = |i: usize| NodeCalibration {
        node_id: ids[i],
        offset_m: r.offset_m[i],
        sign: r.sign[i],
    };
    Calibration {
        taken: TakenSection {
            date_utc: utc_date(unix_s),
            bus: plan.bus.clone(),
            current_a: args.current_a,
            ground_m: args.ground_m,
        },
        actuator: node(0),
        leg_encoder: node(1),
        body_encoder: node(2),
    }
}

fn write(plan: &Plan, args: &CalibrateArgs, measured: &(Result3, f64)) -> Result<(), CliError> {
    let (r, sense) = measured;
    let c = calibration(plan, args, r);
    c.validate("the measured calibration")
        .map_err(|e| CliError::Runtime(e.to_string()))?;
    write_atomically(&plan.out, &c.to_toml())?;
    let was = [
        (plan.layout.actuator.offset_m, plan.layout.actuator.sign),
        (
            plan.layout.leg_encoder.offset_m,
            plan.layout.leg_encoder.sign,
        ),
        (
            plan.layout.body_encoder.offset_m,
            plan.layout.body_encoder.sign,
        ),
    ];
    if args.json {
        let nodes: Vec<_> = c
            .nodes()
            .iter()
            .map(|(name, n)| serde_json::json!({"role": name, "node_id": n.node_id, "offset_m": n.offset_m, "sign": n.sign}))
            .collect();
        let v = serde_json::json!({
            "file": plan.out.display().to_string(), "bus": plan.bus, "date_utc": c.taken.date_utc,
            "nodes": nodes, "carriage_travel_m": r.carriage_travel_m,
            "leg_extension_m": r.leg_extension_m, "hip_rise_m": r.hip_rise_m,
            "motor_sense": sense,
        });
        println!("{v}");
        return Ok(());
    }
    for ((name, n), (offset, sign)) in c.nodes().iter().zip(was) {
        println!(
            "node {:2} {:<13} offset_m {:>12.6}  sign {:>2}   (the CAN layout had {offset}, {sign})",
            n.node_id, name, n.offset_m, n.sign
        );
    }
    println!(
        "the move: carriage {:.1} mm, leg extended {:.1} mm (the static compression), hip rose {:.1} mm; \
         the motor's positive torque {} the carriage off its stop",
        r.carriage_travel_m * 1e3,
        r.leg_extension_m * 1e3,
        r.hip_rise_m * 1e3,
        if *sense > 0.0 {
            "moves"
        } else {
            "pushes the other way: negative torque moved"
        }
    );
    println!(
        "wrote {} (taken {} on {}); hopperd applies it when its config names it in files.calibration",
        plan.out.display(),
        c.taken.date_utc,
        plan.bus
    );
    Ok(())
}

/// A temporary file beside `path`, renamed over it: never a half-written calibration.
fn write_atomically(path: &Path, text: &str) -> Result<(), CliError> {
    let tmp = path.with_extension("toml.partial");
    let fail = |e: std::io::Error| CliError::Runtime(format!("writing {}: {e}", path.display()));
    std::fs::write(&tmp, text).map_err(fail)?;
    std::fs::rename(&tmp, path).map_err(fail)
}
