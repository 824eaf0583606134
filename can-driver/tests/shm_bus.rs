//! The shm bus: the `CanBus` conformance suite (tests/conformance: what every transport does) on
//! `shm:`, and what only shm does: loss counted for a stalled reader, a listener's long queue,
//! the queue's range, killed nodes' slots reclaimed.

#![allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)

#[macro_use]
mod conformance;

use can_driver::{BusEvent, CanBus, CanFrame, open_bus};
use conformance::{Transport, recv_n};
use proc_rt::child::ChildProcess;
use proc_rt::testing::unique_name;
use std::time::Duration;

/// A bus name no other test (or test run) uses.
fn unique_bus(tag: &str) -> String {
    format!("shm:{}", unique_name(&format!("t-{tag}")))
}

/// A shm bus of each case's own: the cases run in parallel.
struct Shm;

impl Transport for Shm {
    type Guard = ();
    fn bus(_test: &str) -> Option<((), String)> {
        Some(((), unique_bus("conformance")))
    }
}

conformance_tests!(Shm);

fn frame(i: u32) -> CanFrame {
    CanFrame::new(i & 0x7FF, &i.to_le_bytes()).unwrap()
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
        let mut cmd = std::process::Command::new(std::env::current_exe().unwrap());
        cmd.args([
            "--ignored",
            "--exact",
            "child_hold_node",
            "--test-threads=1",
        ])
        .env(HOLD_ENV, &name);
        let child = ChildProcess::spawn_command("hold node", cmd).unwrap();
        assert_eq!(recv_n(watcher.as_mut(), 1)[0].data(), b"up");
        child.kill();
    }
    let mut a = open_bus(&name).unwrap();
    a.send(&frame(1)).unwrap();
    assert_eq!(recv_n(watcher.as_mut(), 1), vec![frame(1)]);
}
