//! `hopper log record`: hopper/state, hopper/events, hopper/plan and hopper/stats (and with
//! `--can` every frame of the bus) into an MCAP file until Ctrl-C or `--duration-s`, with a
//! progress line on stderr; the file is finished (summary and indexes) on every clean stop.
//!
//! The recorder is one more subscriber on each channel (queue sizes of ipc-types, safe overflow:
//! hopperd never waits for it) and, with `--can`, one more silent node on the bus. A state sample
//! lost because the recorder fell behind shows as a gap in the cycle numbers; gaps are counted
//! and reported, and `hopper replay` refuses to check across one.

use crate::cli_error::CliError;
use crate::diag::daemon_config::ConfigTexts;
use crate::diag::ipc::{self, Ipc};
use crate::diag::json;
use crate::diag::recording::{
    RecordingWriter, TOPIC_CAN, TOPIC_EVENTS, TOPIC_PLAN, TOPIC_STATE, TOPIC_STATS, ns_of_s,
};
use can_driver::CanBus;
use clap::Args;
use iceoryx2::port::subscriber::Subscriber;
use ipc_types::services;
use std::collections::BTreeMap;
use std::io::{IsTerminal, Write};
use std::path::PathBuf;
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
}

/// The channel subscribers.
struct Ports {
    state: Subscriber<Ipc, ipc_types::StateSample, ()>,
    events: Subscriber<Ipc, ipc_types::Event, ()>,
    plan: Subscriber<Ipc, ipc_types::Plan, ()>,
    stats: Subscriber<Ipc, ipc_types::Stats, ()>,
    bus: Option<Box<dyn CanBus>>,
}

/// What was recorded and lost so far.
#[derive(Debug, Default)]
struct Tally {
    last_cycle: Option<u64>,
    state_gaps: u64,
    state_lost: u64,
    rejected: u64,
    /// Frames the bus dropped from our queue (we fell behind).
    can_lost: u64,
    /// The JSON text of the message being written (reused).
    buf: Vec<u8>,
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
    let mut topics = vec![TOPIC_STATE, TOPIC_EVENTS, TOPIC_PLAN, TOPIC_STATS];
    let bus = if a.can {
        let spec = a.bus.clone().unwrap_or(daemon_cfg.bus.spec.clone());
        let bus = can_driver::open_bus(&spec)
            .map_err(|e| CliError::Runtime(format!("--can: opening the bus {spec}: {e}")))?;
        meta.insert("bus".into(), spec);
        topics.push(TOPIC_CAN);
        Some(bus)
    } else {
        None
    };
    ipc::install_stop_handler().map_err(CliError::Runtime)?;
    let node = ipc::node().map_err(CliError::Runtime)?;
    let rt = |e: ipc_types::services::ServiceError| CliError::Runtime(e.to_string());
    let mut ports = Ports {
        state: ipc::subscriber(&services::open_state(&node).map_err(rt)?, services::STATE)
            .map_err(CliError::Runtime)?,
        events: ipc::subscriber(&services::open_events(&node).map_err(rt)?, services::EVENTS)
            .map_err(CliError::Runtime)?,
        plan: ipc::subscriber(&services::open_plan(&node).map_err(rt)?, services::PLAN)
            .map_err(CliError::Runtime)?,
        stats: ipc::subscriber(&services::open_stats(&node).map_err(rt)?, services::STATS)
            .map_err(CliError::Runtime)?,
        bus,
    };
    let mut w = RecordingWriter::create(&a.out, &topics, meta).map_err(CliError::Runtime)?;
    // Said once every port is attached: from here on nothing published is missed.
    eprintln!(
        "recording {} ({}); Ctrl-C stops",
        a.out.display(),
        topics.join(", ")
    );
    let mut tally = Tally::default();
    let result = record_loop(a, &mut ports, &mut w, &mut tally);
    // Finish the file whatever happened, so what was recorded stays readable.
    let counts = w.finish().map_err(CliError::Runtime)?;
    result?;
    let summary: Vec<String> = counts.iter().map(|(t, n)| format!("{t} {n}")).collect();
    eprintln!(
        "\nrecorded {}: {}; state samples lost {} (in {} gaps), CAN frames lost {}, samples refused {}",
        a.out.display(),
        summary.join(", "),
        tally.state_lost,
        tally.state_gaps,
        tally.can_lost,
        tally.rejected
    );
    Ok(())
}

fn record_loop(
    a: &RecordArgs,
    ports: &mut Ports,
    w: &mut RecordingWriter,
    tally: &mut Tally,
) -> Result<(), CliError> {
    let start = Instant::now();
    let limit = a.duration_s.map(Duration::from_secs_f64);
    let mut next_progress = Duration::from_secs(1);
    let tty = std::io::stderr().is_terminal();
    loop {
        let stop = ipc::stop_requested() || limit.is_some_and(|l| start.elapsed() >= l);
        let n = drain(ports, w, tally).map_err(CliError::Runtime)?;
        if stop {
            return Ok(());
        }
        if start.elapsed() >= next_progress {
            progress(a, w, tally, start.elapsed(), tty);
            next_progress += Duration::from_secs(1);
        }
        if n == 0 {
            std::thread::sleep(Duration::from_millis(1));
        }
    }
}

fn progress(a: &RecordArgs, w: &RecordingWriter, tally: &Tally, t: Duration, tty: bool) {
    let c = |topic: &str| w.counts().get(topic).copied().unwrap_or(0);
    let line = format!(
        "recording {}: {:.0} s, state {}, events {}, plans {}, stats {}, can {}, lost: state {} can {}",
        a.out.display(),
        t.as_secs_f64(),
        c(TOPIC_STATE),
        c(TOPIC_EVENTS),
        c(TOPIC_PLAN),
        c(TOPIC_STATS),
        c(TOPIC_CAN),
        tally.state_lost,
        tally.can_lost
    );
    let mut err = std::io::stderr();
    let _ = if tty {
        write!(err, "\r{line}")
    } else {
        writeln!(err, "{line}")
    };
    let _ = err.flush();
}

fn rx_err(what: &str, e: impl std::fmt::Debug) -> String {
    format!("receiving from {what}: {e:?}")
}

/// Writes everything waiting on every port; returns how many messages were taken.
fn drain(ports: &mut Ports, w: &mut RecordingWriter, tally: &mut Tally) -> Result<usize, String> {
    let mut n = 0;
    let now = ipc::wall_ns;
    while let Some(s) = ports.state.receive().map_err(|e| rx_err(TOPIC_STATE, e))? {
        n += 1;
        let p = s.payload();
        if p.validate().is_err() {
            tally.rejected += 1;
            continue;
        }
        if let Some(last) = tally.last_cycle
            && p.cycle > last + 1
        {
            tally.state_gaps += 1;
            tally.state_lost += p.cycle - last - 1;
        }
        tally.last_cycle = Some(p.cycle);
        tally.buf.clear();
        json::write_state(&mut tally.buf, p)?;
        w.write_bytes(TOPIC_STATE, now(), ns_of_s(p.t_s), &tally.buf)?;
    }
    while let Some(s) = ports
        .events
        .receive()
        .map_err(|e| rx_err(TOPIC_EVENTS, e))?
    {
        n += 1;
        let p = s.payload();
        if p.validate().is_err() {
            tally.rejected += 1;
            continue;
        }
        w.write(TOPIC_EVENTS, now(), ns_of_s(p.t_s), &json::event(p))?;
    }
    while let Some(s) = ports.plan.receive().map_err(|e| rx_err(TOPIC_PLAN, e))? {
        n += 1;
        let p = s.payload();
        if p.validate().is_err() {
            tally.rejected += 1;
            continue;
        }
        w.write(TOPIC_PLAN, now(), 0, &json::plan(p))?;
    }
    while let Some(s) = ports.stats.receive().map_err(|e| rx_err(TOPIC_STATS, e))? {
        n += 1;
        let p = s.payload();
        if p.validate().is_err() {
            tally.rejected += 1;
            continue;
        }
        w.write(TOPIC_STATS, now(), ns_of_s(p.t_s), &json::stats(p))?;
    }
    if let Some(bus) = ports.bus.as_mut() {
        while let Some(ev) = bus.try_recv().map_err(|e| format!("the bus: {e}"))? {
            n += 1;
            let t_s = ipc::monotonic_s();
            tally.buf.clear();
            json::write_can_frame(&mut tally.buf, ev.frame(), t_s)?;
            w.write_bytes(TOPIC_CAN, now(), ns_of_s(t_s), &tally.buf)?;
        }
        tally.can_lost = bus.stats().lost_frames;
    }
    Ok(n)
}
