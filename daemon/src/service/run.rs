//! hopperd from the command line to the exit code.
//!
//! Exit codes: 0 after SIGINT/SIGTERM or `--max-cycles` (zero current sent, drives idle);
//! 2 for bad input: arguments (clap), config and schedule files, and missing real-time rights
//! without `--allow-non-rt` (the message lists each missing right); 1 for a failure while
//! starting the bus or iceoryx2, or while running (the clock, the RT setup itself).

use crate::cycle::Cycle;
use crate::service::drives::Drives;
use crate::service::io_thread::{self, IoPorts, IoReport};
use crate::service::options::Options;
use crate::service::outlet::{self, Shared};
use crate::service::rt_loop::{Loop, LoopParts};
use crate::service::setup::{self, Setup};
use can_driver::{BusError, BusSpec, CanBus};
use ipc_types::services;
use proc_rt::exit::{Failure, exit_code};
use proc_rt::lock::{HolderLock, LockError};
use proc_rt::rt::setup::{RtGrant, RtRequest, check_rt_rights, enter_rt, request_zero_cpu_latency};
use proc_rt::{signals, watchdog};
use std::process::ExitCode;
use std::time::Duration;

/// Stack of the RT thread, and how much of it is pre-faulted under mlockall.
const RT_STACK_BYTES: usize = 2 << 20;
const PREFAULT_STACK_BYTES: usize = 256 << 10;
/// Lock-step: the touchdown cycle waits for its plan at most this fraction of the drives'
/// watchdog time (hopper-sim's lock-step drive trips on wall-clock silence).
const PLAN_WAIT_OF_WATCHDOG: f64 = 0.8;

pub fn main(opts: Options) -> ExitCode {
    can_driver::shm::quiet_iceoryx2_logs();
    exit_code("hopperd", run(&opts))
}

/// `rt.core` must be a CPU this process may run on, with or without the RT rights: otherwise
/// the loop could not be pinned and would run with no RT setup at all (issue 15: `rt.core = 99`
/// with `--allow-non-rt` did, its warning hidden). A config error, exit 2.
fn check_core(s: &Setup, opts: &Options) -> Result<(), Failure> {
    let core = s.cfg.rt.core as usize;
    let Some(allowed) = proc_rt::rt::setup::allowed_cores() else {
        return Ok(()); // unreadable: check_rt_rights names it
    };
    if allowed.contains(&core) {
        return Ok(());
    }
    let file = opts.config.as_ref().map_or_else(
        || stack_config::EMBEDDED_DAEMON.to_string(),
        |p| p.display().to_string(),
    );
    Err(Failure::Input(format!(
        "{file}: `rt.core` = {core}: not a CPU this process may run on (allowed: {allowed:?}); \
         choose one of them"
    )))
}

/// The RT request of the config, or None to run without RT (with the warning printed).
fn rt_request(s: &Setup, opts: &Options) -> Result<Option<RtRequest>, Failure> {
    check_core(s, opts)?;
    let req = RtRequest {
        core: s.cfg.rt.core as usize,
        priority: s.cfg.rt.priority as u8,
        lock_memory: true,
        prefault_stack_bytes: PREFAULT_STACK_BYTES,
    };
    let rights = check_rt_rights(&req);
    if rights.sufficient() {
        return Ok(Some(req));
    }
    if opts.allow_non_rt {
        eprintln!(
            "hopperd: warning: running without real-time setup (--allow-non-rt); missing:\n{rights}"
        );
        return Ok(None);
    }
    Err(Failure::Input(format!(
        "the real-time loop needs rights this process lacks (rt.core = {}, rt.priority = {}):\n{rights}\n\
         run as root, with CAP_SYS_NICE + CAP_IPC_LOCK, or under config/systemd/hopperd.service \
         (LimitRTPRIO, LimitMEMLOCK=infinity); or pass --allow-non-rt to run without them",
        req.core, req.priority
    )))
}

fn bus_failure(e: BusError) -> Failure {
    match e {
        BusError::BadSpec { .. } => Failure::Input(format!("--bus / bus.spec: {e}")),
        other => Failure::Runtime(other.to_string()),
    }
}

/// The bus the RT thread receives (and on SocketCAN sends) on, and on shm a second node the I/O
/// thread sends on (iceoryx2's publisher allocates per frame). The two shm nodes drop each
/// other's frames, so hopperd never receives its own commands (as on SocketCAN): a command for
/// our drives that comes in is another node's.
/// The RT thread's bus and, on shm, the I/O thread's.
type Buses = (Box<dyn CanBus>, Option<Box<dyn CanBus>>);

fn open_buses(spec: &BusSpec) -> Result<Buses, Failure> {
    match spec {
        BusSpec::Shm(name) => {
            let (rx, tx) = can_driver::shm::ShmBus::pair(name).map_err(bus_failure)?;
            Ok((Box::new(rx), Some(Box::new(tx))))
        }
        BusSpec::SocketCan(_) => Ok((spec.open().map_err(bus_failure)?, None)),
    }
}

fn run(opts: &Options) -> Result<(), Failure> {
    let s = setup::load(opts).map_err(Failure::Input)?;
    let rt = rt_request(&s, opts)?;
    eprintln!(
        "hopperd: {} on {}, controller {}{}, {}{}",
        if opts.lockstep {
            "lock-step"
        } else {
            "real time"
        },
        s.bus,
        s.cfg.controller.kind,
        if s.model.planar.is_some() {
            " (planar robot: leg-angle law in flight, corrected FF+EFL in stance)"
        } else {
            ""
        },
        match rt {
            Some(r) => format!("SCHED_FIFO {} on core {}", r.priority, r.core),
            None => "no RT setup".to_string(),
        },
        if s.schedule.is_empty() {
            String::new()
        } else {
            format!(", apex schedule of {} entries", s.schedule.len())
        }
    );
    let mut cycle =
        Cycle::new(&s.cfg, &s.model, &s.layout).map_err(|e| Failure::Input(e.to_string()))?;
    if !s.schedule.is_empty() {
        cycle.set_apex_schedule(&s.schedule);
    }
    cycle.set_launch_from_rest(opts.launch_from_rest);
    cycle.set_needs_calibration(s.needs_calibration);
    match &s.calibration {
        Some(c) => eprintln!("hopperd: {}", setup::calibration_note(c, &s.bus)),
        None if s.needs_calibration => eprintln!(
            "hopperd: no calibration file (files.calibration): {} is a real bus, arming is \
             refused until `hopper calibrate` has taken one",
            s.bus
        ),
        None => {}
    }
    let drives = Drives::new(&s.layout, s.model.planar.is_some())
        .map_err(|e| Failure::Input(e.to_string()))?;
    let prefix = services::env_prefix();
    // Held until the process ends (the kernel lets go of them if it is killed).
    let _locks = one_controller(&s.bus, prefix.as_deref())?;
    signals::install().map_err(Failure::Runtime)?;
    let (bus, tx_bus) = open_buses(&s.bus)?;
    let node = services::node().map_err(Failure::runtime)?;
    let plans = services::open_plan_in(&node, prefix.as_deref())
        .map_err(Failure::runtime)?
        .subscriber_builder()
        .buffer_size(services::PLAN_QUEUE)
        .create()
        .map_err(Failure::runtime_debug(
            "hopper/plan: creating the subscriber",
        ))?;
    let io_ports = IoPorts::open(tx_bus, prefix.as_deref()).map_err(Failure::runtime)?;
    let shared = Shared::new();
    let (rt_side, io_side) = outlet::rings(&shared, io_ports_relay(&s.bus));
    let lp = Loop::new(LoopParts {
        cycle,
        drives,
        bus,
        plans,
        out: rt_side,
        period_s: s.cfg.rt.period_s,
        auto_arm: opts.arm,
        lockstep_timeout: Duration::from_secs_f64(opts.lockstep_timeout_s),
        plan_timeout: Duration::from_secs_f64(
            opts.lockstep_timeout_s
                .min(PLAN_WAIT_OF_WATCHDOG * s.layout.timing.watchdog_s),
        ),
    });
    let io_rt = rt.map(|r| (r.core, r.priority.saturating_sub(1).max(1)));
    let io = std::thread::Builder::new()
        .name("hopperd-io".into())
        .spawn(move || {
            if let Some((core, prio)) = io_rt {
                io_priority(core, prio);
            }
            io_thread::run(io_ports, io_side)
        })
        .map_err(Failure::runtime)?;
    // As cyclictest does: keep the CPUs out of deep idle states while the RT loop runs.
    let _cpu_latency = rt.and_then(|_| request_zero_cpu_latency().ok());
    let dog = watchdog::spawn(shared.clone());
    let (lockstep, max_cycles) = (opts.lockstep, opts.max_cycles);
    let rt_thread = std::thread::Builder::new()
        .name("hopperd-rt".into())
        .stack_size(RT_STACK_BYTES)
        .spawn(move || rt_main(lp, rt, lockstep, max_cycles))
        .map_err(Failure::runtime)?;
    let outcome = rt_thread
        .join()
        .map_err(|_| Failure::Runtime("the RT thread panicked".into()))?;
    let io_report = io.join().unwrap_or_default();
    if let Some(d) = dog {
        let _ = d.join();
    }
    let (lp, grant) = outcome?;
    report(&lp, &io_report, grant, opts.stats_json);
    drop(node);
    Ok(())
}

/// One controller per bus and per IPC namespace: an OS-level lock on each (proc_rt::lock), taken
/// before anything is opened. A second hopperd is refused, naming the first.
fn one_controller(bus: &BusSpec, prefix: Option<&str>) -> Result<[HolderLock; 2], Failure> {
    let dir = proc_rt::lock::lock_dir();
    let started = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let holder = format!(
        "hopperd pid {} on bus {bus}, HOPPER_IPC_PREFIX {}, started at Unix time {started}",
        std::process::id(),
        prefix.map_or("unset".to_string(), |p| format!("{p:?}"))
    );
    let take = |name: String, what: String| {
        HolderLock::acquire(&dir, &name, &what, &holder).map_err(|e| match e {
            LockError::Held { .. } => Failure::Runtime(format!(
                "{e}
one controller per bus and per IPC namespace: stop that hopperd, or give                  this one another --bus and HOPPER_IPC_PREFIX"
            )),
            other => Failure::Runtime(other.to_string()),
        })
    };
    let bus_lock = take(format!("bus-{bus}"), format!("the bus {bus}"))?;
    let ipc_lock = take(
        format!("ipc-{}", prefix.unwrap_or("")),
        format!(
            "the IPC namespace {}",
            prefix.map_or("(no HOPPER_IPC_PREFIX)".to_string(), |p| format!("{p:?}"))
        ),
    )?;
    Ok([bus_lock, ipc_lock])
}

fn io_ports_relay(spec: &BusSpec) -> bool {
    matches!(spec, BusSpec::Shm(_))
}

/// The I/O thread under the RT thread: same core, one priority lower (best effort).
fn io_priority(core: usize, priority: u8) {
    let _ = core_affinity::set_for_current(core_affinity::CoreId { id: core });
    // Failure leaves it SCHED_OTHER.
    let _ = proc_rt::rt::setup::set_fifo(priority);
}

type RtOutcome = Result<(Loop, Option<RtGrant>), Failure>;

fn rt_main(
    mut lp: Loop,
    rt: Option<RtRequest>,
    lockstep: bool,
    max_cycles: Option<u64>,
) -> RtOutcome {
    let grant = match rt.map(|r| enter_rt(&r)).transpose() {
        Ok(g) => g,
        Err(e) => {
            lp.shut_down(0.0);
            return Err(Failure::Runtime(format!(
                "real-time setup of the loop thread: {e}"
            )));
        }
    };
    lp.acc.rt = grant.is_some();
    let stop = &signals::STOP;
    let r = if lockstep {
        lp.run_lockstep(stop, max_cycles)
    } else {
        lp.run_realtime(stop, max_cycles)
    };
    r.map_err(Failure::runtime)?;
    Ok((lp, grant))
}

fn report(lp: &Loop, io: &IoReport, grant: Option<RtGrant>, json: bool) {
    let c = lp.cycle.counters();
    let rt = match grant {
        Some(g) => format!("SCHED_FIFO {} on core {}", g.priority, g.core),
        None => "no RT setup".to_string(),
    };
    eprintln!(
        "hopperd: {} cycles ({rt}), {} deadline misses, {} plans applied, {} fallbacks, {} faults, \
         {} frames relayed ({} send errors)",
        c.cycles,
        lp.acc.deadline_misses,
        c.plans_applied,
        c.plan_fallbacks,
        c.faults,
        io.frames_sent,
        io.frame_send_errors
    );
    if json {
        println!("{}", lp.acc.json(&c, &lp.bus_stats(), lp.dropped()));
    }
}
