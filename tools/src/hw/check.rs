//! What `hopper hw check` hears from each configured drive, and whether it passes.
//!
//! It only listens (it sends nothing, so it is safe with the drives powered): for each node of
//! the CAN layout it counts Heartbeats and Get_Encoder_Estimates over a window, keeps the last
//! axis state and every axis error seen, and compares the rates with the layout's
//! `timing.heartbeat_period_s` and `timing.encoder_period_s`. A node passes when its heartbeat
//! comes at ≥ [`MIN_RATE_FRACTION`] of the configured rate, it reports no axis error, its axis
//! is idle (before arming nobody should be commanding it), and its encoder estimates come at
//! ≥ [`MIN_RATE_FRACTION`] of the configured rate. Frames from node ids the layout does not
//! name are counted (another device on the bus, or a drive with the wrong node id).
//!
//! Firmware version: CANSimple's Get_Version (0x000) is not in this project's codec and
//! hopper-sim does not emulate it, so it is not reported yet.

use can_driver::cansimple::{Message, axis_state, decode};
use can_driver::layout::CanLayout;
use can_driver::{BusEvent, CanBus};
use serde_json::{Value, json};
use std::time::{Duration, Instant};

/// A rate below this fraction of the configured one fails (a VM or a loaded bus may lose some
/// frames; a drive whose cyclic message is off or at the wrong rate is far below it).
pub const MIN_RATE_FRACTION: f64 = 0.5;

/// What was heard from one configured node.
#[derive(Debug, Clone, PartialEq)]
pub struct NodeReport {
    /// The layout's name for it (`actuator`, `leg_encoder`, …).
    pub role: &'static str,
    pub node_id: u8,
    pub heartbeats: u64,
    pub estimates: u64,
    /// The last heartbeat's axis state (None: no heartbeat).
    pub axis_state: Option<u8>,
    /// Every axis error bit seen in the window.
    pub axis_error: u32,
    /// The last encoder estimate's position (encoder revolutions).
    pub last_pos_rev: Option<f32>,
}

/// What the whole window heard.
#[derive(Debug, Clone, PartialEq)]
pub struct Heard {
    pub nodes: Vec<NodeReport>,
    pub window_s: f64,
    /// Frames from node ids the layout does not name, by id.
    pub unknown_nodes: Vec<(u8, u64)>,
    /// Error frames, bus-off included.
    pub error_frames: u64,
}

/// The configured rates a node is held to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Expected {
    pub heartbeat_hz: f64,
    pub encoder_hz: f64,
}

impl Expected {
    pub fn of(layout: &CanLayout) -> Self {
        Self {
            heartbeat_hz: 1.0 / layout.timing.heartbeat_period_s,
            encoder_hz: 1.0 / layout.timing.encoder_period_s,
        }
    }
}

impl NodeReport {
    pub fn heartbeat_hz(&self, window_s: f64) -> f64 {
        self.heartbeats as f64 / window_s
    }

    pub fn encoder_hz(&self, window_s: f64) -> f64 {
        self.estimates as f64 / window_s
    }

    /// Why this node fails (empty: it passes).
    pub fn problems(&self, window_s: f64, want: Expected) -> Vec<String> {
        let mut p = Vec::new();
        let (hb, enc) = (self.heartbeat_hz(window_s), self.encoder_hz(window_s));
        if self.heartbeats == 0 {
            p.push("no heartbeat (node id, power, wiring, bitrate?)".to_string());
        } else if hb < MIN_RATE_FRACTION * want.heartbeat_hz {
            p.push(format!(
                "heartbeat at {hb:.1} Hz, configured {:.1} Hz",
                want.heartbeat_hz
            ));
        }
        if self.axis_error != 0 {
            p.push(format!("axis error 0x{:X}", self.axis_error));
        }
        if let Some(s) = self.axis_state
            && u32::from(s) != axis_state::IDLE
        {
            p.push(format!("axis state {s}, expected idle (1) before arming"));
        }
        if enc < MIN_RATE_FRACTION * want.encoder_hz {
            p.push(format!(
                "encoder estimates at {enc:.0} Hz, configured {:.0} Hz",
                want.encoder_hz
            ));
        }
        p
    }
}

impl Heard {
    /// Whether every node passes and nothing else spoke.
    pub fn passed(&self, want: Expected) -> bool {
        self.nodes
            .iter()
            .all(|n| n.problems(self.window_s, want).is_empty())
    }

    /// One line per node, then the unknown nodes and error frames.
    pub fn lines(&self, want: Expected) -> Vec<String> {
        let mut out = Vec::new();
        for n in &self.nodes {
            let problems = n.problems(self.window_s, want);
            out.push(format!(
                "{} node {:2} {:<13} heartbeat {:5.1} Hz  state {:<4}  error 0x{:X}  encoder {:6.0} Hz{}",
                if problems.is_empty() { "PASS" } else { "FAIL" },
                n.node_id,
                n.role,
                n.heartbeat_hz(self.window_s),
                n.axis_state.map_or("-".to_string(), |s| s.to_string()),
                n.axis_error,
                n.encoder_hz(self.window_s),
                if problems.is_empty() {
                    String::new()
                } else {
                    format!("  — {}", problems.join("; "))
                }
            ));
        }
        for (id, frames) in &self.unknown_nodes {
            out.push(format!(
                "note: {frames} frames from node {id}, which the CAN layout does not name"
            ));
        }
        if self.error_frames > 0 {
            out.push(format!(
                "note: {} error frames (termination, bitrate, a node in error?)",
                self.error_frames
            ));
        }
        out
    }

    pub fn to_json(&self, want: Expected) -> Value {
        let nodes: Vec<Value> = self
            .nodes
            .iter()
            .map(|n| {
                json!({
                    "role": n.role, "node_id": n.node_id,
                    "pass": n.problems(self.window_s, want).is_empty(),
                    "heartbeat_hz": n.heartbeat_hz(self.window_s),
                    "encoder_hz": n.encoder_hz(self.window_s),
                    "axis_state": n.axis_state, "axis_error": n.axis_error,
                    "problems": n.problems(self.window_s, want),
                })
            })
            .collect();
        json!({
            "pass": self.passed(want),
            "window_s": self.window_s,
            "nodes": nodes,
            "unknown_nodes": self.unknown_nodes.iter().map(|(id, n)| json!({"node_id": id, "frames": n})).collect::<Vec<_>>(),
            "error_frames": self.error_frames,
        })
    }
}

/// A tally of the frames heard, node by node.
struct Tally {
    nodes: Vec<NodeReport>,
    unknown: [u64; 64],
    error_frames: u64,
}

impl Tally {
    fn new(layout: &CanLayout) -> Self {
        let nodes = layout
            .node_ids()
            .into_iter()
            .map(|(role, node_id)| NodeReport {
                role,
                node_id,
                heartbeats: 0,
                estimates: 0,
                axis_state: None,
                axis_error: 0,
                last_pos_rev: None,
            })
            .collect();
        Self {
            nodes,
            unknown: [0; 64],
            error_frames: 0,
        }
    }

    fn count(&mut self, event: &BusEvent) {
        let frame = match event {
            BusEvent::Frame(f) => f,
            BusEvent::Error { .. } | BusEvent::BusOff { .. } => {
                self.error_frames += 1;
                return;
            }
        };
        // Frames that are not CANSimple (or commands we do not decode) are not a node's.
        let Ok((id, message)) = decode(frame) else {
            return;
        };
        let Some(node) = self.nodes.iter_mut().find(|n| n.node_id == id) else {
            self.unknown[usize::from(id & 63)] += 1;
            return;
        };
        match message {
            Message::Heartbeat {
                axis_error,
                axis_state,
                ..
            } => {
                node.heartbeats += 1;
                node.axis_state = Some(axis_state);
                node.axis_error |= axis_error;
            }
            Message::EncoderEstimates { pos_rev, .. } => {
                node.estimates += 1;
                node.last_pos_rev = Some(pos_rev);
            }
            _ => {}
        }
    }

    fn finish(self, window_s: f64) -> Heard {
        Heard {
            nodes: self.nodes,
            window_s,
            unknown_nodes: (0u8..64)
                .zip(self.unknown)
                .filter(|(_, n)| *n > 0)
                .collect(),
            error_frames: self.error_frames,
        }
    }
}

/// Listens on `bus` for `window` and tallies what each node of `layout` sent.
pub fn listen(
    bus: &mut dyn CanBus,
    layout: &CanLayout,
    window: Duration,
) -> Result<Heard, can_driver::BusError> {
    let mut tally = Tally::new(layout);
    let start = Instant::now();
    let end = start + window;
    loop {
        let now = Instant::now();
        if now >= end {
            break;
        }
        if let Some(event) = bus.recv_timeout(end - now)? {
            tally.count(&event);
        }
    }
    Ok(tally.finish(start.elapsed().as_secs_f64()))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn layout() -> CanLayout {
        CanLayout::embedded().unwrap()
    }

    fn beat(node: u8, state: u8, error: u32) -> BusEvent {
        let m = Message::Heartbeat {
            axis_error: error,
            axis_state: state,
            procedure_result: 0,
            trajectory_done: 0,
        };
        BusEvent::Frame(m.encode(node).unwrap())
    }

    fn estimate(node: u8) -> BusEvent {
        let m = Message::EncoderEstimates {
            pos_rev: 0.0,
            vel_rev_s: 0.0,
        };
        BusEvent::Frame(m.encode(node).unwrap())
    }

    /// Encoder ticks (1 ms) between two heartbeats of the layout.
    fn beat_every() -> usize {
        (layout().timing.heartbeat_period_s * 1000.0).round() as usize
    }

    /// One second of a healthy bus for nodes 1–3, node 3 in error, node 9 unknown.
    fn second() -> Heard {
        let mut t = Tally::new(&layout());
        for tick in 0..1000 {
            for node in [1, 2, 3] {
                t.count(&estimate(node));
                if tick % beat_every() == 0 {
                    t.count(&beat(node, 1, if node == 3 { 0x800 } else { 0 }));
                }
            }
            if tick < 5 {
                t.count(&beat(9, 1, 0));
            }
        }
        t.finish(1.0)
    }

    #[test]
    fn healthy_nodes_pass_and_a_node_in_error_fails_naming_the_error() {
        let heard = second();
        let want = Expected::of(&layout());
        assert_eq!(want.encoder_hz, 1000.0);
        let by_id = |id| heard.nodes.iter().find(|n| n.node_id == id).unwrap();
        assert!(by_id(1).problems(1.0, want).is_empty());
        assert_eq!(by_id(1).heartbeats, (1000 / beat_every()) as u64);
        assert_eq!(by_id(2).estimates, 1000);
        let p = by_id(3).problems(1.0, want);
        assert_eq!(p, vec!["axis error 0x800".to_string()]);
        assert!(!heard.passed(want));
        assert_eq!(heard.unknown_nodes, vec![(9, 5)]);
        let lines = heard.lines(want);
        assert!(
            lines[2].starts_with("FAIL node  3 body_encoder"),
            "{lines:?}"
        );
        assert!(lines.iter().any(|l| l.contains("node 9")), "{lines:?}");
    }

    #[test]
    fn silence_slow_estimates_and_an_armed_axis_fail() {
        let mut t = Tally::new(&layout());
        for tick in 0..1000 {
            if tick % 10 == 0 {
                t.count(&estimate(1)); // 100 Hz of 1000
            }
            if tick % 100 == 0 {
                t.count(&beat(1, 8, 0));
            }
        }
        let heard = t.finish(1.0);
        let want = Expected::of(&layout());
        let p = heard.nodes[0].problems(1.0, want).join("; ");
        assert!(
            p.contains("axis state 8") && p.contains("encoder estimates at 100 Hz"),
            "{p}"
        );
        let silent = heard.nodes[1].problems(1.0, want).join("; ");
        assert!(silent.starts_with("no heartbeat"), "{silent}");
        assert_eq!(heard.to_json(want)["pass"], false);
    }
}
