//! Online identification on the stack: hopper-planner `--identify on --trim-apex off`, starting
//! from a saved belief with the wrong friction, in lock-step with hopper-sim on
//! config/realism/robot.toml, against the in-process identifying study from the same belief (and
//! the same belief without learning). Its own test binary: the IPC namespace is per process.
#![allow(clippy::unwrap_used)]

mod common;

use common::identify::{
    WRONG_B1_N_S_PER_M, on_published_inputs, setup, state_dir_with_wrong_belief, wrong_belief,
};
use control::controller::ControllerKind;
use control::identified::{FILE_NAME, Identified};
use plant_sim::closed_loop::run_apex_schedule;
use std::time::Duration;
use studies::closed_loop::loop_settings;
use studies::identify::{ae_from_pct, learn};

#[test]
fn a_wrong_friction_is_learned_on_the_stack_as_in_process() {
    common::namespace("identify-stack");
    let bins = common::binaries();
    let kind = ControllerKind::Ff;
    let label = "identify robot.toml ff";
    let dir = state_dir_with_wrong_belief("identify-stack");
    let (mut spec, realism) = common::robot_profile_spec("identify-stack", kind);
    // Without the apex trim: this is the estimator's test, on the planner's inputs against the
    // study's, and the trim's feedback on the outcome would blur it (identification with the
    // trim, the default: tests/tests/identify_trim_stack.rs).
    spec.planner_args = [
        "--identify",
        "on",
        "--trim-apex",
        "off",
        "--state-dir",
        &dir.display().to_string(),
    ]
    .map(String::from)
    .to_vec();
    // The one-shot FF, whose wrong friction the identification has to put right (the receding
    // FF, hopperd's default for the FF alone, absorbs a wrong friction by itself; identifying
    // under it is measured in docs/realism.md).
    spec.ff_horizon = Some(control::receding::FfHorizon::OneShot);
    let (report, _) = common::run_stack(label, &spec, &bins, Duration::from_secs(300));

    let (setup, schedule) = setup(kind, realism);
    // The study's identifying run (the drive's measured positions and actual current) ...
    let learning = learn(&setup, &schedule, kind, wrong_belief()).unwrap();
    let cfg = setup.cfg;
    // ... the same on what the planner reads on hopper/state, with its estimator ...
    let published =
        on_published_inputs(&setup, &schedule, kind, common::identify::planner_lead_s());
    let wrong_controller = setup.controller(kind, &wrong_belief()).unwrap();
    let settings = loop_settings(&setup, &schedule).unwrap();
    // ... and the wrong belief without learning.
    let fixed = run_apex_schedule(&cfg, &wrong_controller, &schedule.apex_m, &settings).unwrap();

    let ae =
        |r: &plant_sim::closed_loop::RunResult, i: usize| 100.0 * r.hops[i].relative_error().abs();
    let (mut worst_study_pp, mut worst_published_pp) = (0.0f64, 0.0f64);
    for (i, h) in report.hops.iter().enumerate() {
        let stack = 100.0 * h.record.relative_error().abs();
        let (study, same, without) = (
            ae(&learning.result, i),
            ae(&published.result, i),
            ae(&fixed, i),
        );
        worst_study_pp = worst_study_pp.max((stack - study).abs());
        worst_published_pp = worst_published_pp.max((stack - same).abs());
        let est = &published.estimates[i];
        eprintln!(
            "hop {:2}: AE stack {stack:7.3} %  in process on hopper/state's inputs {same:7.3} %  \
             study (drive's inputs) {study:7.3} %  not learning {without:7.3} %   in-process f1 \
             {:.3} b1 {:.3}",
            i + 1,
            est.f1_n,
            est.b1_n_s_per_m,
        );
    }
    let stack_tail = ae_from_pct(&report.run_result(), 11);
    let published_tail = ae_from_pct(&published.result, 11);
    let learning_tail = ae_from_pct(&learning.result, 11);
    let fixed_tail = ae_from_pct(&fixed, 11);
    eprintln!(
        "{label}: AE from hop 11: stack {stack_tail:.3} %, in process on hopper/state's inputs \
         {published_tail:.3} %, study {learning_tail:.3} %, not learning {fixed_tail:.3} %; worst \
         per-hop difference of the stack from the first {worst_published_pp:.3} pp, from the \
         study {worst_study_pp:.3} pp"
    );
    eprintln!("planner: {:?}", report.planner_stats());
    assert_eq!(report.hops.len(), common::HOPS);
    // Learning pays on the stack: from hop 11 the apex error is well below the same belief's
    // without learning (measured: see docs/realism.md).
    assert!(
        stack_tail < 0.5 * fixed_tail,
        "{label}: {stack_tail} % against {fixed_tail} % without learning"
    );
    // ... and is the in-process identifying run's on the same inputs, and the study's, over hops
    // 11–30 within the 0.1 pp each (measured: the stack 4.402 %, in process on its
    // inputs 4.361 %, the study 4.331 %; 4.450 % on the stack until the planner modelled the
    // touchdown cycle's current from the command as sent, hopper/state's `u_prev_a`, not the
    // one its sample went out with before the plan; before the modelled current went through
    // the drives' PLL 4.673, 4.521 and 4.600 %). Untrimmed, the one-shot FF carries each apex's
    // small difference (f32 frames, a touchdown a sample apart) into the next touchdown, each
    // hop within 1 pp (measured 0.41 pp at most, 0.86 before `u_prev_a`). The planner takes its
    // modelled current common::identify::planner_lead_s() back, as late as the drive's
    // (without it the stack was 0.32 pp worse in process: docs/realism.md); the three hops
    // before the first estimate is adopted to 0.05 pp (measured 0.023).
    common::assert_ae_within(label, stack_tail, published_tail, 0.1);
    common::assert_ae_within(label, stack_tail, learning_tail, 0.1);
    assert!(worst_published_pp < 1.0, "{label}: {worst_published_pp} pp");
    for i in 0..3 {
        let d = 100.0 * report.hops[i].record.relative_error().abs() - ae(&published.result, i);
        assert!(d.abs() < 0.05, "{label}: hop {}: {d} pp", i + 1);
    }
    let hopperd = common::clean_hopperd_stats(&report, label);
    assert_eq!(hopperd["faults"], 0, "{hopperd}");
    let planner = report.planner_stats().unwrap();
    assert_eq!(planner["invalid_plans"], 0, "{planner}");
    assert!(planner["model_rebuilds"].as_u64().unwrap() > 0, "{planner}");
    assert_eq!(planner["model_resets"], 0, "{planner}");
    // The planner saved its estimate on the clean stop: γ and b1 nearer the truth than the start
    // (f1 is the least well seen on this robot: docs/realism.md).
    let text = std::fs::read_to_string(dir.join(FILE_NAME)).unwrap();
    let saved = Identified::parse(
        &text,
        FILE_NAME,
        &control::identify::EstimatorParams::DEFAULT.bounds_for(&cfg.model),
    )
    .unwrap();
    let truth = studies::identify::truth(&cfg.model, &realism);
    eprintln!("saved: {saved:?}; truth γ {:.3}", truth.gamma_n_per_a);
    assert!(saved.windows > 0, "{saved:?}");
    assert!(
        (saved.gamma_n_per_a - truth.gamma_n_per_a).abs()
            < (cfg.model.gamma_n_per_a - truth.gamma_n_per_a).abs()
            && (saved.b1_n_s_per_m - truth.b1_n_s_per_m).abs()
                < (WRONG_B1_N_S_PER_M - truth.b1_n_s_per_m).abs(),
        "{saved:?}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
