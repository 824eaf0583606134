//! `Plant::advance` allocates nothing (it runs inside the simulator's real-time loop): a counting
//! global allocator sees zero allocations on this thread over many hops.

#![allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report

use control::ModelParams;
use plant_sim::{Phase, Plant, Terrain};

#[global_allocator]
static ALLOC: alloc_count::CountingAllocator = alloc_count::CountingAllocator::new();

#[test]
fn advance_does_not_allocate() {
    let mut plant = Plant::new(ModelParams::HOPPER_C, Terrain::new(2, 0.01).unwrap(), 0.7).unwrap();
    let before = ALLOC.thread_allocations();
    let mut events = 0;
    for _ in 0..2000 {
        let u = if plant.state().phase == Phase::Stance {
            8.0
        } else {
            0.0
        };
        events += plant.advance(u, 1e-3).len();
        std::hint::black_box(plant.energy());
    }
    let after = ALLOC.thread_allocations();
    assert!(
        events >= 6,
        "the run must include touchdowns, lift-offs and apexes"
    );
    assert_eq!(after - before, 0, "allocations in advance");
}
