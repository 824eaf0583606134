//! `hopper bench can`: the shm CAN bus (`shm:`), as `can-driver/examples/bench_shm.rs` measures
//! it but between two threads of one process: the sender stamps each frame with
//! CLOCK_MONOTONIC, the receiver (blocked in `recv_timeout`, as hopperd's bus reader) takes
//! now − stamp. Paced at 1 kHz (the control loop's rate: includes the receiver's wake-up) and
//! back to back (one frame in flight, acknowledged), plus a throughput run.

use super::{Summary, now_ns, warn_debug};
use crate::cli_error::CliError;
use can_driver::{BusEvent, CanBus, CanFrame, open_bus};
use clap::Args;
use serde_json::json;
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
}

const ID_STAMP: u32 = 0x200;
const ID_ACK: u32 = 0x201;
const ID_QUIT: u32 = 0x7FE;
const WINDOW: u64 = 128;
const TIMEOUT: Duration = Duration::from_secs(5);

fn frame(id: u32, w: u64) -> Result<CanFrame, String> {
    CanFrame::new(id, &w.to_le_bytes()).map_err(|e| e.to_string())
}

fn word(f: &CanFrame) -> u64 {
    let mut b = [0u8; 8];
    b[..f.data().len()].copy_from_slice(f.data());
    u64::from_le_bytes(b)
}

fn next(bus: &mut dyn CanBus) -> Result<CanFrame, String> {
    match bus.recv_timeout(TIMEOUT).map_err(|e| e.to_string())? {
        Some(BusEvent::Frame(f)) => Ok(f),
        Some(other) => Err(format!("unexpected {other:?}")),
        None => Err("no frame for 5 s".into()),
    }
}

/// The receiving node: records one-way latencies, acknowledges each stamped frame whose word has
/// the high bit set (back to back) and every WINDOW/4 frames of the throughput run.
fn receiver(spec: String) -> Result<(Vec<u64>, Vec<u64>, u64), String> {
    let mut bus = open_bus(&spec).map_err(|e| e.to_string())?;
    bus.send(&frame(ID_ACK, 0)?).map_err(|e| e.to_string())?;
    let (mut paced, mut b2b, mut count) = (Vec::new(), Vec::new(), 0u64);
    loop {
        let f = next(bus.as_mut())?;
        match f.id() {
            ID_STAMP => {
                let w = word(&f);
                let lat = now_ns().saturating_sub(w & !(3 << 62));
                match w >> 62 {
                    0 => paced.push(lat),
                    1 => {
                        b2b.push(lat);
                        bus.send(&frame(ID_ACK, 0)?).map_err(|e| e.to_string())?;
                    }
                    _ => {
                        count += 1;
                        if count.is_multiple_of(WINDOW / 4) {
                            bus.send(&frame(ID_ACK, count)?)
                                .map_err(|e| e.to_string())?;
                        }
                    }
                }
            }
            ID_QUIT => return Ok((paced, b2b, bus.stats().lost_frames)),
            other => return Err(format!("unexpected id 0x{other:X}")),
        }
    }
}

fn sender(bus: &mut dyn CanBus, a: &CanArgs) -> Result<f64, String> {
    // The receiver says it is there.
    next(bus)?;
    let mut due = Instant::now();
    for _ in 0..a.samples {
        due += Duration::from_millis(1);
        if let Some(w) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(w);
        }
        bus.send(&frame(ID_STAMP, now_ns())?)
            .map_err(|e| e.to_string())?;
    }
    for _ in 0..a.samples {
        bus.send(&frame(ID_STAMP, now_ns() | 1 << 62)?)
            .map_err(|e| e.to_string())?;
        next(bus)?;
    }
    let start = Instant::now();
    let (mut sent, mut acked) = (0u64, 0u64);
    let target = a.frames - a.frames % (WINDOW / 4);
    while acked < target {
        while sent < target && sent - acked < WINDOW {
            sent += 1;
            bus.send(&frame(ID_STAMP, 2 << 62)?)
                .map_err(|e| e.to_string())?;
        }
        acked = word(&next(bus)?);
    }
    let fps = target as f64 / start.elapsed().as_secs_f64();
    bus.send(&frame(ID_QUIT, 0)?).map_err(|e| e.to_string())?;
    Ok(fps)
}

pub fn run(a: &CanArgs) -> Result<(), CliError> {
    if !(1..=1_000_000).contains(&a.samples) || !(WINDOW..=100_000_000).contains(&a.frames) {
        return Err(CliError::Input(format!(
            "--samples must be 1..=1000000 and --frames {WINDOW}..=100000000"
        )));
    }
    warn_debug();
    can_driver::shm::quiet_iceoryx2_logs();
    let spec = format!("shm:bench-can-{}", std::process::id());
    let mut bus = open_bus(&spec).map_err(|e| CliError::Runtime(e.to_string()))?;
    let s2 = spec.clone();
    let rx = std::thread::spawn(move || receiver(s2));
    let fps = sender(bus.as_mut(), a).map_err(CliError::Runtime)?;
    let (paced, b2b, lost) = rx
        .join()
        .map_err(|_| CliError::Runtime("the receiver panicked".into()))?
        .map_err(CliError::Runtime)?;
    let none = || CliError::Runtime("no latency sample".into());
    let paced = Summary::of(paced).ok_or_else(none)?;
    let b2b = Summary::of(b2b).ok_or_else(none)?;
    println!("shm CAN one-way latency, paced 1 kHz: {}", paced.line());
    println!("shm CAN one-way latency, back to back: {}", b2b.line());
    println!("shm CAN throughput: {fps:.0} frames/s (window {WINDOW}), receiver lost {lost}");
    if a.json {
        println!(
            "{}",
            json!({"bench": "can", "paced": paced.json(), "back_to_back": b2b.json(),
                   "frames_per_s": fps, "lost_frames": lost})
        );
    }
    Ok(())
}
