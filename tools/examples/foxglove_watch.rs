//! A Foxglove client for measurements: connects to `hopper foxglove` as the Foxglove app does
//! (subprotocol `foxglove.sdk.v1`), subscribes to every advertised channel, takes every message
//! until the server closes the connection (or `SECONDS` pass), then prints one JSON line: the
//! messages and bytes received per topic. `tools/scripts/foxglove-rt.sh` runs it beside a
//! real-time stack.
//!
//!   cargo run --release -p tools --example foxglove_watch -- [PORT (8765)] [SECONDS]

use serde_json::{Value, json};
use std::collections::BTreeMap;
use std::net::TcpStream;
use std::process::ExitCode;
use std::time::{Duration, Instant};
use tungstenite::client::IntoClientRequest;
use tungstenite::{Message, WebSocket};

type Ws = WebSocket<TcpStream>;

fn connect(port: u16) -> Result<Ws, String> {
    let mut req = format!("ws://127.0.0.1:{port}/")
        .into_client_request()
        .map_err(|e| e.to_string())?;
    let protocol = "foxglove.sdk.v1".parse().map_err(|e| format!("{e}"))?;
    req.headers_mut().insert("Sec-WebSocket-Protocol", protocol);
    // The server may still be starting: try for 10 s.
    let end = Instant::now() + Duration::from_secs(10);
    let stream = loop {
        match TcpStream::connect(("127.0.0.1", port)) {
            Ok(s) => break s,
            Err(e) if Instant::now() >= end => return Err(format!("127.0.0.1:{port}: {e}")),
            Err(_) => std::thread::sleep(Duration::from_millis(100)),
        }
    };
    let (ws, _) = tungstenite::client(req, stream).map_err(|e| format!("handshake: {e}"))?;
    Ok(ws)
}

/// Subscribes to every channel of the first advertisement; subscription id → topic.
fn subscribe_all(ws: &mut Ws) -> Result<BTreeMap<u32, String>, String> {
    loop {
        let msg = ws
            .read()
            .map_err(|e| format!("waiting for channels: {e}"))?;
        let Message::Text(t) = msg else { continue };
        let v: Value = serde_json::from_str(&t).map_err(|e| e.to_string())?;
        if v["op"] != "advertise" {
            continue;
        }
        let channels = v["channels"].as_array().cloned().unwrap_or_default();
        let mut subs = BTreeMap::new();
        let mut list = Vec::new();
        for (i, c) in channels.iter().enumerate() {
            let id = u32::try_from(i + 1).map_err(|e| e.to_string())?;
            subs.insert(id, c["topic"].as_str().unwrap_or("?").to_string());
            list.push(json!({"id": id, "channelId": c["id"]}));
        }
        let req = json!({"op": "subscribe", "subscriptions": list});
        ws.send(Message::text(req.to_string()))
            .map_err(|e| format!("subscribing: {e}"))?;
        return Ok(subs);
    }
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let port = args.first().map_or(Ok(8765), |p| p.parse::<u16>());
    let limit = args.get(1).map(|s| s.parse::<f64>());
    let (Ok(port), Some(Ok(_)) | None) = (port, &limit) else {
        eprintln!("usage: foxglove_watch [PORT] [SECONDS]");
        return ExitCode::from(2);
    };
    let limit = limit.and_then(Result::ok).map(Duration::from_secs_f64);
    match watch(port, limit) {
        Ok(v) => {
            println!("{v}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("foxglove_watch: {e}");
            ExitCode::from(1)
        }
    }
}

fn watch(port: u16, limit: Option<Duration>) -> Result<Value, String> {
    let mut ws = connect(port)?;
    let subs = subscribe_all(&mut ws)?;
    eprintln!("foxglove_watch: subscribed to {:?}", subs.values());
    let start = Instant::now();
    let mut counts: BTreeMap<String, (u64, u64)> = BTreeMap::new();
    while limit.is_none_or(|l| start.elapsed() < l) {
        match ws.read() {
            Ok(Message::Binary(b)) if b.len() >= 13 && b[0] == 1 => {
                let sub = u32::from_le_bytes([b[1], b[2], b[3], b[4]]);
                let topic = subs.get(&sub).cloned().unwrap_or_else(|| "?".into());
                let e = counts.entry(topic).or_default();
                e.0 += 1;
                e.1 += (b.len() - 13) as u64;
            }
            Ok(Message::Close(_)) | Err(_) => break,
            Ok(_) => {}
        }
    }
    let per_topic: serde_json::Map<String, Value> = counts
        .into_iter()
        .map(|(t, (n, bytes))| (t, json!({"messages": n, "bytes": bytes})))
        .collect();
    Ok(json!({"seconds": start.elapsed().as_secs_f64(), "topics": per_topic}))
}
