//! `Plant::advance` allocates nothing (it runs inside the simulator's real-time loop): a counting
//! global allocator sees zero allocations on this thread over many hops.

#![allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use control::ModelParams;
use plant_sim::{Phase, Plant, Terrain};

struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

// SAFETY: forwards to the system allocator; the counter is a const-initialised thread-local.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn advance_does_not_allocate() {
    let mut plant = Plant::new(ModelParams::HOPPER_C, Terrain::new(2, 0.01).unwrap(), 0.7).unwrap();
    let before = ALLOCATIONS.with(Cell::get);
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
    let after = ALLOCATIONS.with(Cell::get);
    assert!(
        events >= 6,
        "the run must include touchdowns, lift-offs and apexes"
    );
    assert_eq!(after - before, 0, "allocations in advance");
}
