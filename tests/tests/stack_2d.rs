//! The planar (2D) robot on the stack: hopper-sim (the planar plant, the leg-angle drive and the
//! boom encoder emulated), hopper-planner (corrected target) and hopperd (leg-angle law in flight,
//! passive leg in stance) as three processes over a shm bus, lock-step, on config/hopperd-2d.toml
//! over the study schedule. It hops forward at about the in-process study's speed, and its apexes
//! and AE are those of `hopper study 2d --corrected` (same schedule, seed, start and terrain).
#![allow(clippy::unwrap_used)]

mod common;

use control::HopperConfig;
use control::planar::controller::{EnergyTarget, PlanarController};
use launcher::{Stack, StackSpec};
use plant_sim::Terrain;
use plant_sim::closed_loop::{LoopSettings, RunResult, run_apex_schedule};
use plant_sim::realism::{Profile, Realism};
use std::path::PathBuf;
use std::time::Duration;

/// Hops compared (the study schedule has 37; the issue asks for ≥ 10).
const HOPS: usize = 30;

const HOPPERD_2D: &str = include_str!("../../config/hopperd-2d.toml");
const MODEL_2D: &str = include_str!("../../config/hopper-2d.toml");
const CAN_2D: &str = include_str!("../../config/can-2d.toml");

/// config/hopperd-2d.toml and the files it names in a directory of this test's own, with the
/// simulated drive watchdog at 0.5 s instead of 50 ms (lock-step stands still while hopperd is
/// silent, but the watchdog runs on the wall clock, and a shared VM stalls processes for 50 ms
/// at times: tests/tests/lockstep.rs does the same for 1D). Nothing else changes.
fn tolerant_2d_config() -> PathBuf {
    let dir = std::env::temp_dir().join(format!("stack-2d-{}-config", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let can = launcher::config::relaxed_can(CAN_2D, 0.5).unwrap();
    std::fs::write(dir.join("hopperd-2d.toml"), HOPPERD_2D).unwrap();
    std::fs::write(dir.join("hopper-2d.toml"), MODEL_2D).unwrap();
    std::fs::write(dir.join("can-2d.toml"), can).unwrap();
    dir.join("hopperd-2d.toml")
}

/// `hopper study 2d --corrected` in process over the first `n` hops of the study schedule.
fn in_process(cfg: &HopperConfig, n: usize) -> RunResult {
    in_process_on(cfg, n, Realism::IDEAL)
}

/// `hopper study 2d --corrected --realism` on `realism`'s robot (its touchdown and lift-off
/// detected as hopperd does on a realistic profile, no observer: hopperd-2d.toml has none).
fn in_process_on(cfg: &HopperConfig, n: usize, realism: Realism) -> RunResult {
    let (initial_apex_m, apex_m) = common::study_schedule();
    let (params, flight) = (cfg.planar_params().unwrap(), cfg.planar.unwrap().flight);
    let controller = PlanarController::new(
        &params,
        cfg.limits,
        &cfg.efl,
        flight,
        EnergyTarget::Corrected,
    )
    .unwrap();
    let settings = LoopSettings {
        control_period_s: cfg.sim.control_period_s,
        start_apex_m: initial_apex_m,
        terrain: Terrain::new(cfg.sim.seed, cfg.sim.terrain_amplitude_m).unwrap(),
        realism,
        detection: studies::closed_loop::detection(&realism),
        observer: None,
    };
    run_apex_schedule(cfg, &controller, &apex_m[..n], &settings).unwrap()
}

#[test]
fn the_planar_robot_hops_forward_on_the_stack_as_in_process() {
    common::namespace("stack2d");
    let bins = common::binaries();
    let cfg = control::config::parse_config(MODEL_2D, "config/hopper-2d.toml").unwrap();
    let mut spec = StackSpec::new(&common::bus("stack2d"));
    spec.config = Some(tolerant_2d_config());
    spec.schedule = Some(common::study_schedule_file("stack2d"));
    spec.seed = Some(cfg.sim.seed);
    spec.start_apex_m = Some(common::study_schedule().0);
    spec.realism = Some("ideal".into());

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
    let reference = in_process(&cfg, HOPS);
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

/// The planar robot on config/realism/robot.toml (the drives, their PLL estimates, the bus, the
/// mechanics and the compliant floor) on the stack against `hopper study 2d --realism` on the
/// same profile: the same robot in both, so the AE agrees within the 0.1 pp the realism issue
/// asks for (hopperd-2d.toml runs no observer, nor does the planar study).
#[test]
fn the_planar_robot_on_the_robot_profile_matches_the_in_process_study() {
    common::namespace("stack2d-robot");
    let bins = common::binaries();
    let cfg = control::config::parse_config(MODEL_2D, "config/hopper-2d.toml").unwrap();
    let label = "stack_2d robot.toml";
    let mut spec = StackSpec::new(&common::bus("stack2d-robot"));
    spec.config = Some(tolerant_2d_config());
    spec.schedule = Some(common::study_schedule_file("stack2d-robot"));
    spec.seed = Some(cfg.sim.seed);
    spec.start_apex_m = Some(common::study_schedule().0);
    spec.realism = Some("robot".into());
    let (report, _) = common::run_stack(label, &spec, &bins, Duration::from_secs(240));
    let reference = in_process_on(&cfg, HOPS, Profile::robot().nominal());
    for (i, (h, r)) in report.hops.iter().zip(&reference.hops).enumerate() {
        eprintln!(
            "hop {i:2}: desired {:.4}  achieved {:.6} / {:.6} ({:+.3} mm)",
            h.record.desired_apex_m,
            h.record.achieved_apex_m,
            r.achieved_apex_m,
            1e3 * (h.record.achieved_apex_m - r.achieved_apex_m),
        );
    }
    let (multi, single) = (report.ae_pct(HOPS), reference.ae_pct());
    eprintln!(
        "{label}: AE stack {multi:.4} %, in-process {single:.4} %, in-process forward speed {:.4} m/s",
        reference.mean_forward_speed_m_per_s()
    );
    common::assert_ae_within(label, multi, single, 0.1);
}
