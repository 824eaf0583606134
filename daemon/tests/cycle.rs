//! The per-cycle step end to end on scripted encoder frames: phases, plans, fallback, faults.
#![allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)

mod common;

use common::{Rig, Truth, in_flight, in_stance, with_command, with_plan};
use control::plan_table::{command_on_table, command_on_table_with, plan_believed};
use control::stance::StanceState;
use ipc_types::*;

fn command(kind: CommandKind, apex_m: f64) -> CommandRequest {
    CommandRequest::new(11, kind, apex_m)
}

/// The leg on the plan's reference sample `r`, 3 mm into stance.
fn on_plan(r: &RefSample) -> Truth {
    Truth {
        la_m: r.la_m,
        dla_m_per_s: r.dla_m_per_s,
        compression_m: 0.534 - r.l_m + 0.003,
        dcompression_m_per_s: -r.dl_m_per_s,
        y_m: 0.534,
        dy_m_per_s: r.dl_m_per_s,
        ..Truth::default()
    }
}

/// Armed and in flight.
fn flying(rig: &mut Rig) {
    let arm = command(CommandKind::Arm, 0.0);
    let out = rig.step_with(&in_flight(-1.0), with_command(&arm));
    let r = out.response.unwrap();
    assert_eq!(r.validate().unwrap().0, CommandStatus::Accepted);
    assert_eq!(r.request_id, 11);
    assert!(out.drives_enabled);
    // The actuator's next heartbeat confirms closed loop; flight starts in the cycle after it.
    let out = rig.step(&in_flight(-1.0));
    assert_eq!(out.state.validate(), Ok(Phase::Armed));
    let out = rig.step(&in_flight(-1.0));
    assert_eq!(out.state.validate(), Ok(Phase::Flight));
    assert_eq!(out.u_a, 0.0);
}

#[test]
fn idle_sends_nothing_and_arming_needs_every_encoder() {
    let mut rig = Rig::new(|_| {});
    rig.sending[..3].copy_from_slice(&[true, false, true]);
    let out = rig.step(&in_flight(0.0));
    assert_eq!((out.u_a, out.drives_enabled), (0.0, false));
    assert_eq!(out.state.flags & state_flags::ESTIMATE_VALID, 0);
    let arm = command(CommandKind::Arm, 0.0);
    let out = rig.step_with(&in_flight(0.0), with_command(&arm));
    assert_eq!(out.response.unwrap().status, CommandStatus::NotReady.code());
    rig.sending = [true; 5];
    let out = rig.step_with(&in_flight(0.0), with_command(&arm));
    assert_eq!(out.response.unwrap().status, CommandStatus::Accepted.code());
    assert_eq!(
        out.state.flags & state_flags::ESTIMATE_VALID,
        state_flags::ESTIMATE_VALID
    );
}

#[test]
fn a_hop_touchdown_plan_liftoff_apex() {
    let mut rig = Rig::new(|_| {});
    flying(&mut rig);
    let out = rig.step(&in_stance(0.003));
    let ev = out.event.unwrap();
    assert_eq!(ev.validate(), Ok((EventKind::Touchdown, None)));
    assert_eq!((ev.stance_id, out.state.stance_id), (1, 1));
    assert_eq!(out.u_a, 0.0, "no plan yet");
    let (ctl, plan) = rig.plan(1);
    // On the plan one cycle after touchdown (FF+EFL then commands about u_FF).
    let x = on_plan(&plan.samples[1]);
    let out = rig.step_with(&x, with_plan(&plan));
    assert_eq!(
        out.state.flags & state_flags::PLAN_ACTIVE,
        state_flags::PLAN_ACTIVE
    );
    // One cycle after the touchdown cycle, from the estimate the frames carried.
    let est = StanceState::from(&out.state);
    // The drives' current is still 0 A: every command before this one was 0.
    let want = command_on_table_with(&ctl, ctl.efl(), &plan, rig.cfg.rt.period_s, &est, 0.0);
    assert_eq!(out.u_a, want.u_a);
    assert_eq!(out.state.u_ff_a, plan.u_ff_a);
    assert!(out.u_a > 0.0);
    assert_eq!(rig.cycle.counters().plans_applied, 1);
    let out = rig.step(&in_flight(0.5));
    assert_eq!(
        out.event.unwrap().validate(),
        Ok((EventKind::LiftOff, None))
    );
    assert_eq!(out.u_a, 0.0);
    rig.step(&in_flight(0.1));
    let mut top = in_flight(-0.01);
    top.y_m = 0.71;
    let ev = rig.step(&top).event.unwrap();
    assert_eq!(ev.validate(), Ok((EventKind::Apex, None)));
    assert!((ev.value - 0.71).abs() < 1e-6, "{}", ev.value);
}

#[test]
fn without_a_plan_by_the_deadline_the_stance_falls_back_to_the_last_u_ff() {
    let mut rig = Rig::new(|_| {});
    flying(&mut rig);
    rig.step(&in_stance(0.003));
    let (_, plan) = rig.plan(1);
    let out = rig.step_with(&in_stance(0.004), with_plan(&plan));
    assert_eq!(out.state.u_ff_a, plan.u_ff_a);
    rig.step(&in_flight(0.5));
    rig.step(&in_stance(0.003)); // stance 2, no plan
    let deadline_cycles =
        (rig.cfg.controller.plan_deadline_s / rig.cfg.rt.period_s).round() as usize;
    for _ in 1..deadline_cycles {
        let out = rig.step(&in_stance(0.004));
        assert_eq!(out.u_a, 0.0, "before the deadline");
    }
    let out = rig.step(&in_stance(0.004));
    assert_eq!(
        out.u_a, plan.u_ff_a,
        "fallback: FF at the last plan's current"
    );
    assert_eq!(
        out.state.flags & state_flags::PLAN_FALLBACK,
        state_flags::PLAN_FALLBACK
    );
    assert_eq!(rig.cycle.counters().plan_fallbacks, 1);
    let (_, late) = rig.plan(2);
    let out = rig.step_with(&in_stance(0.004), with_plan(&late));
    assert_eq!(
        out.u_a, plan.u_ff_a,
        "a late plan does not switch the law mid-stance"
    );
    assert_eq!(rig.cycle.counters().plans_ignored, 1);
}

/// Issue 15, finding 5: with the planner stopped, hopping went on on the fallback forever (23
/// fallbacks, AE 83 %). Now the `controller.max_fallback_hops`-th stance in a row on the fallback
/// is a fault (zero current, drives idle: the hopping dies out); a planned stance resets the count.
#[test]
fn too_many_fallback_stances_in_a_row_stop_the_robot() {
    let mut rig = Rig::new(|c| c.controller.max_fallback_hops = 3);
    flying(&mut rig);
    let deadline = (rig.cfg.controller.plan_deadline_s / rig.cfg.rt.period_s).round() as usize;
    let unplanned_stance = |rig: &mut Rig| {
        let mut last = rig.step(&in_stance(0.003));
        for _ in 0..=deadline {
            last = rig.step(&in_stance(0.004));
        }
        last
    };
    for n in 1..=2 {
        let out = unplanned_stance(&mut rig);
        assert_ne!(
            out.state.flags & state_flags::PLAN_FALLBACK,
            0,
            "stance {n}"
        );
        rig.step(&in_flight(0.5));
    }
    // A planned stance in between starts the count again.
    rig.step(&in_stance(0.003));
    let (_, plan) = rig.plan(3);
    rig.step_with(&in_stance(0.004), with_plan(&plan));
    rig.step(&in_flight(0.5));
    for n in 4..=5 {
        let out = unplanned_stance(&mut rig);
        assert_eq!(out.state.phase, Phase::Stance.code(), "stance {n}");
        rig.step(&in_flight(0.5));
    }
    rig.step(&in_stance(0.003));
    let mut fault = None;
    for _ in 0..=deadline {
        let out = rig.step(&in_stance(0.004));
        if out.event.is_some_and(|e| e.kind == EventKind::Fault.code()) {
            fault = Some(out);
            break;
        }
    }
    let out = fault.expect("the third fallback stance in a row is a fault");
    assert_eq!(out.event.unwrap().value, 3.0);
    expect_fault(&mut rig, out, FaultReason::FallbackLimit, NodeCode::None);
    // Reset and armed again: the count starts from zero.
    rig.arm_and_fly(&in_flight(-1.0));
    let out = unplanned_stance(&mut rig);
    assert_eq!(
        out.state.phase,
        Phase::Stance.code(),
        "one fallback after re-arming"
    );
}

/// Runs until the fault event; checks it is reported once, the current is zero, the drives idle,
/// and that reset brings the daemon back to idle.
fn expect_fault(
    rig: &mut Rig,
    out: daemon::cycle::CycleOutput,
    reason: FaultReason,
    node: NodeCode,
) {
    let ev = out.event.unwrap();
    assert_eq!(ev.validate(), Ok((EventKind::Fault, Some(reason))));
    assert_eq!(ev.node, node.code());
    assert_eq!((out.u_a, out.drives_enabled), (0.0, false));
    assert_eq!(out.state.phase, Phase::Fault.code());
    for _ in 0..5 {
        let out = rig.step(&in_stance(0.004));
        assert!(out.event.is_none(), "reported once");
        assert_eq!(out.u_a, 0.0);
    }
    rig.sending = [true; 5];
    let reset = command(CommandKind::Reset, 0.0);
    let out = rig.step_with(&in_flight(0.0), with_command(&reset));
    assert_eq!(
        out.response.unwrap().validate().unwrap(),
        (CommandStatus::Accepted, Phase::Idle, None)
    );
}

#[test]
fn a_stale_encoder_is_a_fault() {
    let mut rig = Rig::new(|_| {});
    flying(&mut rig);
    rig.sending[..3].copy_from_slice(&[true, true, false]);
    let n = rig.cfg.safety.stale_encoder_cycles;
    for _ in 1..n {
        assert!(rig.step(&in_flight(-1.0)).event.is_none());
    }
    let out = rig.step(&in_flight(-1.0));
    expect_fault(
        &mut rig,
        out,
        FaultReason::StaleEncoder,
        NodeCode::BodyEncoder,
    );
}

#[test]
fn la_outside_the_soft_limits_is_a_fault() {
    let mut rig = Rig::new(|_| {});
    flying(&mut rig);
    let mut x = in_stance(0.004);
    x.la_m = rig.cfg.safety.la_max_m + 0.002;
    let out = rig.step(&x);
    expect_fault(
        &mut rig,
        out,
        FaultReason::LaOutOfLimits,
        NodeCode::Actuator,
    );
}

#[test]
fn a_heartbeat_axis_error_is_a_fault() {
    let mut rig = Rig::new(|_| {});
    flying(&mut rig);
    rig.heartbeat_error = can_driver::cansimple::AXIS_ERROR_WATCHDOG_TIMER_EXPIRED;
    let out = rig.step(&in_flight(-1.0));
    rig.heartbeat_error = 0;
    assert_eq!(
        out.event.unwrap().value,
        f64::from(can_driver::cansimple::AXIS_ERROR_WATCHDOG_TIMER_EXPIRED)
    );
    expect_fault(&mut rig, out, FaultReason::AxisError, NodeCode::Actuator);
}

#[test]
fn the_efl_follows_the_parameters_the_plan_came_with() {
    let mut rig = Rig::new(|_| {});
    flying(&mut rig);
    rig.step(&in_stance(0.003));
    let (ctl, mut plan) = rig.plan(1);
    // The planner's online estimate: other friction than hopperd's config.
    plan.f1_n += 1.0;
    plan.b1_n_s_per_m += 5.0;
    // Off the plan, so that the EFL's correction (and its model) matters.
    let mut x = on_plan(&plan.samples[1]);
    x.dla_m_per_s += 0.05;
    let out = rig.step_with(&x, with_plan(&plan));
    let est = StanceState::from(&out.state);
    let dt = rig.cfg.rt.period_s;
    let believed = plan_believed(&plan, ctl.planner().params()).unwrap();
    let efl = ctl.efl().with_params(&believed).unwrap();
    assert_eq!(
        out.u_a,
        command_on_table_with(&ctl, &efl, &plan, dt, &est, 0.0).u_a
    );
    let own = command_on_table(&ctl, &plan, dt, &est).u_a;
    assert!((out.u_a - own).abs() > 1e-6, "{} vs {own}", out.u_a);
}

#[test]
fn a_plan_whose_parameters_are_out_of_bounds_is_refused() {
    for (param, value) in [
        ("f1_n", 50.0),
        ("gamma_n_per_a", 1.0),
        ("b1_n_s_per_m", -1.0),
        (
            "k_n_per_m",
            1.5 * control::HopperConfig::HOPPER_C.model.k_n_per_m,
        ),
    ] {
        let mut rig = Rig::new(|_| {});
        flying(&mut rig);
        rig.step(&in_stance(0.003));
        let (_, mut plan) = rig.plan(1);
        match param {
            "f1_n" => plan.f1_n = value,
            "gamma_n_per_a" => plan.gamma_n_per_a = value,
            "k_n_per_m" => plan.k_n_per_m = value,
            _ => plan.b1_n_s_per_m = value,
        }
        let out = rig.step_with(&in_stance(0.004), with_plan(&plan));
        let ev = out.event.unwrap();
        assert_eq!(ev.value, value, "the event names the offending value");
        expect_fault(&mut rig, out, FaultReason::PlanOutOfRange, NodeCode::None);
        assert_eq!(rig.cycle.counters().plans_applied, 0);
    }
}

#[test]
fn plans_for_another_stance_or_out_of_range_are_faults() {
    for (stance_id, u_ff_a, reason) in [
        (5, None, FaultReason::PlanWrongStance),
        (1, Some(25.0), FaultReason::PlanOutOfRange),
    ] {
        let mut rig = Rig::new(|_| {});
        flying(&mut rig);
        rig.step(&in_stance(0.003));
        let (_, mut plan) = rig.plan(stance_id);
        if let Some(u) = u_ff_a {
            plan.u_ff_a = u;
        }
        let out = rig.step_with(&in_stance(0.004), with_plan(&plan));
        expect_fault(&mut rig, out, reason, NodeCode::None);
    }
}

#[test]
fn stop_latches_and_commands_are_answered() {
    let mut rig = Rig::new(|_| {});
    flying(&mut rig);
    let apex = command(CommandKind::SetApex, 0.7);
    let out = rig.step_with(&in_flight(-1.0), with_command(&apex));
    assert_eq!(out.response.unwrap().status, CommandStatus::Accepted.code());
    assert_eq!(rig.cycle.apex_target_m(), 0.7);
    let bad = command(CommandKind::SetApex, -0.7);
    let out = rig.step_with(&in_flight(-1.0), with_command(&bad));
    assert_eq!(
        out.response.unwrap().status,
        CommandStatus::BadArgument.code()
    );
    let mut old = command(CommandKind::Arm, 0.0);
    old.header.layout_version += 1;
    let out = rig.step_with(&in_flight(-1.0), with_command(&old));
    assert_eq!(
        out.response.unwrap().status,
        CommandStatus::Malformed.code()
    );
    // Stop in flight begins a landing: the drives stay armed on the brake's current.
    let stop = command(CommandKind::Stop, 0.0);
    let out = rig.step_with(&in_flight(-1.0), with_command(&stop));
    assert_eq!(
        out.response.unwrap().validate().unwrap(),
        (CommandStatus::Accepted, Phase::Flight, None)
    );
    assert_eq!(
        out.event.unwrap().validate(),
        Ok((EventKind::Landing, None))
    );
    assert!(out.drives_enabled);
    assert!((0.0..=daemon::landing::BRAKE_CURRENT_MAX_A).contains(&out.u_a));
    // A second stop stops at once.
    let out = rig.step_with(&in_flight(-1.0), with_command(&stop));
    assert_eq!(
        out.response.unwrap().validate().unwrap(),
        (
            CommandStatus::Accepted,
            Phase::Fault,
            Some(FaultReason::Stopped)
        )
    );
    expect_fault(&mut rig, out, FaultReason::Stopped, NodeCode::None);
}

#[test]
fn without_a_landing_stop_stops_at_once() {
    let mut rig = Rig::new(|c| c.safety.landing_timeout_s = Some(0.0));
    flying(&mut rig);
    let stop = command(CommandKind::Stop, 0.0);
    let out = rig.step_with(&in_flight(-1.0), with_command(&stop));
    expect_fault(&mut rig, out, FaultReason::Stopped, NodeCode::None);
}

/// Issue 15, finding 4: `cmd apex 5` (or 1000) was accepted and the planner planned 20 A into the
/// travel stop every stance; `apex 0.3` (below L0) hopped on at the fallback current; with a
/// schedule an accepted `cmd apex` was dropped at the next touchdown. Now a target outside the
/// band the next hop can reach is refused with the band, and with a schedule every one is.
#[test]
fn set_apex_outside_the_reachable_band_or_under_a_schedule_is_refused_with_the_band() {
    let mut rig = Rig::new(|_| {});
    flying(&mut rig);
    let (lo, hi) = rig.cycle.apex_band();
    // From the initial target 0.634 m (a 10 cm clearance): about 0.62 … 0.72 m.
    assert!(
        lo > 0.55 && lo < 0.634 && hi > 0.634 && hi < 0.8,
        "{lo} … {hi}"
    );
    for h in [5.0, 1000.0, 0.3, hi + 0.001, lo - 0.001] {
        let out = rig.step_with(
            &in_flight(-1.0),
            with_command(&command(CommandKind::SetApex, h)),
        );
        let r = out.response.unwrap();
        assert_eq!(r.status, CommandStatus::BadArgument.code(), "{h}");
        assert_eq!((r.band_min_m, r.band_max_m), (lo, hi), "{h}");
        assert_eq!(
            rig.cycle.apex_target_m(),
            0.634,
            "{h}: the target is unchanged"
        );
    }
    let mid = 0.5 * (lo + hi);
    let out = rig.step_with(
        &in_flight(-1.0),
        with_command(&command(CommandKind::SetApex, mid)),
    );
    assert_eq!(out.response.unwrap().status, CommandStatus::Accepted.code());
    assert_eq!(rig.cycle.apex_target_m(), mid);
    // With a schedule, the schedule sets every target.
    let mut rig = Rig::new(|_| {});
    rig.cycle.set_apex_schedule(&[0.65, 0.66]);
    flying(&mut rig);
    let out = rig.step_with(
        &in_flight(-1.0),
        with_command(&command(CommandKind::SetApex, 0.65)),
    );
    let r = out.response.unwrap();
    assert_eq!(r.status, CommandStatus::ScheduleRunning.code());
    assert!(r.band_max_m > r.band_min_m);
    assert_eq!(rig.cycle.apex_target_m(), 0.65);
}

#[test]
fn lock_step_takes_the_touchdown_plan_in_the_touchdown_cycle() {
    let mut rig = Rig::new(|_| {});
    flying(&mut rig);
    let (ctl, plan) = rig.plan(1);
    // Not a touchdown cycle: nothing is taken.
    let mut out = rig.step(&in_flight(-1.0));
    let before = out;
    assert_eq!(rig.cycle.take_awaited_plan(&plan, &mut out), None);
    assert_eq!(out, before);
    // At touchdown on the plan's first reference sample.
    let x = on_plan(&plan.samples[0]);
    let mut out = rig.step(&x);
    assert_eq!(out.event.unwrap().kind, EventKind::Touchdown.code());
    assert_eq!(out.u_a, 0.0, "no plan with the cycle's inputs");
    assert_eq!(rig.cycle.take_awaited_plan(&plan, &mut out), None);
    // The command of the plan at t = 0 from the touchdown cycle's estimate.
    let est = StanceState::from(&out.state);
    let want = command_on_table_with(&ctl, ctl.efl(), &plan, 0.0, &est, 0.0);
    assert_eq!(out.u_a, want.u_a);
    assert!(out.u_a > 0.0);
    assert_eq!(out.state.u_a, want.u_a);
    assert_eq!(out.state.u_ff_a, plan.u_ff_a);
    assert_eq!(out.event.unwrap().kind, EventKind::Touchdown.code());
    assert_ne!(out.state.flags & state_flags::PLAN_ACTIVE, 0);
    let c = rig.cycle.counters();
    assert_eq!((c.plans_applied, c.plan_latency_max_s), (1, 0.0));
    assert_eq!(c.cycles, 5, "the touchdown cycle is counted once");
    // Taken once: a second call does nothing.
    let again = out;
    assert_eq!(rig.cycle.take_awaited_plan(&plan, &mut out), None);
    assert_eq!(out, again);
    // The touchdown's sample went out with no current; the next one says what was sent in
    // its place (what hopper-planner's estimator models the drive's current from).
    let next = rig.step(&on_plan(&plan.samples[1]));
    assert_eq!(next.state.u_prev_a, want.u_a);
    assert_ne!(next.state.u_prev_a, 0.0);
}

#[test]
fn a_plan_for_another_stance_in_the_touchdown_cycle_is_a_fault_event() {
    let mut rig = Rig::new(|_| {});
    flying(&mut rig);
    let (_, plan) = rig.plan(5);
    let mut out = rig.step(&in_stance(0.003));
    let ev = rig.cycle.take_awaited_plan(&plan, &mut out).unwrap();
    assert_eq!(
        ev.validate(),
        Ok((EventKind::Fault, Some(FaultReason::PlanWrongStance)))
    );
    assert_eq!((out.u_a, out.drives_enabled), (0.0, false));
    assert_eq!(out.state.phase, Phase::Fault.code());
    assert_eq!(rig.cycle.counters().faults, 1);
}

#[test]
fn the_apex_schedule_sets_each_stances_target_at_its_touchdown() {
    let mut rig = Rig::new(|_| {});
    rig.cycle.set_apex_schedule(&[0.70, 0.65]);
    flying(&mut rig);
    assert_eq!(
        rig.cycle.apex_target_m(),
        0.70,
        "the first entry before any touchdown"
    );
    let mut targets = Vec::new();
    for _ in 0..3 {
        let out = rig.step(&in_stance(0.003));
        assert_eq!(out.event.unwrap().kind, EventKind::Touchdown.code());
        targets.push((out.state.stance_id, out.state.apex_target_m));
        rig.step(&in_flight(0.5));
        rig.step(&in_flight(-0.5));
    }
    assert_eq!(targets, vec![(1, 0.70), (2, 0.65), (3, 0.65)]);
}

/// The actuator's Get_Iq of a cycle goes out on that cycle's state sample in the model's
/// amperes, flagged (hopper-planner's estimator places each command's arrival from it); a
/// cycle without one says so by the flag, its `iq_a` 0.
#[test]
fn the_actuators_measured_current_goes_out_flagged_on_its_cycle() {
    let mut rig = Rig::new(|_| {});
    flying(&mut rig);
    let none = rig.step(&in_flight(-1.0));
    assert_eq!(none.state.flags & state_flags::IQ_MEASURED, 0);
    assert_eq!(none.state.iq_a, 0.0);
    let units = rig.layout.actuator.units().unwrap();
    let iq = can_driver::cansimple::Message::Iq {
        setpoint_a: 2.0,
        measured_a: 1.5,
    }
    .encode(rig.layout.actuator.node_id)
    .unwrap();
    rig.cycle.on_frame(&iq).unwrap();
    let out = rig.step(&in_flight(-1.0));
    assert_ne!(out.state.flags & state_flags::IQ_MEASURED, 0);
    assert_eq!(out.state.iq_a, units.model_current_a_from_iq_a(1.5));
    assert!(out.state.validate().is_ok());
    // Taken in its cycle only.
    let after = rig.step(&in_flight(-1.0));
    assert_eq!(after.state.flags & state_flags::IQ_MEASURED, 0);
}
