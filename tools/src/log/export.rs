//! `hopper log export FILE --csv DIR`: one CSV per channel (`hopper_state.csv`, …), one row per
//! message: `log_time_ns,publish_time_ns` and every scalar field of the message (columns in
//! name order). An array field goes to a file of its own, `<channel>.<field>.csv`, one row per
//! element with the message's `log_time_ns` and the element's `index` in front (e.g. each plan's
//! reference samples in `hopper_plan.samples.csv`, keyed by log time and also by `stance_id`
//! through the parent row). A channel without messages gets a file with the header only.
//! `hopper/can` is one row per frame with the id and the data in hex (`id` `0x029`, 8 digits for
//! an extended id; `data` `0000803F00000000`, candump's byte order), not a decimal id and a file
//! of bytes.

use crate::cli_error::CliError;
use crate::diag::recording::{self, Message};
use serde_json::Value;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

pub fn run(file: &Path, dir: &Path) -> Result<(), CliError> {
    let rec = recording::read(file).map_err(CliError::Input)?;
    std::fs::create_dir_all(dir)
        .map_err(|e| CliError::Runtime(format!("cannot create {}: {e}", dir.display())))?;
    for topic in rec.channels.keys() {
        let hex: Vec<Message>;
        let mut msgs: Vec<&Message> = rec.topic(topic).collect();
        if topic == CAN_TOPIC {
            hex = msgs.iter().map(|m| can_in_hex(m)).collect();
            msgs = hex.iter().collect();
        }
        for (path, text) in channel_csvs(dir, topic, &msgs) {
            std::fs::write(&path, text)
                .map_err(|e| CliError::Runtime(format!("cannot write {}: {e}", path.display())))?;
            println!("wrote {}", path.display());
        }
    }
    Ok(())
}

const CAN_TOPIC: &str = "hopper/can";

/// A hopper/can message with `id` and `data` in hex (strings).
fn can_in_hex(m: &Message) -> Message {
    let mut value = m.value.clone();
    let extended = value.get("extended").and_then(Value::as_bool) == Some(true);
    if let Some(id) = value.get("id").and_then(Value::as_u64) {
        value["id"] = Value::from(if extended {
            format!("0x{id:08X}")
        } else {
            format!("0x{id:03X}")
        });
    }
    if let Some(bytes) = value.get("data").and_then(Value::as_array) {
        let hex: String = bytes
            .iter()
            .filter_map(Value::as_u64)
            .map(|b| format!("{b:02X}"))
            .collect();
        value["data"] = Value::from(hex);
    }
    Message { value, ..m.clone() }
}

/// `hopper/state` → `hopper_state`.
fn file_stem(topic: &str) -> String {
    topic
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect()
}

/// A CSV cell: numbers and booleans as JSON writes them, strings quoted when needed.
fn cell(v: &Value) -> String {
    match v {
        Value::String(s) if s.contains([',', '"', '\n']) => {
            format!("\"{}\"", s.replace('"', "\"\""))
        }
        Value::String(s) => s.clone(),
        Value::Null => String::new(),
        other => other.to_string(),
    }
}

fn is_scalar(v: &Value) -> bool {
    !matches!(v, Value::Array(_) | Value::Object(_))
}

/// The CSV files of one channel: the main one and one per array field.
fn channel_csvs(dir: &Path, topic: &str, msgs: &[&Message]) -> Vec<(PathBuf, String)> {
    let stem = file_stem(topic);
    let mut columns: Vec<String> = Vec::new();
    let mut arrays: Vec<String> = Vec::new();
    for m in msgs {
        if let Value::Object(o) = &m.value {
            for (k, v) in o {
                let list = if is_scalar(v) {
                    &mut columns
                } else {
                    &mut arrays
                };
                if !list.contains(k) {
                    list.push(k.clone());
                }
            }
        }
    }
    columns.sort();
    let mut main = String::from("log_time_ns,publish_time_ns");
    for c in &columns {
        let _ = write!(main, ",{c}");
    }
    main.push('\n');
    for m in msgs {
        let _ = write!(main, "{},{}", m.log_time_ns, m.publish_time_ns);
        for c in &columns {
            let _ = write!(main, ",{}", m.value.get(c).map(cell).unwrap_or_default());
        }
        main.push('\n');
    }
    let mut out = vec![(dir.join(format!("{stem}.csv")), main)];
    for field in &arrays {
        out.push((
            dir.join(format!("{stem}.{field}.csv")),
            array_csv(msgs, field),
        ));
    }
    out
}

/// Keys of a message copied into its array rows (the plan's stance, a sample's cycle).
const PARENT_KEYS: [&str; 2] = ["stance_id", "cycle"];

/// One row per element of the array `field` of every message.
fn array_csv(msgs: &[&Message], field: &str) -> String {
    let elements = |m: &&Message| {
        m.value
            .get(field)
            .and_then(Value::as_array)
            .cloned()
            .unwrap_or_default()
    };
    let mut keys: Vec<String> = Vec::new();
    for m in msgs {
        for e in elements(m) {
            if let Value::Object(o) = e {
                for k in o.keys() {
                    if !keys.contains(k) {
                        keys.push(k.clone());
                    }
                }
            }
        }
    }
    keys.sort();
    // The parent's keys, so each element row says whose it is.
    let parents: Vec<&str> = PARENT_KEYS
        .iter()
        .copied()
        .filter(|k| msgs.iter().any(|m| m.value.get(*k).is_some()))
        .collect();
    let mut text = String::from("log_time_ns");
    for k in &parents {
        let _ = write!(text, ",{k}");
    }
    text.push_str(",index");
    if keys.is_empty() {
        text.push_str(",value");
    }
    for k in &keys {
        let _ = write!(text, ",{k}");
    }
    text.push('\n');
    for m in msgs {
        for (i, e) in elements(m).iter().enumerate() {
            let _ = write!(text, "{}", m.log_time_ns);
            for k in &parents {
                let _ = write!(text, ",{}", m.value.get(*k).map(cell).unwrap_or_default());
            }
            let _ = write!(text, ",{i}");
            if keys.is_empty() {
                let _ = write!(text, ",{}", cell(e));
            }
            let row: BTreeMap<&str, String> = keys
                .iter()
                .map(|k| (k.as_str(), e.get(k).map(cell).unwrap_or_default()))
                .collect();
            for k in &keys {
                let _ = write!(text, ",{}", row[k.as_str()]);
            }
            text.push('\n');
        }
    }
    text
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use serde_json::json;

    fn msg(t: u64, value: Value) -> Message {
        Message {
            topic: "hopper/plan".into(),
            log_time_ns: t,
            publish_time_ns: 0,
            value,
        }
    }

    #[test]
    fn can_frames_are_one_row_each_with_hex_id_and_data() {
        let frame = |id: u64, extended: bool| Message {
            topic: CAN_TOPIC.into(),
            log_time_ns: 1,
            publish_time_ns: 0,
            value: json!({"id": id, "extended": extended, "len": 2, "data": [0, 255]}),
        };
        let (a, b) = (
            can_in_hex(&frame(0x29, false)),
            can_in_hex(&frame(0x1234, true)),
        );
        let files = channel_csvs(Path::new("/d"), CAN_TOPIC, &[&a, &b]);
        assert_eq!(files.len(), 1, "no file of bytes");
        assert_eq!(
            files[0].1,
            "log_time_ns,publish_time_ns,data,extended,id,len\n1,0,00FF,false,0x029,2\n1,0,00FF,true,0x00001234,2\n"
        );
    }

    #[test]
    fn scalars_become_columns_and_arrays_files_of_their_own() {
        let a = msg(
            5,
            json!({"u": 1.5, "name": "a,b", "stance_id": 7, "s": [{"l": 1}, {"l": 2}]}),
        );
        let b = msg(
            6,
            json!({"u": 2, "name": "c", "stance_id": 8, "s": [{"l": 3}]}),
        );
        let files = channel_csvs(Path::new("/d"), "hopper/plan", &[&a, &b]);
        assert_eq!(files[0].0, Path::new("/d/hopper_plan.csv"));
        assert_eq!(
            files[0].1,
            "log_time_ns,publish_time_ns,name,stance_id,u\n5,0,\"a,b\",7,1.5\n6,0,c,8,2\n"
        );
        assert_eq!(files[1].0, Path::new("/d/hopper_plan.s.csv"));
        assert_eq!(
            files[1].1,
            "log_time_ns,stance_id,index,l\n5,7,0,1\n5,7,1,2\n6,8,0,3\n"
        );
    }

    #[test]
    fn arrays_of_numbers_get_a_value_column() {
        let a = msg(1, json!({"bins": [4, 5]}));
        let files = channel_csvs(Path::new("/d"), "hopper/stats", &[&a]);
        assert_eq!(files[1].1, "log_time_ns,index,value\n1,0,4\n1,1,5\n");
    }
}
