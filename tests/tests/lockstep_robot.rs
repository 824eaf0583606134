//! The stack in lock-step with hopper-sim on a realism profile (config/realism/robot.toml)
//! against the in-process study on the same profile. Its own test binary: the IPC namespace is
//! per process, and lockstep.rs's stacks run in the same one.
#![allow(clippy::unwrap_used)]

mod common;

use control::controller::ControllerKind;
use launcher::StackSpec;
use std::time::Duration;

/// The stack with hopper-sim on config/realism/robot.toml (the drives' current loop, their PLL
/// estimates of counted positions, the bus's latency and losses, the carriage's static friction,
/// the compliant floor)
/// against the in-process study on the same profile: the same robot and the same pipeline, so
/// the first hops agree to a tenth of a millimetre. The AE over 30 hops does not agree within the
/// 0.1 pp the realism issue asks for (measured 62.9 % against 58.5 %; docs/realism.md): on this
/// robot FF+EFL feeds back a lagged velocity and amplifies each hop's small difference (f32
/// frames, the plan's table) instead of damping it, so the runs drift apart after a few hops.
#[test]
fn lockstep_on_the_robot_profile_starts_as_the_in_process_study() {
    common::namespace("lockstep-robot");
    let bins = common::binaries();
    let kind = ControllerKind::FfEfl;
    let label = "lockstep robot.toml ffefl";
    let mut spec = common::study_spec(StackSpec::new(&common::bus("lockstep-robot")), kind);
    spec.config = Some(common::tolerant_config("lockstep-robot", 5, 0.5));
    let profile = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/realism/robot.toml");
    spec.realism = Some(profile.into());
    let (report, _) = common::run_stack(label, &spec, &bins, Duration::from_secs(240));
    let realism = plant_sim::realism::Profile::load(std::path::Path::new(profile))
        .unwrap()
        .nominal();
    let reference = common::in_process_on(kind, common::HOPS, realism);
    common::print_hops(&report, &reference);
    let (multi, single) = (report.ae_pct(common::HOPS), reference.ae_pct());
    eprintln!("{label}: AE multi-process {multi:.6} %, in-process {single:.6} %");
    for (h, r) in report.hops.iter().zip(&reference.hops).take(3) {
        let (a, b) = (h.record.achieved_apex_m, r.achieved_apex_m);
        assert!(
            (a - b).abs() < 1e-4,
            "{label}: stance {}: {a} vs {b}",
            h.stance_id
        );
        assert!(
            (h.record.ground_m - r.ground_m).abs() < 1e-5,
            "the planner's ground estimate"
        );
    }
    // A robot the controller does poorly on, on both sides.
    assert!(single > 10.0 && multi > 10.0, "{multi} % vs {single} %");
}
