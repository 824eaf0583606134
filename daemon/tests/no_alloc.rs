//! The per-cycle step allocates nothing after warm-up: a counting global allocator over thousands
//! of cycles of hopping (flight, touchdown, plan, stance, lift-off, apex), commands and a fault.
#![allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)

mod common;

use common::{Rig, Truth, in_flight, with_command};
use daemon::cycle::CycleInputs;
use ipc_types::*;

#[global_allocator]
static ALLOC: alloc_count::CountingAllocator = alloc_count::CountingAllocator::new();

/// The leg's compression over one scripted hop of `n` cycles: flight, stance (a half sine), flight.
fn truth_at(k: usize, plan: &Plan) -> Truth {
    const HOP: usize = 400;
    let i = k % HOP;
    if (100..300).contains(&i) {
        let s = plan.samples[(i - 100).min(plan.n_samples as usize - 1)];
        let c = 0.03 * ((i - 100) as f64 * std::f64::consts::PI / 200.0).sin();
        return Truth {
            la_m: s.la_m,
            dla_m_per_s: s.dla_m_per_s,
            compression_m: c,
            dcompression_m_per_s: 0.0,
            y_m: 0.534 - c,
            dy_m_per_s: 0.0,
            ..Truth::default()
        };
    }
    // Rising after lift-off, falling before touchdown: an apex in between.
    let dy = if i >= 300 {
        1.0 - (i - 300) as f64 * 0.02
    } else {
        -(i as f64) * 0.01
    };
    in_flight(dy)
}

#[test]
fn thousands_of_cycles_allocate_nothing_after_warm_up() {
    // With the state observer, its bound out of reach: the scripted hops jump as no robot does.
    let mut rig = Rig::new(|c| {
        c.observer.enabled = true;
        c.observer.innovation_max_m = 1e3;
    });
    // Touchdown is detected at i = 105 of each hop (0.03·sin(5π/200) > 2 mm); the plan comes next
    // cycle. One plan per stance, prepared up front (the planner's work, not the loop's).
    let plans: Vec<Box<Plan>> = (1..=40).map(|id| rig.plan(id).1).collect();
    let arm = CommandRequest::new(1, CommandKind::Arm, 0.0);
    let apex = CommandRequest::new(2, CommandKind::SetApex, 0.7);
    let stop = CommandRequest::new(3, CommandKind::Stop, 0.0);
    let reset = CommandRequest::new(4, CommandKind::Reset, 0.0);
    rig.step_with(&in_flight(0.0), with_command(&arm));
    let mut events = [0u32; 6];
    let run = |rig: &mut Rig, from: usize, to: usize, events: &mut [u32; 6]| {
        for k in from..to {
            let id = rig.cycle.counters().cycles;
            let stance_id = (k / 400 + 1) as u64;
            let plan = (k % 400 == 106).then(|| &*plans[(stance_id as usize - 1) % plans.len()]);
            // The first stop begins a landing (the brake's current), the second stops at once.
            let command = match k {
                9000 | 9500 => Some(&stop),
                _ if k % 1000 == 500 => Some(&apex),
                9501 => Some(&reset),
                9502 => Some(&arm),
                _ => None,
            };
            let x = truth_at(k, &plans[0]);
            let out = rig.step_with(
                &x,
                CycleInputs {
                    t_s: id as f64,
                    command,
                    plan,
                    ..Default::default()
                },
            );
            if let Some(e) = out.event {
                events[e.kind as usize] += 1;
            }
        }
    };
    run(&mut rig, 0, 800, &mut events); // warm-up: two hops
    let before = ALLOC.thread_allocations();
    run(&mut rig, 800, 10_000, &mut events);
    let after = ALLOC.thread_allocations();
    assert_eq!(
        after - before,
        0,
        "allocations in 9200 cycles after warm-up"
    );
    // It really hopped: every kind of event occurred, and plans were applied.
    let [_, td, lo, ap, fault, landing] = events;
    assert!(
        td >= 20 && lo >= 20 && ap >= 20,
        "touchdowns {td}, lift-offs {lo}, apexes {ap}"
    );
    assert_eq!((landing, fault), (1, 1), "the landing, then the stop");
    assert!(
        rig.cycle.counters().plans_applied >= 20,
        "{:?}",
        rig.cycle.counters()
    );
}
