//! The `CanBus` conformance suite: what every transport must do, written once, generic over the
//! transport, and run on each by [`conformance_tests!`] (as iceoryx2 runs one generic suite on
//! each of its backends). `shm_bus.rs` runs it on `shm:` under every `cargo test`;
//! `socketcan_vcan.rs` on vcan0 (in the qemu guest of tests/vcan/run-vm.sh; skipped on a host
//! without vcan0). What only one transport does (shm's loss counting, vcan's error filters,
//! hopper-sim on vcan0) stays in that transport's file.
//!
//! Each case opens its nodes with [`open_bus`] on the spec [`Transport::bus`] gives it, so it sees
//! a transport only through the `CanBus` trait.
#![allow(dead_code)] // each instantiation uses all of it, the module is included by two binaries

use can_driver::bus::BusErrorKind;
use can_driver::cansimple::{Decoder, Message, NodeRole};
use can_driver::layout::CanLayout;
use can_driver::{BusEvent, CanBus, CanFrame, open_bus};
use proc_rt::child::ChildProcess;
use std::time::Duration;

/// Long enough for a frame to cross even in a slow emulated guest.
pub const WAIT: Duration = Duration::from_secs(5);
/// How long we wait to conclude that nothing more comes.
pub const QUIET: Duration = Duration::from_millis(200);
/// Linux `CAN_ERR_CRTL` (controller problems) and its data[1] bit "RX warning level".
pub const CAN_ERR_CRTL: u32 = 0x0000_0004;
pub const CAN_ERR_CRTL_RX_WARNING: u8 = 0x04;
/// Linux `CAN_ERR_BUSOFF`.
pub const CAN_ERR_BUSOFF: u32 = 0x0000_0040;

/// A transport under test.
pub trait Transport {
    /// Held for the whole case (vcan0 is one bus for every test: they take turns on it).
    type Guard;
    /// The spec of a bus for the case `test` (its own `shm:` bus, or `vcan0`) and its guard;
    /// `None` when this machine cannot run it (said on stderr, the case passes as skipped).
    fn bus(test: &str) -> Option<(Self::Guard, String)>;
}

/// Instantiates every case of the suite as a `#[test]` of the including test binary (which says
/// `#[macro_use] mod conformance;`), on `$transport`, plus the ignored child-process helper that
/// [`cases::conformance_a_second_process_sees_the_frames`] starts.
macro_rules! conformance_tests {
    ($transport:ty) => {
        conformance_tests!(@cases $transport;
            conformance_two_nodes_hear_each_other_in_order_without_echo,
            conformance_three_nodes_each_hear_both_others,
            conformance_frames_arrive_in_the_order_sent,
            conformance_extended_remote_and_error_frames_cross_the_bus,
            conformance_recv_timeout_returns_none_when_nothing_comes,
            conformance_cansimple_messages_cross_with_the_config_units,
            conformance_frames_of_a_node_that_leaves_right_after_sending_still_arrive,
            conformance_a_second_process_sees_the_frames,
        );

        /// Run only as the child of `conformance_a_second_process_sees_the_frames`.
        #[test]
        #[ignore = "child-process helper; run by conformance_a_second_process_sees_the_frames"]
        fn conformance_child_echo_node() {
            conformance::child_echo_node();
        }
    };
    (@cases $transport:ty; $($case:ident),+ $(,)?) => {
        $(
            #[test]
            fn $case() {
                conformance::run::<$transport>(
                    stringify!($case),
                    conformance::cases::$case,
                );
            }
        )+
    };
}

/// Runs `case` on a bus of `T` unless `T` cannot run here.
pub fn run<T: Transport>(test: &str, case: fn(&str)) {
    if let Some((_guard, spec)) = T::bus(test) {
        case(&spec);
    }
}

fn frame(i: u32) -> CanFrame {
    CanFrame::new(i & 0x7FF, &i.to_le_bytes()).unwrap()
}

fn open(spec: &str) -> Box<dyn CanBus> {
    open_bus(spec).unwrap()
}

/// Receives `n` frames (failing on timeout or any other event) and returns them.
pub fn recv_n(bus: &mut dyn CanBus, n: usize) -> Vec<CanFrame> {
    let mut out = Vec::new();
    while out.len() < n {
        match bus.recv_timeout(WAIT).unwrap() {
            Some(BusEvent::Frame(f)) => out.push(f),
            Some(other) => panic!("{}: unexpected event {other:?}", bus.name()),
            None => panic!(
                "{}: timed out after {} of {n} frames",
                bus.name(),
                out.len()
            ),
        }
    }
    out
}

fn assert_quiet(bus: &mut dyn CanBus, why: &str) {
    assert_eq!(bus.recv_timeout(QUIET).unwrap(), None, "{why}");
}

/// Environment of the child started by [`cases::conformance_a_second_process_sees_the_frames`].
const CHILD_ENV: &str = "HOPPER_CONFORMANCE_CHILD_BUS";
const CHILD_FRAMES: u32 = 50;

/// The child: joins the bus named in its environment, says "ready", and echoes what it hears with
/// the id + 1.
pub fn child_echo_node() {
    let spec = std::env::var(CHILD_ENV).expect("run by the parent test");
    let mut bus = open(&spec);
    bus.send(&CanFrame::new(0x7FF, b"ready").unwrap()).unwrap();
    for f in recv_n(bus.as_mut(), CHILD_FRAMES as usize) {
        bus.send(&CanFrame::new(f.id() + 1, f.data()).unwrap())
            .unwrap();
    }
}

/// The cases, each on the bus spec it is given.
pub mod cases {
    use super::*;

    /// Frames cross both ways in order, neither node hears its own, and both count them.
    pub fn conformance_two_nodes_hear_each_other_in_order_without_echo(spec: &str) {
        let (mut a, mut b) = (open(spec), open(spec));
        assert_eq!(a.name(), spec);
        let sent: Vec<CanFrame> = (0..100).map(frame).collect();
        for f in &sent {
            a.send(f).unwrap();
        }
        assert_eq!(recv_n(b.as_mut(), sent.len()), sent);
        assert_eq!(
            a.try_recv().unwrap(),
            None,
            "a must not hear its own frames"
        );
        b.send(&frame(7)).unwrap();
        assert_eq!(recv_n(a.as_mut(), 1), vec![frame(7)]);
        assert_quiet(b.as_mut(), "b must not hear its own frame");
        assert_quiet(a.as_mut(), "nothing more for a");
        for (bus, tx, rx) in [(&a, 100, 1), (&b, 1, 100)] {
            let s = bus.stats();
            assert_eq!((s.tx_frames, s.rx_frames), (tx, rx), "{s:?}");
            assert_eq!(
                (s.lost_frames, s.error_frames, s.malformed),
                (0, 0, 0),
                "{s:?}"
            );
        }
    }

    pub fn conformance_three_nodes_each_hear_both_others(spec: &str) {
        let mut nodes: Vec<Box<dyn CanBus>> = (0..3).map(|_| open(spec)).collect();
        for (k, node) in nodes.iter_mut().enumerate() {
            for i in 0..10 {
                node.send(&frame(100 * k as u32 + i)).unwrap();
            }
        }
        for (k, node) in nodes.iter_mut().enumerate() {
            let got = recv_n(node.as_mut(), 20);
            for other in (0..3).filter(|&o| o != k) {
                let from_other: Vec<CanFrame> = got
                    .iter()
                    .copied()
                    .filter(|f| f.id() / 100 == other as u32)
                    .collect();
                let expected: Vec<CanFrame> =
                    (0..10).map(|i| frame(100 * other as u32 + i)).collect();
                assert_eq!(from_other, expected, "node {k} hearing node {other}");
            }
            assert!(
                got.iter().all(|f| f.id() / 100 != k as u32),
                "node {k} heard itself"
            );
            assert_eq!(node.try_recv().unwrap(), None);
        }
    }

    /// 200 frames of every id in a range arrive in the order sent (ids do not reorder them).
    pub fn conformance_frames_arrive_in_the_order_sent(spec: &str) {
        let (mut a, mut b) = (open(spec), open(spec));
        let count: u16 = 200;
        for i in 0..count {
            let f = CanFrame::new(0x100 + u32::from(i % 0x100), &i.to_le_bytes()).unwrap();
            a.send(&f).unwrap();
        }
        for (i, got) in (0..count).zip(recv_n(b.as_mut(), usize::from(count))) {
            assert_eq!(got.data(), &i.to_le_bytes()[..], "frame {i} out of order");
        }
    }

    /// An extended and a remote frame come out as frames; error frames as classified events:
    /// a controller problem as `Error` (its class and data), a bus-off as `BusOff`, counted as
    /// error frames, not received frames. (vcan has no controller to raise bus errors: a node
    /// writes what a controller would, as the kernel delivers it.)
    pub fn conformance_extended_remote_and_error_frames_cross_the_bus(spec: &str) {
        let (mut a, mut b) = (open(spec), open(spec));
        let ext = CanFrame::new_extended(0x1ABC_DEF0, &[9; 8]).unwrap();
        let rtr = CanFrame::new_remote(0x29, false, 8).unwrap();
        let warning = CanFrame::new_error(CAN_ERR_CRTL, &[0, CAN_ERR_CRTL_RX_WARNING]).unwrap();
        let busoff = CanFrame::new_error(CAN_ERR_BUSOFF, &[0; 8]).unwrap();
        for f in [ext, rtr, warning, busoff] {
            a.send(&f).unwrap();
        }
        assert_eq!(b.recv_timeout(WAIT).unwrap(), Some(BusEvent::Frame(ext)));
        assert_eq!(b.recv_timeout(WAIT).unwrap(), Some(BusEvent::Frame(rtr)));
        match b.recv_timeout(WAIT).unwrap() {
            Some(BusEvent::Error { kind, frame }) => {
                assert_eq!(kind, BusErrorKind::Controller(CAN_ERR_CRTL_RX_WARNING));
                assert!(frame.is_error());
            }
            other => panic!("expected BusEvent::Error, got {other:?}"),
        }
        assert!(matches!(
            b.recv_timeout(WAIT).unwrap(),
            Some(BusEvent::BusOff { .. })
        ));
        let s = b.stats();
        assert_eq!(
            (s.rx_frames, s.error_frames, s.bus_off_events),
            (2, 2, 1),
            "{s:?}"
        );
    }

    pub fn conformance_recv_timeout_returns_none_when_nothing_comes(spec: &str) {
        let mut a = open(spec);
        assert_eq!(a.recv_timeout(Duration::from_millis(20)).unwrap(), None);
        assert_eq!(a.try_recv().unwrap(), None);
    }

    /// CANSimple messages encoded by one node are decoded by another with the node map and
    /// units of config/can.toml (a current through the torque constant, a hip height through
    /// offset and sign); a frame with a wrong length crosses and is rejected, counted.
    pub fn conformance_cansimple_messages_cross_with_the_config_units(spec: &str) {
        let (mut host, mut drives) = (open(spec), open(spec));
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
        // Commands from the host reach the actuator; reports from the drives reach the host.
        // Returns the receiving side's decoder.
        let check = |from: &mut dyn CanBus, to: &mut dyn CanBus, node, msgs: &[Message], role| {
            let mut at = Decoder::new(layout.node_map().unwrap());
            assert_eq!(cross(from, to, &mut at, node, msgs), vec![role; msgs.len()]);
            at
        };
        check(
            &mut *host,
            &mut *drives,
            act.node_id,
            &commands,
            NodeRole::Actuator,
        );
        let mut at_host = check(
            &mut *drives,
            &mut *host,
            body.node_id,
            &reports,
            NodeRole::BodyEncoder,
        );
        if let Message::EncoderEstimates { pos_rev, vel_rev_s } = reports[0] {
            assert!((body_units.m_from_rev(f64::from(pos_rev)) - hip_m).abs() < 1e-6);
            let v = body_units.m_per_s_from_rev_per_s(f64::from(vel_rev_s));
            assert!((v + 0.5).abs() < 1e-6);
        }
        let back_a = act_units.current_a_from_torque_nm(f64::from(torque_nm));
        assert!(
            (back_a - current_a).abs() < 1e-5,
            "current {current_a} A came back as {back_a} A"
        );
        // Encoder estimates with 3 bytes: crosses the bus, rejected by the decoder, counted.
        let short = CanFrame::new(u32::from(body.node_id) << 5 | 0x009, &[1, 2, 3]).unwrap();
        drives.send(&short).unwrap();
        assert!(at_host.decode(&recv_n(host.as_mut(), 1)[0]).is_err());
        assert_eq!(
            (at_host.stats().decoded, at_host.stats().wrong_lengths),
            (2, 1)
        );
    }

    /// Sends each of `msgs` as `node_id` on `from`; each must come out of `to`'s decoder as sent,
    /// from that node. Returns the role the decoder gave each.
    fn cross(
        from: &mut dyn CanBus,
        to: &mut dyn CanBus,
        decoder: &mut Decoder,
        node_id: u8,
        msgs: &[Message],
    ) -> Vec<NodeRole> {
        let mut roles = Vec::new();
        for m in msgs {
            from.send(&m.encode(node_id).unwrap()).unwrap();
            let got = decoder.decode(&recv_n(to, 1)[0]).unwrap();
            assert_eq!((got.node_id, got.message), (node_id, *m));
            roles.push(got.role);
        }
        roles
    }

    pub fn conformance_frames_of_a_node_that_leaves_right_after_sending_still_arrive(spec: &str) {
        let mut rx = open(spec);
        let reader = std::thread::spawn(move || recv_n(rx.as_mut(), 50));
        let mut tx = open(spec);
        let sent: Vec<CanFrame> = (0..50).map(frame).collect();
        for f in &sent {
            tx.send(f).unwrap();
        }
        drop(tx);
        assert_eq!(reader.join().unwrap(), sent);
    }

    /// A node in another process (this test binary re-run as `conformance_child_echo_node`)
    /// hears the frames and its answers come back, in order.
    pub fn conformance_a_second_process_sees_the_frames(spec: &str) {
        let mut bus = open(spec);
        let mut cmd = std::process::Command::new(std::env::current_exe().unwrap());
        cmd.args([
            "--ignored",
            "--exact",
            "conformance_child_echo_node",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(CHILD_ENV, spec);
        let child = ChildProcess::spawn_command("echo node", cmd).unwrap();
        assert_eq!(recv_n(bus.as_mut(), 1)[0].data(), b"ready");
        let sent: Vec<CanFrame> = (0..CHILD_FRAMES).map(|i| frame(2 * i)).collect();
        for f in &sent {
            bus.send(f).unwrap();
        }
        let echoed = recv_n(bus.as_mut(), sent.len());
        let expected: Vec<CanFrame> = sent
            .iter()
            .map(|f| CanFrame::new(f.id() + 1, f.data()).unwrap())
            .collect();
        assert_eq!(echoed, expected);
        let out = child.wait(WAIT);
        assert_eq!(out.code(), Some(0), "{}", out.stderr_tail);
    }
}
