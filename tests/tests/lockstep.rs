//! hopper-sim + hopper-planner + hopperd as three processes over a shm bus, lock-step, 30 hops of
//! the study schedule: the apex AE equals the in-process study's (`hopper study apex`, same seed,
//! start apex and terrain) within 0.1 percentage point, with 0 deadline misses.
#![allow(clippy::unwrap_used)]

mod common;

use control::controller::ControllerKind;
use launcher::{Stack, StackSpec, Timing};
use std::time::{Duration, Instant};

#[test]
fn lockstep_ffefl_reproduces_the_in_process_study() {
    common::namespace("lockstep");
    let bins = common::binaries();
    let kind = ControllerKind::FfEfl;
    let (initial_apex_m, _) = common::study_schedule();
    let mut spec = StackSpec::new(&common::bus("lockstep"));
    spec.timing = Timing::Lockstep;
    spec.controller = Some(kind);
    spec.schedule = Some(common::workspace_file("config/study-apex.toml"));
    spec.seed = Some(control::HopperConfig::HOPPER_C.sim.seed);
    spec.start_apex_m = Some(initial_apex_m);

    let t = Instant::now();
    let mut stack = Stack::start(&spec, &bins).unwrap();
    let waited = stack.wait_for_hops(
        common::HOPS,
        Duration::from_secs(240),
        Duration::from_secs(5),
        &mut |p| {
            eprintln!(
                "lockstep: {} / {} hops after {:.1?}",
                p.hops.len(),
                p.want,
                p.elapsed
            )
        },
    );
    let report = stack.stop();
    if let Err(e) = waited {
        panic!(
            "{e}\nhopperd stderr:\n{}\nplanner stderr:\n{}\nsim stderr:\n{}",
            report.hopperd.as_ref().map_or("", |c| &c.stderr_tail),
            report.planner.as_ref().map_or("", |c| &c.stderr_tail),
            report.sim.as_ref().map_or("", |c| &c.stderr_tail),
        );
    }
    let wall = t.elapsed();

    let reference = common::in_process(kind, common::HOPS);
    let multi = report.ae_pct(common::HOPS);
    let single = reference.ae_pct();
    for (i, (h, r)) in report.hops.iter().zip(&reference.hops).enumerate() {
        eprintln!(
            "hop {i:2}: stance {:2} desired {:.4} / {:.4}  achieved {:.6} / {:.6}  ground {:+.5} / {:+.5}  u_ff {:.3} / {:.3}{}",
            h.stance_id,
            h.record.desired_apex_m,
            r.desired_apex_m,
            h.record.achieved_apex_m,
            r.achieved_apex_m,
            h.record.ground_m,
            r.ground_m,
            h.record.u_ff_a,
            r.u_ff_a,
            if h.planned { "" } else { "  (no plan)" }
        );
    }
    let hopperd = report.hopperd_stats().expect("hopperd's --stats-json line");
    eprintln!("hopperd: {hopperd}");
    eprintln!("planner: {:?}", report.planner_stats());
    eprintln!(
        "AE multi-process {multi:.6} %, in-process {single:.6} %, wall {wall:.1?} for {} hops",
        common::HOPS
    );
    // The same hops: each desired apex is the schedule's (the plan's target is hopperd's).
    for (h, r) in report.hops.iter().zip(&reference.hops) {
        assert!((h.record.desired_apex_m - r.desired_apex_m).abs() < 1e-12);
        assert!(h.planned, "stance {} ran without a plan", h.stance_id);
    }
    assert!(
        (multi - single).abs() <= 0.1,
        "AE {multi} % multi-process vs {single} % in-process"
    );
    assert_eq!(hopperd["deadline_misses"], 0, "{hopperd}");
    assert_eq!(hopperd["plan_fallbacks"], 0, "{hopperd}");
    assert!(hopperd["plans_applied"].as_u64().unwrap() >= common::HOPS as u64);
}
