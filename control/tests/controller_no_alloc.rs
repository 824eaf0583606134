//! The per-stance plan and the per-cycle command allocate nothing (counting global allocator).

#![allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)

use control::HopperConfig;
use control::controller::{Controller, ControllerKind};
use control::flight::touchdown_from_apex;
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to the system allocator, only counting calls.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        // SAFETY: same layout contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: ptr came from System.alloc with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn planning_and_commanding_allocate_nothing() {
    let cfg = HopperConfig::HOPPER_C;
    let controllers: Vec<Controller> = ControllerKind::ALL
        .iter()
        .map(|&k| Controller::new(k, &cfg.model, cfg.limits, &cfg.efl, true).unwrap())
        .collect();
    let td = touchdown_from_apex(&cfg.model, 0.70, 0.0).unwrap();
    let before = ALLOCATIONS.load(Ordering::SeqCst);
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
    let after = ALLOCATIONS.load(Ordering::SeqCst);
    assert!(total > 0.0);
    assert_eq!(after - before, 0, "allocations in plan/command");
}
