//! The state observer in the cycle (`[observer]`): what the controller and the state sample get
//! in place of the drives' lagging velocities, and its divergence as a latched fault.
#![allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)

mod common;

use common::{Rig, Truth, with_command};
use ipc_types::*;

const G: f64 = 9.81;
/// How late the scripted drives' velocity is (a PLL lags a constant acceleration a by 2a/ω:
/// 2 ms at ODrive's default 1000 rad/s).
const LAG_S: f64 = 0.002;

/// Falling from rest at 0.8 m since t = 0, the drives reporting the rate of `LAG_S` ago.
fn fall(t_s: f64) -> Truth {
    Truth {
        y_m: 0.8 - 0.5 * G * t_s * t_s,
        dy_m_per_s: -G * (t_s - LAG_S).max(0.0),
        ..Truth::default()
    }
}

fn observed_rig(on: bool) -> Rig {
    Rig::new(|c| c.observer.enabled = on)
}

/// Arms at rest, then lets go: `cycles` cycles of the fall; the last output.
fn arm_and_drop(rig: &mut Rig, cycles: usize) -> CycleOutput {
    let arm = CommandRequest::new(1, CommandKind::Arm, 0.0);
    let mut out = rig.step_with(&fall(0.0), with_command(&arm));
    assert_eq!(out.response.unwrap().status, CommandStatus::Accepted.code());
    for k in 1..=cycles {
        out = rig.step(&fall(k as f64 * rig.cfg.rt.period_s));
    }
    out
}

use daemon::cycle::CycleOutput;

#[test]
fn the_observed_fall_rate_replaces_the_drives_lagging_one() {
    let dt = observed_rig(true).cfg.rt.period_s;
    let n = 100;
    let t = n as f64 * dt;
    let truth = -G * t;
    let mut seen = [0.0; 2];
    for (i, on) in [false, true].into_iter().enumerate() {
        let mut rig = observed_rig(on);
        let out = arm_and_drop(&mut rig, n);
        assert_eq!(out.state.validate(), Ok(Phase::Flight));
        assert_eq!(
            out.state.flags & state_flags::OBSERVED != 0,
            on,
            "the OBSERVED flag with the observer {on}"
        );
        seen[i] = out.state.dy_m_per_s;
    }
    // Off: the drives' rate, G·LAG_S slow; on: the fall's own.
    assert!((seen[0] - (truth + G * LAG_S)).abs() < 1e-4, "{seen:?}");
    assert!((seen[1] - truth).abs() < 2e-3, "{seen:?} vs {truth}");
    assert!((seen[1] - truth).abs() < 0.2 * G * LAG_S);
}

/// `[observer]` in its sensors form (robot.toml's encoders): hopperd derives each channel's gains
/// and observes the fall with them, as closely as with the fixed gains but not identically (the
/// boom's channel trusts its 10 µm counts less).
#[test]
fn the_sensors_form_observes_with_the_derived_gains() {
    let sensors = |c: &mut stack_config::DaemonConfig| {
        let o = &mut c.observer;
        o.enabled = true;
        (o.position_gain, o.rate_gain_per_s) = (None, None);
        o.carriage_count_m = Some(1.220703125e-6);
        o.leg_count_m = Some(1e-6);
        o.body_count_m = Some(1e-5);
        o.carriage_noise_m = Some(0.0);
        o.leg_noise_m = Some(0.0);
        o.body_noise_m = Some(0.0);
        o.process_noise_m_per_s2 = Some(1.0);
    };
    let mut derived = Rig::new(sensors);
    let hip = derived.cfg.observer.params(1e-3).unwrap().hip;
    assert!(hip.position_gain < 0.6, "{hip:?}");
    let n = 100;
    let truth = -G * n as f64 * derived.cfg.rt.period_s;
    let seen = arm_and_drop(&mut derived, n).state.dy_m_per_s;
    let fixed = arm_and_drop(&mut observed_rig(true), n).state.dy_m_per_s;
    assert!((seen - truth).abs() < 2e-3, "{seen} vs {truth}");
    assert_ne!(seen, fixed, "the derived gains are not the fixed ones");
}

#[test]
fn a_reading_the_observer_cannot_have_is_a_latched_fault() {
    let mut rig = observed_rig(true);
    let dt = rig.cfg.rt.period_s;
    let out = arm_and_drop(&mut rig, 50);
    assert_eq!(out.state.validate(), Ok(Phase::Flight));
    assert!(rig.cycle.counters().observer_residual_max_m < 1e-4);
    // The hip reads 5 cm off the fall for one cycle (a slipped encoder, a bad offset).
    let mut jump = fall(51.0 * dt);
    jump.y_m += 0.05;
    let out = rig.step(&jump);
    let ev = out.event.unwrap();
    assert_eq!(
        ev.validate(),
        Ok((EventKind::Fault, Some(FaultReason::ObserverDiverged)))
    );
    assert!((ev.value - 0.05).abs() < 5e-3, "the residual: {}", ev.value);
    assert_eq!((out.u_a, out.drives_enabled), (0.0, false));
    // Latched: the fall goes on, the phase stays Fault; the observer has started again.
    for k in 52..60 {
        let out = rig.step(&fall(k as f64 * dt));
        assert_eq!(out.state.validate(), Ok(Phase::Fault));
        assert!(out.event.is_none());
        assert_eq!(
            rig.cycle.latched_fault().unwrap().reason,
            FaultReason::ObserverDiverged
        );
    }
    let out = rig.step(&fall(60.0 * dt));
    assert_ne!(out.state.flags & state_flags::OBSERVED, 0);
}

#[test]
fn disarmed_a_divergence_only_restarts_the_observer() {
    let mut rig = observed_rig(true);
    let dt = rig.cfg.rt.period_s;
    for k in 0..20 {
        rig.step(&fall(k as f64 * dt));
    }
    let mut jump = fall(20.0 * dt);
    jump.y_m += 0.05;
    let out = rig.step(&jump);
    assert!(out.event.is_none(), "{:?}", out.event);
    assert_eq!(out.state.validate(), Ok(Phase::Idle));
    assert_eq!(out.state.flags & state_flags::OBSERVED, 0, "restarting");
    let out = rig.step(&fall(21.0 * dt));
    assert_ne!(out.state.flags & state_flags::OBSERVED, 0);
}

#[test]
fn the_planar_robot_refuses_the_observer_by_name() {
    let layout =
        can_driver::layout::CanLayout::from_toml_str(include_str!("../../config/can-2d.toml"), "c")
            .unwrap();
    let mut cfg = stack_config::DaemonConfig::from_toml_str(
        include_str!("../../config/hopperd-2d.toml"),
        "d",
    )
    .unwrap();
    assert!(!cfg.observer.enabled, "hopperd-2d.toml has it off");
    cfg.observer.enabled = true;
    let e = daemon::cycle::Cycle::new(&cfg, &control::HopperConfig::HOPPER_2D, &layout)
        .err()
        .unwrap();
    assert!(e.to_string().contains("observer.enabled = false"), "{e}");
}

/// 150 ms into the fall the hip drops at ≈ 1.5 m/s: a few milliseconds unseen are many mm.
const FALLING_CYCLES: usize = 150;

/// The frames the drives sent at each of `times_s` (a backlog hopperd takes in one cycle).
fn queue_estimates(rig: &mut Rig, times_s: impl Iterator<Item = f64>) {
    for t in times_s {
        rig.measure(&fall(t));
        for i in 0..3 {
            let f = rig.frames[i];
            rig.cycle.on_frame(&f).unwrap();
        }
    }
}

/// Ten cycles of the fall from cycle `from` on: no fault, the fall's rate observed, and no
/// residual of the run above a millimetre.
fn follows_the_fall_from(rig: &mut Rig, from: usize) {
    let dt = rig.cfg.rt.period_s;
    for k in from..from + 10 {
        let t = k as f64 * dt;
        let out = rig.step(&fall(t));
        assert!(out.event.is_none(), "cycle {k}: {:?}", out.event);
        assert_eq!(out.state.validate(), Ok(Phase::Flight));
        let dy = out.state.dy_m_per_s;
        assert!((dy + G * t).abs() < 2e-3, "cycle {k}: {dy}");
    }
    let residual = rig.cycle.counters().observer_residual_max_m;
    assert!(residual < 1e-3, "{residual}");
}

#[test]
fn after_a_late_cycle_the_backlog_of_estimates_is_predicted_over() {
    let mut rig = observed_rig(true);
    let dt = rig.cfg.rt.period_s;
    arm_and_drop(&mut rig, FALLING_CYCLES);
    // hopperd slept through 20 periods (the machine stalled it) while the drives went on
    // sending: it takes their 21 estimates in one cycle, the last ≈ 32 mm below one period's
    // prediction.
    let late = 20;
    rig.t_s += late as f64 * dt;
    queue_estimates(
        &mut rig,
        (1..=late).map(|k| (FALLING_CYCLES + k) as f64 * dt),
    );
    follows_the_fall_from(&mut rig, FALLING_CYCLES + late + 1);
}

#[test]
fn while_the_drives_send_nothing_the_observer_waits_for_their_data() {
    // hopper run's relaxed staleness for a loaded machine (the simulator stalls too).
    let mut rig = Rig::new(|c| {
        c.observer.enabled = true;
        c.safety.stale_encoder_cycles = 50;
    });
    let dt = rig.cfg.rt.period_s;
    arm_and_drop(&mut rig, FALLING_CYCLES);
    // The robot's side is silent for 12 cycles (the simulator stalled with the machine: its
    // time stood still), then sends the 12 estimates it owes at once and goes on. Taken as
    // readings, the stale estimates would pull the observer back and the first new one would
    // be ≈ 18 mm off; predicted over wall time, the observer would run 12 periods ahead.
    let silent = 12;
    rig.sending[..3].fill(false);
    for _ in 0..silent {
        let out = rig.step(&fall(FALLING_CYCLES as f64 * dt));
        assert!(out.event.is_none(), "{:?}", out.event);
    }
    rig.sending[..3].fill(true);
    queue_estimates(
        &mut rig,
        (1..=silent).map(|k| (FALLING_CYCLES + k) as f64 * dt),
    );
    follows_the_fall_from(&mut rig, FALLING_CYCLES + silent + 1);
}

/// The state sample carries the positions as the drives read them beside the observer's
/// (`la_read_m`, `l_read_m`): hopper-planner's estimator regresses those, since with a
/// look-ahead the observer's are predicted on the very belief it corrects.
#[test]
fn the_sample_carries_the_positions_as_read_beside_the_observers() {
    let mut rig = Rig::new(|c| {
        c.observer.enabled = true;
        c.observer.predict_ahead_s = Some(0.0005);
    });
    let dt = rig.cfg.rt.period_s;
    // Falling, the carriage sliding out at 0.1 m/s.
    let moving = |t_s: f64| Truth {
        la_m: 0.01 + 0.1 * t_s,
        dla_m_per_s: 0.1,
        ..fall(t_s)
    };
    let arm = CommandRequest::new(1, CommandKind::Arm, 0.0);
    rig.step_with(&moving(0.0), with_command(&arm));
    let mut out = rig.step(&moving(dt));
    for k in 2..=100 {
        out = rig.step(&moving(k as f64 * dt));
    }
    let truth = moving(100.0 * dt);
    let s = out.state;
    assert_ne!(s.flags & state_flags::OBSERVED, 0);
    assert!((s.la_read_m - truth.la_m).abs() < 1e-6, "{s:?}");
    assert_eq!(s.l_read_m, s.l_m, "in flight both are the rod on its stop");
    // The observer's carriage is 0.5 ms further out (0.05 mm at 0.1 m/s).
    let ahead_m = s.la_m - s.la_read_m;
    assert!(ahead_m > 2e-5 && ahead_m < 1e-4, "{ahead_m} m");
}
