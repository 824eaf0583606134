//! `hopper hw check`: listen to the bus and say, node by node, whether each configured drive is
//! there, healthy and idle, before anything is armed (see [`check`] for the rules). It sends
//! nothing. Exit 0 when every node passes, 1 when one fails, 2 for bad input.

use crate::cli_error::CliError;
use can_driver::layout::CanLayout;
use clap::{Args, Subcommand};
use std::path::PathBuf;
use std::time::Duration;

#[path = "hw/check.rs"]
pub mod check;
#[path = "hw/positions.rs"]
pub mod positions;

#[derive(Debug, Args)]
pub struct HwArgs {
    #[command(subcommand)]
    command: HwCommand,
}

#[derive(Debug, Subcommand)]
enum HwCommand {
    /// Listen to each configured drive (heartbeat, axis state, errors, encoder rate) and print
    /// PASS/FAIL per node; sends nothing.
    Check(CheckArgs),
}

#[derive(Debug, Args)]
pub struct CheckArgs {
    /// Bus: `can0`, `vcan0`, `shm:<name>` (default: bus.spec of the hopperd config).
    #[arg(long)]
    pub bus: Option<String>,
    /// A hopperd config (config/hopperd.toml): its CAN layout names the nodes and rates;
    /// default: the embedded configs.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// How long to listen, in seconds (at least two heartbeat periods).
    #[arg(long, default_value_t = 1.0)]
    pub listen_s: f64,
    /// The bitrate the drives use (docs/hardware.md: 1 Mbit/s); a real interface at another
    /// one fails.
    #[arg(long, default_value_t = BITRATE_BPS)]
    pub bitrate: u32,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: HwArgs) -> Result<(), CliError> {
    match args.command {
        HwCommand::Check(a) => run_check(&a),
    }
}

/// The layout, the bounds of the positions, and the bus `--config`/`--bus` name.
fn layout_and_bus(args: &CheckArgs) -> Result<(CanLayout, positions::Bounds, String), CliError> {
    let s =
        stack_config::load(args.config.as_deref()).map_err(|e| CliError::Input(e.to_string()))?;
    let bus = args.bus.clone().unwrap_or(s.daemon.bus.spec.clone());
    bus.parse::<can_driver::BusSpec>()
        .map_err(|e| CliError::Input(format!("--bus: {e}")))?;
    let bounds = positions::Bounds::of(&s);
    Ok((s.can, bounds, bus))
}

/// `--listen-s`, checked against the layout's heartbeat period.
fn window(listen_s: f64, layout: &CanLayout) -> Result<Duration, CliError> {
    let least = 2.0 * layout.timing.heartbeat_period_s;
    if !(listen_s.is_finite() && (least..=600.0).contains(&listen_s)) {
        return Err(CliError::Input(format!(
            "--listen-s must be between {least} s (two heartbeat periods) and 600 s, got {listen_s}"
        )));
    }
    Ok(Duration::from_secs_f64(listen_s))
}

/// Listens on `bus` for `window` as one more node and tallies what the layout's nodes sent.
pub fn listen(bus: &str, layout: &CanLayout, window: Duration) -> Result<check::Heard, CliError> {
    let mut node = can_driver::open_bus(bus).map_err(|e| CliError::Runtime(e.to_string()))?;
    check::listen(node.as_mut(), layout, window).map_err(|e| CliError::Runtime(e.to_string()))
}

/// The interface itself (SocketCAN buses that are not vcan): up, bitrate, controller state.
pub struct Interface {
    pub lines: Vec<String>,
    pub pass: bool,
    json: serde_json::Value,
}

/// The drives' bitrate (docs/hardware.md).
pub const BITRATE_BPS: u32 = 1_000_000;

pub fn interface_check(bus: &str, bitrate_bps: u32) -> Result<Option<Interface>, CliError> {
    let Ok(can_driver::BusSpec::SocketCan(iface)) = bus.parse::<can_driver::BusSpec>() else {
        return Ok(None);
    };
    let kind = can_driver::link_kind::link_kind(&iface)
        .map_err(|e| CliError::Runtime(format!("{iface}: {e}")))?;
    if kind.as_deref() == Some("vcan") {
        return Ok(Some(Interface {
            lines: vec![format!(
                "note: {iface} is a vcan (virtual): no bitrate or controller to check"
            )],
            pass: true,
            json: serde_json::json!({"name": iface, "kind": "vcan"}),
        }));
    }
    let s = can_driver::link_settings::link_settings(&iface)
        .map_err(|e| CliError::Runtime(e.to_string()))?;
    let problems = s.problems(bitrate_bps);
    let mut lines = vec![format!(
        "{} interface {iface} ({})  {}  bitrate {}  restart-ms {}  state {}{}",
        if problems.is_empty() { "PASS" } else { "FAIL" },
        kind.as_deref().unwrap_or("no kind"),
        if s.up { "up" } else { "down" },
        s.bitrate_bps.map_or("-".into(), |b| b.to_string()),
        s.restart_ms.map_or("-".into(), |m| m.to_string()),
        s.state.unwrap_or("-"),
        if problems.is_empty() {
            String::new()
        } else {
            format!("  — {}", problems.join("; "))
        }
    )];
    lines.extend(s.notes().into_iter().map(|n| format!("note: {n}")));
    Ok(Some(Interface {
        pass: problems.is_empty(),
        json: serde_json::json!({
            "name": iface, "kind": kind, "up": s.up, "bitrate_bps": s.bitrate_bps,
            "restart_ms": s.restart_ms, "state": s.state, "problems": problems,
        }),
        lines,
    }))
}

fn run_check(args: &CheckArgs) -> Result<(), CliError> {
    launcher::quiet_ipc_logs();
    let (layout, bounds, bus) = layout_and_bus(args)?;
    let window = window(args.listen_s, &layout)?;
    if !args.json {
        eprintln!(
            "hopper hw check: listening on {bus} for {:.1} s (nothing is sent)",
            window.as_secs_f64()
        );
    }
    let interface = interface_check(&bus, args.bitrate)?;
    if !args.json {
        // Before listening: a bus that cannot be opened still shows what is wrong with it.
        for line in interface.iter().flat_map(|i| &i.lines) {
            println!("{line}");
        }
    }
    let heard = listen(&bus, &layout, window)?;
    let want = check::Expected::of(&layout);
    let link_ok = interface.as_ref().is_none_or(|i| i.pass);
    let at = positions::Positions::read(&heard, &layout, bounds.l0_m);
    let placed = at.problems(bounds).is_empty();
    if args.json {
        let mut v = heard.to_json(want);
        v["pass"] = (heard.passed(want) && link_ok && placed).into();
        v["interface"] = interface.map_or(serde_json::Value::Null, |i| i.json);
        v["positions"] = at.to_json(bounds);
        println!("{v}");
    } else {
        for line in heard.lines(want) {
            println!("{line}");
        }
        println!("{}", at.line(bounds));
        println!("firmware version: not queried (Get_Version is not in the codec yet)");
    }
    if !link_ok {
        return Err(CliError::Runtime(format!(
            "hw check on {bus}: the interface's settings are wrong (above)"
        )));
    }
    if !placed {
        return Err(CliError::Runtime(format!(
            "hw check on {bus}: the positions say an offset or a sign is wrong (above)"
        )));
    }
    if heard.passed(want) {
        Ok(())
    } else {
        Err(CliError::Runtime(format!(
            "hw check on {bus}: {} of {} nodes failed",
            heard
                .nodes
                .iter()
                .filter(|n| !n.problems(heard.window_s, want).is_empty())
                .count(),
            heard.nodes.len()
        )))
    }
}
