//! Two measures against the compliant floor and the unmodelled actuator, in the closed loop on
//! the robot profile: the learned foot sink (control::footing) and the receding FF.

#![allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report

use control::HopperConfig;
use control::controller::{Controller, ControllerKind};
use control::footing::PadSink;
use control::observer::ObserverParams;
use plant_sim::Terrain;
use plant_sim::closed_loop::{Detection, LoopSettings, Replan, RunResult, run_apex_schedule};
use plant_sim::realism::{Profile, Realism};

const CFG: HopperConfig = HopperConfig::HOPPER_C;
/// From config/study-apex.toml's start: climbs, a hold and descents.
const SCHEDULE: [f64; 10] = [
    0.674, 0.714, 0.754, 0.784, 0.784, 0.739, 0.704, 0.674, 0.674, 0.674,
];
const RECEDING: Replan = Replan::Receding(control::receding::Receding {
    after_s: 0.020,
    every_s: 0.005,
    until_remaining_s: 0.020,
});

/// `kind` on `realism`, observed and detected as hopperd does.
fn run(kind: ControllerKind, realism: Realism, replan: Replan, sink: bool) -> RunResult {
    let c = Controller::new(kind, &CFG.model, CFG.limits, &CFG.efl, false).unwrap();
    let settings = LoopSettings {
        control_period_s: CFG.sim.control_period_s,
        start_apex_m: 0.634,
        terrain: Terrain::new(7, 0.01).unwrap(),
        realism,
        detection: Detection::Compression {
            touchdown_m: 0.002,
            liftoff_m: 0.0005,
        },
        observer: Some(ObserverParams::DEFAULT),
        replan,
        sink_weight: sink.then_some(PadSink::DEFAULT_WEIGHT),
        apex_trim: None,
    };
    run_apex_schedule(&CFG, &c, &SCHEDULE, &settings).unwrap()
}

/// Mean signed apex error from hop `from` on, in metres.
fn bias_m(r: &RunResult, from: usize) -> f64 {
    let hops = &r.hops[from..];
    hops.iter()
        .map(|h| h.achieved_apex_m - h.desired_apex_m)
        .sum::<f64>()
        / hops.len() as f64
}

#[test]
fn planning_on_the_ground_as_read_overshoots_and_the_learned_sink_takes_it_out() {
    let robot = Profile::robot().nominal();
    let read = run(ControllerKind::FfEfl, robot, Replan::Off, false);
    let learned = run(ControllerKind::FfEfl, robot, Replan::Off, true);
    // The foot has sunk into its pad when touchdown is detected: the plan's ground is low, so
    // the apex it aims at is high.
    assert!(bias_m(&read, 2) > 0.002, "{} m", bias_m(&read, 2));
    assert!(
        bias_m(&learned, 2).abs() < 0.3 * bias_m(&read, 2),
        "{} m against {} m",
        bias_m(&learned, 2),
        bias_m(&read, 2)
    );
    assert!(learned.ae_pct() < 0.5 * read.ae_pct());
    // The planned ground is raised by the sink (≈ 3–4 mm) from the second stance on.
    let raised_m = learned.hops[5].ground_m - read.hops[5].ground_m;
    assert!((0.002..0.006).contains(&raised_m), "{raised_m} m");
}

#[test]
fn on_a_rigid_floor_the_learned_sink_changes_next_to_nothing() {
    let mut rigid = Profile::robot().nominal();
    rigid.ground.enabled = false;
    let read = run(ControllerKind::FfEfl, rigid, Replan::Off, false);
    let learned = run(ControllerKind::FfEfl, rigid, Replan::Off, true);
    // What is learned is the scatter of the touchdown reading (the observer's hip just after
    // the impact, tenths of a millimetre), not a sink.
    for (a, b) in read.hops.iter().zip(&learned.hops) {
        assert!((a.ground_m - b.ground_m).abs() < 1e-3, "{a:?} {b:?}");
    }
    assert!((read.ae_pct() - learned.ae_pct()).abs() < 0.5);
}

#[test]
fn the_receding_ff_corrects_the_ff_within_the_stance() {
    // The FF alone believes the screw lossless (it is 0.9 efficient): planned once, every hop
    // falls short; re-solved during the stance from the observed state, the shortfall is seen
    // and made up before lift-off.
    let robot = Profile::robot().nominal();
    let once = run(ControllerKind::Ff, robot, Replan::Off, true);
    let receding = run(ControllerKind::Ff, robot, RECEDING, true);
    assert!(bias_m(&once, 0) < -0.02, "{} m", bias_m(&once, 0));
    assert!(
        receding.ae_pct() < 0.15 * once.ae_pct(),
        "{} % against {} %",
        receding.ae_pct(),
        once.ae_pct()
    );
    // The re-solves changed the current: the stance's mean is not the touchdown plan's.
    let moved = receding
        .hops
        .iter()
        .filter(|h| (h.mean_current_a - h.u_ff_a).abs() > 0.05)
        .count();
    assert!(moved >= SCHEDULE.len() / 2, "{moved} of {}", SCHEDULE.len());
}

#[test]
fn on_the_idealised_robot_the_receding_ff_finds_the_plan_it_had() {
    let c = Controller::new(ControllerKind::Ff, &CFG.model, CFG.limits, &CFG.efl, false).unwrap();
    let settings = |replan, sink_weight| LoopSettings {
        control_period_s: CFG.sim.control_period_s,
        start_apex_m: 0.634,
        terrain: Terrain::new(7, 0.01).unwrap(),
        realism: Realism::IDEAL,
        detection: Detection::PlantEvents,
        observer: None,
        replan,
        sink_weight,
        apex_trim: None,
    };
    let plain = run_apex_schedule(&CFG, &c, &SCHEDULE, &settings(Replan::Off, None)).unwrap();
    let receding = run_apex_schedule(&CFG, &c, &SCHEDULE, &settings(RECEDING, None)).unwrap();
    assert!(plain.ae_pct() < 1e-4, "{} %", plain.ae_pct());
    // Re-solved from the exact state, the plan is the same plan: the apexes agree to the
    // search's tolerance.
    for (a, b) in plain.hops.iter().zip(&receding.hops) {
        assert!(
            (a.achieved_apex_m - b.achieved_apex_m).abs() < 1e-6,
            "{a:?} {b:?}"
        );
    }
}
