//! Benchmark of the shm CAN transport between two processes: frames per second and one-way latency.
//!
//! `cargo run --release -p can-driver --example bench_shm [-- --frames N --samples M]`
//!
//! The program re-runs itself as the second process (the peer) on a fresh bus `shm:bench<pid>`.
//! - Throughput: N frames to the peer with at most WINDOW in flight (the peer acknowledges every
//!   ACK_EVERY frames), so the peer's queue never overflows; frames/s over the whole run, and the
//!   peer's lost-frame count (must be 0).
//! - One-way latency: M pings, one in flight, each carrying its CLOCK_MONOTONIC send time; the peer
//!   takes the difference on receipt (both processes read the same system-wide clock) and sends it
//!   back. Measured back to back, and paced at 1 kHz like the control loop (the receiver sleeps in
//!   `recv_timeout` between frames, so the paced figure includes its wake-up).

use can_driver::{BusEvent, CanBus, CanFrame, open_bus};
use std::process::{Command, ExitCode};
use std::time::{Duration, Instant};

const ID_DATA: u32 = 0x100;
const ID_ACK: u32 = 0x101;
const ID_PING: u32 = 0x200;
const ID_PONG: u32 = 0x201;
const ID_READY: u32 = 0x7F0;
const ID_QUIT: u32 = 0x7FE;
const WINDOW: u64 = 128;
const ACK_EVERY: u64 = 32;
const TIMEOUT: Duration = Duration::from_secs(5);

fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: valid pointer to a timespec; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

fn frame(id: u32, a: u64) -> Result<CanFrame, String> {
    CanFrame::new(id, &a.to_le_bytes()).map_err(|e| e.to_string())
}

fn word(f: &CanFrame) -> u64 {
    let mut b = [0u8; 8];
    b[..f.data().len()].copy_from_slice(f.data());
    u64::from_le_bytes(b)
}

/// The next data/remote frame, or an error after TIMEOUT.
fn next(bus: &mut dyn CanBus) -> Result<CanFrame, String> {
    match bus.recv_timeout(TIMEOUT).map_err(|e| e.to_string())? {
        Some(BusEvent::Frame(f)) => Ok(f),
        Some(other) => Err(format!("unexpected {other:?}")),
        None => Err("peer silent for 5 s".into()),
    }
}

fn peer(bus_name: &str) -> Result<(), String> {
    let mut bus = open_bus(bus_name).map_err(|e| e.to_string())?;
    bus.send(&frame(ID_READY, 0)?).map_err(|e| e.to_string())?;
    let mut count = 0u64;
    loop {
        let f = next(bus.as_mut())?;
        match f.id() {
            ID_DATA => {
                count += 1;
                if count.is_multiple_of(ACK_EVERY) || word(&f) == u64::MAX {
                    // Low 32 bits: frames received so far; high 32: frames lost so far.
                    let lost = bus.stats().lost_frames.min(u64::from(u32::MAX));
                    let ack = frame(ID_ACK, (lost << 32) | (count & 0xFFFF_FFFF))?;
                    bus.send(&ack).map_err(|e| e.to_string())?;
                }
            }
            ID_PING => {
                let one_way_ns = monotonic_ns().saturating_sub(word(&f));
                bus.send(&frame(ID_PONG, one_way_ns)?)
                    .map_err(|e| e.to_string())?;
            }
            ID_QUIT => return Ok(()),
            other => return Err(format!("peer got unexpected id 0x{other:X}")),
        }
    }
}

struct Args {
    frames: u64,
    samples: usize,
}

fn parse_args(args: &[String]) -> Result<Args, String> {
    let mut out = Args {
        frames: 200_000,
        samples: 5_000,
    };
    let mut it = args.iter();
    while let Some(a) = it.next() {
        let mut value = |name: &str| -> Result<u64, String> {
            let v = it.next().ok_or(format!("{name} needs a value"))?;
            v.parse::<u64>()
                .ok()
                .filter(|&n| n > 0)
                .ok_or(format!("{name} {v:?}: expected a positive integer"))
        };
        match a.as_str() {
            "--frames" => out.frames = value("--frames")?,
            "--samples" => out.samples = value("--samples")? as usize,
            other => {
                return Err(format!(
                    "unknown argument {other:?} (expected --frames N, --samples M)"
                ));
            }
        }
    }
    Ok(out)
}

fn throughput(bus: &mut dyn CanBus, n: u64) -> Result<(f64, u64), String> {
    let start = Instant::now();
    let (mut sent, mut acked, mut peer_lost) = (0u64, 0u64, 0u64);
    while acked < n {
        while sent < n && sent - acked < WINDOW {
            sent += 1;
            let payload = if sent == n { u64::MAX } else { sent };
            bus.send(&frame(ID_DATA, payload)?)
                .map_err(|e| e.to_string())?;
        }
        let f = next(bus)?;
        if f.id() == ID_ACK {
            let w = word(&f);
            acked = w & 0xFFFF_FFFF;
            peer_lost = w >> 32;
        }
    }
    Ok((n as f64 / start.elapsed().as_secs_f64(), peer_lost))
}

fn latencies(
    bus: &mut dyn CanBus,
    samples: usize,
    pace: Option<Duration>,
) -> Result<Vec<u64>, String> {
    let mut out = Vec::with_capacity(samples);
    let mut due = Instant::now();
    for _ in 0..samples {
        if let Some(p) = pace {
            due += p;
            if let Some(w) = due.checked_duration_since(Instant::now()) {
                std::thread::sleep(w);
            }
        }
        bus.send(&frame(ID_PING, monotonic_ns())?)
            .map_err(|e| e.to_string())?;
        let f = next(bus)?;
        if f.id() != ID_PONG {
            return Err(format!("expected a pong, got 0x{:X}", f.id()));
        }
        out.push(word(&f));
    }
    out.sort_unstable();
    Ok(out)
}

fn percentile_us(sorted_ns: &[u64], p: f64) -> f64 {
    let i = ((sorted_ns.len() - 1) as f64 * p).round() as usize;
    sorted_ns[i] as f64 / 1000.0
}

fn report(label: &str, ns: &[u64]) {
    println!(
        "shm one-way latency, {label}: samples={} p50_us={:.1} p99_us={:.1} max_us={:.1}",
        ns.len(),
        percentile_us(ns, 0.5),
        percentile_us(ns, 0.99),
        percentile_us(ns, 1.0)
    );
}

fn host(args: Args) -> Result<(), String> {
    let bus_name = format!("shm:bench{}", std::process::id());
    let mut bus = open_bus(&bus_name).map_err(|e| e.to_string())?;
    let exe = std::env::current_exe().map_err(|e| e.to_string())?;
    let mut child = Command::new(exe)
        .args(["--peer", &bus_name])
        .spawn()
        .map_err(|e| format!("starting the peer: {e}"))?;
    let result = (|| {
        if next(bus.as_mut())?.id() != ID_READY {
            return Err("the peer did not say ready".to_string());
        }
        let (fps, lost) = throughput(bus.as_mut(), args.frames)?;
        println!(
            "shm throughput: frames={} frames_per_s={fps:.0} window={WINDOW} peer_lost_frames={lost}",
            args.frames
        );
        report(
            "back to back",
            &latencies(bus.as_mut(), args.samples, None)?,
        );
        report(
            "paced 1 kHz",
            &latencies(bus.as_mut(), args.samples, Some(Duration::from_millis(1)))?,
        );
        bus.send(&frame(ID_QUIT, 0)?).map_err(|e| e.to_string())
    })();
    let status = child.wait().map_err(|e| e.to_string())?;
    result?;
    if !status.success() {
        return Err(format!("the peer failed: {status}"));
    }
    Ok(())
}

fn main() -> ExitCode {
    can_driver::shm::quiet_iceoryx2_logs();
    let args: Vec<String> = std::env::args().skip(1).collect();
    let result = match args.as_slice() {
        [flag, bus] if flag == "--peer" => peer(bus),
        rest => parse_args(rest).and_then(host),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("bench_shm: {e}");
            ExitCode::FAILURE
        }
    }
}
