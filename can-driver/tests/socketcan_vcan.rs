//! SocketCAN over a real kernel CAN stack on `vcan0`.
//!
//! These tests need the interface `vcan0` (modules can, can-raw, can-dev, vcan). `tests/vcan/run-vm.sh`
//! runs them inside a qemu guest with `HOPPER_REQUIRE_VCAN=1`, where a missing vcan0 is a failure; on a
//! machine without vcan0 and without that variable they print `SKIPPED: no vcan0 ...` and return, so a
//! plain `cargo test` stays green on kernels without CAN support. See tests/vcan/README.md.
#![cfg(target_os = "linux")]

use std::io::{ErrorKind, Write};
use std::time::Duration;

use socketcan::{
    CanErrorFrame, CanFrame, CanSocket, EmbeddedFrame, Frame, Socket, SocketOptions, StandardId,
};

const IFACE: &str = "vcan0";
/// Long enough for a frame to cross vcan0 even in a slow emulated guest.
const RX_TIMEOUT: Duration = Duration::from_secs(2);
/// How long we wait to conclude that a frame is *not* delivered.
const ABSENCE_WAIT: Duration = Duration::from_millis(200);
/// Linux `CAN_ERR_CRTL`: the error class "controller problems" (linux/can/error.h).
const CAN_ERR_CRTL: u32 = 0x0000_0004;
/// Linux `CAN_ERR_CRTL_RX_WARNING`: data[1] bit for "reached warning level for RX errors".
const CAN_ERR_CRTL_RX_WARNING: u8 = 0x04;

/// True when the environment demands vcan0 (inside the VM harness, or a CI with vcan).
fn vcan_required() -> bool {
    std::env::var("HOPPER_REQUIRE_VCAN").is_ok_and(|v| v == "1")
}

/// Opens a raw socket on vcan0; `None` (with a visible message) when there is no vcan0 and it is not
/// required. Panics when HOPPER_REQUIRE_VCAN=1 and vcan0 cannot be opened.
fn open_or_skip(test: &str) -> Option<CanSocket> {
    match CanSocket::open(IFACE) {
        Ok(sock) => Some(sock),
        Err(e) if vcan_required() => {
            panic!("HOPPER_REQUIRE_VCAN=1 but {IFACE} cannot be opened: {e}")
        }
        Err(e) => {
            // Straight to stderr, past libtest's output capture, so the skip is seen in a passing run.
            // One write, so lines of tests running in parallel do not interleave.
            let msg = format!(
                "SKIPPED: no {IFACE} here ({e}); {test} runs under tests/vcan/run-vm.sh or with vcan loaded\n"
            );
            let _ = std::io::stderr().write_all(msg.as_bytes());
            None
        }
    }
}

/// A second socket once the first one proved vcan0 exists: failing here is a real error.
fn open_second() -> CanSocket {
    CanSocket::open(IFACE).unwrap()
}

fn data_frame(id: u16, data: &[u8]) -> CanFrame {
    CanFrame::new(StandardId::new(id).unwrap(), data).unwrap()
}

fn read(sock: &CanSocket) -> CanFrame {
    sock.read_frame_timeout(RX_TIMEOUT).unwrap()
}

/// Asserts that nothing arrives on `sock` within ABSENCE_WAIT.
fn assert_nothing_arrives(sock: &CanSocket, why: &str) {
    match sock.read_frame_timeout(ABSENCE_WAIT) {
        Err(e) if e.kind() == ErrorKind::TimedOut => {}
        Err(e) => panic!("{why}: unexpected error {e}"),
        Ok(frame) => panic!("{why}: got {frame:?}"),
    }
}

#[test]
fn raw_frames_cross_vcan0_both_ways_and_are_not_echoed_to_the_sender() {
    let Some(a) = open_or_skip("raw_frames_cross_vcan0_both_ways") else {
        return;
    };
    let b = open_second();
    let a_to_b = data_frame(0x123, &[0xde, 0xad, 0xbe, 0xef, 1, 2, 3, 4]);
    let b_to_a = data_frame(0x7ff, &[0x55]);

    a.write_frame(&a_to_b).unwrap();
    let got = read(&b);
    assert_eq!((got.raw_id(), got.data()), (0x123, a_to_b.data()));

    b.write_frame(&b_to_a).unwrap();
    let got = read(&a);
    assert_eq!((got.raw_id(), got.data()), (0x7ff, &[0x55][..]));

    // Neither socket may see the frame it sent itself (CAN_RAW_RECV_OWN_MSGS is off by default).
    assert_nothing_arrives(&a, "a received a frame after both were consumed");
    assert_nothing_arrives(&b, "b received a frame after both were consumed");
}

#[test]
fn raw_frames_arrive_in_the_order_sent() {
    let Some(a) = open_or_skip("raw_frames_arrive_in_the_order_sent") else {
        return;
    };
    let b = open_second();
    let count: u16 = 200;
    for i in 0..count {
        a.write_frame(&data_frame(0x100 + (i % 0x100), &i.to_le_bytes()))
            .unwrap();
    }
    for i in 0..count {
        let got = read(&b);
        assert_eq!(got.data(), &i.to_le_bytes()[..], "frame {i} out of order");
    }
}

#[test]
fn raw_error_filter_is_set_and_read_back() {
    let Some(sock) = open_or_skip("raw_error_filter_is_set_and_read_back") else {
        return;
    };
    assert_eq!(
        sock.error_filter().unwrap(),
        0,
        "a new socket reports no errors"
    );
    sock.set_error_filter_accept_all().unwrap();
    assert_eq!(sock.error_filter().unwrap(), socketcan::id::ERR_MASK_ALL);
    sock.set_error_filter(CAN_ERR_CRTL).unwrap();
    assert_eq!(sock.error_filter().unwrap(), CAN_ERR_CRTL);
}

#[test]
fn raw_error_frame_reaches_only_sockets_whose_error_filter_matches() {
    let Some(writer) = open_or_skip("raw_error_frame_reaches_only_matching_sockets") else {
        return;
    };
    let listener = open_second();
    listener.set_error_filter(CAN_ERR_CRTL).unwrap();
    let deaf = open_second(); // default error mask 0: must not see error frames

    // vcan never generates bus errors itself; an error frame written to it is looped back like a data
    // frame and delivered through the receivers' error filters, as a controller's would be.
    let err = CanErrorFrame::new_error(CAN_ERR_CRTL, &[0, CAN_ERR_CRTL_RX_WARNING]).unwrap();
    writer.write_frame(&err).unwrap();

    match read(&listener) {
        CanFrame::Error(got) => {
            assert_eq!(got.error_bits(), CAN_ERR_CRTL);
            assert_eq!(got.data()[1], CAN_ERR_CRTL_RX_WARNING);
        }
        other => panic!("expected an error frame, got {other:?}"),
    }
    assert_nothing_arrives(&deaf, "a socket with error mask 0 received an error frame");
}

// ---- can_driver's SocketCAN backend (open_bus) on vcan0 ------------------------------------------

mod bus {
    use super::{CAN_ERR_CRTL, CAN_ERR_CRTL_RX_WARNING, RX_TIMEOUT, open_or_skip};
    use can_driver::cansimple::{Decoder, Message, NodeRole};
    use can_driver::layout::CanLayout;
    use can_driver::{BusErrorKind, BusEvent, CanBus, CanFrame, open_bus};
    use socketcan::{CanErrorFrame, Socket};
    use std::time::Duration;

    /// Linux `CAN_ERR_BUSOFF` (linux/can/error.h).
    const CAN_ERR_BUSOFF: u32 = 0x0000_0040;

    fn open_pair(test: &str) -> Option<(Box<dyn CanBus>, Box<dyn CanBus>)> {
        open_or_skip(test)?;
        Some((open_bus("vcan0").unwrap(), open_bus("vcan0").unwrap()))
    }

    fn next_frame(bus: &mut dyn CanBus) -> CanFrame {
        match bus.recv_timeout(RX_TIMEOUT).unwrap() {
            Some(BusEvent::Frame(f)) => f,
            other => panic!("{}: expected a frame, got {other:?}", bus.name()),
        }
    }

    #[test]
    fn bus_frames_cross_vcan0_both_ways_and_are_counted() {
        let Some((mut a, mut b)) = open_pair("bus_frames_cross_vcan0_both_ways") else {
            return;
        };
        assert_eq!(a.name(), "vcan0");
        let a_to_b = CanFrame::new(0x021, &[1, 2, 3]).unwrap();
        let b_to_a = CanFrame::new(0x7e0, &[9; 8]).unwrap();
        a.send(&a_to_b).unwrap();
        assert_eq!(next_frame(b.as_mut()), a_to_b);
        b.send(&b_to_a).unwrap();
        assert_eq!(next_frame(a.as_mut()), b_to_a);
        // Nothing more: in particular neither node hears its own frame.
        assert_eq!(a.recv_timeout(Duration::from_millis(200)).unwrap(), None);
        assert_eq!(b.try_recv().unwrap(), None);
        for bus in [&a, &b] {
            let s = bus.stats();
            assert_eq!((s.tx_frames, s.rx_frames, s.error_frames), (1, 1, 0));
        }
    }

    #[test]
    fn bus_cansimple_messages_cross_vcan0_encoded_and_decoded_with_config_units() {
        let Some((mut host, mut drives)) = open_pair("bus_cansimple_end_to_end") else {
            return;
        };
        let layout = CanLayout::embedded().unwrap();
        let (act, body) = (layout.actuator, layout.body_encoder);
        let (act_units, body_units) = (act.units().unwrap(), body.units().unwrap());

        // Host → actuator: a model current, converted to motor torque for Set_Input_Torque.
        let current_a = 3.25;
        let torque_nm = act_units.torque_nm_from_current_a(current_a) as f32;
        let commands = [
            Message::SetAxisState { state: 8 },
            Message::SetInputTorque { torque_nm },
            Message::ClearErrors { identify: 0 },
        ];
        // Body encoder → host: the hip height in revolutions (offset 1 m, sign −1 in the config).
        let hip_m = 0.8125;
        let reports = [
            Message::EncoderEstimates {
                pos_rev: body_units.rev_from_m(hip_m) as f32,
                vel_rev_s: body_units.rev_per_s_from_m_per_s(-0.5) as f32,
            },
            Message::Heartbeat {
                axis_error: 0,
                axis_state: 8,
                procedure_result: 0,
                trajectory_done: 0,
            },
        ];
        let mut at_drives = Decoder::new(layout.node_map().unwrap());
        for m in commands {
            host.send(&m.encode(act.node_id).unwrap()).unwrap();
            let got = at_drives.decode(&next_frame(drives.as_mut())).unwrap();
            assert_eq!(
                (got.node_id, got.role, got.message),
                (act.node_id, NodeRole::Actuator, m)
            );
        }
        let mut at_host = Decoder::new(layout.node_map().unwrap());
        for m in reports {
            drives.send(&m.encode(body.node_id).unwrap()).unwrap();
            let got = at_host.decode(&next_frame(host.as_mut())).unwrap();
            assert_eq!(
                (got.node_id, got.role, got.message),
                (body.node_id, NodeRole::BodyEncoder, m)
            );
            if let Message::EncoderEstimates { pos_rev, vel_rev_s } = got.message {
                assert!((body_units.m_from_rev(f64::from(pos_rev)) - hip_m).abs() < 1e-6);
                assert!(
                    (body_units.m_per_s_from_rev_per_s(f64::from(vel_rev_s)) + 0.5).abs() < 1e-6
                );
            }
        }
        let back_a = act_units.current_a_from_torque_nm(f64::from(torque_nm));
        assert!(
            (back_a - current_a).abs() < 1e-5,
            "current {current_a} A came back as {back_a} A"
        );

        // A malformed frame (encoder estimates with 3 bytes) crosses the bus and is rejected, counted.
        let short = CanFrame::new(u32::from(body.node_id) << 5 | 0x009, &[1, 2, 3]).unwrap();
        drives.send(&short).unwrap();
        assert!(at_host.decode(&next_frame(host.as_mut())).is_err());
        assert_eq!(
            (at_host.stats().decoded, at_host.stats().wrong_lengths),
            (2, 1)
        );
    }

    #[test]
    fn bus_error_frames_written_to_vcan0_are_reported_as_error_and_bus_off_events() {
        let Some(writer) = open_or_skip("bus_error_frames_reported") else {
            return;
        };
        let mut bus = open_bus("vcan0").unwrap();
        // vcan has no controller to raise bus errors, so a test node writes what a controller would.
        let warning =
            CanErrorFrame::new_error(CAN_ERR_CRTL, &[0, CAN_ERR_CRTL_RX_WARNING]).unwrap();
        writer.write_frame(&warning).unwrap();
        match bus.recv_timeout(RX_TIMEOUT).unwrap() {
            Some(BusEvent::Error { kind, frame }) => {
                assert_eq!(kind, BusErrorKind::Controller(CAN_ERR_CRTL_RX_WARNING));
                assert!(frame.is_error());
            }
            other => panic!("expected BusEvent::Error, got {other:?}"),
        }
        writer
            .write_frame(&CanErrorFrame::new_error(CAN_ERR_BUSOFF, &[]).unwrap())
            .unwrap();
        assert!(matches!(
            bus.recv_timeout(RX_TIMEOUT).unwrap(),
            Some(BusEvent::BusOff { .. })
        ));
        let s = bus.stats();
        assert_eq!((s.error_frames, s.bus_off_events, s.rx_frames), (2, 1, 0));
    }
}
