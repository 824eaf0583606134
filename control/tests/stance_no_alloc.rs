//! `StanceModel::solve` must not touch the heap: it runs in the planner's hot path.

#![allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use control::ModelParams;
use control::flight::touchdown_from_apex;
use control::stance::StanceModel;

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to the system allocator unchanged; only counts calls.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn solve_allocates_nothing() {
    let p = ModelParams::HOPPER_C;
    let model = StanceModel::new(&p).unwrap();
    let touchdowns: Vec<_> = (0..6)
        .map(|i| touchdown_from_apex(&p, 0.55 + 0.05 * f64::from(i), 0.0).unwrap())
        .collect();
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    let mut solves = 0;
    let mut sum = 0.0;
    for td in &touchdowns {
        for iu in 0..=40 {
            let u = 0.5 * f64::from(iu);
            // Results and errors alike must come without the heap.
            if let Ok(sol) = model.solve(td, u) {
                sum += sol.liftoff_velocity_m_s() + sol.energy().aed_j + sol.state_at(0.05).l_m;
            }
            let _ = model.solve(td, f64::NAN);
            solves += 2;
        }
    }
    let after = ALLOCATIONS.load(Ordering::SeqCst);
    assert!(sum.is_finite());
    assert_eq!(
        after - before,
        0,
        "{} allocations in {solves} solves",
        after - before
    );
}
