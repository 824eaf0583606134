//! `hopper bench can`: the shm CAN bus (`shm:`) between two processes: this one and a peer (this
//! executable again, `hopper bench can --peer BUS`) on a fresh bus `shm:bench-can-<pid>`.
//! - One-way latency: pings, one in flight, each carrying its CLOCK_MONOTONIC send time; the peer
//!   (blocked in `recv_timeout`, as hopperd's bus reader) takes now − stamp on receipt (both
//!   processes read the same system-wide clock) and sends it back. Paced at 1 kHz like the
//!   control loop (so the figure includes the peer's wake-up), and back to back.
//! - Throughput: frames to the peer with at most WINDOW in flight (the peer acknowledges every
//!   ACK_EVERY frames), so its queue never overflows; frames/s, and the peer's lost-frame count.

use super::{Summary, now_ns, warn_debug};
use crate::cli_error::CliError;
use can_driver::{BusEvent, CanBus, CanFrame, open_bus};
use clap::Args;
use serde_json::json;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

#[derive(Debug, Args)]
pub struct CanArgs {
    /// Latency samples per mode.
    #[arg(long, default_value_t = 3000)]
    samples: usize,
    /// Frames of the throughput run.
    #[arg(long, default_value_t = 100_000)]
    frames: u64,
    /// One JSON line.
    #[arg(long)]
    json: bool,
    /// Internal: be the peer process on this bus.
    #[arg(long, hide = true, value_name = "BUS")]
    peer: Option<String>,
}

const ID_DATA: u32 = 0x100;
const ID_ACK: u32 = 0x101;
const ID_PING: u32 = 0x200;
const ID_PONG: u32 = 0x201;
const ID_READY: u32 = 0x7F0;
const ID_QUIT: u32 = 0x7FE;
const WINDOW: u64 = 128;
const ACK_EVERY: u64 = 32;
const TIMEOUT: Duration = Duration::from_secs(5);

fn frame(id: u32, w: u64) -> Result<CanFrame, String> {
    CanFrame::new(id, &w.to_le_bytes()).map_err(|e| e.to_string())
}

fn word(f: &CanFrame) -> u64 {
    let mut b = [0u8; 8];
    b[..f.data().len()].copy_from_slice(f.data());
    u64::from_le_bytes(b)
}

fn send(bus: &mut dyn CanBus, id: u32, w: u64) -> Result<(), String> {
    bus.send(&frame(id, w)?).map_err(|e| e.to_string())
}

/// The next frame, or an error after TIMEOUT.
fn next(bus: &mut dyn CanBus) -> Result<CanFrame, String> {
    match bus.recv_timeout(TIMEOUT).map_err(|e| e.to_string())? {
        Some(BusEvent::Frame(f)) => Ok(f),
        Some(other) => Err(format!("unexpected {other:?}")),
        None => Err("no frame for 5 s".into()),
    }
}

/// The peer process: answers each ping with its one-way latency, and acknowledges data frames
/// (low 32 bits: frames received so far; high 32: frames lost so far).
fn peer(spec: &str) -> Result<(), String> {
    let mut bus = open_bus(spec).map_err(|e| e.to_string())?;
    send(bus.as_mut(), ID_READY, 0)?;
    let mut count = 0u64;
    loop {
        let f = next(bus.as_mut())?;
        match f.id() {
            ID_DATA => {
                count += 1;
                if count.is_multiple_of(ACK_EVERY) || word(&f) == u64::MAX {
                    let lost = bus.stats().lost_frames.min(u64::from(u32::MAX));
                    send(bus.as_mut(), ID_ACK, (lost << 32) | (count & 0xFFFF_FFFF))?;
                }
            }
            ID_PING => send(bus.as_mut(), ID_PONG, now_ns().saturating_sub(word(&f)))?,
            ID_QUIT => return Ok(()),
            other => return Err(format!("unexpected id 0x{other:X}")),
        }
    }
}

fn latencies(bus: &mut dyn CanBus, n: usize, pace: Option<Duration>) -> Result<Vec<u64>, String> {
    let mut out = Vec::with_capacity(n);
    let mut due = Instant::now();
    for _ in 0..n {
        if let Some(p) = pace {
            due += p;
            if let Some(w) = due.checked_duration_since(Instant::now()) {
                std::thread::sleep(w);
            }
        }
        send(bus, ID_PING, now_ns())?;
        let f = next(bus)?;
        if f.id() != ID_PONG {
            return Err(format!("expected a pong, got 0x{:X}", f.id()));
        }
        out.push(word(&f));
    }
    Ok(out)
}

/// Frames/s of `n` frames with at most WINDOW in flight, and the peer's lost-frame count.
fn throughput(bus: &mut dyn CanBus, n: u64) -> Result<(f64, u64), String> {
    let start = Instant::now();
    let (mut sent, mut acked, mut lost) = (0u64, 0u64, 0u64);
    while acked < n {
        while sent < n && sent - acked < WINDOW {
            sent += 1;
            send(bus, ID_DATA, if sent == n { u64::MAX } else { sent })?;
        }
        let f = next(bus)?;
        if f.id() == ID_ACK {
            let w = word(&f);
            (acked, lost) = (w & 0xFFFF_FFFF, w >> 32);
        }
    }
    Ok((n as f64 / start.elapsed().as_secs_f64(), lost))
}

struct Figures {
    paced: Vec<u64>,
    b2b: Vec<u64>,
    fps: f64,
    lost: u64,
}

fn host(bus: &mut dyn CanBus, a: &CanArgs) -> Result<Figures, String> {
    if next(bus)?.id() != ID_READY {
        return Err("the peer did not say ready".into());
    }
    let paced = latencies(bus, a.samples, Some(Duration::from_millis(1)))?;
    let b2b = latencies(bus, a.samples, None)?;
    let (fps, lost) = throughput(bus, a.frames)?;
    send(bus, ID_QUIT, 0)?;
    Ok(Figures {
        paced,
        b2b,
        fps,
        lost,
    })
}

fn spawn_peer(spec: &str) -> Result<Child, String> {
    let exe = std::env::current_exe().map_err(|e| format!("this executable: {e}"))?;
    Command::new(exe)
        .args(["bench", "can", "--peer", spec])
        .stdout(Stdio::null())
        .spawn()
        .map_err(|e| format!("starting the peer: {e}"))
}

/// Both processes' outcome: the host's figures if the peer ended well too.
fn measure(a: &CanArgs) -> Result<Figures, String> {
    let spec = format!("shm:bench-can-{}", std::process::id());
    let mut bus = open_bus(&spec).map_err(|e| e.to_string())?;
    let mut child = spawn_peer(&spec)?;
    let figures = host(bus.as_mut(), a);
    if figures.is_err() {
        let _ = child.kill();
    }
    let status = child.wait().map_err(|e| e.to_string())?;
    let figures = figures?;
    if !status.success() {
        return Err(format!("the peer failed: {status}"));
    }
    Ok(figures)
}

pub fn run(a: &CanArgs) -> Result<(), CliError> {
    can_driver::shm::quiet_iceoryx2_logs();
    if let Some(spec) = &a.peer {
        return peer(spec).map_err(CliError::Runtime);
    }
    if !(1..=1_000_000).contains(&a.samples) || !(WINDOW..=100_000_000).contains(&a.frames) {
        return Err(CliError::Input(format!(
            "--samples must be 1..=1000000 and --frames {WINDOW}..=100000000"
        )));
    }
    warn_debug();
    let f = measure(a).map_err(CliError::Runtime)?;
    let none = || CliError::Runtime("no latency sample".into());
    let paced = Summary::of(f.paced).ok_or_else(none)?;
    let b2b = Summary::of(f.b2b).ok_or_else(none)?;
    println!(
        "shm CAN one-way latency, two processes, paced 1 kHz: {}",
        paced.line()
    );
    println!(
        "shm CAN one-way latency, two processes, back to back: {}",
        b2b.line()
    );
    println!(
        "shm CAN throughput: {:.0} frames/s (window {WINDOW}), peer lost {}",
        f.fps, f.lost
    );
    if a.json {
        println!(
            "{}",
            json!({"bench": "can", "paced": paced.json(), "back_to_back": b2b.json(),
                   "frames_per_s": f.fps, "lost_frames": f.lost})
        );
    }
    Ok(())
}
