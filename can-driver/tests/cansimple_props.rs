//! Property tests of the CANSimple codec and the candump format: encode→decode is the identity
//! for every message; arbitrary frames never make the decoder panic, and what it rejects is counted.

#![allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)

use can_driver::candump::{LogLine, format_line, parse_line};
use can_driver::cansimple::{Decoder, Message, NodeMap, NodeRole, decode};
use can_driver::frame::{CAN_EFF_FLAG, CAN_ERR_FLAG, CAN_RTR_FLAG, CanFrame};
use proptest::prelude::*;

fn finite() -> impl Strategy<Value = f32> {
    any::<f32>().prop_filter("finite", |x| x.is_finite())
}

fn message() -> impl Strategy<Value = Message> {
    prop_oneof![
        (any::<u32>(), any::<u8>(), any::<u8>(), any::<u8>()).prop_map(|(e, s, p, t)| {
            Message::Heartbeat {
                axis_error: e,
                axis_state: s,
                procedure_result: p,
                trajectory_done: t,
            }
        }),
        any::<u32>().prop_map(|state| Message::SetAxisState { state }),
        (finite(), finite()).prop_map(|(p, v)| Message::EncoderEstimates {
            pos_rev: p,
            vel_rev_s: v
        }),
        finite().prop_map(|t| Message::SetInputTorque { torque_nm: t }),
        (finite(), finite()).prop_map(|(s, m)| Message::Iq {
            setpoint_a: s,
            measured_a: m
        }),
        any::<u8>().prop_map(|identify| Message::ClearErrors { identify }),
        Just(Message::GetError),
        (any::<u32>(), any::<u32>()).prop_map(|(e, r)| Message::Error {
            active_errors: e,
            disarm_reason: r
        }),
    ]
}

/// Any frame the kernel could hand us: standard, extended, remote and error frames, each valid
/// by construction. (Filtering random 32-bit words instead rejects about a third of the draws,
/// and a long run with PROPTEST_CASES aborts on "too many local rejects".)
fn any_frame() -> impl Strategy<Value = CanFrame> {
    let word = prop_oneof![
        (0u32..=0x7FF),
        (0u32..=0x1FFF_FFFF).prop_map(|id| id | CAN_EFF_FLAG),
        (0u32..=0x7FF).prop_map(|id| id | CAN_RTR_FLAG),
        (0u32..=0x1FFF_FFFF).prop_map(|id| id | CAN_EFF_FLAG | CAN_RTR_FLAG),
        (0u32..=0x1FFF_FFFF).prop_map(|class| class | CAN_ERR_FLAG),
    ];
    (word, 0usize..=8, any::<[u8; 8]>())
        .prop_map(|(word, len, data)| CanFrame::from_raw(word, len, &data).unwrap())
}

proptest! {
    #[test]
    fn encode_then_decode_is_the_identity(msg in message(), node in 0u8..=62) {
        let frame = msg.encode(node).unwrap();
        prop_assert_eq!(decode(&frame), Ok((node, msg)));
    }

    #[test]
    fn arbitrary_frames_never_panic_and_rejections_are_counted(frames in proptest::collection::vec(any_frame(), 1..50)) {
        let map = NodeMap::new(&[(1, NodeRole::Actuator), (2, NodeRole::LegEncoder), (3, NodeRole::BodyEncoder)]).unwrap();
        let mut dec = Decoder::new(map);
        let mut rejected = 0u64;
        for f in &frames {
            if dec.decode(f).is_err() {
                rejected += 1;
            }
        }
        let s = dec.stats();
        prop_assert_eq!(s.rejected(), rejected);
        prop_assert_eq!(s.decoded + s.rejected(), frames.len() as u64);
    }

    #[test]
    fn arbitrary_bytes_as_payload_never_panic(id in 0u32..=0x7FF, data in proptest::collection::vec(any::<u8>(), 0..=8)) {
        let frame = CanFrame::new(id, &data).unwrap();
        if let Ok((node, msg)) = decode(&frame) {
            if node == 63 {
                // A captured broadcast frame decodes, but this host never sends to the broadcast
                // address: encoding for node 63 is refused by design.
                prop_assert!(msg.encode(node).is_err());
            } else {
                // Whatever decodes re-encodes to a frame that decodes the same.
                prop_assert_eq!(decode(&msg.encode(node).unwrap()), Ok((node, msg)));
            }
        }
    }

    #[test]
    fn candump_lines_round_trip(frame in any_frame(), t_us in 0u64..=9_999_999_999_999_999, iface in "[a-z][a-z0-9]{0,14}") {
        let line = LogLine { t_us, iface, frame };
        prop_assert_eq!(parse_line(&format_line(&line)), Ok(line));
    }

    #[test]
    fn arbitrary_text_never_panics_the_log_parser(text in "\\PC{0,60}") {
        let _ = parse_line(&text);
    }
}

#[test]
fn non_ascii_data_is_an_error_not_a_panic() {
    assert!(parse_line("(1.000000) vcan0 123#aé0").is_err());
    assert!(parse_line("(1.000000) vcan0 12é#00").is_err());
    assert!(parse_line("(1.00000é) vcan0 123#00").is_err());
}
