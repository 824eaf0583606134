//! The planar robot's cycle allocates nothing after warm-up: a counting global allocator over
//! thousands of cycles of scripted hops (flight with the leg-angle law, touchdown, stance on the
//! fallback, lift-off, apex).
#![allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)

mod common;

use common::{Rig, Truth, arm, planar_flight, with_command};
use daemon::cycle::CycleInputs;

#[global_allocator]
static ALLOC: alloc_count::CountingAllocator = alloc_count::CountingAllocator::new();

#[test]
fn the_planar_cycle_allocates_nothing_after_warm_up() {
    let mut rig = Rig::planar();
    let a = arm();
    rig.step_with(&planar_flight(-0.05, 0.5), with_command(&a));
    let hop = |rig: &mut Rig, k: usize| {
        let i = k % 300;
        let x = if (100..200).contains(&i) {
            let c = 0.02 * ((i - 100) as f64 * std::f64::consts::PI / 100.0).sin();
            Truth {
                compression_m: c,
                y_m: 0.534 - c,
                ..planar_flight(-0.05 + 0.001 * (i - 100) as f64, 0.6)
            }
        } else {
            let dy = if i >= 200 {
                1.0 - (i - 200) as f64 * 0.02
            } else {
                -0.01 * i as f64
            };
            Truth {
                dy_m_per_s: dy,
                ..planar_flight(-0.05, 0.6)
            }
        };
        rig.step_with(&x, CycleInputs::default())
    };
    for k in 0..600 {
        hop(&mut rig, k);
    }
    let before = ALLOC.thread_allocations();
    let mut nonzero_tau = 0;
    for k in 600..6000 {
        nonzero_tau += usize::from(hop(&mut rig, k).tau_n_m != 0.0);
    }
    assert_eq!(
        ALLOC.thread_allocations() - before,
        0,
        "allocations after warm-up"
    );
    assert!(
        nonzero_tau > 1000,
        "{nonzero_tau} flight cycles with hip torque"
    );
    assert!(
        rig.cycle.counters().plan_fallbacks >= 10,
        "stances ran (on the fallback)"
    );
}
