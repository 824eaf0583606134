//! hopper's MCAP recordings: one channel per iceoryx2 service (topic = service name, e.g.
//! `hopper/state`) plus `hopper/can` for raw frames; messages are JSON (`message_encoding`
//! "json") described by a JSON Schema (`schema encoding` "jsonschema"), which Foxglove and
//! PlotJuggler read as they are. Each message's `log_time` is when the recorder received it
//! (ns since the Unix epoch); its `publish_time` is the payload's own `t_s` (CLOCK_MONOTONIC, or
//! simulated time in a lock-step run) in ns. A metadata record `hopper` holds what replay needs
//! besides the messages (see [`META_NAME`]).

use crate::diag::json;
use mcap::records::{MessageHeader, Metadata};
use serde_json::Value;
use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

pub const TOPIC_STATE: &str = ipc_types::services::STATE;
pub const TOPIC_EVENTS: &str = ipc_types::services::EVENTS;
pub const TOPIC_PLAN: &str = ipc_types::services::PLAN;
pub const TOPIC_STATS: &str = ipc_types::services::STATS;
pub const TOPIC_MODEL: &str = ipc_types::services::MODEL;
pub const TOPIC_CAN: &str = "hopper/can";

/// The metadata record's name. Keys: `layout_version` (ipc-types), `recorder` (hopper's
/// version), and, when `log record` was told, `hopperd_config` (the daemon config's text),
/// `controller` (hopperd's `--controller`) and `efl_order` (hopperd's `--efl-order`).
pub const META_NAME: &str = "hopper";

/// (topic, schema title, example message the schema is derived from).
fn channel_spec(topic: &str) -> Option<(&'static str, Value)> {
    Some(match topic {
        TOPIC_STATE => (
            "hopper.StateSample",
            json::state(&ipc_types::StateSample::zeroed()),
        ),
        TOPIC_EVENTS => (
            "hopper.Event",
            json::event(&ipc_types::Event::new(
                ipc_types::EventKind::Apex,
                0,
                0.0,
                0,
                0.0,
            )),
        ),
        TOPIC_PLAN => ("hopper.Plan", json::example_plan()),
        TOPIC_STATS => ("hopper.Stats", json::example_stats()),
        TOPIC_MODEL => (
            "hopper.ModelEstimate",
            json::model(&ipc_types::ModelEstimate::zeroed()),
        ),
        TOPIC_CAN => {
            let f = can_driver::CanFrame::new(0, &[0]).ok()?;
            ("hopper.CanFrame", json::can_frame(&f, 0.0))
        }
        _ => return None,
    })
}

/// The schema of a topic's channel: its name (e.g. `hopper.StateSample`) and its JSON Schema
/// text (encoding "jsonschema"), the same for a recording and for `hopper foxglove`'s live
/// channels; `None` for a topic hopper has no channel for.
pub fn channel_schema(topic: &str) -> Option<(&'static str, String)> {
    let (title, example) = channel_spec(topic)?;
    Some((title, json::schema_of(title, &example).to_string()))
}

/// The schema encoding and message encoding of every channel.
pub const SCHEMA_ENCODING: &str = "jsonschema";
pub const MESSAGE_ENCODING: &str = "json";

/// Writes a recording; [`RecordingWriter::finish`] writes the summary and index.
pub struct RecordingWriter {
    w: mcap::Writer<BufWriter<File>>,
    channels: HashMap<String, u16>,
    counts: BTreeMap<String, u64>,
    sequence: u32,
}

fn mcap_err(path: &Path, e: impl std::fmt::Display) -> String {
    format!("{}: {e}", path.display())
}

impl RecordingWriter {
    /// Creates `path` with one channel per topic in `topics` and the metadata record `meta`.
    pub fn create(
        path: &Path,
        topics: &[&str],
        meta: BTreeMap<String, String>,
    ) -> Result<Self, String> {
        let file = File::create(path).map_err(|e| mcap_err(path, e))?;
        // LZ4 chunks: a third of the JSON's size at a small cost (zstd packs tighter but is
        // several times slower, and the recorder must keep up with a lock-step run).
        let mut w = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Lz4))
            .profile("")
            .library(concat!("hopper ", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))
            .map_err(|e| mcap_err(path, e))?;
        let mut channels = HashMap::new();
        for &topic in topics {
            let (title, schema) =
                channel_schema(topic).ok_or_else(|| format!("no channel spec for {topic}"))?;
            let schema_id = w
                .add_schema(title, SCHEMA_ENCODING, schema.as_bytes())
                .map_err(|e| mcap_err(path, e))?;
            let id = w
                .add_channel(schema_id, topic, MESSAGE_ENCODING, &BTreeMap::new())
                .map_err(|e| mcap_err(path, e))?;
            channels.insert(topic.to_string(), id);
        }
        let counts = topics.iter().map(|t| (t.to_string(), 0)).collect();
        w.write_metadata(&Metadata {
            name: META_NAME.into(),
            metadata: meta,
        })
        .map_err(|e| mcap_err(path, e))?;
        Ok(Self {
            w,
            channels,
            counts,
            sequence: 0,
        })
    }

    /// A message as a JSON value (the tests' way; the tools write pre-serialised bytes).
    #[cfg(test)]
    pub fn write(
        &mut self,
        topic: &str,
        log_time_ns: u64,
        publish_time_ns: u64,
        msg: &Value,
    ) -> Result<(), String> {
        self.write_bytes(
            topic,
            log_time_ns,
            publish_time_ns,
            msg.to_string().as_bytes(),
        )
    }

    /// A message already serialised as JSON text.
    pub fn write_bytes(
        &mut self,
        topic: &str,
        log_time_ns: u64,
        publish_time_ns: u64,
        json: &[u8],
    ) -> Result<(), String> {
        let &channel_id = self
            .channels
            .get(topic)
            .ok_or_else(|| format!("{topic} is not a channel of this recording"))?;
        self.sequence = self.sequence.wrapping_add(1);
        let header = MessageHeader {
            channel_id,
            sequence: self.sequence,
            log_time: log_time_ns,
            publish_time: publish_time_ns,
        };
        self.w
            .write_to_known_channel(&header, json)
            .map_err(|e| format!("writing a {topic} message: {e}"))?;
        *self.counts.entry(topic.to_string()).or_default() += 1;
        Ok(())
    }

    /// Messages written per topic so far.
    pub fn counts(&self) -> &BTreeMap<String, u64> {
        &self.counts
    }

    /// Writes the summary section (schemas, channels, statistics, indexes) and the footer.
    pub fn finish(mut self) -> Result<BTreeMap<String, u64>, String> {
        self.w
            .finish()
            .map_err(|e| format!("finishing the recording: {e}"))?;
        Ok(self.counts)
    }
}

/// A `t_s` in seconds as MCAP nanoseconds (negative and non-finite → 0).
pub fn ns_of_s(t_s: f64) -> u64 {
    if t_s.is_finite() && t_s > 0.0 {
        (t_s * 1e9).round() as u64
    } else {
        0
    }
}

/// One message of a recording.
#[derive(Debug, Clone)]
pub struct Message {
    pub topic: String,
    pub log_time_ns: u64,
    pub publish_time_ns: u64,
    pub value: Value,
}

/// A whole recording in memory (a minute of hopping is ≈ 60 000 state messages, ≈ 30 MB).
#[derive(Debug, Clone, Default)]
pub struct Recording {
    pub messages: Vec<Message>,
    pub metadata: BTreeMap<String, String>,
    /// Channel topics declared in the file, with their message counts (0 for none).
    pub channels: BTreeMap<String, u64>,
}

impl Recording {
    /// The messages of one topic, in file order.
    pub fn topic<'a>(&'a self, topic: &'a str) -> impl Iterator<Item = &'a Message> + 'a {
        self.messages.iter().filter(move |m| m.topic == topic)
    }
}

/// Reads and checks a recording: MCAP structure, JSON of every message, the metadata record.
pub fn read(path: &Path) -> Result<Recording, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    parse(&bytes).map_err(|e| format!("{}: {e}", path.display()))
}

pub fn parse(bytes: &[u8]) -> Result<Recording, String> {
    let mut rec = Recording::default();
    let summary = mcap::Summary::read(bytes)
        .map_err(|e| format!("not a readable MCAP file: {e}"))?
        .ok_or("the MCAP file has no summary: the recording was not finished (killed?)")?;
    for ch in summary.channels.values() {
        rec.channels.insert(ch.topic.clone(), 0);
    }
    for idx in &summary.metadata_indexes {
        if idx.name == META_NAME {
            let m = mcap::read::metadata(bytes, idx).map_err(|e| format!("metadata: {e}"))?;
            rec.metadata = m.metadata;
        }
    }
    let stream = mcap::MessageStream::new(bytes).map_err(|e| format!("not MCAP: {e}"))?;
    for (i, m) in stream.enumerate() {
        let m = m.map_err(|e| format!("message {i}: {e}"))?;
        let value: Value = serde_json::from_slice(&m.data)
            .map_err(|e| format!("message {i} on {}: not JSON: {e}", m.channel.topic))?;
        *rec.channels.entry(m.channel.topic.clone()).or_default() += 1;
        rec.messages.push(Message {
            topic: m.channel.topic.clone(),
            log_time_ns: m.log_time,
            publish_time_ns: m.publish_time,
            value,
        });
    }
    Ok(rec)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn a_recording_reads_back_with_its_channels_metadata_and_messages() {
        let dir = std::env::temp_dir().join(format!("hopper-rec-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("t.mcap");
        let meta = BTreeMap::from([("controller".to_string(), "ff".to_string())]);
        let mut w = RecordingWriter::create(&path, &[TOPIC_STATE, TOPIC_PLAN], meta).unwrap();
        let mut s = ipc_types::StateSample::zeroed();
        for c in 0..3 {
            s.cycle = c;
            w.write(TOPIC_STATE, 10 + c, c, &json::state(&s)).unwrap();
        }
        assert!(w.write(TOPIC_CAN, 0, 0, &Value::Null).is_err());
        let counts = w.finish().unwrap();
        assert_eq!(counts[TOPIC_STATE], 3);
        let rec = read(&path).unwrap();
        assert_eq!(rec.metadata["controller"], "ff");
        assert_eq!(rec.channels[TOPIC_STATE], 3);
        assert_eq!(rec.channels[TOPIC_PLAN], 0);
        let cycles: Vec<u64> = rec
            .topic(TOPIC_STATE)
            .map(|m| m.value["cycle"].as_u64().unwrap())
            .collect();
        assert_eq!(cycles, [0, 1, 2]);
        // Cut short (as by SIGKILL before finish): refused with the reason.
        let bytes = std::fs::read(&path).unwrap();
        let err = parse(&bytes[..bytes.len() / 2]).unwrap_err();
        assert!(err.contains("MCAP"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
