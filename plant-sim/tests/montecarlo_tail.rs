//! The Monte Carlo's tail (docs/realism.md "The Monte Carlo's tail, traced"), robot by robot in
//! the closed loop as `hopper study montecarlo --no-learn-sink --predict-ahead-ms 0.5` runs it.
//!
//! Lost estimate frames: the observer corrects only with the estimates that arrived, as
//! hopperd's does. A lost frame leaves the encoder's last estimate in the reading;
//! correcting with it pulled the observer back by what the robot moved in a period (1.8 mm at
//! touchdown speed), which the swept rate gain turned into a 0.7 m/s error on the hip's rate,
//! and a touchdown planned from it overshot its apex by up to half its clearance (the Monte
//! Carlo's worst robots, docs/realism.md "Monte Carlo").

#![allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report

use control::HopperConfig;
use control::apex_trim::TrimParams;
use control::controller::{Controller, ControllerKind};
use control::current_loop::{CurrentLoopUse, DEFAULT_EFL_ORDER};
use control::observer::{Fresh, ObserverParams, SHIPPED_PREDICT_AHEAD_S};
use plant_sim::Terrain;
use plant_sim::closed_loop::{Detection, LoopSettings, Replan, RunResult, run_apex_schedule};
use plant_sim::realism::{Profile, RealRobot, Realism};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

const CFG: HopperConfig = HopperConfig::HOPPER_C;
/// config/study-apex.toml's base schedule.
const SCHEDULE: [f64; 37] = [
    0.674, 0.714, 0.754, 0.784, 0.784, 0.739, 0.704, 0.674, 0.649, 0.631, 0.616, 0.605, 0.596,
    0.589, 0.583, 0.579, 0.576, 0.576, 0.614, 0.654, 0.694, 0.694, 0.667, 0.646, 0.629, 0.664,
    0.704, 0.734, 0.701, 0.672, 0.649, 0.631, 0.616, 0.605, 0.597, 0.634, 0.654,
];

/// FF+EFL on `realism` as the studies run it with the sink off and the shipped look-ahead.
fn ae_pct(realism: Realism) -> f64 {
    run(realism, TrimParams::DEFAULT).ae_pct()
}

/// [`ae_pct`]'s run, with the trim `trim`.
fn run(realism: Realism, trim: TrimParams) -> RunResult {
    let current_loop = CurrentLoopUse {
        omega_c_rad_per_s: ObserverParams::DEFAULT.current_bandwidth_rad_per_s,
        ff: false,
        efl_order: DEFAULT_EFL_ORDER,
    };
    let c = Controller::new(
        ControllerKind::FfEfl,
        &CFG.model,
        CFG.limits,
        &CFG.efl,
        false,
    )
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
        observer: Some(ObserverParams {
            predict_ahead_s: SHIPPED_PREDICT_AHEAD_S,
            ..ObserverParams::DEFAULT
        }),
        replan: Replan::Off,
        sink_weight: None,
        apex_trim: Some(trim),
    };
    run_apex_schedule(&CFG, &c, &SCHEDULE, &settings).unwrap()
}

/// Monte Carlo robot `i` of robot.toml, as `hopper study montecarlo` draws it.
fn drawn(i: u64) -> Realism {
    let profile = Profile::robot();
    let mut rng = ChaCha8Rng::seed_from_u64(profile.seed);
    rng.set_stream(i);
    profile.draw(&mut rng, profile.seed.wrapping_add(i)).realism
}

#[test]
fn a_stiff_springs_first_hops_are_trimmed() {
    // Robot 178 (its spring 4.2 % stiffer than believed) missed its first two apexes by +6.2 %
    // and +7.4 % of the clearance, the trim learning from the second hop's apex on.
    // Learning from the first (the height its touchdown fell from its start), the second
    // misses by 2.2 %; the robot's AE 2.00 % → 1.79 % (1.889 % with each miss weighed by its
    // clearance: the second hop 2.3 %).
    let r = run(drawn(178), TrimParams::DEFAULT);
    let rel: Vec<f64> = r.hops[..2]
        .iter()
        .map(|h| 100.0 * h.relative_error())
        .collect();
    assert!(rel[0] > 5.0, "the first hop, untrimmed, {} %", rel[0]);
    assert!(rel[1].abs() < 3.0, "the second hop {} %", rel[1]);
    assert!(r.ae_pct() < 1.95, "AE {} %", r.ae_pct());
}

#[test]
fn the_slopes_prior_lets_the_fit_follow_a_stiff_spring() {
    // Robot 131 (its spring 4.2 % stiffer): 1.124 % with the slopes' prior at 0.05.
    let narrow = TrimParams {
        prior_std: [0.003, 0.05, 0.05, 0.05],
        ..TrimParams::DEFAULT
    };
    let (now, before) = (
        run(drawn(131), TrimParams::DEFAULT).ae_pct(),
        run(drawn(131), narrow).ae_pct(),
    );
    // Measured without the look-ahead (as shipped), each miss weighed by its clearance: 0.697 %
    // with 0.15, the default now, against 1.002 % (at a millimetre's scatter 0.823 against
    // 1.020 %; with the 0.5 ms look-ahead 0.877 against 1.124 %, before its prediction moved
    // the hip with the leg in stance; 0.908 against 0.917 % after). With the speed change a
    // regressor, which takes out part of what the slopes did: 0.676 against 0.832 %.
    assert!(
        now < 0.75 && now < 0.85 * before,
        "{now} % against {before} %"
    );
}

#[test]
fn lost_estimate_frames_do_not_throw_the_observer_off() {
    // One estimate frame in fifty lost (twenty times robot.toml's): 2.38 % when the observer
    // corrected with the repeated estimates, 0.212 % (0.252 % with each miss weighed by its
    // clearance); robot.toml's own 0.231 %.
    let mut lossy = Profile::robot().nominal();
    lossy.timing.estimate_loss_probability = 0.02;
    let ae = ae_pct(lossy);
    assert!(ae < 0.4, "AE {ae} % with 2 % of the estimate frames lost");
}

#[test]
fn the_robot_says_which_estimates_arrived() {
    let terrain = Terrain::new(CFG.sim.seed, CFG.sim.terrain_amplitude_m).unwrap();
    let mut all_lost = Profile::robot().nominal();
    all_lost.timing.estimate_loss_probability = 1.0;
    let mut r = RealRobot::new(&CFG, &all_lost, terrain, 0.634).unwrap();
    assert_eq!(r.fresh_estimates(), Fresh::ALL, "before any period");
    r.advance(0.0, 0.0, CFG.sim.control_period_s);
    let none = Fresh {
        la: false,
        l: false,
        hip_y: false,
    };
    assert_eq!(r.fresh_estimates(), none);
    let mut none_lost = all_lost;
    none_lost.timing.estimate_loss_probability = 0.0;
    let mut r = RealRobot::new(&CFG, &none_lost, terrain, 0.634).unwrap();
    r.advance(0.0, 0.0, CFG.sim.control_period_s);
    assert_eq!(r.fresh_estimates(), Fresh::ALL);
}
