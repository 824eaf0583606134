//! What the real-time path allocates on the shm bus, after warm-up, counted by a global allocator
//! (one test in this binary, so no other test thread allocates meanwhile).
//!
//! Receiving (`try_recv`, `recv_timeout`) allocates nothing. Sending allocates exactly one small
//! block per frame, inside iceoryx2 0.10: every `Publisher::loan_uninit` creates the sample's
//! shared state with `Arc::new` (iceoryx2 `ChunkMutSharedState::new`), freed again when the
//! sample is sent. Our own code adds nothing, and nothing stays allocated (no growth).

#![allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)

use can_driver::{BusEvent, CanBus, CanFrame, open_bus};
use std::time::Duration;

#[global_allocator]
static ALLOC: alloc_count::CountingAllocator = alloc_count::CountingAllocator::new();

fn allocations_during(f: impl FnOnce()) -> (u64, i64) {
    let ((), counts) = ALLOC.during(f);
    (counts.allocations, counts.live_bytes)
}

const CYCLES: usize = 1000;
/// One control cycle: a torque command to the drives, three encoder estimates back.
const FRAMES_PER_CYCLE: usize = 4;

#[test]
fn the_rt_path_allocates_only_iceoryx2s_per_loan_block_and_never_grows() {
    let name = format!("shm:alloc{}", std::process::id());
    let mut host = open_bus(&name).unwrap();
    let mut drives = open_bus(&name).unwrap();
    let cmd = CanFrame::new(0x2E, &[0; 4]).unwrap();
    let est: Vec<CanFrame> = (1..=3)
        .map(|n| CanFrame::new(n << 5 | 9, &[0; 8]).unwrap())
        .collect();
    let send_all = |host: &mut dyn CanBus, drives: &mut dyn CanBus| {
        host.send(&cmd).unwrap();
        for f in &est {
            drives.send(f).unwrap();
        }
    };
    for _ in 0..100 {
        send_all(host.as_mut(), drives.as_mut());
        while host.try_recv().unwrap().is_some() {}
        while drives.try_recv().unwrap().is_some() {}
    }

    let (send_allocs, send_growth) = allocations_during(|| {
        for _ in 0..CYCLES {
            send_all(host.as_mut(), drives.as_mut());
        }
    });
    // Safe overflow keeps the newest QUEUE_FRAMES of them in each queue for the receive count.
    let mut received = 0;
    let (recv_allocs, recv_growth) = allocations_during(|| {
        while let Some(BusEvent::Frame(_)) = drives.try_recv().unwrap() {
            received += 1;
        }
        while let Some(BusEvent::Frame(_)) = host.recv_timeout(Duration::ZERO).unwrap() {
            received += 1;
        }
        let _ = host.recv_timeout(Duration::from_millis(1)).unwrap();
    });
    assert!(received > 0, "the receive side had frames to read");
    assert_eq!(recv_allocs, 0, "receiving allocated");
    assert_eq!(recv_growth, 0);
    assert_eq!(
        send_allocs,
        (CYCLES * FRAMES_PER_CYCLE) as u64,
        "one block per sent frame (iceoryx2's loan), none of ours"
    );
    assert_eq!(send_growth, 0, "sending left memory allocated");
}
