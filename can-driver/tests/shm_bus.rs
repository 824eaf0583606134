//! The shm bus's semantics: every other node sees every frame in order, no echo, loss counted,
//! a second process on the same bus.

#![allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)

use can_driver::{BusEvent, CanBus, CanFrame, open_bus};
use std::process::Command;
use std::time::Duration;

const WAIT: Duration = Duration::from_secs(5);

/// A bus name no other test (or test run) uses.
fn unique_bus(tag: &str) -> String {
    use std::sync::atomic::{AtomicU32, Ordering};
    static N: AtomicU32 = AtomicU32::new(0);
    format!(
        "shm:t{}-{}-{}",
        std::process::id(),
        tag,
        N.fetch_add(1, Ordering::Relaxed)
    )
}

fn frame(i: u32) -> CanFrame {
    CanFrame::new(i & 0x7FF, &i.to_le_bytes()).unwrap()
}

/// Receives `n` frames (failing on timeout) and returns them.
fn recv_n(bus: &mut dyn CanBus, n: usize) -> Vec<CanFrame> {
    let mut out = Vec::new();
    while out.len() < n {
        match bus.recv_timeout(WAIT).unwrap() {
            Some(BusEvent::Frame(f)) => out.push(f),
            Some(other) => panic!("unexpected event {other:?}"),
            None => panic!("timed out after {} of {n} frames", out.len()),
        }
    }
    out
}

#[test]
fn two_nodes_see_each_others_frames_in_order_without_echo() {
    let name = unique_bus("two");
    let mut a = open_bus(&name).unwrap();
    let mut b = open_bus(&name).unwrap();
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
    assert_eq!(b.try_recv().unwrap(), None);
    assert_eq!((a.stats().tx_frames, a.stats().rx_frames), (100, 1));
    assert_eq!((b.stats().tx_frames, b.stats().rx_frames), (1, 100));
    assert_eq!(b.stats().lost_frames, 0);
}

#[test]
fn three_nodes_each_hear_both_others() {
    let name = unique_bus("three");
    let mut nodes: Vec<Box<dyn CanBus>> = (0..3).map(|_| open_bus(&name).unwrap()).collect();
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
            let expected: Vec<CanFrame> = (0..10).map(|i| frame(100 * other as u32 + i)).collect();
            assert_eq!(from_other, expected, "node {k} hearing node {other}");
        }
        assert!(
            got.iter().all(|f| f.id() / 100 != k as u32),
            "node {k} heard itself"
        );
        assert_eq!(node.try_recv().unwrap(), None);
    }
}

#[test]
fn a_stalled_reader_counts_every_frame_it_lost() {
    let name = unique_bus("stall");
    let mut tx = open_bus(&name).unwrap();
    let mut rx = open_bus(&name).unwrap();
    let queue = can_driver::shm::QUEUE_FRAMES;
    let n = 3 * queue + 17;
    for i in 0..n as u32 {
        tx.send(&frame(i)).unwrap();
    }
    let mut got = Vec::new();
    while let Some(ev) = rx.try_recv().unwrap() {
        if let BusEvent::Frame(f) = ev {
            got.push(f);
        }
    }
    // The first frame is not known to be preceded by anything, so losses before it are
    // invisible; send one more after the stall so the gap is closed and counted.
    tx.send(&frame(n as u32)).unwrap();
    got.extend(recv_n(rx.as_mut(), 1));
    let stats = rx.stats();
    assert!(got.len() < n, "the reader stalled, so frames were lost");
    assert!(got.len() <= queue + 1);
    // Received frames are the newest ones, still in order.
    let ids: Vec<u32> = got
        .iter()
        .map(|f| u32::from_le_bytes(f.data().try_into().unwrap()))
        .collect();
    assert!(ids.windows(2).all(|w| w[0] < w[1]), "order kept: {ids:?}");
    assert_eq!(*ids.last().unwrap(), n as u32);
    // Every frame after the first one received is either received or counted as lost.
    let first = u64::from(ids[0]);
    assert_eq!(stats.rx_frames + stats.lost_frames, n as u64 + 1 - first);
}

/// A listener opened for recording keeps [`MAX_QUEUE_FRAMES`] through a stall in which a default
/// node, beside it on the same bus, keeps only [`QUEUE_FRAMES`].
#[test]
fn a_listener_keeps_its_long_queue_through_a_stall() {
    use can_driver::shm::{MAX_QUEUE_FRAMES, QUEUE_FRAMES};
    let name = unique_bus("listener");
    let spec: can_driver::BusSpec = name.parse().unwrap();
    let mut tx = open_bus(&name).unwrap();
    let mut plain = open_bus(&name).unwrap();
    let mut listener = spec.open_listener().unwrap();
    let n = MAX_QUEUE_FRAMES as u32;
    for i in 0..n {
        tx.send(&frame(i)).unwrap();
    }
    let drain = |bus: &mut dyn CanBus| {
        let mut ids = Vec::new();
        while let Some(ev) = bus.try_recv().unwrap() {
            if let BusEvent::Frame(f) = ev {
                ids.push(u32::from_le_bytes(f.data().try_into().unwrap()));
            }
        }
        ids
    };
    let heard = drain(listener.as_mut());
    assert_eq!(heard, (0..n).collect::<Vec<_>>(), "every frame, in order");
    assert_eq!(listener.stats().lost_frames, 0);
    let plain_heard = drain(plain.as_mut());
    assert!(
        plain_heard.len() <= QUEUE_FRAMES + 1,
        "{}",
        plain_heard.len()
    );
}

#[test]
fn a_queue_outside_its_range_is_refused() {
    use can_driver::shm::{MAX_QUEUE_FRAMES, ShmBus};
    for frames in [0, MAX_QUEUE_FRAMES + 1] {
        let name = unique_bus("queue-range");
        let name = name.trim_start_matches("shm:");
        let err = ShmBus::open_with_queue(name, frames)
            .err()
            .unwrap()
            .to_string();
        assert!(
            err.contains(&format!("{frames} frames is not in 1..={MAX_QUEUE_FRAMES}")),
            "{err}"
        );
    }
}

#[test]
fn frames_with_flags_survive_the_bus() {
    let name = unique_bus("flags");
    let mut a = open_bus(&name).unwrap();
    let mut b = open_bus(&name).unwrap();
    let ext = CanFrame::new_extended(0x1ABC_DEF0, &[9; 8]).unwrap();
    let rtr = CanFrame::new_remote(0x29, false, 8).unwrap();
    let busoff = CanFrame::new_error(0x40, &[0; 8]).unwrap();
    for f in [ext, rtr, busoff] {
        a.send(&f).unwrap();
    }
    assert_eq!(b.recv_timeout(WAIT).unwrap(), Some(BusEvent::Frame(ext)));
    assert_eq!(b.recv_timeout(WAIT).unwrap(), Some(BusEvent::Frame(rtr)));
    assert_eq!(
        b.recv_timeout(WAIT).unwrap(),
        Some(BusEvent::BusOff { frame: busoff })
    );
    assert_eq!(b.stats().bus_off_events, 1);
}

#[test]
fn recv_timeout_returns_none_when_nothing_comes() {
    let name = unique_bus("quiet");
    let mut a = open_bus(&name).unwrap();
    assert_eq!(a.recv_timeout(Duration::from_millis(20)).unwrap(), None);
    assert_eq!(a.try_recv().unwrap(), None);
}

const CHILD_ENV: &str = "HOPPER_SHM_CHILD_BUS";
const CHILD_FRAMES: u32 = 50;

/// Run only as the child of `a_second_process_sees_the_frames`: echoes what it hears, +1 on the id.
#[test]
#[ignore = "child-process helper; run by a_second_process_sees_the_frames"]
fn child_echo_node() {
    let name = std::env::var(CHILD_ENV).expect("run by the parent test");
    let mut bus = open_bus(&name).unwrap();
    bus.send(&CanFrame::new(0x7FF, b"ready").unwrap()).unwrap();
    for f in recv_n(bus.as_mut(), CHILD_FRAMES as usize) {
        bus.send(&CanFrame::new(f.id() + 1, f.data()).unwrap())
            .unwrap();
    }
}

#[test]
fn a_second_process_sees_the_frames() {
    let name = unique_bus("proc");
    let mut bus = open_bus(&name).unwrap();
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args([
            "--ignored",
            "--exact",
            "child_echo_node",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(CHILD_ENV, &name)
        .spawn()
        .unwrap();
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
    assert!(child.wait().unwrap().success());
}

#[test]
fn frames_of_a_node_that_leaves_right_after_sending_still_arrive() {
    let name = unique_bus("leave");
    let mut rx = open_bus(&name).unwrap();
    let reader = std::thread::spawn(move || recv_n(rx.as_mut(), 50));
    let mut tx = open_bus(&name).unwrap();
    let sent: Vec<CanFrame> = (0..50).map(frame).collect();
    for f in &sent {
        tx.send(f).unwrap();
    }
    drop(tx);
    assert_eq!(reader.join().unwrap(), sent);
}

const HOLD_ENV: &str = "HOPPER_SHM_HOLD_BUS";

/// Run only as a child of `killed_nodes_do_not_use_up_the_bus`: joins the bus, sends, waits to die.
#[test]
#[ignore = "child-process helper; run by killed_nodes_do_not_use_up_the_bus"]
fn child_hold_node() {
    let name = std::env::var(HOLD_ENV).expect("run by the parent test");
    let mut bus = open_bus(&name).unwrap();
    bus.send(&CanFrame::new(0x7FF, b"up").unwrap()).unwrap();
    std::thread::sleep(Duration::from_secs(60));
}

#[test]
fn killed_nodes_do_not_use_up_the_bus() {
    let name = unique_bus("killed");
    let mut watcher = open_bus(&name).unwrap();
    // More dead nodes than the bus has node slots: each open must clean up the dead before it.
    for _ in 0..can_driver::shm::MAX_NODES + 2 {
        let mut child = Command::new(std::env::current_exe().unwrap())
            .args([
                "--ignored",
                "--exact",
                "child_hold_node",
                "--test-threads=1",
            ])
            .env(HOLD_ENV, &name)
            .stdout(std::process::Stdio::null())
            .spawn()
            .unwrap();
        assert_eq!(recv_n(watcher.as_mut(), 1)[0].data(), b"up");
        child.kill().unwrap();
        child.wait().unwrap();
    }
    let mut a = open_bus(&name).unwrap();
    a.send(&frame(1)).unwrap();
    assert_eq!(recv_n(watcher.as_mut(), 1), vec![frame(1)]);
}
