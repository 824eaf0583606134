//! The receding FF on the stack: hopperd marks the samples to re-solve from, hopper-planner
//! answers each with a plan from that cycle, hopperd follows it; in lock-step on
//! config/realism/robot.toml against the in-process study's receding FF. Its own test binary:
//! the IPC namespace is per process.
#![allow(clippy::unwrap_used)]

mod common;

use control::controller::ControllerKind;
use control::receding::Receding;
use plant_sim::closed_loop::Replan;
use std::time::Duration;

/// The FF alone (hopperd.toml's `ff_horizon = "auto"` recedes for it) on the robot profile, the
/// stack against `hopper study apex --controller ff` (receding by default there too): the same
/// re-solves in the same cycles, so the AE over 30 hops agrees within the 0.1 pp issue 13 asks
/// for, and far below the one-shot FF's (measured on the stack: 1.648 % receding against
/// 1.664 % in process, and 32.9 % one-shot).
#[test]
fn the_receding_ff_on_the_stack_matches_the_in_process_study() {
    common::namespace("receding-stack");
    let bins = common::binaries();
    let kind = ControllerKind::Ff;
    let label = "receding FF, lock-step robot.toml";
    let (spec, realism) = common::robot_profile_spec("receding-stack", kind);
    let (report, _) = common::run_stack(label, &spec, &bins, Duration::from_secs(240));
    let replan = Replan::Receding(Receding::default());
    let reference = common::in_process_replanning(kind, common::HOPS, realism, replan);
    common::print_hops(&report, &reference);
    let (multi, single) = (report.ae_pct(common::HOPS), reference.ae_pct());
    eprintln!("{label}: AE multi-process {multi:.6} %, in-process {single:.6} %");
    common::assert_ae_within(label, multi, single, 0.1);
    assert!(
        multi < 5.0,
        "{label}: {multi} %: the one-shot FF's is ≈ 33 %"
    );
    let hopperd = common::clean_hopperd_stats(&report, label);
    // Every re-solve asked for was answered and followed; none was stale or failed.
    let applied = hopperd["replans_applied"].as_u64().unwrap();
    let per_stance = applied as f64 / common::HOPS as f64;
    eprintln!("{label}: {applied} re-solves followed ({per_stance:.1} per stance)");
    // Measured: 858 over 30 stances (28.6 each: from 20 ms every 5 ms of a ≈ 0.18 s stance).
    assert!(per_stance >= 10.0, "{hopperd}");
    assert_eq!(hopperd["replans_stale"], 0, "{hopperd}");
    assert_eq!(hopperd["replans_failed"], 0, "{hopperd}");
    let planner = report
        .planner_stats()
        .expect("the planner's --stats-json line");
    assert_eq!(planner["replans"].as_u64(), Some(applied), "{planner}");
}
