//! The realism layer in the closed loop: the idealised profile is the plant itself to the last
//! bit, a profile repeats exactly, and each effect does to the robot what it should.

#![allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report

use control::HopperConfig;
use control::controller::{Controller, ControllerKind};
use control::observer::ObserverParams;
use plant_sim::Terrain;
use plant_sim::closed_loop::{Detection, LoopSettings, Replan, RunResult, run_apex_schedule};
use plant_sim::realism::{Profile, RealRobot, Realism};

const CFG: HopperConfig = HopperConfig::HOPPER_C;
/// From config/study-apex.toml's start: climbs, a hold and descents.
const SCHEDULE: [f64; 8] = [0.674, 0.714, 0.754, 0.784, 0.784, 0.739, 0.704, 0.674];

fn run(kind: ControllerKind, realism: Realism) -> RunResult {
    run_observed(kind, realism, None)
}

fn run_observed(
    kind: ControllerKind,
    realism: Realism,
    observer: Option<ObserverParams>,
) -> RunResult {
    let c = Controller::new(kind, &CFG.model, CFG.limits, &CFG.efl, false).unwrap();
    let settings = LoopSettings {
        control_period_s: CFG.sim.control_period_s,
        start_apex_m: 0.634,
        terrain: Terrain::new(7, 0.01).unwrap(),
        realism,
        detection: Detection::PlantEvents,
        observer,
        replan: Replan::Off,
        sink_weight: None,
        apex_trim: None,
    };
    run_apex_schedule(&CFG, &c, &SCHEDULE, &settings).unwrap()
}

/// The robot profile with only `section`'s effect on.
fn only(section: &str) -> Realism {
    let mut r = Profile::robot().nominal();
    r.drive.enabled = section == "drive";
    r.sensing.enabled = section == "sensing";
    r.timing.enabled = section == "timing";
    r.plant.enabled = section == "plant";
    r.ground.enabled = section == "ground";
    r
}

/// Mean signed apex error over the hops, in metres.
fn bias_m(r: &RunResult) -> f64 {
    let n = r.hops.len() as f64;
    r.hops
        .iter()
        .map(|h| h.achieved_apex_m - h.desired_apex_m)
        .sum::<f64>()
        / n
}

#[test]
fn the_ideal_profile_is_the_idealised_loop_to_the_last_bit() {
    for kind in [
        ControllerKind::Ff,
        ControllerKind::Efl,
        ControllerKind::FfEfl,
    ] {
        let ideal = Profile::ideal().nominal();
        assert!(ideal.is_ideal());
        assert_eq!(run(kind, ideal), run(kind, Realism::IDEAL), "{kind}");
    }
}

#[test]
fn a_profile_and_its_seed_repeat_exactly_and_another_seed_differs() {
    // Compared as text: a fallback hop's predicted apex is NaN, which is not equal to itself.
    let text = |r: Realism| format!("{:?}", run(ControllerKind::FfEfl, r));
    let robot = Profile::robot().nominal();
    assert_eq!(text(robot), text(robot));
    // The seed draws the jitter and the lost frames.
    let timing = only("timing");
    assert_ne!(text(timing), text(Realism { seed: 99, ..timing }));
}

#[test]
fn a_lossy_screw_costs_the_open_loop_ff_height_and_the_feedback_wins_it_back() {
    // Drive only: the force is 0.9 of what the FF believes (screw efficiency), and lags.
    let drive = only("drive");
    let ff = run(ControllerKind::Ff, drive);
    let ideal_ff = run(ControllerKind::Ff, Realism::IDEAL);
    assert!(
        bias_m(&ff) < -0.005,
        "FF undershoots: bias {} m",
        bias_m(&ff)
    );
    assert!(ff.ae_pct() > 100.0 * ideal_ff.ae_pct() + 1.0);
    let ffefl = run(ControllerKind::FfEfl, drive);
    assert!(
        ffefl.ae_pct() < 0.2 * ff.ae_pct(),
        "FF+EFL {} % vs FF {} %",
        ffefl.ae_pct(),
        ff.ae_pct()
    );
}

#[test]
fn latency_and_lost_frames_leave_ffefl_close_and_the_nominal_mechanics_change_nothing() {
    let timing = run(ControllerKind::FfEfl, only("timing"));
    let ideal = run(ControllerKind::FfEfl, Realism::IDEAL);
    assert_ne!(timing, ideal);
    assert!(timing.ae_pct() < 0.1, "{} %", timing.ae_pct());
    // The plant section's nominal mechanics are the believed ones but for the carriage's static
    // friction (1.3 × f1), which only delays its breakaway from home: a small effect.
    let plant = run(ControllerKind::Ff, only("plant"));
    let ideal_ff = run(ControllerKind::Ff, Realism::IDEAL);
    assert!(
        plant.ae_pct() > ideal_ff.ae_pct() && plant.ae_pct() < 0.01,
        "{} %",
        plant.ae_pct()
    );
}

#[test]
fn a_stiffer_spring_than_believed_throws_the_open_loop_ff_high() {
    let mut r = only("plant");
    r.plant.spring_k_ratio = 1.05;
    let ff = run(ControllerKind::Ff, r);
    assert!(bias_m(&ff).abs() > 1e-3, "bias {} m", bias_m(&ff));
}

#[test]
fn the_body_velocity_lags_the_fall_by_the_pll_and_positions_are_counts() {
    // In free fall at −g the drive's PLL reports the velocity 2g/bandwidth behind (a type-2 loop
    // lags a ramp in velocity by kp·a/ki); the carriage at its home stop reads a whole count.
    let mut r = only("sensing");
    r.sensing.estimate_age_s = 0.0;
    let mut robot = RealRobot::new(&CFG, &r, Terrain::new(7, 0.0).unwrap(), 0.9).unwrap();
    for _ in 0..60 {
        robot.advance(0.0, 0.0, 1e-3);
    }
    let (m, t) = (robot.measured(), robot.state());
    assert!(t.leg.is_none(), "still in flight");
    let want = 2.0 * CFG.model.g_m_per_s2 / r.sensing.pll_bandwidth_rad_per_s;
    let lag = m.hip_dy_m_per_s - t.hip_dy_m_per_s;
    assert!((lag - want).abs() < 0.1 * want, "lag {lag} vs {want}");
    let counts = m.la_m / r.sensing.carriage_count_m;
    assert!(
        (counts - counts.round()).abs() < 1e-6 && t.la_m == 0.0,
        "{}",
        m.la_m
    );
}

#[test]
fn the_planar_robot_reads_its_leg_angle_and_boom_through_counts_and_plls() {
    // The planar robot's leg angle comes from the hip motor's encoder through its gear, and the
    // hip's forward position from the boom's: both counted and estimated like the other axes.
    let cfg = HopperConfig::HOPPER_2D;
    let mut r = only("sensing");
    r.sensing.estimate_age_s = 0.0;
    let s = r.sensing;
    let mut robot = RealRobot::new(&cfg, &r, Terrain::new(7, 0.0).unwrap(), 0.9).unwrap();
    for _ in 0..60 {
        robot.advance(0.0, 0.05, 1e-3);
    }
    let (m, t) = (robot.measured(), robot.state());
    assert!(
        t.leg.is_none() && t.hip_dx_m_per_s > 0.1,
        "in flight, moving: {t:?}"
    );
    // Moving forward at constant speed the boom's PLL tracks the ramp: within a count, and its
    // velocity within the count's worth of one step.
    assert!(m.hip_x_m != t.hip_x_m, "the boom is read, not copied");
    assert!(
        (m.hip_x_m - t.hip_x_m).abs() <= s.boom_count_m,
        "{} vs {}",
        m.hip_x_m,
        t.hip_x_m
    );
    assert!((m.hip_dx_m_per_s - t.hip_dx_m_per_s).abs() < 1e-3, "{m:?}");
    // The hip torque turns the leg: its angle is read within the PLL's lag of a few counts.
    assert!(
        m.theta_rad != t.theta_rad,
        "the leg angle is read, not copied"
    );
    assert!(
        (m.theta_rad - t.theta_rad).abs() < 20.0 * s.leg_angle_count_rad,
        "{m:?} vs {t:?}"
    );
    // The 1D robot has no such axes: its θ and x stay exactly 0.
    let mut one_d = RealRobot::new(&CFG, &r, Terrain::new(7, 0.0).unwrap(), 0.9).unwrap();
    one_d.advance(0.0, 0.0, 1e-3);
    let m1 = one_d.measured();
    assert_eq!(
        (m1.theta_rad, m1.hip_x_m, m1.hip_dx_m_per_s),
        (0.0, 0.0, 0.0)
    );
}

#[test]
fn the_observer_takes_the_pll_lag_out_of_ffefl() {
    // The drives' PLL velocities lag the rod's compression rate: FF+EFL reading them is far
    // off on the sensing alone; the observer's model-based rates bring it back.
    let sensing = only("sensing");
    let plain = run(ControllerKind::FfEfl, sensing).ae_pct();
    let observed = run_observed(
        ControllerKind::FfEfl,
        sensing,
        Some(ObserverParams::DEFAULT),
    )
    .ae_pct();
    assert!(plain > 10.0, "without the observer: {plain} %");
    assert!(observed < 0.1 * plain, "{observed} % against {plain} %");
}

/// On the compliant floor alone, with touchdown and lift-off known as hopperd knows them (from
/// the rod's compression), every hop of the schedule is detected and flown; the floor takes the
/// foot's impact instead of the model's instant stop, which the FF does not know of.
#[test]
fn on_the_compliant_floor_every_hop_is_detected_from_the_compression() {
    let c = Controller::new(
        ControllerKind::FfEfl,
        &CFG.model,
        CFG.limits,
        &CFG.efl,
        false,
    )
    .unwrap();
    let settings = LoopSettings {
        control_period_s: CFG.sim.control_period_s,
        start_apex_m: 0.634,
        terrain: Terrain::new(7, 0.01).unwrap(),
        realism: only("ground"),
        detection: Detection::Compression {
            touchdown_m: 0.002,
            liftoff_m: 0.0005,
        },
        observer: None,
        replan: Replan::Off,
        sink_weight: None,
        apex_trim: None,
    };
    let r = run_apex_schedule(&CFG, &c, &SCHEDULE, &settings).unwrap();
    assert_eq!(r.hops.len(), SCHEDULE.len());
    assert_eq!((r.stalled_at, r.fallbacks()), (None, 0), "{r:?}");
    let ideal = run(ControllerKind::FfEfl, Realism::IDEAL);
    assert_ne!(r.ae_pct(), ideal.ae_pct());
    assert!(r.ae_pct() < 5.0, "{} %", r.ae_pct());
}
