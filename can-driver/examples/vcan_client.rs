//! SocketCAN benchmark client for vcan0 (run by tests/vcan/run-vm.sh inside the qemu guest, or natively).
//!
//! `vcan_client bench [--iface vcan0] [--frames N] [--samples M]` prints one line
//! `HOPPER-VCAN-BENCH frames=N frames_per_s=.. samples=M latency_p50_us=.. latency_p99_us=.. latency_max_us=..`
//! - throughput: N frames from one socket to another on the same interface, at most WINDOW in flight
//!   (so the receiver's queue never overflows and no frame is lost), frames received per second;
//! - one-way latency: M times, the time from just before `write` on one socket to the return of `read` on
//!   the other (one frame in flight, sender and receiver in one thread).

#[cfg(target_os = "linux")]
mod bench {
    use std::time::{Duration, Instant};

    use socketcan::{CanFrame, CanSocket, EmbeddedFrame, Socket, StandardId};

    /// Frames in flight during the throughput run: well below the default socket receive queue.
    const WINDOW: u32 = 32;
    const RX_TIMEOUT: Duration = Duration::from_secs(2);
    const BENCH_ID: u16 = 0x321;

    pub struct Args {
        pub iface: String,
        pub frames: u32,
        pub samples: u32,
    }

    pub fn parse(args: &[String]) -> Result<Args, String> {
        let mut it = args.iter();
        match it.next().map(String::as_str) {
            Some("bench") => {}
            Some(other) => return Err(format!("unknown subcommand {other:?}; expected \"bench\"")),
            None => return Err("missing subcommand; expected \"bench\"".into()),
        }
        let mut out = Args {
            iface: "vcan0".into(),
            frames: 20_000,
            samples: 5_000,
        };
        while let Some(flag) = it.next() {
            let value = it.next().ok_or_else(|| format!("{flag} needs a value"))?;
            match flag.as_str() {
                "--iface" => out.iface = value.clone(),
                "--frames" => out.frames = positive(flag, value)?,
                "--samples" => out.samples = positive(flag, value)?,
                _ => return Err(format!("unknown option {flag:?}")),
            }
        }
        Ok(out)
    }

    fn positive(flag: &str, value: &str) -> Result<u32, String> {
        match value.parse::<u32>() {
            Ok(n) if n > 0 => Ok(n),
            _ => Err(format!("{flag} must be a positive integer, got {value:?}")),
        }
    }

    fn frame(seq: u32) -> Result<CanFrame, String> {
        let id = StandardId::new(BENCH_ID).ok_or("bench id out of range")?;
        CanFrame::new(id, &seq.to_le_bytes())
            .ok_or_else(|| "cannot build a bench frame".to_string())
    }

    fn recv_seq(rx: &CanSocket) -> Result<u32, String> {
        let got = rx
            .read_frame_timeout(RX_TIMEOUT)
            .map_err(|e| format!("receive: {e}"))?;
        let bytes: [u8; 4] = got
            .data()
            .try_into()
            .map_err(|_| format!("unexpected frame {got:?}"))?;
        Ok(u32::from_le_bytes(bytes))
    }

    fn send(tx: &CanSocket, seq: u32) -> Result<(), String> {
        tx.write_frame_insist(&frame(seq)?)
            .map_err(|e| format!("send: {e}"))
    }

    /// Frames per second through the interface, checking every frame arrives in order.
    fn throughput(tx: &CanSocket, rx: &CanSocket, frames: u32) -> Result<f64, String> {
        let start = Instant::now();
        let mut sent = 0;
        while sent < frames.min(WINDOW) {
            send(tx, sent)?;
            sent += 1;
        }
        for expected in 0..frames {
            let seq = recv_seq(rx)?;
            if seq != expected {
                return Err(format!(
                    "frame {expected} expected, {seq} received: lost or reordered"
                ));
            }
            if sent < frames {
                send(tx, sent)?;
                sent += 1;
            }
        }
        Ok(f64::from(frames) / start.elapsed().as_secs_f64())
    }

    /// One-way latencies in microseconds, sorted.
    fn latencies_us(tx: &CanSocket, rx: &CanSocket, samples: u32) -> Result<Vec<f64>, String> {
        let mut out = Vec::with_capacity(samples as usize);
        for seq in 0..samples {
            let t0 = Instant::now();
            send(tx, seq)?;
            let got = recv_seq(rx)?;
            out.push(t0.elapsed().as_secs_f64() * 1e6);
            if got != seq {
                return Err(format!("latency frame {seq} expected, {got} received"));
            }
        }
        out.sort_by(f64::total_cmp);
        Ok(out)
    }

    /// Nearest-rank percentile of sorted, non-empty data.
    fn percentile(sorted: &[f64], p: f64) -> f64 {
        let rank = (p * sorted.len() as f64).ceil() as usize;
        sorted[rank.clamp(1, sorted.len()) - 1]
    }

    pub fn run(args: &Args) -> Result<String, String> {
        let open = |role: &str| {
            CanSocket::open(&args.iface).map_err(|e| format!("open {} ({role}): {e}", args.iface))
        };
        let (tx, rx) = (open("sender")?, open("receiver")?);
        let fps = throughput(&tx, &rx, args.frames)?;
        let lat = latencies_us(&tx, &rx, args.samples)?;
        Ok(format!(
            "HOPPER-VCAN-BENCH frames={} frames_per_s={fps:.0} samples={} latency_p50_us={:.1} \
             latency_p99_us={:.1} latency_max_us={:.1}",
            args.frames,
            args.samples,
            percentile(&lat, 0.50),
            percentile(&lat, 0.99),
            percentile(&lat, 1.0),
        ))
    }
}

#[cfg(target_os = "linux")]
fn main() -> std::process::ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match bench::parse(&args).and_then(|a| bench::run(&a)) {
        Ok(line) => {
            println!("{line}");
            std::process::ExitCode::SUCCESS
        }
        Err(msg) => {
            eprintln!("vcan_client: {msg}");
            std::process::ExitCode::from(1)
        }
    }
}

#[cfg(not(target_os = "linux"))]
fn main() {
    eprintln!("vcan_client: SocketCAN exists only on Linux");
    std::process::exit(1);
}
