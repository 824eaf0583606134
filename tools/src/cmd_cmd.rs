//! `hopper cmd arm|disarm|stop|reset|apex H`: one request to hopperd over hopper/command
//! (iceoryx2 request–response, `CommandRequest` → `CommandResponse`), and its answer printed:
//! status, phase after the command, latched fault.
//!
//! Exit codes: 0 accepted; 1 refused by hopperd (wrong phase, not ready, a schedule running,
//! malformed) or no answer within `--timeout-s` (no hopperd serving the channel); 2 bad input (an
//! apex that is not a positive finite height, or one outside the band the next hop can reach,
//! which hopperd's answer gives and this prints).

use crate::cli_error::CliError;
use crate::diag::{ipc, json};
use clap::{Args, Subcommand};
use ipc_types::services;
use ipc_types::{CommandKind, CommandRequest, CommandResponse, CommandStatus};
use std::time::{Duration, Instant};

#[derive(Debug, Args)]
pub struct CmdArgs {
    #[command(subcommand)]
    command: Cmd,
    /// Give up when hopperd has not answered within this many seconds.
    #[arg(long, value_name = "S", default_value_t = 2.0, global = true)]
    timeout_s: f64,
    /// Print the answer as one JSON line.
    #[arg(long, global = true)]
    json: bool,
}

#[derive(Debug, Clone, Copy, Subcommand)]
enum Cmd {
    /// Idle → armed (drives in closed loop, hopping starts when the leg leaves the ground).
    Arm,
    /// Armed, flight or stance → idle.
    Disarm,
    /// Flight or stance: land (a brake on the carriage, the apex decays), then, standing still on
    /// the foot, zero current and drives idle, latched like a fault; any other phase, or a second
    /// stop while landing: at once.
    Stop,
    /// Clear a latched fault (fault → idle).
    Reset,
    /// Set the desired apex height (world frame, m) for the following stances; hopperd refuses
    /// one outside the band the next hop can reach (its answer gives the band), and any while a
    /// --schedule runs.
    Apex {
        /// Hip height at apex, metres (> 0; within the reachable band).
        #[arg(allow_negative_numbers = true)]
        height_m: f64,
    },
}

fn request(cmd: Cmd) -> Result<(CommandKind, f64), CliError> {
    Ok(match cmd {
        Cmd::Arm => (CommandKind::Arm, 0.0),
        Cmd::Disarm => (CommandKind::Disarm, 0.0),
        Cmd::Stop => (CommandKind::Stop, 0.0),
        Cmd::Reset => (CommandKind::Reset, 0.0),
        Cmd::Apex { height_m } if height_m.is_finite() && height_m > 0.0 => {
            (CommandKind::SetApex, height_m)
        }
        Cmd::Apex { height_m } => {
            return Err(CliError::Input(format!(
                "apex HEIGHT_M = {height_m}: must be a finite height > 0 m (hopperd's answer then \
                 gives the band of apexes the next hop can reach)"
            )));
        }
    })
}

/// A request id unlikely to repeat between tools: the pid and the time.
fn request_id() -> u64 {
    (u64::from(std::process::id()) << 32) ^ (ipc::wall_ns() & 0xFFFF_FFFF)
}

pub fn run(a: CmdArgs) -> Result<(), CliError> {
    if !(a.timeout_s.is_finite() && a.timeout_s > 0.0 && a.timeout_s <= 3600.0) {
        return Err(CliError::Input(format!(
            "--timeout-s {}: must be in (0, 3600] seconds",
            a.timeout_s
        )));
    }
    let (kind, apex_m) = request(a.command)?;
    let req = CommandRequest::new(request_id(), kind, apex_m);
    let resp = send(&req, Duration::from_secs_f64(a.timeout_s))?;
    let (status, phase, fault) = resp
        .validate()
        .map_err(|e| CliError::Runtime(format!("hopperd's answer is not usable: {e}")))?;
    let band = if kind == CommandKind::SetApex {
        format!(
            ", reachable band {:.4} … {:.4} m",
            resp.band_min_m, resp.band_max_m
        )
    } else {
        String::new()
    };
    if a.json {
        println!("{}", json::response(&resp));
    } else {
        let fault = fault.map_or("none".to_string(), |f| format!("{f:?}"));
        println!("hopperd: {status:?} (phase {phase:?}, fault {fault}{band})");
    }
    match status {
        CommandStatus::Accepted => Ok(()),
        CommandStatus::BadArgument if kind == CommandKind::SetApex => {
            Err(CliError::Input(format!(
                "hopperd refused apex {apex_m} m: the next hop can reach {:.4} … {:.4} m from the \
             current apex (the believed model's reach map); step the target there",
                resp.band_min_m, resp.band_max_m
            )))
        }
        CommandStatus::BadArgument => Err(CliError::Input(format!(
            "hopperd refused the argument of {kind:?}"
        ))),
        CommandStatus::ScheduleRunning => Err(CliError::Runtime(
            "hopperd refused apex: a --schedule is running and sets every target".into(),
        )),
        CommandStatus::NotReady => Err(CliError::Runtime(format!(
            "hopperd refused {kind:?}: not ready ({})",
            fault.map_or("inputs not ready".to_string(), |f| format!(
                "{f:?}: {}",
                f.describe()
            ))
        ))),
        other => Err(CliError::Runtime(format!(
            "hopperd refused {kind:?}: {other:?} in phase {phase:?}"
        ))),
    }
}

/// Sends `req` once a server (hopperd) is connected and waits for its answer.
fn send(req: &CommandRequest, timeout: Duration) -> Result<CommandResponse, CliError> {
    let rt = CliError::Runtime;
    let node = ipc::node().map_err(rt)?;
    let service = services::open_command(&node).map_err(|e| rt(e.to_string()))?;
    let client = service
        .client_builder()
        .create()
        .map_err(|e| rt(format!("creating the command client: {e:?}")))?;
    let start = Instant::now();
    let no_answer = || {
        rt(format!(
            "no answer from hopperd on {} within {:.1} s: is hopperd running (with the same {} prefix)?",
            services::name(services::COMMAND),
            timeout.as_secs_f64(),
            services::PREFIX_ENV
        ))
    };
    // A request sent before a server is connected reaches nobody: wait for one.
    let pending = loop {
        let pending = client
            .send_copy(*req)
            .map_err(|e| rt(format!("sending the request: {e:?}")))?;
        if pending.number_of_server_connections() > 0 {
            break pending;
        }
        drop(pending);
        if start.elapsed() >= timeout {
            return Err(no_answer());
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    loop {
        if let Some(r) = pending
            .receive()
            .map_err(|e| rt(format!("receiving the answer: {e:?}")))?
        {
            let resp = *r.payload();
            if resp.request_id == req.request_id {
                return Ok(resp);
            }
        }
        if start.elapsed() >= timeout {
            return Err(no_answer());
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}
