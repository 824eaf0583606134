//! `hopper log record`: hopper/state, hopper/events, hopper/plan, hopper/stats and hopper/model
//! (the planner's online estimate; and with
//! `--can` every frame of the bus) into an MCAP file until Ctrl-C or `--duration-s`, with a
//! progress line on stderr; the file is finished (summary and indexes) on every clean stop.
//!
//! The recorder is one more subscriber on each channel (queue sizes of ipc-types, safe overflow:
//! hopperd never waits for it) and, with `--can`, one more silent node on the bus. One thread
//! only receives (and stamps) and hands batches to a writer thread, so a slow moment of the
//! writer costs no sample; in a lock-step run the stack goes as fast as the CPUs allow (≈ 13×
//! real time in a release build here), and with `--can` (5 frames a cycle) a bus queue of 256
//! frames overflowed in 4 ms without CPU: the recorder's node has the longest queue the shm bus
//! allows (`BusSpec::open_listener`, 4096 frames, ≈ 60 ms of lock-step); losses beyond that are
//! counted and reported, never hidden. A state sample
//! lost because the recorder fell behind shows as a gap in the cycle numbers; gaps are counted
//! and reported, and `hopper replay` refuses to check across one.

use crate::cli_error::CliError;
use crate::diag::daemon_config::ConfigTexts;
use crate::diag::feed::{self, Item, Ports, Tally};
use crate::diag::ipc;
use crate::diag::recording::{
    RecordingWriter, TOPIC_CAN, TOPIC_EVENTS, TOPIC_MODEL, TOPIC_PLAN, TOPIC_STATE, TOPIC_STATS,
};
use clap::Args;
use std::collections::BTreeMap;
use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, mpsc};
use std::time::{Duration, Instant};

#[derive(Debug, Args)]
pub struct RecordArgs {
    /// The MCAP file to write (replaced if it exists).
    #[arg(long, value_name = "FILE")]
    out: PathBuf,
    /// Also record every raw CAN frame of the bus (channel hopper/can).
    #[arg(long)]
    can: bool,
    /// The bus for --can [default: the daemon config's bus.spec, e.g. shm:hopper].
    #[arg(long, value_name = "SPEC")]
    bus: Option<String>,
    /// Stop after this many seconds (wall clock) [default: at Ctrl-C].
    #[arg(long, value_name = "T")]
    duration_s: Option<f64>,
    /// hopperd's config (noted in the recording for `hopper replay`) [default: the embedded one].
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// hopperd's --controller, if it was given one (noted for `hopper replay`).
    #[arg(long, value_name = "ff|efl|ffefl")]
    controller: Option<String>,
    /// hopperd's --efl-order, if it was given one (noted for `hopper replay`; `hopper run` gives
    /// 4 on a simulated robot without a current loop, the idealised one).
    #[arg(long, value_enum, value_name = "4|5")]
    efl_order: Option<control::efl::EflOrder>,
}

fn check(a: &RecordArgs) -> Result<(), CliError> {
    if let Some(t) = a.duration_s
        && !(t.is_finite() && t > 0.0)
    {
        return Err(CliError::Input(format!(
            "--duration-s {t}: must be a finite number of seconds > 0"
        )));
    }
    if let Some(c) = &a.controller
        && control::controller::ControllerKind::from_name(c).is_none()
    {
        return Err(CliError::Input(format!(
            "--controller {c:?}: must be ff, efl or ffefl"
        )));
    }
    if a.bus.is_some() && !a.can {
        return Err(CliError::Input("--bus is only used with --can".into()));
    }
    Ok(())
}

pub fn run(a: &RecordArgs) -> Result<(), CliError> {
    check(a)?;
    can_driver::shm::quiet_iceoryx2_logs();
    let texts = ConfigTexts::from_file(a.config.as_deref()).map_err(CliError::Input)?;
    let (daemon_cfg, _) = texts.parse().map_err(CliError::Input)?;
    let mut meta = BTreeMap::from([
        (
            "layout_version".to_string(),
            ipc_types::LAYOUT_VERSION.to_string(),
        ),
        (
            "recorder".to_string(),
            concat!("hopper ", env!("CARGO_PKG_VERSION")).to_string(),
        ),
        ("started_unix_ns".to_string(), ipc::wall_ns().to_string()),
    ]);
    texts.to_metadata(&mut meta);
    if let Some(c) = &a.controller {
        meta.insert("controller".into(), c.clone());
    }
    if let Some(o) = a.efl_order {
        meta.insert("efl_order".into(), o.number().to_string());
    }
    let mut topics = vec![
        TOPIC_STATE,
        TOPIC_EVENTS,
        TOPIC_PLAN,
        TOPIC_STATS,
        TOPIC_MODEL,
    ];
    let bus = if a.can {
        let spec = a.bus.clone().unwrap_or(daemon_cfg.bus.spec.clone());
        // The long receive queue: the recorder thread is one of several on a loaded machine.
        let bus = spec
            .parse::<can_driver::BusSpec>()
            .and_then(|b| b.open_listener())
            .map_err(|e| CliError::Runtime(format!("--can: opening the bus {spec}: {e}")))?;
        meta.insert("bus".into(), spec);
        topics.push(TOPIC_CAN);
        Some(bus)
    } else {
        None
    };
    ipc::install_stop_handler().map_err(CliError::Runtime)?;
    let node = ipc::node().map_err(CliError::Runtime)?;
    let mut ports = Ports::attach(&node, bus).map_err(CliError::Runtime)?;
    let w = RecordingWriter::create(&a.out, &topics, meta).map_err(CliError::Runtime)?;
    // Said once every port is attached: from here on nothing published is missed.
    eprintln!(
        "recording {} ({}); Ctrl-C stops",
        a.out.display(),
        topics.join(", ")
    );
    let losses = Arc::new(Losses::default());
    let (tx, rx) = mpsc::channel::<Vec<Item>>();
    let writer = {
        let (out, losses) = (a.out.clone(), Arc::clone(&losses));
        std::thread::Builder::new()
            .name("mcap-writer".into())
            .spawn(move || write_loop(w, &rx, &out, &losses))
            .map_err(|e| CliError::Runtime(format!("starting the writer thread: {e}")))?
    };
    let mut tally = Tally::default();
    let received = receive_loop(a, &mut ports, &tx, &mut tally, &losses);
    // Closing the channel ends the writer, which finishes the file whatever happened, so what
    // was recorded stays readable.
    drop(tx);
    let written = writer
        .join()
        .map_err(|_| CliError::Runtime("the writer thread panicked".into()))?;
    received?;
    let counts = written.map_err(CliError::Runtime)?;
    let summary: Vec<String> = counts.iter().map(|(t, n)| format!("{t} {n}")).collect();
    eprintln!(
        "\nrecorded {}: {}; state samples lost {} (in {} gaps), CAN frames lost {}, samples refused {}",
        a.out.display(),
        summary.join(", "),
        tally.state_lost,
        tally.state_gaps,
        losses.can.load(Ordering::Relaxed),
        tally.rejected
    );
    Ok(())
}

/// With `--can`, a bus that carried no frame for this long is said to be silent (once).
const SILENT_BUS_WARNING: Duration = Duration::from_secs(2);

/// What to say when the bus `--can` joined carries nothing: most likely not the stack's bus.
fn silent_bus_warning(bus: &str, after: Duration) -> String {
    format!(
        "hopper log record: warning: no CAN frame on {bus} in {:.0} s: is it the stack's bus? \
         (`hopper run` makes its own, shm:hopper-run-<pid>: start it with --bus shm:NAME and \
         record with --can --bus shm:NAME)",
        after.as_secs_f64()
    )
}

/// Losses the receiving side saw, for the writer's progress line.
#[derive(Debug, Default)]
struct Losses {
    state: AtomicU64,
    can: AtomicU64,
}

/// The receiving side: takes everything from the ports as fast as it arrives and hands it to the
/// writer thread, so a slow moment of the writer (a chunk compressed, the disk) costs no sample;
/// only a writer slower on average than the stack makes the queue grow.
fn receive_loop(
    a: &RecordArgs,
    ports: &mut Ports,
    tx: &mpsc::Sender<Vec<Item>>,
    tally: &mut Tally,
    losses: &Losses,
) -> Result<(), CliError> {
    let start = Instant::now();
    let limit = a.duration_s.map(Duration::from_secs_f64);
    let mut warned_silent = false;
    loop {
        let stop = ipc::stop_requested() || limit.is_some_and(|l| start.elapsed() >= l);
        let mut batch = Vec::new();
        feed::drain(ports, &mut batch, tally).map_err(CliError::Runtime)?;
        losses.state.store(tally.state_lost, Ordering::Relaxed);
        if let Some(bus) = &ports.bus {
            let stats = bus.stats();
            losses.can.store(stats.lost_frames, Ordering::Relaxed);
            if !warned_silent && stats.rx_frames == 0 && start.elapsed() >= SILENT_BUS_WARNING {
                warned_silent = true;
                eprintln!("{}", silent_bus_warning(bus.name(), SILENT_BUS_WARNING));
            }
        }
        let idle = batch.is_empty();
        if !idle && tx.send(batch).is_err() {
            // The writer stopped (its error is reported by the caller).
            return Ok(());
        }
        if stop {
            return Ok(());
        }
        if idle {
            std::thread::sleep(Duration::from_micros(500));
        }
    }
}

/// The writing side: every batch into the file, a progress line every second, then the summary.
fn write_loop(
    mut w: RecordingWriter,
    rx: &mpsc::Receiver<Vec<Item>>,
    out: &std::path::Path,
    losses: &Losses,
) -> Result<BTreeMap<String, u64>, String> {
    let start = Instant::now();
    let mut next_progress = Duration::from_secs(1);
    let tty = std::io::stderr().is_terminal();
    let mut buf = Vec::new();
    let mut result = Ok(());
    loop {
        match rx.recv_timeout(Duration::from_millis(100)) {
            Ok(batch) => {
                if result.is_ok() {
                    result = batch
                        .iter()
                        .try_for_each(|i| write_item(&mut w, i, &mut buf));
                }
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {}
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
        }
        if start.elapsed() >= next_progress {
            progress(out, &w, losses, start.elapsed(), tty);
            next_progress += Duration::from_secs(1);
        }
    }
    let counts = w.finish()?;
    result.map(|()| counts)
}

fn write_item(w: &mut RecordingWriter, item: &Item, buf: &mut Vec<u8>) -> Result<(), String> {
    let stamp = item.encode(buf)?;
    w.write_bytes(stamp.topic, stamp.log_time_ns, stamp.publish_time_ns, buf)
}

fn progress(out: &std::path::Path, w: &RecordingWriter, losses: &Losses, t: Duration, tty: bool) {
    let c = |topic: &str| w.counts().get(topic).copied().unwrap_or(0);
    let line = format!(
        "recording {}: {:.0} s, state {}, events {}, plans {}, stats {}, model {}, can {}, lost: state {} can {}",
        out.display(),
        t.as_secs_f64(),
        c(TOPIC_STATE),
        c(TOPIC_EVENTS),
        c(TOPIC_PLAN),
        c(TOPIC_STATS),
        c(TOPIC_MODEL),
        c(TOPIC_CAN),
        losses.state.load(Ordering::Relaxed),
        losses.can.load(Ordering::Relaxed)
    );
    let mut err = std::io::stderr();
    let _ = if tty {
        write!(err, "\r{line}")
    } else {
        writeln!(err, "{line}")
    };
    let _ = err.flush();
}
