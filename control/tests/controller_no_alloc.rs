//! The per-stance plan and the per-cycle command allocate nothing (counting global allocator).

#![allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)

use control::HopperConfig;
use control::controller::{Controller, ControllerKind};
use control::flight::touchdown_from_apex;

#[global_allocator]
static ALLOC: alloc_count::CountingAllocator = alloc_count::CountingAllocator::new();

#[test]
fn planning_and_commanding_allocate_nothing() {
    let cfg = HopperConfig::HOPPER_C;
    let controllers: Vec<Controller> = ControllerKind::ALL
        .iter()
        .map(|&k| Controller::new(k, &cfg.model, cfg.limits, &cfg.efl, true).unwrap())
        .collect();
    let td = touchdown_from_apex(&cfg.model, 0.70, 0.0).unwrap();
    let before = ALLOC.thread_allocations();
    let mut total = 0.0;
    for c in &controllers {
        for target in [0.60, 0.72, 2.0] {
            let plan = c.on_touchdown(&td, 0.0, target).unwrap();
            for i in 0..200 {
                let t = 0.001 * i as f64;
                total += c.command(&plan, t, &plan.reference_state_at(t)).u_a;
            }
        }
    }
    let after = ALLOC.thread_allocations();
    assert!(total > 0.0);
    assert_eq!(after - before, 0, "allocations in plan/command");
}

#[test]
fn planning_on_the_current_loop_allocates_nothing() {
    use control::ff::{FfPlanner, SearchMethod};
    let cfg = HopperConfig::HOPPER_C;
    // The table-guided search and the scan it falls back to, at the drive's bandwidth.
    let planners: Vec<FfPlanner> = [SearchMethod::Table, SearchMethod::Illinois]
        .iter()
        .map(|&m| {
            FfPlanner::new(&cfg.model, cfg.limits, m)
                .unwrap()
                .with_current_loop(1000.0)
                .unwrap()
        })
        .collect();
    let td = touchdown_from_apex(&cfg.model, 0.70, 0.0).unwrap();
    let before = ALLOC.thread_allocations();
    let mut total = 0.0;
    for planner in &planners {
        // A reachable target, an unreachable one (golden section) and a receding re-solve from
        // 30 ms into the stance.
        for target in [0.72, 2.0] {
            let plan = planner.plan(&td, 0.0, target).unwrap();
            let mid = plan.reference_state_at(0.03);
            total += plan.u_ff_a + planner.plan(&mid, 0.0, target).unwrap().u_ff_a;
        }
    }
    let after = ALLOC.thread_allocations();
    assert!(total > 0.0);
    assert_eq!(
        after - before,
        0,
        "allocations in plans on the current loop"
    );
}
