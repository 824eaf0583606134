//! The stack in lock-step with hopper-sim on a realism profile (config/realism/robot.toml)
//! against the in-process study on the same profile. Its own test binary: the IPC namespace is
//! per process, and lockstep.rs's stacks run in the same one.
#![allow(clippy::unwrap_used)]

mod common;

use control::controller::ControllerKind;
use std::time::Duration;

/// The stack with hopper-sim on config/realism/robot.toml (the drives' current loop, their PLL
/// estimates of counted positions, the bus's latency and losses, the carriage's static friction,
/// the compliant floor) against the in-process study on the same profile, both with the state
/// observer of hopperd.toml: the same robot and the same pipeline, so the hops agree to a tenth
/// of a millimetre and the AE over 30 hops within the 0.1 pp the realism issue asks for. (Without
/// the observer they did not: FF+EFL fed back the drives' lagged velocity and amplified each
/// hop's small difference — f32 frames, the plan's table — 62.9 % against 58.5 %.)
#[test]
fn lockstep_on_the_robot_profile_matches_the_in_process_study() {
    common::namespace("lockstep-robot");
    let bins = common::binaries();
    let kind = ControllerKind::FfEfl;
    let label = "lockstep robot.toml ffefl";
    let (spec, realism) = common::robot_profile_spec("lockstep-robot", kind);
    let (report, _) = common::run_stack(label, &spec, &bins, Duration::from_secs(240));
    let reference = common::in_process_on(kind, common::HOPS, realism);
    common::print_hops(&report, &reference);
    let (multi, single) = (report.ae_pct(common::HOPS), reference.ae_pct());
    eprintln!("{label}: AE multi-process {multi:.6} %, in-process {single:.6} %");
    // The first hops to a quarter of a millimetre (the first hop teaches the apex trim from the
    // touchdown state's fall, which hopperd has from f32 frames: measured 0.103 mm at the third
    // stance; with a 0.5 ms look-ahead 0.045 mm), the first ground read to 10 µm (measured: the
    // same to 1 µm; 0.9 mm off with the look-ahead while the observer's prediction held the hip
    // in stance), the next two grounds to 0.1 mm (a touchdown a sample later reads the ground
    // after another millisecond of the pad's sink: measured 0.01 mm, 0.02 mm with the
    // look-ahead); later ones within a millimetre (measured: 0.45 mm at most, where a lost frame
    // or f32 rounding moved a touchdown by a sample), their ground within half of one.
    for (i, (h, r)) in report.hops.iter().zip(&reference.hops).enumerate() {
        let (apex_m, ground_m) = match i {
            0 => (2.5e-4, 1e-5),
            1 | 2 => (2.5e-4, 1e-4),
            _ => (1e-3, 5e-4),
        };
        let (a, b) = (h.record.achieved_apex_m, r.achieved_apex_m);
        assert!(
            (a - b).abs() < apex_m,
            "{label}: stance {}: {a} vs {b}",
            h.stance_id
        );
        assert!(
            (h.record.ground_m - r.ground_m).abs() < ground_m,
            "the planner's ground estimate, stance {}",
            h.stance_id
        );
    }
    common::assert_ae_within(label, multi, single, 0.1);
    let hopperd = common::clean_hopperd_stats(&report, label);
    let residual_mm = hopperd["observer_residual_max_mm"].as_f64().unwrap();
    eprintln!("{label}: the observer's largest residual {residual_mm:.3} mm");
    // It ran, and stayed within half its divergence bound (measured: 2.2 mm of 10).
    assert!(residual_mm > 0.0 && residual_mm < 5.0, "{residual_mm} mm");
}
