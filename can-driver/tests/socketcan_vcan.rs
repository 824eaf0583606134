//! SocketCAN over a real kernel CAN stack on `vcan0`.
//!
//! These tests need the interface `vcan0` (modules can, can-raw, can-dev, vcan). `tests/vcan/run-vm.sh`
//! runs them inside a qemu guest with `HOPPER_REQUIRE_VCAN=1`, where a missing vcan0 is a failure; on a
//! machine without vcan0 and without that variable they print `SKIPPED: no vcan0 ...` and return, so a
//! plain `cargo test` stays green on kernels without CAN support. See tests/vcan/README.md.
#![cfg(target_os = "linux")]

use std::io::ErrorKind;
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
            println!(
                "SKIPPED: no {IFACE} here ({e}); {test} runs under tests/vcan/run-vm.sh or with vcan loaded"
            );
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
