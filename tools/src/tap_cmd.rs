//! `hopper tap`: a live view of hopperd — phase, L, La and u as sparklines, the last apexes
//! against their targets, the wake-up latency histogram (hopper/stats), faults (hopper/events);
//! q, Esc or Ctrl-C quits and restores the terminal. `hopper tap --json` prints one JSON line per
//! state sample (every `--every`-th), per event, per stats message and per model estimate instead,
//! each with a `"type"` of `state`, `event`, `stats` or `model` and the payload's fields (see
//! `diag::json`). The live view shows hopper-planner's estimate of γ, b1, f1 (hopper/model) with
//! their standard deviations, when the planner publishes one.
//!
//! Tap is one more subscriber on hopper/state, hopper/events, hopper/stats and hopper/model; the
//! services
//! have safe overflow (checked on attach), so a slow or stopped tap loses its oldest samples and
//! hopperd never waits for it: attaching and detaching never disturb the daemon.

use crate::cli_error::CliError;
use crate::diag::ipc::{self, Ipc};
use crate::diag::json;
use clap::Args;
use iceoryx2::port::subscriber::Subscriber;
use ipc_types::services;
use ipc_types::{Event, ModelEstimate, StateSample, Stats};
use serde_json::Value;
use std::io::Write;
use std::time::{Duration, Instant};

#[path = "tap/view.rs"]
mod view;

#[derive(Debug, Args)]
pub struct TapArgs {
    /// Print JSON lines instead of the live view.
    #[arg(long)]
    json: bool,
    /// With --json: print every N-th state sample (events and stats always).
    #[arg(long, value_name = "N", default_value_t = 1)]
    every: u64,
    /// With --json: stop after this many state lines.
    #[arg(long, value_name = "N")]
    count: Option<u64>,
    /// Stop after this many seconds.
    #[arg(long, value_name = "T")]
    duration_s: Option<f64>,
}

/// The four subscriptions of a tap.
pub struct Ports {
    pub state: Subscriber<Ipc, StateSample, ()>,
    pub events: Subscriber<Ipc, Event, ()>,
    pub stats: Subscriber<Ipc, Stats, ()>,
    pub model: Subscriber<Ipc, ModelEstimate, ()>,
}

impl Ports {
    pub fn attach(node: &iceoryx2::node::Node<Ipc>) -> Result<Self, CliError> {
        let rt = |e: services::ServiceError| CliError::Runtime(e.to_string());
        Ok(Self {
            state: ipc::subscriber(&services::open_state(node).map_err(rt)?, services::STATE)
                .map_err(CliError::Runtime)?,
            events: ipc::subscriber(&services::open_events(node).map_err(rt)?, services::EVENTS)
                .map_err(CliError::Runtime)?,
            stats: ipc::subscriber(&services::open_stats(node).map_err(rt)?, services::STATS)
                .map_err(CliError::Runtime)?,
            model: ipc::subscriber(&services::open_model(node).map_err(rt)?, services::MODEL)
                .map_err(CliError::Runtime)?,
        })
    }
}

/// One received, validated message.
pub enum Received {
    State(StateSample),
    Event(Event),
    Stats(Box<Stats>),
    Model(ModelEstimate),
}

/// Takes everything waiting (invalid samples are skipped and counted in `refused`).
pub fn drain(ports: &Ports, out: &mut Vec<Received>, refused: &mut u64) -> Result<(), CliError> {
    let rx = |what: &str, e: &dyn std::fmt::Debug| {
        CliError::Runtime(format!("receiving from {what}: {e:?}"))
    };
    while let Some(s) = ports.state.receive().map_err(|e| rx("hopper/state", &e))? {
        match s.payload().validate() {
            Ok(_) => out.push(Received::State(*s.payload())),
            Err(_) => *refused += 1,
        }
    }
    while let Some(s) = ports
        .events
        .receive()
        .map_err(|e| rx("hopper/events", &e))?
    {
        match s.payload().validate() {
            Ok(_) => out.push(Received::Event(*s.payload())),
            Err(_) => *refused += 1,
        }
    }
    while let Some(s) = ports.stats.receive().map_err(|e| rx("hopper/stats", &e))? {
        match s.payload().validate() {
            Ok(()) => out.push(Received::Stats(Box::new(*s.payload()))),
            Err(_) => *refused += 1,
        }
    }
    while let Some(s) = ports.model.receive().map_err(|e| rx("hopper/model", &e))? {
        match s.payload().validate() {
            Ok(_) => out.push(Received::Model(*s.payload())),
            Err(_) => *refused += 1,
        }
    }
    Ok(())
}

fn check(a: &TapArgs) -> Result<(), CliError> {
    if a.every == 0 {
        return Err(CliError::Input("--every 0: must be at least 1".into()));
    }
    if let Some(t) = a.duration_s
        && !(t.is_finite() && t > 0.0)
    {
        return Err(CliError::Input(format!(
            "--duration-s {t}: must be a finite number of seconds > 0"
        )));
    }
    if !a.json && (a.count.is_some() || a.every != 1) {
        return Err(CliError::Input("--count and --every go with --json".into()));
    }
    Ok(())
}

pub fn run(a: TapArgs) -> Result<(), CliError> {
    check(&a)?;
    ipc::install_stop_handler().map_err(CliError::Runtime)?;
    let node = ipc::node().map_err(CliError::Runtime)?;
    let ports = Ports::attach(&node)?;
    let limit = a.duration_s.map(Duration::from_secs_f64);
    if a.json {
        json_lines(&a, &ports, limit)
    } else {
        view::run(&ports, limit)
    }
}

/// `value` with `"type": kind` in front.
fn typed(kind: &str, value: Value) -> Value {
    let mut m = serde_json::Map::new();
    m.insert("type".into(), Value::from(kind));
    if let Value::Object(fields) = value {
        m.extend(fields);
    }
    Value::Object(m)
}

/// With --json and nothing received for this long, say on stderr that the tap is waiting (stdout
/// stays JSON only).
const SAY_WAITING_AFTER: Duration = Duration::from_secs(1);

fn json_lines(a: &TapArgs, ports: &Ports, limit: Option<Duration>) -> Result<(), CliError> {
    let start = Instant::now();
    let mut said_waiting = false;
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    let (mut seen, mut printed, mut refused) = (0u64, 0u64, 0u64);
    let mut batch = Vec::new();
    loop {
        if ipc::stop_requested() || limit.is_some_and(|l| start.elapsed() >= l) {
            return Ok(());
        }
        batch.clear();
        drain(ports, &mut batch, &mut refused)?;
        if !said_waiting && seen == 0 && batch.is_empty() && start.elapsed() >= SAY_WAITING_AFTER {
            said_waiting = true;
            eprintln!(
                "hopper tap: waiting for hopperd: no sample on {} yet (is the stack running, under \
                 this HOPPER_IPC_PREFIX?)",
                services::name(services::STATE)
            );
        }
        for r in batch.drain(..) {
            let line = match r {
                Received::State(s) => {
                    seen += 1;
                    if (seen - 1) % a.every != 0 {
                        continue;
                    }
                    printed += 1;
                    typed("state", json::state(&s))
                }
                Received::Event(e) => typed("event", json::event(&e)),
                Received::Stats(s) => typed("stats", json::stats(&s)),
                Received::Model(m) => typed("model", json::model(&m)),
            };
            // A closed pipe (e.g. `| head`) ends the tap quietly.
            if writeln!(out, "{line}").is_err() {
                return Ok(());
            }
            if a.count.is_some_and(|n| printed >= n) {
                let _ = out.flush();
                return Ok(());
            }
        }
        let _ = out.flush();
        std::thread::sleep(Duration::from_millis(2));
    }
}
