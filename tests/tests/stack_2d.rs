//! The planar (2D) robot on the stack: hopper-sim (the planar plant, the leg-angle drive and the
//! boom encoder emulated), hopper-planner (corrected target) and hopperd (leg-angle law in flight,
//! passive leg in stance) as three processes over a shm bus, lock-step, on config/hopperd-2d.toml
//! over the study schedule. It hops forward at about the in-process study's speed, and its apexes
//! and AE are those of `hopper study 2d --corrected` (same schedule, seed, start and terrain).
#![allow(clippy::unwrap_used)]

mod common;

use launcher::Stack;
use std::time::Duration;

/// Hops compared (the study schedule has 37; the issue asks for ≥ 10).
const HOPS: usize = 30;

#[test]
fn the_planar_robot_hops_forward_on_the_stack_as_in_process() {
    common::namespace("stack2d");
    let bins = common::binaries();
    let (cfg, spec) = common::planar::study_2d_stack("stack2d", "ideal");

    let mut stack = Stack::start(&spec, &bins).unwrap();
    let waited = stack.wait_for_hops(
        HOPS,
        Duration::from_secs(240),
        Duration::from_secs(5),
        &mut |p| {
            eprintln!(
                "stack2d: {} / {} hops after {:.1?}",
                p.hops.len(),
                p.want,
                p.elapsed
            )
        },
    );
    let last = stack.collector().last_state().copied();
    let report = stack.stop();
    if let Err(e) = waited {
        panic!("{e}\n{}", common::stderr_of(&report));
    }
    let last = last.expect("a state sample");
    let reference = common::planar::in_process(&cfg, HOPS);
    assert_eq!(
        reference.stalled_at, None,
        "the in-process run made every hop"
    );

    let mut max_apex_diff_m: f64 = 0.0;
    for (i, (h, r)) in report.hops.iter().zip(&reference.hops).enumerate() {
        let d = h.record.achieved_apex_m - r.achieved_apex_m;
        max_apex_diff_m = max_apex_diff_m.max(d.abs());
        eprintln!(
            "hop {i:2}: desired {:.4} / {:.4}  achieved {:.6} / {:.6} ({:+.3} mm)  ground {:+.5} / {:+.5}  u_ff {:.3} / {:.3}",
            h.record.desired_apex_m,
            r.desired_apex_m,
            h.record.achieved_apex_m,
            r.achieved_apex_m,
            1e3 * d,
            h.record.ground_m,
            r.ground_m,
            h.record.u_ff_a,
            r.u_ff_a,
        );
        assert!(
            (h.record.desired_apex_m - r.desired_apex_m).abs() < 1e-12,
            "hop {i}"
        );
        assert!(
            (h.record.ground_m - r.ground_m).abs() < 1e-4,
            "hop {i}: another step"
        );
        assert!(
            h.planned && !h.record.fallback,
            "stance {} ran without its plan",
            h.stance_id
        );
    }
    let multi = report.ae_pct(HOPS);
    let single = reference.ae_pct();
    // Forward: the boom's x over hopperd's time since its first cycle (x = 0 there).
    let speed = last.x_m / last.t_s;
    let speed_ref = reference.mean_forward_speed_m_per_s();
    let xdot_r = cfg.planar.unwrap().flight.xdot_ref_m_per_s;
    eprintln!(
        "AE stack {multi:.4} %, in-process {single:.4} %; largest apex difference {:.3} mm; \
         forward speed {speed:.4} m/s (x {:.3} m at t {:.3} s), in-process {speed_ref:.4} m/s, ẋ_r {xdot_r} m/s",
        1e3 * max_apex_diff_m,
        last.x_m,
        last.t_s
    );
    eprintln!("hopperd: {:?}", report.hopperd_stats());
    // It hops forward at about ẋ_r: eq. (17) with K = 0.4 settles ≈ 0.06 m/s above it
    // (docs/model-2d.md), so the band is ẋ_r ± 0.1 m/s, and the speed is the study's.
    assert!(
        (speed - xdot_r).abs() < 0.1,
        "forward speed {speed} m/s, ẋ_r {xdot_r}"
    );
    assert!(
        (speed - speed_ref).abs() < 0.02,
        "{speed} vs {speed_ref} m/s in process"
    );
    // The same hops as in process. What differs: f32 on the wire, the plan's table instead of the
    // closed form, the idle cycles before arming, and the touchdown sample the planner plans
    // from (hopperd's 2 mm compression threshold, where θ and θ̇ have moved on: u_FF ≈ 0.6 %
    // higher). Measured (debug and release alike): largest apex difference 0.11 mm, AE 0.436 %
    // vs 0.433 %; the limits leave 5× and 20× of margin and still catch a wrong hip torque,
    // ground or target (the naive target alone makes AE 10 %, docs/model-2d.md §8).
    assert!(max_apex_diff_m < 0.5e-3, "{max_apex_diff_m} m");
    common::assert_ae_within("stack_2d", multi, single, 0.05);
    let hopperd = common::clean_hopperd_stats(&report, "stack_2d");
    assert_eq!(hopperd["faults"], 0, "{hopperd}");
}
