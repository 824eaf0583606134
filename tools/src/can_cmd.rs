//! `hopper can dump|play`: capture a bus in can-utils' candump log format and play captures back,
//! so logs move between this project and `candump -l` / `canplayer` both ways.

use crate::CliError;
use can_driver::candump::{LogLine, format_frame, format_line, parse_log};
use can_driver::cansimple::{Decoder, NodeMap, decode};
use can_driver::layout::CanLayout;
use can_driver::{BusError, BusEvent, BusSpec, CanBus, CanFrame};
use clap::{Args, Subcommand};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

#[derive(Args)]
pub struct CanArgs {
    #[command(subcommand)]
    command: CanCommand,
}

#[derive(Subcommand)]
enum CanCommand {
    /// Print every frame on the bus as a candump log line: `(secs.micros) iface ID#DATA`.
    Dump(DumpArgs),
    /// Send the frames of a candump log onto the bus, spaced as their timestamps are.
    Play(PlayArgs),
}

#[derive(Args)]
struct DumpArgs {
    /// The bus: `can0`, `vcan0`, `shm:<name>`.
    #[arg(long)]
    bus: String,
    /// Append the decoded CANSimple message as a `; …` comment (canplayer ignores it).
    #[arg(long)]
    decode: bool,
    /// With --decode: name each node's role from this CAN layout (config/can.toml).
    #[arg(long, requires = "decode")]
    layout: Option<PathBuf>,
    /// The interface name written into each line (default: the bus name).
    #[arg(long)]
    iface: Option<String>,
    /// Stop after this many frames.
    #[arg(long)]
    count: Option<u64>,
}

#[derive(Args)]
struct PlayArgs {
    /// The candump log file.
    file: PathBuf,
    /// The bus: `can0`, `vcan0`, `shm:<name>`.
    #[arg(long)]
    bus: String,
    /// Send as fast as possible instead of honouring the timestamps' spacing.
    #[arg(long)]
    fast: bool,
}

pub fn run(args: CanArgs) -> Result<(), CliError> {
    can_driver::shm::quiet_iceoryx2_logs();
    match args.command {
        CanCommand::Dump(a) => dump(a),
        CanCommand::Play(a) => play(a),
    }
}

/// Bad names are the user's to fix (exit 2); a bus that will not open is a run-time failure.
fn open(spec: &str) -> Result<Box<dyn CanBus>, CliError> {
    let spec: BusSpec = spec
        .parse()
        .map_err(|e: BusError| CliError::Input(format!("--bus: {e}")))?;
    spec.open().map_err(|e| CliError::Runtime(e.to_string()))
}

/// How `--decode` names frames: plain CANSimple, or checked against a layout's node map.
enum Annotator {
    Plain,
    Layout(Decoder),
}

impl Annotator {
    fn new(layout: Option<&Path>) -> Result<Self, CliError> {
        let Some(path) = layout else {
            return Ok(Annotator::Plain);
        };
        let layout = CanLayout::load(path).map_err(|e| CliError::Input(e.to_string()))?;
        let map: NodeMap = layout
            .node_map()
            .map_err(|e| CliError::Input(format!("{}: {e}", path.display())))?;
        Ok(Annotator::Layout(Decoder::new(map)))
    }

    fn comment(&mut self, event: &BusEvent) -> String {
        match event {
            BusEvent::Error { kind, .. } => return format!("; error frame: {kind:?}"),
            BusEvent::BusOff { .. } => return "; error frame: bus-off".into(),
            BusEvent::Frame(_) => {}
        }
        let frame = event.frame();
        match self {
            Annotator::Plain => match decode(frame) {
                Ok((node, msg)) => format!("; node {node} {msg}"),
                Err(e) => format!("; not CANSimple: {e}"),
            },
            Annotator::Layout(dec) => match dec.decode(frame) {
                Ok(d) => format!("; node {} ({:?}) {}", d.node_id, d.role, d.message),
                Err(e) => format!("; rejected: {e}"),
            },
        }
    }
}

fn now_us() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_micros() as u64)
}

fn dump(args: DumpArgs) -> Result<(), CliError> {
    let mut annotate = if args.decode {
        Some(Annotator::new(args.layout.as_deref())?)
    } else {
        None
    };
    let mut bus = open(&args.bus)?;
    let iface = args.iface.unwrap_or_else(|| bus.name().to_string());
    if iface.is_empty() || iface.contains(char::is_whitespace) {
        return Err(CliError::Input(format!(
            "--iface {iface:?}: an interface name must be non-empty without spaces"
        )));
    }
    // Tells a waiting test (or a person) that frames sent from now on will be seen.
    eprintln!("hopper can dump: listening on {}", bus.name());
    let mut out = std::io::BufWriter::new(std::io::stdout().lock());
    let mut seen = 0u64;
    while args.count.is_none_or(|n| seen < n) {
        let event = match bus.try_recv() {
            Ok(Some(ev)) => ev,
            Ok(None) => {
                // Queue drained: show what we have before sleeping.
                out.flush().map_err(write_err)?;
                match bus.recv_timeout(Duration::from_millis(100)) {
                    Ok(Some(ev)) => ev,
                    Ok(None) => continue,
                    Err(e) => return Err(CliError::Runtime(e.to_string())),
                }
            }
            Err(e) => return Err(CliError::Runtime(e.to_string())),
        };
        let line = LogLine {
            t_us: now_us(),
            iface: iface.clone(),
            frame: *event.frame(),
        };
        let mut text = format_line(&line);
        if let Some(a) = annotate.as_mut() {
            text.push(' ');
            text.push_str(&a.comment(&event));
        }
        writeln!(out, "{text}").map_err(write_err)?;
        seen += 1;
    }
    out.flush().map_err(write_err)?;
    report_stats(bus.as_ref());
    Ok(())
}

fn write_err(e: std::io::Error) -> CliError {
    CliError::Runtime(format!("writing the dump: {e}"))
}

fn report_stats(bus: &dyn CanBus) {
    let s = bus.stats();
    eprintln!(
        "hopper can dump: {} frames, {} error frames, {} lost, {} malformed on {}",
        s.rx_frames,
        s.error_frames,
        s.lost_frames,
        s.malformed,
        bus.name()
    );
}

/// Reads and checks a capture: every line parses, timestamps never go backwards.
fn read_capture(path: &Path) -> Result<Vec<LogLine>, CliError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| CliError::Input(format!("{}: {e}", path.display())))?;
    let lines =
        parse_log(&text).map_err(|e| CliError::Input(format!("{}: {e}", path.display())))?;
    // Line numbers for the order check, counting blank lines as parse_log does.
    let numbers: Vec<usize> = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, _)| i + 1)
        .collect();
    for (k, pair) in lines.windows(2).enumerate() {
        if pair[1].t_us < pair[0].t_us {
            return Err(CliError::Input(format!(
                "{}: line {}: timestamp goes back {} µs from the line before",
                path.display(),
                numbers[k + 1],
                pair[0].t_us - pair[1].t_us
            )));
        }
    }
    Ok(lines)
}

fn play(args: PlayArgs) -> Result<(), CliError> {
    let lines = read_capture(&args.file)?;
    let mut bus = open(&args.bus)?;
    let Some(first) = lines.first() else {
        return Ok(());
    };
    let (t0_us, start) = (first.t_us, Instant::now());
    for line in &lines {
        if !args.fast {
            let due = start + Duration::from_micros(line.t_us - t0_us);
            if let Some(wait) = due.checked_duration_since(Instant::now()) {
                std::thread::sleep(wait);
            }
        }
        send(bus.as_mut(), &line.frame)?;
    }
    eprintln!(
        "hopper can play: {} frames sent on {}",
        bus.stats().tx_frames,
        bus.name()
    );
    Ok(())
}

fn send(bus: &mut dyn CanBus, frame: &CanFrame) -> Result<(), CliError> {
    bus.send(frame)
        .map_err(|e| CliError::Runtime(format!("sending {}: {e}", format_frame(frame))))
}
