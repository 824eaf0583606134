//! The planar closed loop of Section V on the base apex schedule and the seeded terrain of the 1D
//! study: the corrected FF+EFL tracks within 0.5 percentage point of the 1D FF+EFL's AE, the
//! naive one shows a clearly larger steady offset (Figs. 13–14).

#![allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report

use control::HopperConfig;
use control::controller::{Controller, ControllerKind};
use control::planar::controller::{EnergyTarget, PlanarController};
use plant_sim::Terrain;
use plant_sim::closed_loop::{LoopSettings, Replan, RunResult, run_apex_schedule};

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
    LoopSettings {
        control_period_s: cfg.sim.control_period_s,
        start_apex_m: schedule().0,
        terrain: Terrain::new(cfg.sim.seed, cfg.sim.terrain_amplitude_m).unwrap(),
        realism: plant_sim::realism::Realism::IDEAL,
        detection: plant_sim::closed_loop::Detection::PlantEvents,
        observer: None,
        replan: Replan::Off,
        sink_weight: None,
    }
}

fn run_2d(cfg: &HopperConfig, target: EnergyTarget) -> RunResult {
    let p = cfg.planar_params().unwrap();
    let flight = cfg.planar.unwrap().flight;
    let c = PlanarController::new(&p, cfg.limits, &cfg.efl, flight, target).unwrap();
    run_apex_schedule(cfg, &c, &schedule().1, &settings(cfg)).unwrap()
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
