//! The planar robot's cycle (config/hopperd-2d.toml's model and CAN layout): it arms only when the
//! leg-angle axis and the boom are heard too, commands the flight leg-angle law in flight (and
//! armed in the air) and no hip torque in stance or armed on the ground, runs the stance law on
//! the state the corrected controller sees, and publishes θ, θ̇, x, ẋ and the hip torque.
#![allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)

mod common;

use common::{Rig, Truth, arm, planar_flight, with_command, with_plan};
use control::HopperConfig;
use control::plan_table::{command_on_table, fill_plan};
use control::planar::StanceState2d;
use control::planar::controller::planar_controller_for;
use daemon::cycle::CycleInputs;
use ipc_types::{CommandStatus, Phase, Plan};

#[test]
fn flight_commands_the_leg_angle_law_and_stance_none_on_the_corrected_stance_state() {
    let mut rig = Rig::planar();
    let pc = planar_controller_for(&HopperConfig::HOPPER_2D, rig.cfg.current_limits())
        .unwrap()
        .unwrap();
    // Not ready while the leg angle and the boom are silent.
    rig.planar_nodes_send(false);
    let a = arm();
    let out = rig.step_with(&planar_flight(-0.05, 0.5), with_command(&a));
    assert_eq!(out.response.unwrap().status, CommandStatus::NotReady.code());
    rig.planar_nodes_send(true);
    let out = rig.step_with(&planar_flight(-0.05, 0.5), with_command(&a));
    assert_eq!(out.response.unwrap().status, CommandStatus::Accepted.code());
    // Armed in the air, before the drives' heartbeats confirm closed loop (in the next cycle;
    // flight starts after it): the leg is placed already, as the in-process loop places it.
    let law = |s: &ipc_types::StateSample| {
        pc.leg_law()
            .torque_n_m(s.theta_rad, s.dtheta_rad_per_s, s.dx_m_per_s)
    };
    assert_eq!(out.tau_n_m, law(&out.state), "the arming cycle");
    let out = rig.step_with(&planar_flight(-0.05, 0.5), CycleInputs::default());
    assert_eq!(rig.cycle.phase(), Phase::Armed);
    assert!(out.tau_n_m != 0.0 && out.tau_n_m == law(&out.state));
    // In flight: the law on the decoded estimates, which the sample carries.
    let mut torques = Vec::new();
    for k in 0..20 {
        let x = planar_flight(-0.05 + 0.002 * f64::from(k), 0.5);
        let out = rig.step_with(&x, CycleInputs::default());
        assert_eq!(rig.cycle.phase(), Phase::Flight);
        let s = out.state;
        assert!((s.theta_rad - x.theta_rad).abs() < 1e-6, "{}", s.theta_rad);
        assert!((s.x_m - x.x_m).abs() < 1e-5 && (s.dx_m_per_s - 0.5).abs() < 1e-5);
        let want = pc
            .leg_law()
            .torque_n_m(s.theta_rad, s.dtheta_rad_per_s, s.dx_m_per_s);
        assert_eq!(out.tau_n_m, want);
        assert_eq!(s.tau_n_m, want);
        assert_eq!(out.u_a, 0.0);
        torques.push(want);
    }
    assert!(torques.iter().all(|t| *t != 0.0), "{torques:?}");
    // Touchdown, then the plan: no hip torque, and the stance law on leg_state_seen.
    let td = Truth {
        compression_m: 0.003,
        dcompression_m_per_s: 1.2,
        y_m: 0.534 * (-0.06f64).cos() - 0.003,
        theta_rad: -0.06,
        dtheta_rad_per_s: 0.9,
        ..planar_flight(-0.06, 0.6)
    };
    let out = rig.step_with(&td, CycleInputs::default());
    assert_eq!(rig.cycle.phase(), Phase::Stance);
    assert_eq!(out.tau_n_m, 0.0);
    let stance = StanceState2d::from(&out.state);
    let pp = pc.on_touchdown(&stance, 0.0, 0.68).unwrap();
    let mut plan = Box::new(Plan::zeroed());
    fill_plan(
        &pp.plan,
        &HopperConfig::HOPPER_2D.model,
        out.state.stance_id,
        rig.cfg.rt.period_s,
        &mut plan,
    )
    .unwrap();
    let out = rig.step_with(&td, with_plan(&plan));
    assert_eq!(out.tau_n_m, 0.0);
    let seen = pc.leg_state_seen(&StanceState2d::from(&out.state));
    let want = command_on_table(pc.stance_controller(), &plan, rig.cfg.rt.period_s, &seen);
    assert!(
        (out.u_a - want.u_a).abs() < 1e-9,
        "{} vs {}",
        out.u_a,
        want.u_a
    );
    // The corrected stance state differs from the plain 1D one (θ̇ ≠ 0 shifts the carriage).
    assert!(seen.la_m > out.state.la_m);
}

/// Armed with the foot on the ground (the rod compressed beyond the touchdown threshold) the
/// leg is not swung: the law is for a leg in the air.
#[test]
fn armed_on_the_ground_commands_no_hip_torque() {
    let mut rig = Rig::planar();
    rig.planar_nodes_send(true);
    let standing = Truth {
        compression_m: 0.003,
        y_m: 0.534 * (-0.05f64).cos() - 0.003,
        ..planar_flight(-0.05, 0.0)
    };
    let out = rig.step_with(&standing, with_command(&arm()));
    assert_eq!(out.response.unwrap().status, CommandStatus::Accepted.code());
    for _ in 0..3 {
        let out = rig.step_with(&standing, CycleInputs::default());
        assert_eq!((rig.cycle.phase(), out.tau_n_m), (Phase::Armed, 0.0));
    }
}
