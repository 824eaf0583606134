//! `hopper foxglove` against a real WebSocket client on a lock-step run of the real stack
//! (hopper-sim, hopper-planner, hopperd started by the launcher over a private shm bus and a
//! private HOPPER_IPC_PREFIX):
//!
//! - the client connects with the Foxglove SDK's subprotocol `foxglove.sdk.v1` (the older
//!   ws-protocol name `foxglove.websocket.v1` alone is refused by the foxglove 0.30 server);
//! - it is advertised hopper/state, hopper/events, hopper/plan, hopper/stats and hopper/model
//!   with JSON messages and exactly the JSON Schemas of a `hopper log record` recording;
//! - it subscribes to hopper/state and hopper/events and receives state samples whose JSON
//!   decodes, field for field and bit for bit, to the samples hopperd published (this test is a
//!   subscriber of its own on hopper/state), in cycle order, stamped with the receive time, and
//!   the hops' events;
//! - `hopper foxglove` stops on SIGTERM with exit 0 and a summary; hopperd missed no deadline.
#![allow(clippy::unwrap_used)]

use ipc_types::StateSample;
use serde_json::Value;
use std::collections::{BTreeMap, HashMap};
use std::io::{BufRead, BufReader};
use std::net::TcpStream;
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, mpsc};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};
use tungstenite::client::IntoClientRequest;
use tungstenite::{Message, WebSocket};

mod support;

use support::{HOPPER, KillOnDrop, Recorder, binaries, start_stack, wait_hops};

const TOPICS: [&str; 5] = [
    "hopper/state",
    "hopper/events",
    "hopper/plan",
    "hopper/stats",
    "hopper/model",
];

/// State samples the client must receive and check.
const WANT_STATES: usize = 2000;

fn wall_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap()
        .as_nanos() as u64
}

/// `hopper foxglove --port 0` started; its port (read from its first line) and the thread
/// that collects the rest of its stderr.
fn start_server() -> (KillOnDrop, u16, std::thread::JoinHandle<String>) {
    let mut child = KillOnDrop(
        Command::new(HOPPER)
            .args(["foxglove", "--port", "0", "--host", "127.0.0.1"])
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    );
    let stderr = child.0.stderr.take().unwrap();
    let (tx, rx) = mpsc::channel();
    let log = std::thread::spawn(move || {
        let mut all = String::new();
        for line in BufReader::new(stderr).lines() {
            let line = line.unwrap_or_default();
            let _ = tx.send(line.clone());
            all += &line;
            all.push('\n');
        }
        all
    });
    let end = Instant::now() + Duration::from_secs(30);
    loop {
        let line = rx
            .recv_timeout(end.saturating_duration_since(Instant::now()))
            .expect("hopper foxglove said where it serves within 30 s");
        if let Some(rest) = line.split("ws://127.0.0.1:").nth(1) {
            let port: String = rest.chars().take_while(char::is_ascii_digit).collect();
            return (child, port.parse().unwrap(), log);
        }
    }
}

/// A WebSocket connection offering `subprotocol`: the socket, or the HTTP status it was refused
/// with.
fn connect(port: u16, subprotocol: &str) -> Result<WebSocket<TcpStream>, u16> {
    let mut req = format!("ws://127.0.0.1:{port}/")
        .into_client_request()
        .unwrap();
    req.headers_mut()
        .insert("Sec-WebSocket-Protocol", subprotocol.parse().unwrap());
    let stream = TcpStream::connect(("127.0.0.1", port)).unwrap();
    match tungstenite::client(req, stream) {
        Ok((ws, resp)) => {
            assert_eq!(
                resp.headers()["Sec-WebSocket-Protocol"],
                subprotocol,
                "the server chose the offered subprotocol"
            );
            Ok(ws)
        }
        Err(tungstenite::HandshakeError::Failure(tungstenite::Error::Http(r))) => {
            Err(r.status().as_u16())
        }
        Err(e) => panic!("handshake: {e}"),
    }
}

/// Text messages until the advertisement of every topic: topic → channel object.
fn advertised(ws: &mut WebSocket<TcpStream>) -> BTreeMap<String, Value> {
    let mut channels = BTreeMap::new();
    let end = Instant::now() + Duration::from_secs(10);
    while channels.len() < TOPICS.len() {
        assert!(Instant::now() < end, "advertised within 10 s: {channels:?}");
        let Message::Text(t) = ws.read().unwrap() else {
            continue;
        };
        let v: Value = serde_json::from_str(&t).unwrap();
        if v["op"] == "advertise" {
            for c in v["channels"].as_array().unwrap() {
                channels.insert(c["topic"].as_str().unwrap().to_string(), c.clone());
            }
        }
    }
    channels
}

/// The JSON Schemas of a (message-less) `hopper log record` recording: topic → (name, schema).
fn recorded_schemas(dir: &Path) -> BTreeMap<String, (String, String)> {
    let path = dir.join("schemas.mcap");
    Recorder::start(&path, &[]).stop();
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    summary
        .channels
        .values()
        .map(|c| {
            let s = c.schema.as_ref().unwrap();
            let text = String::from_utf8(s.data.to_vec()).unwrap();
            (c.topic.clone(), (s.name.clone(), text))
        })
        .collect()
}

/// A binary Message Data frame: (subscription id, log time ns, JSON).
fn message_data(bytes: &[u8]) -> (u32, u64, Value) {
    assert_eq!(bytes[0], 1, "opcode of Message Data");
    let sub = u32::from_le_bytes(bytes[1..5].try_into().unwrap());
    let t = u64::from_le_bytes(bytes[5..13].try_into().unwrap());
    (sub, t, serde_json::from_slice(&bytes[13..]).unwrap())
}

/// What the client received on its two subscriptions.
#[derive(Default)]
struct Received {
    states: Vec<(u64, Value)>,
    events: Vec<Value>,
}

/// Reads until [`WANT_STATES`] state samples and one apex event came (or 240 s passed).
fn receive(mut ws: WebSocket<TcpStream>, state: u32, events: u32) -> Received {
    ws.get_mut()
        .set_read_timeout(Some(Duration::from_secs(5)))
        .unwrap();
    let mut r = Received::default();
    let end = Instant::now() + Duration::from_secs(240);
    let apex = |r: &Received| r.events.iter().any(|e| e["kind_name"] == "apex");
    while (r.states.len() < WANT_STATES || !apex(&r)) && Instant::now() < end {
        match ws.read() {
            Ok(Message::Binary(b)) => {
                let (sub, t, v) = message_data(&b);
                if sub == state {
                    r.states.push((t, v));
                } else if sub == events {
                    r.events.push(v);
                }
            }
            Ok(_) => {}
            Err(tungstenite::Error::Io(e)) if e.kind() == std::io::ErrorKind::WouldBlock => {}
            Err(e) => panic!("reading from hopper foxglove: {e}"),
        }
    }
    let _ = ws.close(None);
    r
}

/// Every state sample published on hopper/state while `stop` is false (this test's own
/// subscriber, with the largest queue the service allows), by cycle.
fn published(stop: Arc<AtomicBool>) -> std::thread::JoinHandle<HashMap<u64, StateSample>> {
    let node = ipc_types::services::node().unwrap();
    let service = ipc_types::services::open_state(&node).unwrap();
    let max = iceoryx2::service::port_factory::PortFactory::static_config(&service)
        .subscriber_max_buffer_size();
    let sub = service
        .subscriber_builder()
        .buffer_size(max)
        .create()
        .unwrap();
    std::thread::spawn(move || {
        let _keep = (node, service);
        let mut seen = HashMap::new();
        while !stop.load(Ordering::Relaxed) {
            while let Some(s) = sub.receive().unwrap() {
                seen.insert(s.payload().cycle, *s.payload());
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        seen
    })
}

#[test]
fn a_websocket_client_subscribes_and_receives_what_hopperd_published() {
    let t0 = Instant::now();
    let pid = std::process::id();
    let prefix = format!("foxglovecli{pid}");
    let bus = format!("shm:foxglovecli{pid}");
    // SAFETY: the only test of this binary; no thread of ours runs yet, and every later reader
    // (this process's iceoryx2 helpers and the child processes) sees the same value.
    unsafe { std::env::set_var(ipc_types::services::PREFIX_ENV, &prefix) };
    launcher::quiet_ipc_logs();
    let dir = std::env::temp_dir().join(format!("hopper-foxglove-cli-{pid}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let bins = binaries();
    // The drives' watchdog at 1 s of wall time: a debug-built stack beside this test, a
    // server and its client on 2 busy cores can stall longer than the robot's 50 ms.
    let config = launcher::config::write_relaxed_config(&dir, 5, 1.0).unwrap();
    let schemas = recorded_schemas(&dir);

    let (mut server, port, server_log) = start_server();
    assert_eq!(
        connect(port, "foxglove.websocket.v1").err(),
        Some(400),
        "the old ws-protocol subprotocol alone"
    );
    let mut ws = connect(port, "foxglove.sdk.v1").unwrap();
    let channels = advertised(&mut ws);
    assert_eq!(
        channels.keys().map(String::as_str).collect::<Vec<_>>(),
        {
            let mut t = TOPICS.to_vec();
            t.sort();
            t
        },
        "the advertised topics"
    );
    for (topic, c) in &channels {
        assert_eq!(c["encoding"], "json", "{topic}");
        assert_eq!(c["schemaEncoding"], "jsonschema", "{topic}");
        let (name, schema) = &schemas[topic];
        assert_eq!(c["schemaName"], name.as_str(), "{topic}: as recorded");
        assert_eq!(c["schema"], schema.as_str(), "{topic}: as recorded");
    }
    let id = |topic: &str| channels[topic]["id"].as_u64().unwrap();
    let subscribe = serde_json::json!({
        "op": "subscribe",
        "subscriptions": [
            {"id": 1, "channelId": id("hopper/state")},
            {"id": 2, "channelId": id("hopper/events")},
        ],
    });
    ws.send(Message::text(subscribe.to_string())).unwrap();

    let stop = Arc::new(AtomicBool::new(false));
    let publisher_side = published(Arc::clone(&stop));
    let client = std::thread::spawn(move || receive(ws, 1, 2));
    let (before_ns, mut stack) = (wall_ns(), start_stack(&bus, &config, &bins));
    wait_hops(&mut stack, 3);
    let got = client.join().unwrap();
    let after_ns = wall_ns();
    stop.store(true, Ordering::Relaxed);
    let seen = publisher_side.join().unwrap();
    let report = stack.stop();
    eprintln!(
        "foxglove_cli: {} states, {} events over the WebSocket, {} published seen, {:.1?}",
        got.states.len(),
        got.events.len(),
        seen.len(),
        t0.elapsed()
    );

    // SIGTERM, as Ctrl-C: a clean stop with the summary.
    // SAFETY: plain signal to our own child.
    unsafe { libc::kill(server.0.id() as i32, libc::SIGTERM) };
    let status = server.0.wait().unwrap();
    let log = server_log.join().unwrap();
    assert!(status.success(), "hopper foxglove: {status}\n{log}");
    assert!(log.contains("served: hopper/state "), "{log}");

    assert!(
        got.states.len() >= WANT_STATES,
        "{} states",
        got.states.len()
    );
    let (mut matched, mut last_cycle) = (0, None);
    for (t, v) in &got.states {
        let s: StateSample = serde_json::from_value(v.clone()).unwrap();
        s.validate().unwrap();
        assert!(
            (before_ns..=after_ns).contains(t),
            "log time {t} is the receive time"
        );
        assert!(
            last_cycle < Some(s.cycle),
            "cycle order: {last_cycle:?} then {}",
            s.cycle
        );
        last_cycle = Some(s.cycle);
        assert!(v["phase_name"].is_string(), "{v}");
        if let Some(p) = seen.get(&s.cycle) {
            assert_eq!(&s, p, "cycle {}: as published", s.cycle);
            assert_eq!(s.l_m.to_bits(), p.l_m.to_bits());
            matched += 1;
        }
    }
    assert!(
        matched * 10 >= got.states.len() * 9,
        "only {matched} of {} states matched a published sample",
        got.states.len()
    );
    let kinds: Vec<&str> = got
        .events
        .iter()
        .map(|e| e["kind_name"].as_str().unwrap())
        .collect();
    assert!(
        kinds.contains(&"touchdown") && kinds.contains(&"apex"),
        "{kinds:?}"
    );
    let hopperd = report.hopperd_stats().expect("hopperd's --stats-json line");
    assert_eq!(hopperd["deadline_misses"], 0, "{hopperd}");
    let _ = std::fs::remove_dir_all(&dir);
    eprintln!("{log}");
}
