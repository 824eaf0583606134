//! `hopper bench ipc`: hopper/state publish → receive latency between two threads, on a
//! private service with hopper/state's settings (ipc-types' queue size, safe overflow), paced
//! like hopperd (default 1 kHz). The publisher stamps each sample with CLOCK_MONOTONIC at send;
//! the subscriber takes now − stamp on receipt. It polls every `--poll-us` (default 50 µs,
//! sleeping between polls as a non-RT reader such as the planner or a tool does: the figure
//! includes that sleep's granularity and the reader's wake-up), or with `--spin` busy-polls
//! (iceoryx2's transport alone, on an idle core; on a busy machine a spinning reader is
//! preempted and its tail grows instead).

use super::{Summary, now_ns, warn_debug};
use crate::cli_error::CliError;
use crate::diag::ipc::{self, Ipc};
use clap::Args;
use iceoryx2::prelude::*;
use ipc_types::StateSample;
use ipc_types::services::{self, MAX_NODES, MAX_PUBLISHERS, MAX_SUBSCRIBERS, STATE_QUEUE};
use serde_json::json;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

#[derive(Debug, Args)]
pub struct IpcArgs {
    /// Samples to send.
    #[arg(long, default_value_t = 5000)]
    samples: usize,
    /// Publish rate.
    #[arg(long, default_value_t = 1000.0)]
    rate_hz: f64,
    /// Sleep between the reader's polls.
    #[arg(long, default_value_t = 50)]
    poll_us: u64,
    /// Busy-poll instead of sleeping.
    #[arg(long)]
    spin: bool,
    /// One JSON line.
    #[arg(long)]
    json: bool,
}

fn open(
    node: &Node<Ipc>,
    name: &str,
) -> Result<
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, StateSample, ()>,
    String,
> {
    node.service_builder(&ServiceName::new(name).map_err(|e| format!("{e:?}"))?)
        .publish_subscribe::<StateSample>()
        .max_publishers(MAX_PUBLISHERS)
        .max_subscribers(MAX_SUBSCRIBERS)
        .max_nodes(MAX_NODES)
        .subscriber_max_buffer_size(STATE_QUEUE)
        .history_size(0)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| format!("opening {name}: {e:?}"))
}

fn subscriber_side(
    name: String,
    ready: Arc<AtomicBool>,
    n: usize,
    poll: Option<Duration>,
) -> Result<Vec<u64>, String> {
    let node = ipc::node()?;
    let sub = ipc::subscriber(&open(&node, &name)?, &name)?;
    ready.store(true, Ordering::SeqCst);
    let mut out = Vec::with_capacity(n);
    let deadline = Instant::now() + Duration::from_secs(60);
    while out.len() < n && Instant::now() < deadline {
        match sub.receive().map_err(|e| format!("{e:?}"))? {
            Some(s) => {
                let t = now_ns();
                out.push(t.saturating_sub(s.payload().cycle));
            }
            None => match poll {
                Some(p) => std::thread::sleep(p),
                None => std::hint::spin_loop(),
            },
        }
    }
    Ok(out)
}

pub fn run(a: &IpcArgs) -> Result<(), CliError> {
    let rate_ok = a.rate_hz > 0.0 && a.rate_hz <= 100_000.0;
    if !(1..=10_000_000).contains(&a.samples) || !rate_ok || !(1..=100_000).contains(&a.poll_us) {
        return Err(CliError::Input(
            "--samples must be 1..=10000000, --rate-hz in (0, 100000], --poll-us 1..=100000".into(),
        ));
    }
    warn_debug();
    let name = format!(
        "{}/bench-ipc-{}",
        services::name(services::STATE),
        std::process::id()
    );
    let node = ipc::node().map_err(CliError::Runtime)?;
    let publisher = open(&node, &name)
        .map_err(CliError::Runtime)?
        .publisher_builder()
        .create()
        .map_err(|e| CliError::Runtime(format!("publisher: {e:?}")))?;
    let ready = Arc::new(AtomicBool::new(false));
    let (r2, n2, name2) = (Arc::clone(&ready), a.samples, name.clone());
    let poll = (!a.spin).then(|| Duration::from_micros(a.poll_us));
    let reader = std::thread::spawn(move || subscriber_side(name2, r2, n2, poll));
    while !ready.load(Ordering::SeqCst) && !reader.is_finished() {
        std::thread::sleep(Duration::from_millis(1));
    }
    // Let the subscriber connect before the first timed sample.
    std::thread::sleep(Duration::from_millis(50));
    let period = Duration::from_secs_f64(1.0 / a.rate_hz);
    let mut due = Instant::now();
    for _ in 0..a.samples {
        due += period;
        if let Some(w) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(w);
        }
        let mut s = StateSample::zeroed();
        s.cycle = now_ns();
        publisher
            .send_copy(s)
            .map_err(|e| CliError::Runtime(format!("publishing: {e:?}")))?;
    }
    let lat = reader
        .join()
        .map_err(|_| CliError::Runtime("the reader thread panicked".into()))?
        .map_err(CliError::Runtime)?;
    let lost = a.samples - lat.len();
    let s = Summary::of(lat).ok_or_else(|| CliError::Runtime("no sample received".into()))?;
    println!(
        "hopper/state publish → receive (threads, {:.0} Hz, reader {}): {}; lost {lost}",
        a.rate_hz,
        if a.spin {
            "spinning".to_string()
        } else {
            format!("polling every {} µs", a.poll_us)
        },
        s.line()
    );
    if a.json {
        let mut v = s.json();
        v["bench"] = json!("ipc");
        v["lost"] = json!(lost);
        v["reader"] = json!(if a.spin { "spin" } else { "poll" });
        v["poll_us"] = json!(a.poll_us);
        println!("{v}");
    }
    Ok(())
}
