//! The planar robot on the stack on config/realism/robot.toml against `hopper study 2d` on the
//! same profile. Its own test binary: the IPC namespace is per process.
#![allow(clippy::unwrap_used)]

mod common;

use plant_sim::realism::Profile;
use std::time::Duration;

/// The planar robot on config/realism/robot.toml (the drives, their PLL estimates, the bus, the
/// mechanics and the compliant floor) on the stack against the in-process loop on the same
/// profile (`hopper study 2d --corrected --realism`'s, with the foot sink learned as the stack's
/// planner learns it): the same robot in both, so the AE should agree within the 0.1 pp the
/// realism issue asks for (hopperd-2d.toml runs no observer, nor does the planar study).
///
/// Ignored (`cargo test -p stack-tests --test stack_2d_robot -- --ignored`): on this profile the
/// planar controller is chaotic, so the two cannot agree. Measured (release binaries, lock-step;
/// docs/realism.md "Not built yet" has the trace): in process a start apex 1 nm higher moves the
/// 30-hop AE from 44.5 % to 50.0 % and 100 nm makes the leg fall in hop 11; the learned sink's
/// run falls in hop 12 (92.9 %); the stack's leg falls over in hop 9 (AE 52.2 % over 9 hops),
/// after which hopper-sim's plant stands still and the test waits out its 240 s. Since hopperd
/// places the leg armed in the air, as the loop does from its first sample, the stack repeats
/// run to run and its first four hops are the loop's within 3 mm; from hop 5 on they part as
/// the loop parts from itself. What the test used to show, the stack "stopping with no fault"
/// after 9 hops and the reference never returning, was a cascade of the plant's (a rising foot
/// landed at once at an apex), fixed in `Plant::next_step`. What would make it pass: a planar
/// controller stable on this profile (an observer; without `[sensing]` study 2d is at 5.07 %).
#[test]
#[ignore = "the planar controller is chaotic on robot.toml (1 nm of start apex moves its AE 5 pp; the stack's leg falls in hop 9)"]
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
