//! `hopper foxglove [--port 8765] [--host 0.0.0.0]`: hopperd's channels live over the Foxglove
//! WebSocket protocol (the official `foxglove` crate's server), so Foxglove on a laptop on the
//! robot's network plots the robot as it hops (`tools/foxglove/hopper-layout.json` has the
//! paper's plots).
//!
//! The topics, schemas and messages are those of `hopper log record`'s MCAP files: the same
//! receiving code and the same JSON ([`crate::diag::feed`], [`recording::channel_schema`]), so a
//! layout made on a recording works live and back. Each message's time is when this process
//! received it (ns since the Unix epoch), as a recording's `log_time`.
//!
//! Like `hopper tap`, this is a separate process and one more subscriber on channels with safe
//! overflow: hopperd never waits for it, and a slow client loses its own oldest messages (the
//! server's per-client queue), never the daemon's. Nothing is serialised while no client
//! subscribes to a topic. The server advertises no capability, so a client can only watch: no
//! publishing, no services, no parameters (commands stay with `hopper cmd`).

use crate::cli_error::CliError;
use crate::diag::feed::{self, Item, Ports, Tally};
use crate::diag::ipc;
use crate::diag::recording::{
    self, MESSAGE_ENCODING, SCHEMA_ENCODING, TOPIC_EVENTS, TOPIC_MODEL, TOPIC_PLAN, TOPIC_STATE,
    TOPIC_STATS,
};
use clap::Args;
use foxglove::{Context, PartialMetadata, RawChannel, Schema, WebSocketServer};
use std::collections::BTreeMap;
use std::net::IpAddr;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// The WebSocket port Foxglove connects to by default.
pub const DEFAULT_PORT: u16 = 8765;

/// The topics served: hopperd's four channels (raw CAN frames stay with `log record --can`).
const TOPICS: [&str; 5] = [
    TOPIC_STATE,
    TOPIC_EVENTS,
    TOPIC_PLAN,
    TOPIC_STATS,
    TOPIC_MODEL,
];

/// How long the loop sleeps when nothing was waiting: 2 ms of samples (≈ 2 state samples in
/// real time) per batch keeps this process's wake-ups at 500 Hz on the robot's computer.
const IDLE_SLEEP: Duration = Duration::from_millis(2);

#[derive(Debug, Args)]
pub struct FoxgloveArgs {
    /// TCP port to listen on (0: any free port, printed at start).
    #[arg(long, value_name = "PORT", default_value_t = DEFAULT_PORT)]
    port: u16,
    /// Address to listen on: every interface by default, so a laptop on the robot's network
    /// connects; 127.0.0.1 for this machine only.
    #[arg(long, value_name = "ADDR", default_value = "0.0.0.0")]
    host: IpAddr,
    /// Stop after this many seconds [default: at Ctrl-C].
    #[arg(long, value_name = "T")]
    duration_s: Option<f64>,
}

fn check(a: &FoxgloveArgs) -> Result<(), CliError> {
    if let Some(t) = a.duration_s
        && !(t.is_finite() && t > 0.0)
    {
        return Err(CliError::Input(format!(
            "--duration-s {t}: must be a finite number of seconds > 0"
        )));
    }
    Ok(())
}

/// One Foxglove channel per topic, with the recordings' schema.
struct Channels(BTreeMap<&'static str, Arc<RawChannel>>);

impl Channels {
    fn new(ctx: &Arc<Context>) -> Result<Self, CliError> {
        let mut map = BTreeMap::new();
        for topic in TOPICS {
            let (name, schema) = recording::channel_schema(topic)
                .ok_or_else(|| CliError::Runtime(format!("no schema for {topic}")))?;
            let channel = ctx
                .channel_builder(topic)
                .message_encoding(MESSAGE_ENCODING)
                .schema(Schema::new(name, SCHEMA_ENCODING, schema.into_bytes()))
                .build_raw()
                .map_err(|e| CliError::Runtime(format!("the channel {topic}: {e}")))?;
            map.insert(topic, channel);
        }
        Ok(Self(map))
    }
}

/// The address as the server binds it (an IPv6 address in brackets).
fn host_text(host: IpAddr) -> String {
    match host {
        IpAddr::V4(h) => h.to_string(),
        IpAddr::V6(h) => format!("[{h}]"),
    }
}

/// A bind failure is the user's to fix (another port or address): exit 2, with what to try.
fn bind_error(a: &FoxgloveArgs, e: &std::io::Error) -> CliError {
    use std::io::ErrorKind;
    let hint = match e.kind() {
        ErrorKind::AddrInUse => {
            " (another `hopper foxglove` or server listens there: choose another --port)"
        }
        ErrorKind::PermissionDenied => {
            " (ports below 1024 need root or CAP_NET_BIND_SERVICE: choose another --port)"
        }
        ErrorKind::AddrNotAvailable => " (--host is not an address of this machine)",
        _ => "",
    };
    CliError::Input(format!(
        "--port {}: cannot listen on {}:{}: {e}{hint}",
        a.port,
        host_text(a.host),
        a.port
    ))
}

fn start_server(
    a: &FoxgloveArgs,
    ctx: &Arc<Context>,
) -> Result<foxglove::WebSocketServerHandle, CliError> {
    WebSocketServer::new()
        .name(concat!("hopper ", env!("CARGO_PKG_VERSION")))
        .bind(host_text(a.host), a.port)
        .context(ctx)
        .start_blocking()
        .map_err(|e| match e {
            foxglove::FoxgloveError::Bind(io) => bind_error(a, &io),
            other => CliError::Runtime(format!("starting the WebSocket server: {other}")),
        })
}

pub fn run(a: FoxgloveArgs) -> Result<(), CliError> {
    check(&a)?;
    let ctx = Context::new();
    let channels = Channels::new(&ctx)?;
    // The port first: a port that cannot be had is said before anything is attached.
    let server = start_server(&a, &ctx)?;
    ipc::install_stop_handler().map_err(CliError::Runtime)?;
    let node = ipc::node().map_err(CliError::Runtime)?;
    let mut ports = Ports::attach(&node, None).map_err(CliError::Runtime)?;
    let url = format!("ws://{}:{}", host_text(a.host), server.port());
    eprintln!(
        "serving {} on {url} (Foxglove: Open connection → Foxglove WebSocket → \
         ws://<this machine>:{}); Ctrl-C stops",
        TOPICS.join(", "),
        server.port()
    );
    let mut served = Served::default();
    let result = serve(&a, &mut ports, &channels, &server, &mut served);
    server.stop().wait_blocking();
    result?;
    eprintln!("{}", served.summary());
    Ok(())
}

/// What was received and passed on.
#[derive(Debug, Default)]
struct Served {
    tally: Tally,
    /// Messages logged to at least one subscribed client, per topic.
    sent: BTreeMap<&'static str, u64>,
}

impl Served {
    fn summary(&self) -> String {
        let sent: Vec<String> = TOPICS
            .iter()
            .map(|t| format!("{t} {}", self.sent.get(t).copied().unwrap_or(0)))
            .collect();
        format!(
            "served: {}; state samples lost {} (in {} gaps), samples refused {}",
            sent.join(", "),
            self.tally.state_lost,
            self.tally.state_gaps,
            self.tally.rejected
        )
    }
}

/// Receives until Ctrl-C or `--duration-s`, logging each message to the channels a client
/// subscribed to; says when the number of connected clients changes.
fn serve(
    a: &FoxgloveArgs,
    ports: &mut Ports,
    channels: &Channels,
    server: &foxglove::WebSocketServerHandle,
    served: &mut Served,
) -> Result<(), CliError> {
    let start = Instant::now();
    let limit = a.duration_s.map(Duration::from_secs_f64);
    let (mut batch, mut buf) = (Vec::new(), Vec::new());
    let mut clients = 0;
    while !(ipc::stop_requested() || limit.is_some_and(|l| start.elapsed() >= l)) {
        batch.clear();
        feed::drain(ports, &mut batch, &mut served.tally).map_err(CliError::Runtime)?;
        for item in &batch {
            forward(item, channels, &mut buf, served)?;
        }
        let now = server.client_count();
        if now != clients {
            eprintln!("hopper foxglove: {}", clients_text(now));
            clients = now;
        }
        if batch.is_empty() {
            std::thread::sleep(IDLE_SLEEP);
        }
    }
    Ok(())
}

/// How many clients are connected, in words.
fn clients_text(n: usize) -> String {
    match n {
        0 => "no client connected".to_string(),
        1 => "1 client connected".to_string(),
        n => format!("{n} clients connected"),
    }
}

/// One message to its channel, encoded only when a client subscribes to it.
fn forward(
    item: &Item,
    channels: &Channels,
    buf: &mut Vec<u8>,
    served: &mut Served,
) -> Result<(), CliError> {
    let Some(channel) = channels.0.get(item.topic()) else {
        return Ok(());
    };
    if !channel.has_sinks() {
        return Ok(());
    }
    let stamp = item.encode(buf).map_err(CliError::Runtime)?;
    channel.log_with_meta(buf, PartialMetadata::with_log_time(stamp.log_time_ns));
    *served.sent.entry(stamp.topic).or_default() += 1;
    Ok(())
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn args(port: u16, host: &str) -> FoxgloveArgs {
        FoxgloveArgs {
            port,
            host: host.parse().unwrap(),
            duration_s: None,
        }
    }

    #[test]
    fn a_port_in_use_is_an_input_error_naming_it() {
        let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let port = taken.local_addr().unwrap().port();
        let a = args(port, "127.0.0.1");
        let err = start_server(&a, &Context::new()).err().unwrap();
        assert_eq!(err.exit_code(), 2);
        let text = err.to_string();
        assert!(text.contains(&format!("--port {port}")), "{text}");
        assert!(text.contains("choose another --port"), "{text}");
    }

    #[test]
    fn every_topic_gets_the_recordings_schema() {
        let ctx = Context::new();
        let ch = Channels::new(&ctx).unwrap();
        assert_eq!(ch.0.len(), TOPICS.len());
        for (topic, c) in &ch.0 {
            let (name, schema) = recording::channel_schema(topic).unwrap();
            let s = c.schema().unwrap();
            assert_eq!((s.name.as_str(), s.encoding.as_str()), (name, "jsonschema"));
            assert_eq!(&s.data[..], schema.as_bytes());
            assert_eq!(c.message_encoding(), "json");
        }
    }

    /// The layout in the repository (tools/foxglove/hopper-layout.json).
    const LAYOUT: &str = include_str!("../foxglove/hopper-layout.json");

    /// Every message path of a layout panel (plot series and raw-message topics).
    fn layout_paths(layout: &serde_json::Value) -> Vec<String> {
        let mut out = Vec::new();
        for panel in layout["configById"].as_object().unwrap().values() {
            for p in panel["paths"].as_array().into_iter().flatten() {
                out.push(p["value"].as_str().unwrap().to_string());
            }
            if let Some(t) = panel["topicPath"].as_str() {
                out.push(t.to_string());
            }
        }
        out
    }

    /// `topic{name==…}.field`: the topic, then every field name the path reads (filter and value).
    fn split_path(path: &str) -> (&str, Vec<&str>) {
        let end = path.find(['{', '.']).unwrap_or(path.len());
        let (topic, rest) = path.split_at(end);
        let mut fields = Vec::new();
        if let Some(filter) = rest.strip_prefix('{') {
            let (cond, after) = filter.split_once('}').unwrap();
            fields.push(cond.split("==").next().unwrap());
            fields.extend(after.strip_prefix('.'));
        } else {
            fields.extend(rest.strip_prefix('.'));
        }
        (topic, fields)
    }

    /// A renamed field or topic would leave a panel of the layout empty: every path names a
    /// served topic and fields its schema has; the mosaic names only configured panels.
    #[test]
    fn the_layout_reads_only_served_topics_and_their_fields() {
        let layout: serde_json::Value = serde_json::from_str(LAYOUT).unwrap();
        let paths = layout_paths(&layout);
        assert!(paths.len() >= 10, "{paths:?}");
        for path in &paths {
            let (topic, fields) = split_path(path);
            assert!(
                TOPICS.contains(&topic),
                "{path}: topic {topic:?} is not served"
            );
            let (_, schema) = recording::channel_schema(topic).unwrap();
            let schema: serde_json::Value = serde_json::from_str(&schema).unwrap();
            for f in fields {
                assert!(
                    schema["properties"].get(f).is_some(),
                    "{path}: {topic} has no field {f:?}"
                );
            }
        }
        for needed in [
            "u_a",
            "u_ff_a",
            "u_efl_a",
            "l_m",
            "la_m",
            "phase_name",
            "h_des_m",
        ] {
            assert!(
                paths.iter().any(|p| p.ends_with(&format!(".{needed}"))),
                "no panel shows {needed}"
            );
        }
        let mut leaves = Vec::new();
        let mut stack = vec![&layout["layout"]];
        while let Some(node) = stack.pop() {
            match node {
                serde_json::Value::String(id) => leaves.push(id.as_str()),
                _ => stack.extend([&node["first"], &node["second"]]),
            }
        }
        let configured: Vec<&str> = layout["configById"]
            .as_object()
            .unwrap()
            .keys()
            .map(String::as_str)
            .collect();
        leaves.sort_unstable();
        assert_eq!(leaves, configured, "every panel placed once");
    }

    #[test]
    fn a_layout_path_splits_into_topic_and_fields() {
        assert_eq!(
            split_path(r#"hopper/events{kind_name=="apex"}.value"#),
            ("hopper/events", vec!["kind_name", "value"])
        );
        assert_eq!(
            split_path("hopper/state.l_m"),
            ("hopper/state", vec!["l_m"])
        );
        assert_eq!(split_path("hopper/events"), ("hopper/events", vec![]));
    }

    #[test]
    fn client_counts_read_as_words() {
        assert_eq!(clients_text(0), "no client connected");
        assert_eq!(clients_text(1), "1 client connected");
        assert_eq!(clients_text(3), "3 clients connected");
    }

    #[test]
    fn an_ipv6_host_is_bracketed_and_a_bad_duration_refused() {
        assert_eq!(host_text("::1".parse().unwrap()), "[::1]");
        assert_eq!(host_text("0.0.0.0".parse().unwrap()), "0.0.0.0");
        let mut a = args(0, "127.0.0.1");
        a.duration_s = Some(f64::NAN);
        assert_eq!(check(&a).unwrap_err().exit_code(), 2);
    }
}
