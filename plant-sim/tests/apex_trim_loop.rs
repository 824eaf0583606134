//! The apex trim (control::apex_trim) in the closed loop on the robot profile: a robot whose
//! spring is not the believed one misses every apex the same way, and the trim takes that out;
//! on the nominal robot it takes out the FF's bias.

#![allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report

use control::HopperConfig;
use control::apex_trim::TrimParams;
use control::controller::{Controller, ControllerKind};
use control::current_loop::{CurrentLoopUse, DEFAULT_EFL_ORDER};
use control::footing::{PadSink, sink_learned};
use control::observer::ObserverParams;
use plant_sim::Terrain;
use plant_sim::closed_loop::{Detection, LoopSettings, Replan, RunResult, run_apex_schedule};
use plant_sim::realism::{Profile, Realism};

const CFG: HopperConfig = HopperConfig::HOPPER_C;
/// config/study-apex.toml's first 20 targets: climbs, a hold and descents.
const SCHEDULE: [f64; 20] = [
    0.674, 0.714, 0.754, 0.784, 0.784, 0.739, 0.704, 0.674, 0.649, 0.631, 0.616, 0.605, 0.596,
    0.589, 0.583, 0.579, 0.576, 0.576, 0.614, 0.654,
];

/// `kind` on `realism` as the studies run it there (observer, sink, hopperd's detection, the
/// fifth-order EFL), with the trim or without.
fn run(kind: ControllerKind, realism: Realism, trim: bool, replan: Replan) -> RunResult {
    let current_loop = CurrentLoopUse {
        omega_c_rad_per_s: ObserverParams::DEFAULT.current_bandwidth_rad_per_s,
        ff: false,
        efl_order: DEFAULT_EFL_ORDER,
    };
    let c = Controller::new(kind, &CFG.model, CFG.limits, &CFG.efl, false)
        .and_then(|c| c.with_current_loop(&CFG.efl, &current_loop))
        .unwrap();
    let settings = LoopSettings {
        control_period_s: CFG.sim.control_period_s,
        start_apex_m: 0.634,
        terrain: Terrain::new(CFG.sim.seed, CFG.sim.terrain_amplitude_m).unwrap(),
        realism,
        detection: Detection::Compression {
            touchdown_m: 0.002,
            liftoff_m: 0.0005,
        },
        observer: Some(ObserverParams::DEFAULT),
        replan,
        // The foot sink as the defaults have it: learned only without the trim.
        sink_weight: sink_learned(None, trim).then_some(PadSink::DEFAULT_WEIGHT),
        apex_trim: trim.then_some(TrimParams::DEFAULT),
    };
    run_apex_schedule(&CFG, &c, &SCHEDULE, &settings).unwrap()
}

/// Mean |apex error| / clearance from hop `from` on, %.
fn ae_from_pct(r: &RunResult, from: usize) -> f64 {
    let hops = &r.hops[from..];
    100.0
        * hops
            .iter()
            .map(|h| (h.achieved_apex_m - h.desired_apex_m).abs() / h.clearance_m)
            .sum::<f64>()
        / hops.len() as f64
}

#[test]
fn a_spring_softer_than_believed_is_trimmed_out_within_a_few_hops() {
    let mut robot = Profile::robot().nominal();
    robot.plant.spring_k_ratio = 0.95;
    let plain = run(ControllerKind::FfEfl, robot, false, Replan::Off);
    let trimmed = run(ControllerKind::FfEfl, robot, true, Replan::Off);
    let (p, t) = (ae_from_pct(&plain, 5), ae_from_pct(&trimmed, 5));
    // Untrimmed every apex falls short by ≈ 7 % of its clearance; trimmed, from hop 5 on the
    // misses are a fifth of that at most.
    assert!(p > 4.0, "untrimmed {p} %");
    assert!(t < 0.2 * p, "trimmed {t} % against {p} %");
    // It never acts before it has seen an apex: the first hop is the same.
    assert_eq!(
        plain.hops[0].achieved_apex_m,
        trimmed.hops[0].achieved_apex_m
    );
}

#[test]
fn on_the_nominal_robot_the_trim_takes_out_the_ffs_bias() {
    let robot = Profile::robot().nominal();
    let receding = Replan::Receding(control::receding::Receding {
        after_s: 0.020,
        every_s: 0.005,
        until_remaining_s: 0.020,
    });
    let plain = run(ControllerKind::Ff, robot, false, receding);
    let trimmed = run(ControllerKind::Ff, robot, true, receding);
    let bias = |r: &RunResult| {
        r.hops[5..]
            .iter()
            .map(|h| h.achieved_apex_m - h.desired_apex_m)
            .sum::<f64>()
            / (r.hops.len() - 5) as f64
    };
    // The receding FF alone lands its apexes over a millimetre high on average (the floor and
    // the screw's efficiency, which its model has not); trimmed, the bias is a third of that.
    let (p, t) = (bias(&plain), bias(&trimmed));
    assert!(p > 0.001, "untrimmed bias {p} m");
    assert!(t.abs() < p / 3.0, "trimmed bias {t} m against {p} m");
    assert!(ae_from_pct(&trimmed, 5) < ae_from_pct(&plain, 5));
}
