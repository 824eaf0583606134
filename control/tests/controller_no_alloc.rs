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
