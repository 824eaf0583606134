//! ODrive CANSimple over classic CAN: 11-bit id = node_id << 5 | cmd_id, little-endian payloads.
//!
//! Layouts (ODrive firmware `can_simple`, docs "CAN Protocol"):
//!
//! | cmd | message | DLC | bytes |
//! |---|---|---|---|
//! | 0x001 | Heartbeat | 8 | axis_error u32 @0, axis_state u8 @4, procedure_result u8 @5, trajectory_done u8 @6, reserved @7 |
//! | 0x003 | Get_Error | RTR (request) / 8 (answer) | active_errors u32 @0, disarm_reason u32 @4 |
//! | 0x007 | Set_Axis_State | 4 | axis_requested_state u32 @0 |
//! | 0x009 | Get_Encoder_Estimates | 8 | pos_estimate f32 @0 [rev], vel_estimate f32 @4 [rev/s] |
//! | 0x00E | Set_Input_Torque | 4 | input_torque f32 @0 [N·m] |
//! | 0x014 | Get_Iq | 8 | iq_setpoint f32 @0 [A], iq_measured f32 @4 [A] |
//! | 0x018 | Clear_Errors | 1 (0 accepted) | identify u8 @0 |
//!
//! Get_Error (ODrive firmware 0.6) is not sent cyclically: the host asks with a remote frame of
//! the command ([`Message::GetError`], DLC 8) and the drive answers with a data frame
//! ([`Message::Error`]). A remote frame of any other command is refused.
//!
//! Everything malformed is a typed [`DecodeError`], and a [`Decoder`] counts each kind.

use crate::frame::{CAN_SFF_MASK, CanFrame};
use thiserror::Error;

/// Command ids (the low 5 bits of the CAN id).
pub mod cmd {
    pub const HEARTBEAT: u8 = 0x001;
    pub const GET_ERROR: u8 = 0x003;
    pub const SET_AXIS_STATE: u8 = 0x007;
    pub const GET_ENCODER_ESTIMATES: u8 = 0x009;
    pub const SET_INPUT_TORQUE: u8 = 0x00E;
    pub const GET_IQ: u8 = 0x014;
    pub const CLEAR_ERRORS: u8 = 0x018;
}

/// ODrive axis states used here (AxisState enum of the firmware).
pub mod axis_state {
    pub const UNDEFINED: u32 = 0;
    pub const IDLE: u32 = 1;
    pub const CLOSED_LOOP_CONTROL: u32 = 8;
}

/// Axis error bit a drive reports when its command watchdog expired.
pub const AXIS_ERROR_WATCHDOG_TIMER_EXPIRED: u32 = 0x800;

/// Node ids are 6 bits; 0x3F is ODrive's broadcast address.
pub const MAX_NODE_ID: u8 = 0x3E;

/// One CANSimple message, in the drive's own units (revolutions, N·m, A).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Message {
    Heartbeat {
        axis_error: u32,
        axis_state: u8,
        procedure_result: u8,
        trajectory_done: u8,
    },
    /// The host's request for a [`Message::Error`] (a remote frame).
    GetError,
    /// The drive's answer to Get_Error: its active error bits and why it last disarmed.
    Error {
        active_errors: u32,
        disarm_reason: u32,
    },
    SetAxisState {
        state: u32,
    },
    EncoderEstimates {
        pos_rev: f32,
        vel_rev_s: f32,
    },
    SetInputTorque {
        torque_nm: f32,
    },
    Iq {
        setpoint_a: f32,
        measured_a: f32,
    },
    ClearErrors {
        identify: u8,
    },
}

/// Why a message could not be encoded.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
pub enum EncodeError {
    #[error("node id {0} is out of range (0..=62; 63 is the broadcast address)")]
    NodeId(u8),
    #[error("a float field is NaN or infinite: {0}")]
    NonFinite(f32),
}

/// Why a frame is not a valid CANSimple message for this bus.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Error)]
pub enum DecodeError {
    #[error("error frame, not a CANSimple message")]
    ErrorFrame,
    #[error("extended (29-bit) id 0x{0:08X}; CANSimple uses 11-bit ids")]
    ExtendedId(u32),
    #[error("remote request for command 0x{cmd:02X} of node {node_id}")]
    RemoteRequest { node_id: u8, cmd: u8 },
    #[error("unknown command 0x{cmd:02X} from node {node_id}")]
    UnknownCommand { node_id: u8, cmd: u8 },
    #[error("command 0x{cmd:02X} needs DLC {expected}, got {got}")]
    WrongLength { cmd: u8, expected: u8, got: u8 },
    #[error("command 0x{cmd:02X} of node {node_id} carries a NaN or infinite float")]
    NonFinite { node_id: u8, cmd: u8 },
    #[error("node {0} is not in the configured node map")]
    UnknownNode(u8),
}

fn f32_at(d: &[u8], at: usize) -> f32 {
    f32::from_le_bytes([d[at], d[at + 1], d[at + 2], d[at + 3]])
}

fn u32_at(d: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([d[at], d[at + 1], d[at + 2], d[at + 3]])
}

impl Message {
    pub fn cmd_id(&self) -> u8 {
        match self {
            Message::Heartbeat { .. } => cmd::HEARTBEAT,
            Message::GetError | Message::Error { .. } => cmd::GET_ERROR,
            Message::SetAxisState { .. } => cmd::SET_AXIS_STATE,
            Message::EncoderEstimates { .. } => cmd::GET_ENCODER_ESTIMATES,
            Message::SetInputTorque { .. } => cmd::SET_INPUT_TORQUE,
            Message::Iq { .. } => cmd::GET_IQ,
            Message::ClearErrors { .. } => cmd::CLEAR_ERRORS,
        }
    }

    /// The frame node `node_id` (or the host addressing it) puts on the bus.
    pub fn encode(&self, node_id: u8) -> Result<CanFrame, EncodeError> {
        if node_id > MAX_NODE_ID {
            return Err(EncodeError::NodeId(node_id));
        }
        let id = u32::from(node_id) << 5 | u32::from(self.cmd_id());
        if *self == Message::GetError {
            // A request: a remote frame with the answer's length.
            return CanFrame::new_remote(id & CAN_SFF_MASK, false, 8)
                .map_err(|_| EncodeError::NodeId(node_id));
        }
        let mut buf = [0u8; 8];
        let len = self.write_payload(&mut buf)?;
        // id < 0x7FF and len <= 8 by construction, so this cannot fail.
        CanFrame::new(id & CAN_SFF_MASK, &buf[..len]).map_err(|_| EncodeError::NodeId(node_id))
    }

    fn write_payload(&self, buf: &mut [u8; 8]) -> Result<usize, EncodeError> {
        let finite = |x: f32| {
            if x.is_finite() {
                Ok(x)
            } else {
                Err(EncodeError::NonFinite(x))
            }
        };
        let pair = |buf: &mut [u8; 8], a: f32, b: f32| -> Result<usize, EncodeError> {
            buf[..4].copy_from_slice(&finite(a)?.to_le_bytes());
            buf[4..].copy_from_slice(&finite(b)?.to_le_bytes());
            Ok(8)
        };
        match *self {
            Message::Heartbeat {
                axis_error,
                axis_state,
                procedure_result,
                trajectory_done,
            } => {
                buf[..4].copy_from_slice(&axis_error.to_le_bytes());
                buf[4] = axis_state;
                buf[5] = procedure_result;
                buf[6] = trajectory_done;
                Ok(8)
            }
            // Sent as a remote frame by `encode`.
            Message::GetError => Ok(0),
            Message::Error {
                active_errors,
                disarm_reason,
            } => {
                buf[..4].copy_from_slice(&active_errors.to_le_bytes());
                buf[4..].copy_from_slice(&disarm_reason.to_le_bytes());
                Ok(8)
            }
            Message::SetAxisState { state } => {
                buf[..4].copy_from_slice(&state.to_le_bytes());
                Ok(4)
            }
            Message::EncoderEstimates { pos_rev, vel_rev_s } => pair(buf, pos_rev, vel_rev_s),
            Message::SetInputTorque { torque_nm } => {
                buf[..4].copy_from_slice(&finite(torque_nm)?.to_le_bytes());
                Ok(4)
            }
            Message::Iq {
                setpoint_a,
                measured_a,
            } => pair(buf, setpoint_a, measured_a),
            Message::ClearErrors { identify } => {
                buf[0] = identify;
                Ok(1)
            }
        }
    }
}

impl std::fmt::Display for Message {
    /// One line for logs and `hopper can dump --decode`, in the drive's units.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Message::Heartbeat {
                axis_error,
                axis_state,
                procedure_result,
                trajectory_done,
            } => write!(
                f,
                "Heartbeat axis_error=0x{axis_error:08X} axis_state={axis_state} procedure_result={procedure_result} trajectory_done={trajectory_done}"
            ),
            Message::GetError => write!(f, "Get_Error (request)"),
            Message::Error {
                active_errors,
                disarm_reason,
            } => write!(
                f,
                "Get_Error active_errors=0x{active_errors:08X} disarm_reason=0x{disarm_reason:08X}"
            ),
            Message::SetAxisState { state } => write!(f, "Set_Axis_State state={state}"),
            Message::EncoderEstimates { pos_rev, vel_rev_s } => {
                write!(
                    f,
                    "Get_Encoder_Estimates pos_rev={pos_rev} vel_rev_s={vel_rev_s}"
                )
            }
            Message::SetInputTorque { torque_nm } => {
                write!(f, "Set_Input_Torque torque_nm={torque_nm}")
            }
            Message::Iq {
                setpoint_a,
                measured_a,
            } => write!(f, "Get_Iq setpoint_a={setpoint_a} measured_a={measured_a}"),
            Message::ClearErrors { identify } => write!(f, "Clear_Errors identify={identify}"),
        }
    }
}

/// Splits a frame into (node id, message), checking everything except the node map.
pub fn decode(frame: &CanFrame) -> Result<(u8, Message), DecodeError> {
    if frame.is_error() {
        return Err(DecodeError::ErrorFrame);
    }
    if frame.is_extended() {
        return Err(DecodeError::ExtendedId(frame.id()));
    }
    let node_id = (frame.id() >> 5) as u8;
    let cmd = (frame.id() & 0x1F) as u8;
    if frame.is_remote() {
        return match cmd {
            cmd::GET_ERROR => Ok((node_id, Message::GetError)),
            _ => Err(DecodeError::RemoteRequest { node_id, cmd }),
        };
    }
    let d = frame.data();
    let need = |expected: u8| {
        if d.len() == usize::from(expected) {
            Ok(())
        } else {
            Err(DecodeError::WrongLength {
                cmd,
                expected,
                got: d.len() as u8,
            })
        }
    };
    let finite = |x: f32| {
        if x.is_finite() {
            Ok(x)
        } else {
            Err(DecodeError::NonFinite { node_id, cmd })
        }
    };
    let msg = match cmd {
        cmd::HEARTBEAT => {
            need(8)?;
            Message::Heartbeat {
                axis_error: u32_at(d, 0),
                axis_state: d[4],
                procedure_result: d[5],
                trajectory_done: d[6],
            }
        }
        cmd::GET_ERROR => {
            need(8)?;
            Message::Error {
                active_errors: u32_at(d, 0),
                disarm_reason: u32_at(d, 4),
            }
        }
        cmd::SET_AXIS_STATE => {
            need(4)?;
            Message::SetAxisState {
                state: u32_at(d, 0),
            }
        }
        cmd::GET_ENCODER_ESTIMATES => {
            need(8)?;
            Message::EncoderEstimates {
                pos_rev: finite(f32_at(d, 0))?,
                vel_rev_s: finite(f32_at(d, 4))?,
            }
        }
        cmd::SET_INPUT_TORQUE => {
            need(4)?;
            Message::SetInputTorque {
                torque_nm: finite(f32_at(d, 0))?,
            }
        }
        cmd::GET_IQ => {
            need(8)?;
            Message::Iq {
                setpoint_a: finite(f32_at(d, 0))?,
                measured_a: finite(f32_at(d, 4))?,
            }
        }
        // Older firmware sends Clear_Errors without a payload.
        cmd::CLEAR_ERRORS if d.is_empty() => Message::ClearErrors { identify: 0 },
        cmd::CLEAR_ERRORS => {
            need(1)?;
            Message::ClearErrors { identify: d[0] }
        }
        _ => return Err(DecodeError::UnknownCommand { node_id, cmd }),
    };
    Ok((node_id, msg))
}

/// What a configured node is on this robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NodeRole {
    /// The series-elastic actuator's drive (carriage position, current commands).
    Actuator,
    /// Rod compression L0 − L.
    LegEncoder,
    /// Hip height.
    BodyEncoder,
    /// The 2D robot's hip motor.
    LegAngle,
    /// The 2D robot's boom encoder: forward hip travel x.
    BoomEncoder,
}

/// A node map that cannot be used.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Error)]
pub enum NodeMapError {
    #[error("node id {0} is out of range (0..=62; 63 is the broadcast address)")]
    OutOfRange(u8),
    #[error("node id {0} is configured twice")]
    DuplicateId(u8),
    #[error("role {0:?} is given to two nodes")]
    DuplicateRole(NodeRole),
}

/// Configured node ids → roles; a fixed table so lookups never allocate.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeMap {
    roles: [Option<NodeRole>; MAX_NODE_ID as usize + 1],
}

impl NodeMap {
    pub fn new(entries: &[(u8, NodeRole)]) -> Result<Self, NodeMapError> {
        let mut roles = [None; MAX_NODE_ID as usize + 1];
        for (i, &(id, role)) in entries.iter().enumerate() {
            if id > MAX_NODE_ID {
                return Err(NodeMapError::OutOfRange(id));
            }
            if roles[usize::from(id)].is_some() {
                return Err(NodeMapError::DuplicateId(id));
            }
            if entries[..i].iter().any(|&(_, r)| r == role) {
                return Err(NodeMapError::DuplicateRole(role));
            }
            roles[usize::from(id)] = Some(role);
        }
        Ok(Self { roles })
    }

    pub fn role_of(&self, node_id: u8) -> Option<NodeRole> {
        self.roles.get(usize::from(node_id)).copied().flatten()
    }

    pub fn node_of(&self, role: NodeRole) -> Option<u8> {
        self.roles
            .iter()
            .position(|r| *r == Some(role))
            .map(|i| i as u8)
    }
}

/// Counters of what a [`Decoder`] accepted and rejected, by reason. Serialized as the rejections
/// alone (hopper-sim's stats report them by reason).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct DecodeStats {
    #[serde(skip)]
    pub decoded: u64,
    pub error_frames: u64,
    pub extended_ids: u64,
    pub remote_requests: u64,
    pub unknown_commands: u64,
    pub wrong_lengths: u64,
    pub non_finite: u64,
    pub unknown_nodes: u64,
}

impl DecodeStats {
    pub fn rejected(&self) -> u64 {
        self.error_frames
            + self.extended_ids
            + self.remote_requests
            + self.unknown_commands
            + self.wrong_lengths
            + self.non_finite
            + self.unknown_nodes
    }

    fn count(&mut self, e: &DecodeError) {
        let c = match e {
            DecodeError::ErrorFrame => &mut self.error_frames,
            DecodeError::ExtendedId(_) => &mut self.extended_ids,
            DecodeError::RemoteRequest { .. } => &mut self.remote_requests,
            DecodeError::UnknownCommand { .. } => &mut self.unknown_commands,
            DecodeError::WrongLength { .. } => &mut self.wrong_lengths,
            DecodeError::NonFinite { .. } => &mut self.non_finite,
            DecodeError::UnknownNode(_) => &mut self.unknown_nodes,
        };
        *c += 1;
    }
}

/// A message from (or to) a configured node.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decoded {
    pub node_id: u8,
    pub role: NodeRole,
    pub message: Message,
}

/// Decodes frames against the node map and counts every rejection.
#[derive(Debug, Clone)]
pub struct Decoder {
    map: NodeMap,
    stats: DecodeStats,
}

impl Decoder {
    pub fn new(map: NodeMap) -> Self {
        Self {
            map,
            stats: DecodeStats::default(),
        }
    }

    pub fn decode(&mut self, frame: &CanFrame) -> Result<Decoded, DecodeError> {
        let result = decode(frame).and_then(|(node_id, message)| {
            let role = self
                .map
                .role_of(node_id)
                .ok_or(DecodeError::UnknownNode(node_id))?;
            Ok(Decoded {
                node_id,
                role,
                message,
            })
        });
        match &result {
            Ok(_) => self.stats.decoded += 1,
            Err(e) => self.stats.count(e),
        }
        result
    }

    pub fn stats(&self) -> DecodeStats {
        self.stats
    }

    pub fn node_map(&self) -> &NodeMap {
        &self.map
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)
mod tests {
    use super::*;

    #[test]
    fn ids_and_layouts_follow_cansimple() {
        let f = Message::SetInputTorque { torque_nm: 1.5 }
            .encode(3)
            .unwrap();
        assert_eq!(f.id(), 3 << 5 | 0x0E);
        assert_eq!(f.data(), 1.5f32.to_le_bytes());
        let hb = Message::Heartbeat {
            axis_error: 0x0102_0304,
            axis_state: 8,
            procedure_result: 1,
            trajectory_done: 1,
        }
        .encode(1)
        .unwrap();
        assert_eq!(hb.id(), 0x21);
        assert_eq!(hb.data(), [4, 3, 2, 1, 8, 1, 1, 0]);
        let enc = Message::EncoderEstimates {
            pos_rev: -2.0,
            vel_rev_s: 0.25,
        }
        .encode(2)
        .unwrap();
        assert_eq!(enc.id(), 0x49);
        assert_eq!(enc.data()[..4], (-2.0f32).to_le_bytes());
        assert_eq!(enc.data()[4..], 0.25f32.to_le_bytes());
    }

    #[test]
    fn get_error_is_a_remote_request_answered_by_a_data_frame() {
        let req = Message::GetError.encode(1).unwrap();
        assert!(req.is_remote());
        assert_eq!((req.id(), req.len()), (1 << 5 | 0x03, 8));
        assert_eq!(decode(&req), Ok((1, Message::GetError)));
        let answer = Message::Error {
            active_errors: 0x800,
            disarm_reason: 0x40,
        };
        let f = answer.encode(4).unwrap();
        assert!(!f.is_remote());
        assert_eq!(f.data(), [0, 8, 0, 0, 0x40, 0, 0, 0]);
        assert_eq!(decode(&f), Ok((4, answer)));
        // Only Get_Error may be asked for with a remote frame.
        let rtr = CanFrame::new_remote(1 << 5 | 0x09, false, 8).unwrap();
        assert_eq!(
            decode(&rtr),
            Err(DecodeError::RemoteRequest { node_id: 1, cmd: 9 })
        );
    }

    #[test]
    fn malformed_frames_are_typed_errors() {
        let f = |id, d: &[u8]| CanFrame::new(id, d).unwrap();
        assert_eq!(
            decode(&f(0x29, &[0; 7])),
            Err(DecodeError::WrongLength {
                cmd: 9,
                expected: 8,
                got: 7
            })
        );
        assert_eq!(
            decode(&f(0x24, &[])),
            Err(DecodeError::UnknownCommand { node_id: 1, cmd: 4 })
        );
        let nan = f32::NAN.to_le_bytes();
        assert_eq!(
            decode(&f(0x2E, &nan)),
            Err(DecodeError::NonFinite {
                node_id: 1,
                cmd: 0x0E
            })
        );
        let inf = f32::INFINITY.to_le_bytes();
        let mut d = [0u8; 8];
        d[4..].copy_from_slice(&inf);
        assert_eq!(
            decode(&f(0x34, &d)),
            Err(DecodeError::NonFinite {
                node_id: 1,
                cmd: 0x14
            })
        );
        let rtr = CanFrame::new_remote(0x29, false, 8).unwrap();
        assert_eq!(
            decode(&rtr),
            Err(DecodeError::RemoteRequest { node_id: 1, cmd: 9 })
        );
        let ext = CanFrame::new_extended(0x29, &[]).unwrap();
        assert_eq!(decode(&ext), Err(DecodeError::ExtendedId(0x29)));
        assert_eq!(
            decode(&CanFrame::new_error(0x40, &[]).unwrap()),
            Err(DecodeError::ErrorFrame)
        );
        assert!(matches!(
            Message::SetInputTorque {
                torque_nm: f32::NAN
            }
            .encode(1),
            Err(EncodeError::NonFinite(_))
        ));
        assert_eq!(
            Message::ClearErrors { identify: 0 }.encode(63),
            Err(EncodeError::NodeId(63))
        );
    }

    #[test]
    fn the_decoder_checks_the_node_map_and_counts_rejections() {
        let map = NodeMap::new(&[(1, NodeRole::Actuator), (2, NodeRole::LegEncoder)]).unwrap();
        assert_eq!(map.node_of(NodeRole::LegEncoder), Some(2));
        assert_eq!(map.role_of(5), None);
        let mut dec = Decoder::new(map);
        let ok = Message::SetAxisState { state: 8 }.encode(1).unwrap();
        assert_eq!(dec.decode(&ok).unwrap().role, NodeRole::Actuator);
        let stranger = Message::SetAxisState { state: 8 }.encode(9).unwrap();
        assert_eq!(dec.decode(&stranger), Err(DecodeError::UnknownNode(9)));
        let short = CanFrame::new(0x21, &[0; 3]).unwrap();
        assert!(dec.decode(&short).is_err());
        let s = dec.stats();
        assert_eq!(
            (s.decoded, s.unknown_nodes, s.wrong_lengths, s.rejected()),
            (1, 1, 1, 2)
        );
    }

    #[test]
    fn bad_node_maps_are_refused() {
        use NodeRole::*;
        assert_eq!(
            NodeMap::new(&[(63, Actuator)]),
            Err(NodeMapError::OutOfRange(63))
        );
        assert_eq!(
            NodeMap::new(&[(1, Actuator), (1, LegEncoder)]),
            Err(NodeMapError::DuplicateId(1))
        );
        assert_eq!(
            NodeMap::new(&[(1, Actuator), (2, Actuator)]),
            Err(NodeMapError::DuplicateRole(Actuator))
        );
    }
}
