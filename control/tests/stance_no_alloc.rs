//! `StanceModel::solve` must not touch the heap: it runs in the planner's hot path.

#![allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report

use control::ModelParams;
use control::flight::touchdown_from_apex;
use control::stance::StanceModel;

#[global_allocator]
static ALLOC: alloc_count::CountingAllocator = alloc_count::CountingAllocator::new();

#[test]
fn solve_allocates_nothing() {
    let p = ModelParams::HOPPER_C;
    let model = StanceModel::new(&p).unwrap();
    let touchdowns: Vec<_> = (0..6)
        .map(|i| touchdown_from_apex(&p, 0.55 + 0.05 * f64::from(i), 0.0).unwrap())
        .collect();
    // This thread's own count: the test harness's other threads allocate as they please.
    let before = ALLOC.thread_allocations();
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
    let after = ALLOC.thread_allocations();
    assert!(sum.is_finite());
    assert_eq!(
        after - before,
        0,
        "{} allocations in {solves} solves",
        after - before
    );
}
