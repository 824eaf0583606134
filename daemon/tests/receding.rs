//! The receding FF in hopperd's cycle: which samples ask for a re-solve, which re-solved plans
//! are followed and from when, and which are discarded or kept out (issue 13).
#![allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)

mod common;

use common::{Rig, in_flight, in_stance, with_command, with_plan};
use control::controller::ControllerKind;
use control::receding::FfHorizon;
use daemon::cycle::CycleOutput;
use ipc_types::*;

/// Armed, in flight, touched down (stance 1) and on `plan` from the next cycle; returns the
/// touchdown cycle.
fn on_first_plan(rig: &mut Rig, plan: &Plan) -> u64 {
    let arm = CommandRequest::new(11, CommandKind::Arm, 0.0);
    rig.step_with(&in_flight(-1.0), with_command(&arm));
    rig.step(&in_flight(-1.0));
    rig.step(&in_flight(-1.0));
    let td = rig.step(&in_stance(0.003));
    assert_eq!(td.event.unwrap().kind, EventKind::Touchdown.code());
    let out = rig.step_with(&in_stance(0.004), with_plan(plan));
    assert_eq!(out.state.plan_from_cycle, td.state.cycle);
    td.state.cycle
}

fn replan_due(out: &CycleOutput) -> bool {
    out.state.flags & state_flags::REPLAN_DUE != 0
}

/// One cycle in stance, with `plan` received in it.
fn stance_step(rig: &mut Rig, plan: Option<&Plan>) -> CycleOutput {
    match plan {
        Some(p) => rig.step_with(&in_stance(0.004), with_plan(p)),
        None => rig.step(&in_stance(0.004)),
    }
}

/// The FF alone, receding by `auto` (hopperd.toml's default horizon).
fn ff_rig() -> Rig {
    Rig::new(|c| c.controller.kind = ControllerKind::Ff)
}

/// `plan` re-solved from `cycle` at the FF current `u_ff_a`.
fn resolved(plan: &Plan, cycle: u64, u_ff_a: f64) -> Box<Plan> {
    let mut p = Box::new(*plan);
    p.from_cycle = cycle;
    p.u_ff_a = u_ff_a;
    p
}

#[test]
fn the_samples_ask_for_re_solves_on_the_schedule_of_the_in_process_study() {
    let mut rig = ff_rig();
    let (_, plan) = rig.plan(1);
    let td = on_first_plan(&mut rig, &plan);
    let schedule = rig.cfg.controller.receding_cycles(rig.cfg.rt.period_s);
    let schedule = schedule.unwrap();
    let span = u64::from(plan.n_samples - 1);
    let mut asked = Vec::new();
    // Without answers the touchdown plan stays in force: due while it leaves > 20 cycles.
    for _ in 0..span {
        let out = stance_step(&mut rig, None);
        if replan_due(&out) {
            asked.push(out.state.cycle - td);
        }
        assert_eq!(out.state.plan_from_cycle, td);
    }
    let want: Vec<u64> = (1..span).filter(|&k| schedule.due(k, k, span)).collect();
    assert_eq!(asked, want);
    assert_eq!(asked.first(), Some(&20), "the first at 20 ms");
    assert_eq!(asked.get(1), Some(&25), "then every 5 ms");
    assert!(span - asked.last().unwrap() > 20, "none in the last 20 ms");
}

#[test]
fn a_newer_re_solve_is_followed_from_its_cycle_and_a_stale_or_failed_one_is_counted() {
    let mut rig = ff_rig();
    let (_, plan) = rig.plan(1);
    let td = on_first_plan(&mut rig, &plan);
    while !replan_due(&stance_step(&mut rig, None)) {}
    let asked = td + 20;
    // The answer comes a cycle late (real time): followed, its reference from `asked` on.
    let newer = resolved(&plan, asked, plan.u_ff_a + 1.0);
    let out = stance_step(&mut rig, Some(&newer));
    assert_eq!((out.u_a, out.state.plan_from_cycle), (newer.u_ff_a, asked));
    // Solved from an older cycle than the plan in force (reordered): discarded.
    let stale = resolved(&plan, asked - 5, plan.u_ff_a + 2.0);
    let out = stance_step(&mut rig, Some(&stale));
    assert_eq!((out.u_a, out.state.plan_from_cycle), (newer.u_ff_a, asked));
    // From a cycle that has not happened: discarded too.
    let future = resolved(&plan, out.state.cycle + 3, plan.u_ff_a + 3.0);
    assert_eq!(stance_step(&mut rig, Some(&future)).u_a, newer.u_ff_a);
    // The planner could not re-solve: the plan in force stays.
    let mut failed = resolved(&plan, asked + 1, 0.0);
    failed.validity = PlanValidity::Invalid.code();
    let out = stance_step(&mut rig, Some(&failed));
    assert_eq!((out.u_a, out.state.plan_from_cycle), (newer.u_ff_a, asked));
    let c = rig.cycle.counters();
    assert_eq!(
        (c.replans_applied, c.replans_stale, c.replans_failed),
        (1, 2, 1)
    );
    assert_eq!(c.plans_applied, 1, "the touchdown plan");
    assert_eq!(c.faults, 0);
}

#[test]
fn the_reference_time_of_a_re_solve_counts_from_its_cycle() {
    let mut rig = Rig::new(|c| {
        c.controller.ff_horizon = Some(FfHorizon::Receding);
        c.controller.efl_order = Some(4); // whose law does not read the drives' current
    });
    let (ctl, plan) = rig.plan(1);
    let td = on_first_plan(&mut rig, &plan);
    while !replan_due(&stance_step(&mut rig, None)) {}
    let asked = td + 20;
    // The touchdown plan's table, re-based: its sample k now belongs to cycle asked + k.
    let mut newer = resolved(&plan, asked, plan.u_ff_a);
    for (k, s) in newer.samples.iter_mut().enumerate() {
        *s = plan.samples[(k + 7).min(plan.samples.len() - 1)];
    }
    let out = rig.step_with(&in_stance(0.004), with_plan(&newer));
    let est = control::stance::StanceState::from(&out.state);
    let i_a = f64::NAN;
    let want = control::plan_table::command_on_table_with(
        &ctl,
        ctl.efl(),
        &newer,
        rig.cfg.rt.period_s,
        &est,
        i_a,
    );
    assert_eq!(out.state.plan_from_cycle, asked);
    assert_eq!(out.u_a, want.u_a, "one cycle into the re-solved plan");
}

#[test]
fn in_lock_step_the_re_solve_is_awaited_and_taken_in_the_cycle_that_asked() {
    let mut rig = ff_rig();
    let (_, plan) = rig.plan(1);
    on_first_plan(&mut rig, &plan);
    let mut out = loop {
        let out = rig.step(&in_stance(0.004));
        if out.state.flags & state_flags::REPLAN_DUE != 0 {
            break out;
        }
        assert!(!rig.cycle.plan_awaited());
    };
    assert!(rig.cycle.plan_awaited());
    let newer = resolved(&plan, out.state.cycle, plan.u_ff_a + 1.0);
    assert_eq!(rig.cycle.take_awaited_plan(&newer, &mut out), None);
    assert_eq!(out.u_a, newer.u_ff_a, "in effect in its own cycle");
    assert_eq!(out.state.plan_from_cycle, out.state.cycle);
    assert!(!rig.cycle.plan_awaited(), "taken once");
    assert_eq!(rig.cycle.counters().replans_applied, 1);
}

#[test]
fn the_one_shot_ff_asks_for_nothing_and_ignores_a_second_plan() {
    let mut rig = Rig::new(|c| {
        c.controller.kind = ControllerKind::Ff;
        c.controller.ff_horizon = Some(FfHorizon::OneShot);
    });
    let (_, plan) = rig.plan(1);
    let td = on_first_plan(&mut rig, &plan);
    for _ in 0..40 {
        assert!(!replan_due(&stance_step(&mut rig, None)));
    }
    let second = resolved(&plan, td + 30, plan.u_ff_a + 1.0);
    assert_eq!(stance_step(&mut rig, Some(&second)).u_a, plan.u_ff_a);
    let c = rig.cycle.counters();
    assert_eq!((c.plans_ignored, c.replans_applied), (1, 0));
}

#[test]
fn under_ff_efl_auto_is_the_one_shot_ff() {
    let mut rig = Rig::new(|_| {});
    assert_eq!(rig.cfg.controller.kind, ControllerKind::FfEfl);
    let (_, plan) = rig.plan(1);
    on_first_plan(&mut rig, &plan);
    for _ in 0..40 {
        assert!(!replan_due(&stance_step(&mut rig, None)));
    }
}
