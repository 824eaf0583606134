//! SocketCAN benchmark client for vcan0 (run by tests/vcan/run-vm.sh inside the qemu guest, or natively).
//!
//! `vcan_client bench [--iface vcan0] [--frames N] [--samples M]` prints one line per path,
//! `HOPPER-VCAN-BENCH path=P frames=N frames_per_s=.. samples=M latency_p50_us=.. latency_p99_us=.. latency_max_us=..`,
//! for P = `socketcan` (the socketcan crate's blocking sockets) and `canbus` (`can_driver::open_bus`, the
//! `CanBus` trait the controller uses: non-blocking socket, poll, error frames enabled).
//! - throughput: N frames from one node to another on the same interface, at most WINDOW in flight
//!   (so the receiver's queue never overflows and no frame is lost), frames received per second;
//! - one-way latency: M times, the time from just before the send on one node to the return of the
//!   receive on the other (one frame in flight, sender and receiver in one thread).

#[cfg(target_os = "linux")]
mod bench {
    use std::time::{Duration, Instant};

    use can_driver::{BusEvent, CanBus, open_bus};
    use socketcan::{CanSocket, EmbeddedFrame, Socket, StandardId};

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

    /// One sending and one receiving node on the interface; frames carry a sequence number.
    trait Pair {
        fn send(&mut self, seq: u32) -> Result<(), String>;
        fn recv(&mut self) -> Result<u32, String>;
    }

    fn seq_of(data: &[u8]) -> Result<u32, String> {
        let bytes: [u8; 4] = data
            .try_into()
            .map_err(|_| format!("unexpected payload {data:02x?}"))?;
        Ok(u32::from_le_bytes(bytes))
    }

    struct Raw(CanSocket, CanSocket);

    impl Pair for Raw {
        fn send(&mut self, seq: u32) -> Result<(), String> {
            let id = StandardId::new(BENCH_ID).ok_or("bench id out of range")?;
            let frame = socketcan::CanFrame::new(id, &seq.to_le_bytes()).ok_or("bench frame")?;
            self.0
                .write_frame_insist(&frame)
                .map_err(|e| format!("send: {e}"))
        }

        fn recv(&mut self) -> Result<u32, String> {
            let got = self
                .1
                .read_frame_timeout(RX_TIMEOUT)
                .map_err(|e| format!("receive: {e}"))?;
            seq_of(got.data())
        }
    }

    struct Bus(Box<dyn CanBus>, Box<dyn CanBus>);

    impl Pair for Bus {
        fn send(&mut self, seq: u32) -> Result<(), String> {
            let frame = can_driver::CanFrame::new(u32::from(BENCH_ID), &seq.to_le_bytes())
                .map_err(|e| format!("bench frame: {e}"))?;
            self.0.send(&frame).map_err(|e| format!("send: {e}"))
        }

        fn recv(&mut self) -> Result<u32, String> {
            match self.1.recv_timeout(RX_TIMEOUT) {
                Ok(Some(BusEvent::Frame(f))) => seq_of(f.data()),
                Ok(Some(other)) => Err(format!("unexpected bus event {other:?}")),
                Ok(None) => Err(format!("no frame within {RX_TIMEOUT:?}")),
                Err(e) => Err(format!("receive: {e}")),
            }
        }
    }

    /// Frames per second through the interface, checking every frame arrives in order.
    fn throughput(pair: &mut dyn Pair, frames: u32) -> Result<f64, String> {
        let start = Instant::now();
        let mut sent = 0;
        while sent < frames.min(WINDOW) {
            pair.send(sent)?;
            sent += 1;
        }
        for expected in 0..frames {
            let seq = pair.recv()?;
            if seq != expected {
                return Err(format!(
                    "frame {expected} expected, {seq} received: lost or reordered"
                ));
            }
            if sent < frames {
                pair.send(sent)?;
                sent += 1;
            }
        }
        Ok(f64::from(frames) / start.elapsed().as_secs_f64())
    }

    /// One-way latencies in microseconds, sorted.
    fn latencies_us(pair: &mut dyn Pair, samples: u32) -> Result<Vec<f64>, String> {
        let mut out = Vec::with_capacity(samples as usize);
        for seq in 0..samples {
            let t0 = Instant::now();
            pair.send(seq)?;
            let got = pair.recv()?;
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

    fn measure(path: &str, pair: &mut dyn Pair, args: &Args) -> Result<String, String> {
        let fps = throughput(pair, args.frames)?;
        let lat = latencies_us(pair, args.samples)?;
        Ok(format!(
            "HOPPER-VCAN-BENCH path={path} frames={} frames_per_s={fps:.0} samples={} \
             latency_p50_us={:.1} latency_p99_us={:.1} latency_max_us={:.1}",
            args.frames,
            args.samples,
            percentile(&lat, 0.50),
            percentile(&lat, 0.99),
            percentile(&lat, 1.0),
        ))
    }

    pub fn run(args: &Args) -> Result<Vec<String>, String> {
        let raw_socket = |role: &str| {
            CanSocket::open(&args.iface).map_err(|e| format!("open {} ({role}): {e}", args.iface))
        };
        let bus = |role: &str| open_bus(&args.iface).map_err(|e| format!("open_bus ({role}): {e}"));
        let mut raw = Raw(raw_socket("sender")?, raw_socket("receiver")?);
        let first = measure("socketcan", &mut raw, args)?;
        drop(raw);
        let mut trait_path = Bus(bus("sender")?, bus("receiver")?);
        Ok(vec![first, measure("canbus", &mut trait_path, args)?])
    }
}

#[cfg(target_os = "linux")]
fn main() -> std::process::ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match bench::parse(&args).and_then(|a| bench::run(&a)) {
        Ok(lines) => {
            for line in lines {
                println!("{line}");
            }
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
