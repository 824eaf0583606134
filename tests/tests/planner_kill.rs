//! The planner is killed (SIGKILL) in the middle of a lock-step run: hopperd keeps running
//! (cycles advance, the stances without a plan are counted as fallbacks, it keeps hopping), and
//! a restarted planner reconnects (iceoryx2 dead-node cleanup) and plans again (plans_applied
//! grows).
//!
//! (hopperd restarting under a running planner is tested with a fake hopperd in
//! planner/tests/planner_bin.rs: the real hopper-sim's drive trips when its commander goes.)
#![allow(clippy::unwrap_used)]

mod common;

use control::controller::ControllerKind;
use launcher::{Stack, StackSpec};
use std::time::{Duration, Instant};

/// hopper/stats counters (cycles, plans_applied, plan_fallbacks) once the stack has made `hops`.
fn counters_after(stack: &mut Stack, hops: usize) -> (u64, u64, u64) {
    stack
        .wait_for_hops(
            hops,
            Duration::from_secs(120),
            Duration::from_secs(5),
            &mut |p| eprintln!("planner_kill: {} / {} hops", p.hops.len(), p.want),
        )
        .unwrap();
    // hopper/stats comes once a second: wait for one from after this point.
    let cycles_now = stack.collector().last_state().unwrap().cycle;
    let end = Instant::now() + Duration::from_secs(10);
    loop {
        stack.poll().unwrap();
        if let Some(s) = stack.stats()
            && s.cycles >= cycles_now
        {
            return (s.cycles, s.plans_applied, s.plan_fallbacks);
        }
        assert!(Instant::now() < end, "no hopper/stats sample within 10 s");
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// The index of the first hop at or after `from` that ran on a plan (the restarted planner's
/// first), waiting for it at most 60 s.
fn first_planned_hop_from(stack: &mut Stack, from: usize) -> usize {
    let end = Instant::now() + Duration::from_secs(60);
    loop {
        stack.poll().unwrap();
        if let Some(i) = stack.hops()[from.min(stack.hops().len())..]
            .iter()
            .position(|h| h.planned && !h.record.fallback)
        {
            return from + i;
        }
        assert!(
            Instant::now() < end,
            "the restarted planner planned no hop within 60 s"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[test]
fn hopperd_outlives_a_killed_planner_and_a_restarted_one_plans_again() {
    common::namespace("planner-kill");
    let bins = common::binaries();
    let mut spec = common::study_spec(
        StackSpec::new(&common::bus("planner-kill")),
        ControllerKind::FfEfl,
    );
    // Without a planner, hopperd's lock-step touchdown cycle waits 0.8 × the drive watchdog for a
    // plan: with the default 50 ms that leaves 10 ms before hopper-sim's drive trips, which a
    // stall of this shared VM can eat. A 0.5 s watchdog leaves 100 ms.
    spec.config = Some(common::tolerant_config("planner-kill", 5, 0.5));
    let t = Instant::now();
    let mut stack = Stack::start(&spec, &bins).unwrap();

    let (c1, applied1, fallbacks1) = counters_after(&mut stack, 4);
    assert!(applied1 >= 4, "planned from the start: {applied1}");
    assert_eq!(fallbacks1, 0);

    let killed = stack.kill_planner().unwrap();
    assert!(killed.killed);
    // Lock-step runs fast: count from the hops made when the planner was gone.
    let at_kill = stack.hops().len();
    let (c2, applied2, fallbacks2) = counters_after(&mut stack, at_kill + 4);
    assert!(
        c2 > c1,
        "hopperd's cycles advance without the planner: {c1} → {c2}"
    );
    assert!(
        fallbacks2 >= 3,
        "the stances without a planner run on the fallback: {fallbacks2}"
    );
    let unplanned = stack.hops()[at_kill + 1..]
        .iter()
        .filter(|h| !h.planned && h.record.fallback)
        .count();
    assert!(
        unplanned >= 3,
        "{unplanned} hops without a plan after the kill"
    );

    stack.restart_planner().unwrap();
    // The new planner's ports are open, but iceoryx2 connects them to hopperd's on the next
    // connection update of each side; under load (lock-step makes a hop in ≈ 40 ms) the first
    // touchdown or two after the restart can still run on the fallback. Count from the first
    // hop the restarted planner planned.
    let restarted_at = stack.hops().len();
    let at_restart = first_planned_hop_from(&mut stack, restarted_at);
    let (c3, applied3, _) = counters_after(&mut stack, at_restart + 4);
    assert!(c3 > c2);
    assert!(
        applied3 >= applied2 + 3,
        "the restarted planner plans again: plans applied {applied2} → {applied3}"
    );
    for h in stack.hops() {
        eprintln!(
            "stance {:2}: planned {:5} fallback {:5} apex {:.4} target {:.4}",
            h.stance_id,
            h.planned,
            h.record.fallback,
            h.record.achieved_apex_m,
            h.record.desired_apex_m
        );
    }
    // From the first planned hop after the restart, every one is planned.
    assert!(
        stack.hops()[at_restart..]
            .iter()
            .all(|h| h.planned && !h.record.fallback),
        "hops after the restart (from {at_restart}) must run on plans"
    );

    let report = stack.stop();
    let hopperd = report.hopperd_stats().unwrap();
    assert_eq!(hopperd["faults"], 0, "{hopperd}");
    let planner = report.planner_stats().unwrap();
    assert!(planner["plans"].as_u64().unwrap() >= 3, "{planner}");
    eprintln!(
        "planner_kill: cycles {c1} → {c2} → {c3}, plans applied {applied1} → {applied2} → {applied3}, \
         fallbacks {fallbacks1} → {fallbacks2}; {:.1?}",
        t.elapsed()
    );
}
