//! The planar robot on the stack on config/realism/robot.toml against `hopper study 2d` on the
//! same profile. Its own test binary: the IPC namespace is per process.
#![allow(clippy::unwrap_used)]

mod common;

use plant_sim::realism::Profile;
use std::time::Duration;

/// The planar robot on config/realism/robot.toml (the drives, their PLL estimates, the bus, the
/// mechanics and the compliant floor) on the stack against `hopper study 2d --realism` on the
/// same profile: the same robot in both, so the AE agrees within the 0.1 pp the realism issue
/// asks for (hopperd-2d.toml runs no observer, nor does the planar study).
///
/// Not met yet, so ignored (`cargo test -p stack-tests --test stack_2d_robot -- --ignored`):
/// measured with the release binaries, the stack's planar robot on robot.toml stopped hopping
/// after 9 of the 30 hops (28666 cycles, no fault; in a debug run the 0.5 s drive watchdog
/// tripped first, AxisError 0x800, under a load average of 8), while `hopper study 2d` on the
/// same profile hops all 37 (AE 58.6 %). Why the two part is not found yet.
#[test]
#[ignore = "the planar stack on robot.toml stops after 9 hops where study 2d hops all 37"]
fn the_planar_robot_on_the_robot_profile_matches_the_in_process_study() {
    common::namespace("stack2d-robot");
    let bins = common::binaries();
    let label = "stack_2d robot.toml";
    let (cfg, spec) = common::planar::study_2d_stack("stack2d-robot", "robot");
    let (report, _) = common::run_stack(label, &spec, &bins, Duration::from_secs(240));
    let reference = common::planar::in_process_on(&cfg, common::HOPS, Profile::robot().nominal());
    for (i, (h, r)) in report.hops.iter().zip(&reference.hops).enumerate() {
        eprintln!(
            "hop {i:2}: desired {:.4}  achieved {:.6} / {:.6} ({:+.3} mm)",
            h.record.desired_apex_m,
            h.record.achieved_apex_m,
            r.achieved_apex_m,
            1e3 * (h.record.achieved_apex_m - r.achieved_apex_m),
        );
    }
    let (multi, single) = (report.ae_pct(common::HOPS), reference.ae_pct());
    eprintln!(
        "{label}: AE stack {multi:.4} %, in-process {single:.4} %, in-process forward speed {:.4} m/s",
        reference.mean_forward_speed_m_per_s()
    );
    common::assert_ae_within(label, multi, single, 0.1);
}
