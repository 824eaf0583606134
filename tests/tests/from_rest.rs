//! A start from standstill, three processes over a shm bus in lock-step: hopper-sim stands the
//! robot at rest on its foot (`--from-rest`), hopperd arms it and, still for 0.2 s, begins a
//! launch stance (`--launch-from-rest`), hopper-planner plans it from the resting state
//! (control::launch), and the schedule is control::launch::pump_up_m's pump-up into the study
//! schedule. The hops count from the first flight: stance 1 is the launch, every stance is
//! planned, and the AE over the first 10 hops (pump-up included) is at most 1 % on the
//! idealised robot.
#![allow(clippy::unwrap_used)]

mod common;

use control::HopperConfig;
use control::controller::ControllerKind;
use launcher::StackSpec;
use std::time::Duration;

const FROM_REST_HOPS: usize = 10;

#[test]
fn the_robot_starts_from_rest_and_hops_the_schedule() {
    common::namespace("from-rest");
    let bins = common::binaries();
    let c = HopperConfig::HOPPER_C;
    let (_, study) = common::study_schedule();
    let ramp = control::launch::pump_up_m(&c.model, c.limits, study[0], c.sim.terrain_amplitude_m)
        .unwrap();
    let apex_m: Vec<f64> = ramp.iter().chain(&study).copied().collect();
    let file = std::env::temp_dir().join(format!("from-rest-{}.toml", std::process::id()));
    let list: Vec<String> = apex_m.iter().map(f64::to_string).collect();
    std::fs::write(&file, format!("apex_m = [{}]\n", list.join(", "))).unwrap();

    let mut spec = common::study_spec(
        StackSpec::new(&common::bus("from-rest")),
        ControllerKind::FfEfl,
    );
    spec.config = Some(common::tolerant_config("from-rest", 5, 0.5));
    spec.schedule = Some(file.clone());
    spec.from_rest = true;
    let (report, wall) = common::try_run_stack_n(
        "from rest",
        &spec,
        &bins,
        FROM_REST_HOPS,
        Duration::from_secs(240),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    std::fs::remove_file(&file).unwrap();

    for (i, h) in report.hops.iter().take(FROM_REST_HOPS).enumerate() {
        eprintln!(
            "hop {:2} stance {:2}: desired {:.4} m, achieved {:.4} m, u_ff {:.3} A",
            i + 1,
            h.stance_id,
            h.record.desired_apex_m,
            h.record.achieved_apex_m,
            h.record.u_ff_a
        );
        assert_eq!(h.stance_id, i as u64 + 1, "the hops count from the launch");
        assert!((h.record.desired_apex_m - apex_m[i]).abs() < 1e-12);
        assert!(
            h.planned && !h.record.fallback,
            "stance {} without its plan",
            h.stance_id
        );
    }
    let ae = report.ae_pct(FROM_REST_HOPS);
    eprintln!(
        "from rest: {} pump-up stances, AE {ae:.5} % over {FROM_REST_HOPS} hops, {wall:.1?}",
        ramp.len()
    );
    assert!(ae <= 1.0, "AE {ae} % from rest");
    let hopperd = common::clean_hopperd_stats(&report, "from rest");
    assert_eq!(hopperd["plan_fallbacks"], 0, "{hopperd}");
}
