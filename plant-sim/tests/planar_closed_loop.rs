//! The planar closed loop of Section V on the base apex schedule and the seeded terrain of the 1D
//! study: the corrected FF+EFL tracks within 0.5 percentage point of the 1D FF+EFL's AE, the
//! naive one shows a clearly larger steady offset (Figs. 13–14); the ideal profile is that run
//! to the last bit, and on the compliant floor the planar robot hops the whole schedule.

#![allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report

use control::HopperConfig;
use control::controller::{Controller, ControllerKind};
use control::planar::controller::{EnergyTarget, PlanarController};
use plant_sim::Terrain;
use plant_sim::closed_loop::{Detection, LoopSettings, Replan, RunResult, run_apex_schedule};
use plant_sim::realism::{Profile, Realism};

/// The base schedule of the 1D study (`config/study-apex.toml`): its initial apex and targets.
fn schedule() -> (f64, Vec<f64>) {
    let text = include_str!("../../config/study-apex.toml");
    let numbers = |s: &str| -> Vec<f64> {
        s.split(|c: char| !(c.is_ascii_digit() || c == '.'))
            .filter_map(|t| t.parse().ok())
            .collect()
    };
    let code: String = text
        .lines()
        .map(|l| l.split('#').next().unwrap_or(""))
        .collect::<Vec<_>>()
        .join("\n");
    let (head, list) = code.split_once("\napex_m =").unwrap();
    let initial = numbers(head.split_once("initial_apex_m =").unwrap().1)[0];
    (initial, numbers(list))
}

fn settings(cfg: &HopperConfig) -> LoopSettings {
    settings_on(cfg, Realism::IDEAL, Detection::PlantEvents)
}

fn settings_on(cfg: &HopperConfig, realism: Realism, detection: Detection) -> LoopSettings {
    LoopSettings {
        control_period_s: cfg.sim.control_period_s,
        start_apex_m: schedule().0,
        terrain: Terrain::new(cfg.sim.seed, cfg.sim.terrain_amplitude_m).unwrap(),
        realism,
        detection,
        observer: None,
        replan: Replan::Off,
        sink_weight: None,
        apex_trim: None,
    }
}

fn run_2d(cfg: &HopperConfig, target: EnergyTarget) -> RunResult {
    run_2d_on(cfg, target, &settings(cfg))
}

fn run_2d_on(cfg: &HopperConfig, target: EnergyTarget, settings: &LoopSettings) -> RunResult {
    let p = cfg.planar_params().unwrap();
    let flight = cfg.planar.unwrap().flight;
    let c = PlanarController::new(&p, cfg.limits, &cfg.efl, flight, target).unwrap();
    run_apex_schedule(cfg, &c, &schedule().1, settings).unwrap()
}

/// The 1D FF+EFL on the 1D part of `cfg`.
fn ae_1d(cfg: &HopperConfig) -> f64 {
    let one_d = HopperConfig {
        planar: None,
        ..*cfg
    };
    let c = Controller::new(
        ControllerKind::FfEfl,
        &one_d.model,
        one_d.limits,
        &one_d.efl,
        false,
    )
    .unwrap();
    run_apex_schedule(&one_d, &c, &schedule().1, &settings(&one_d))
        .unwrap()
        .ae_pct()
}

#[test]
fn corrected_tracks_like_1d_and_naive_shows_the_offset() {
    let cfg = HopperConfig::HOPPER_2D;
    let one_d = ae_1d(&cfg);
    let naive = run_2d(&cfg, EnergyTarget::Naive);
    let corrected = run_2d(&cfg, EnergyTarget::Corrected);
    let paper = run_2d(&cfg, EnergyTarget::Paper);
    for (name, r) in [
        ("naive", &naive),
        ("paper", &paper),
        ("corrected", &corrected),
    ] {
        eprintln!(
            "{name}: AE {:.3} %, mean error {:+.3} %, mean current {:.3} A, speed {:.3} m/s, stalled at {:?}",
            r.ae_pct(),
            r.mean_error_pct(),
            r.mean_current_a(),
            r.mean_forward_speed_m_per_s(),
            r.stalled_at
        );
    }
    eprintln!("1D FF+EFL AE {one_d:.3} %");
    assert_eq!(naive.stalled_at, None);
    assert_eq!(corrected.stalled_at, None);
    assert!(
        (corrected.ae_pct() - one_d).abs() <= 0.5,
        "corrected {} vs 1D {one_d}",
        corrected.ae_pct()
    );
    // Naive: a steady offset (Fig. 13): below the target at nearly every hop, its mean error
    // several times the corrected run's AE.
    let below = naive
        .hops
        .iter()
        .filter(|h| h.relative_error() < 0.0)
        .count();
    assert!(
        below as f64 >= 0.9 * naive.hops.len() as f64,
        "{below} hops below"
    );
    assert!(-naive.mean_error_pct() > 4.0 * corrected.ae_pct().max(0.5));
    // The paper's estimates (19)–(20) remove that offset on average (the scatter stays).
    assert!(paper.mean_error_pct().abs() < 0.25 * naive.mean_error_pct().abs());
}

/// `config/realism/ideal.toml` is the planar robot of the paper's study, to the last bit of
/// every hop (so `hopper study 2d --realism ideal` keeps its figures), and its AE is the
/// corrected controller's 0.42 % of docs/model-2d.md §8.
#[test]
fn the_ideal_profile_is_the_idealised_planar_loop_to_the_last_bit() {
    let cfg = HopperConfig::HOPPER_2D;
    let ideal = Profile::ideal().nominal();
    assert!(ideal.is_ideal());
    let on_profile = run_2d_on(
        &cfg,
        EnergyTarget::Corrected,
        &settings_on(&cfg, ideal, Detection::PlantEvents),
    );
    let idealised = run_2d(&cfg, EnergyTarget::Corrected);
    assert_eq!(on_profile, idealised);
    assert!(
        (idealised.ae_pct() - 0.42).abs() < 0.01,
        "{}",
        idealised.ae_pct()
    );
}

/// On robot.toml's floor alone (the pad's stiffness and damping, every other effect off) the
/// planar robot hops the whole schedule, its touchdowns and lift-offs detected from the rod's
/// compression as hopperd does, and the floor shows in its apexes.
#[test]
fn on_the_compliant_floor_the_planar_robot_hops_the_schedule() {
    let cfg = HopperConfig::HOPPER_2D;
    let mut floor = Realism::IDEAL;
    floor.ground = Profile::robot().nominal().ground;
    assert!(floor.ground.enabled);
    let detection = Detection::Compression {
        touchdown_m: 0.002,
        liftoff_m: 0.0005,
    };
    let r = run_2d_on(
        &cfg,
        EnergyTarget::Corrected,
        &settings_on(&cfg, floor, detection),
    );
    let rigid = run_2d(&cfg, EnergyTarget::Corrected);
    eprintln!(
        "floor: AE {:.3} %, speed {:.3} m/s; rigid: AE {:.3} %",
        r.ae_pct(),
        r.mean_forward_speed_m_per_s(),
        rigid.ae_pct()
    );
    assert_eq!(r.stalled_at, None);
    assert_eq!(r.hops.len(), schedule().1.len());
    assert_ne!(r.ae_pct(), rigid.ae_pct());
    assert!((r.mean_forward_speed_m_per_s() - 0.72).abs() < 0.1);
}

/// The planar robot on the whole of robot.toml (the corrected controller reading the drives'
/// PLL estimates, the learned sink as the stack plans it) loses its leg angle around hop 10 and
/// ends apexes with its foot below the next step while the swinging leg lifts it. Such an apex
/// used to land the rising foot on the floor, which let it go at once, whose apex followed at
/// once: a cascade in which each control period moved the plant by ~0.1 µs (the run, and
/// hopper-sim's lock-step, crawled with no hop and no fault). Now every control period moves
/// the plant by one period until it has fallen or the schedule is done.
#[test]
fn a_foot_rising_inside_the_next_step_does_not_land_at_once() {
    let cfg = HopperConfig::HOPPER_2D;
    let settings = LoopSettings {
        sink_weight: Some(control::footing::PadSink::DEFAULT_WEIGHT),
        apex_trim: None,
        ..settings_on(
            &cfg,
            Profile::robot().nominal(),
            Detection::Compression {
                touchdown_m: 0.002,
                liftoff_m: 0.0005,
            },
        )
    };
    let p = cfg.planar_params().unwrap();
    let flight = cfg.planar.unwrap().flight;
    let c =
        PlanarController::new(&p, cfg.limits, &cfg.efl, flight, EnergyTarget::Corrected).unwrap();
    let dt_s = cfg.sim.control_period_s;
    let (mut last_t_s, mut samples) = (None::<f64>, 0usize);
    let mut check = |s: &plant_sim::closed_loop::Sample| {
        if let Some(t0) = last_t_s {
            let moved_s = s.state.t_s - t0;
            assert!(
                (moved_s - dt_s).abs() < 1e-9,
                "sample {samples} (hop {}): the plant moved {moved_s} s in one period",
                s.hop
            );
        }
        last_t_s = Some(s.state.t_s);
        samples += 1;
    };
    let schedule = &schedule().1[..16];
    let r =
        plant_sim::closed_loop::run_apex_schedule_traced(&cfg, &c, schedule, &settings, &mut check)
            .unwrap();
    // The cascade came in hop index 13 of this run; the leg falls before the schedule's end.
    assert!(samples > 5_000, "{samples} samples");
    assert!(r.stalled_at.is_some_and(|h| h > 8), "{:?}", r.stalled_at);
}
