//! Online identification with the apex trim beside it on the stack, as hopper-planner runs by
//! default (`--identify on`), under hopperd's default FF horizon (receding for the FF alone,
//! one-shot under the EFL), in lock-step with hopper-sim on config/realism/robot.toml from a
//! wrong friction, against the in-process identifying run on the planner's inputs. Its own test
//! binary: the IPC namespace is per process.
#![allow(clippy::unwrap_used)]

mod common;

use common::identify::{on_published_inputs, setup, state_dir_with_wrong_belief};
use control::controller::ControllerKind;
use control::receding::Receding;
use plant_sim::closed_loop::Replan;
use std::time::Duration;
use studies::closed_loop::{ReplanChoice, apex_trim_for, sink_weight_for};
use studies::identify::ae_from_pct;

fn check(kind: ControllerKind, from_hop: usize, bound_pct: f64) {
    common::namespace("identify-trim");
    let test = format!("identify-trim-{}", kind.name());
    let bins = common::binaries();
    let label = format!("identify+trim robot.toml {}", kind.name());
    let dir = state_dir_with_wrong_belief(&test);
    let (mut spec, realism) = common::robot_profile_spec(&test, kind);
    spec.planner_args = [
        "--identify",
        "on",
        "--state-dir",
        &dir.display().to_string(),
    ]
    .map(String::from)
    .to_vec();
    let (report, _) = common::run_stack(&label, &spec, &bins, Duration::from_secs(300));
    let (mut setup, schedule) = setup(kind, realism);
    // hopperd's default horizon (receding for the FF alone), the trim, and the foot sink as
    // the planner's default has it beside the trim.
    setup.replan = ReplanChoice::Auto(Replan::Receding(Receding::default()));
    setup.apex_trim = apex_trim_for(&realism, true);
    setup.sink_weight = sink_weight_for(&realism, control::footing::sink_learned(None, true));
    let published =
        on_published_inputs(&setup, &schedule, kind, common::identify::planner_lead_s());
    for (i, h) in report.hops.iter().enumerate() {
        eprintln!(
            "hop {:2}: stack {:7.3} %  in process {:7.3} %",
            i + 1,
            100.0 * h.record.relative_error(),
            100.0 * published.result.hops[i].relative_error()
        );
    }
    let stack = ae_from_pct(&report.run_result(), from_hop);
    let in_process = ae_from_pct(&published.result, from_hop);
    eprintln!("{label}: AE from hop {from_hop}: stack {stack:.4} %, in process {in_process:.4} %");
    eprintln!("planner: {:?}", report.planner_stats());
    // Over the hops within its 0.1 pp (measured: FF 0.274 % against 0.278 % from hop
    // 11, FF+EFL 0.243 % against 0.313 % from hop 6), since the in-process observer takes each
    // plan's belief when hopperd's does (at the plan, not at the apex the estimate is adopted
    // at: 0.398 against 0.241 % and 0.777 against 0.633 % before) and the estimator reads the
    // positions as the drives report them, its modelled current through their PLL ...
    common::assert_ae_within(&label, stack, in_process, 0.1);
    // ... and within `bound_pct` (untrimmed the one-shot FF's identification was 4.6 %).
    assert!(stack < bound_pct, "{label}: {stack} %");
    let planner = report.planner_stats().unwrap();
    assert!(planner["model_rebuilds"].as_u64().unwrap() > 0, "{planner}");
    assert!(
        planner["apex_trim_hops"].as_u64().unwrap() > 20,
        "{planner}"
    );
    assert_eq!(planner["model_resets"], 0, "{planner}");
    let hopperd = common::clean_hopperd_stats(&report, &label);
    assert_eq!(hopperd["faults"], 0, "{hopperd}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The FF alone within the 1 % from hop 11, FF+EFL within its 0.5 % from hop 6
/// (measured 0.274 % and 0.243 %), both within its 0.1 pp of in-process. One test, the two
/// stacks one after the other: the file's IPC namespace is its process's.
///
/// The FF alone parted from in-process at hop 3 (0.35 % against 0.98 %; from hop 11 0.386
/// against 0.278 %) until the planner's estimator modelled the current from each cycle's
/// command as sent (hopper/state's `u_prev_a`): in lock-step a sample goes out before the plan
/// awaited in its cycle replaces its command, which for the receding FF is 28 cycles a stance,
/// and the first windows' friction, ill-conditioned, took that up (b1 6.02 against 2.89 N·s/m
/// at stance 3).
#[test]
fn identifying_with_the_trim_on_the_stack_matches_in_process() {
    check(ControllerKind::Ff, 11, 1.0);
    check(ControllerKind::FfEfl, 6, 0.5);
}
