//! The realism profile's carriage friction in the plant: the carriage breaks away at the static
//! friction, not the kinetic one; sliding, the friction falls along the Stribeck curve; each
//! direction has its own level; and the energy account still closes.

#![allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report

use control::ModelParams;
use plant_sim::{CarriageFriction, CarriageMode, Phase, Plant, PlantEvent, Terrain};

const P: ModelParams = ModelParams::HOPPER_C;

fn friction(static_ratio: f64, asymmetry: f64) -> CarriageFriction {
    CarriageFriction {
        kinetic_pos_n: P.f1_n,
        kinetic_neg_n: P.f1_n * asymmetry,
        static_pos_n: P.f1_n * static_ratio,
        static_neg_n: P.f1_n * asymmetry * static_ratio,
        stribeck_velocity_m_per_s: 0.005,
    }
}

/// In flight at the home stop, a current whose push beats the kinetic friction by 15 % but not
/// a static friction 30 % above it: the carriage stays home with it, and slides without it.
#[test]
fn the_carriage_breaks_away_at_the_static_friction() {
    let u_a = (P.k_n_per_m * P.c_m + 1.15 * P.f1_n) / P.gamma_n_per_a;
    let carriage_after = |f: Option<CarriageFriction>| {
        let mut plant = Plant::new(P, Terrain::new(1, 0.0).unwrap(), 0.9).unwrap();
        plant.set_carriage_friction(f);
        for _ in 0..20 {
            plant.advance(u_a, 1e-3);
        }
        let s = plant.state();
        assert_eq!(s.phase, Phase::Flight);
        (s.carriage, s.la_m)
    };
    assert_eq!(
        carriage_after(Some(friction(1.3, 1.0))),
        (CarriageMode::Home, 0.0)
    );
    let (mode, la) = carriage_after(None);
    assert!(la > 0.0, "{mode:?} at {la}");
}

#[test]
fn sliding_friction_falls_from_static_to_kinetic_along_the_stribeck_curve() {
    let f = friction(1.3, 0.8);
    assert_eq!(f.sliding_n(1.0, 0.0), f.static_pos_n);
    let at_vs = f.sliding_n(1.0, 0.005);
    let want = P.f1_n + 0.3 * P.f1_n * (-1.0f64).exp();
    assert!((at_vs - want).abs() < 1e-12, "{at_vs} vs {want}");
    assert!((f.sliding_n(1.0, 0.1) - P.f1_n).abs() < 1e-9 * P.f1_n);
    // The other direction has its own level: 0.8 of it.
    assert!((f.sliding_n(-1.0, -0.1) - 0.8 * P.f1_n).abs() < 1e-9 * P.f1_n);
    assert_eq!(f.breakaway_n(-1.0), f.static_neg_n);
    assert_eq!(f.breakaway_n(1.0), f.static_pos_n);
}

/// Hops at a constant stance current with Stribeck friction: the account (kinetic + potential +
/// spring + losses − work) stays constant, and the friction loss differs from Coulomb's.
#[test]
fn the_energy_account_closes_with_stribeck_friction() {
    let hop = |f: Option<CarriageFriction>| {
        let mut plant = Plant::new(P, Terrain::new(3, 0.01).unwrap(), 0.7).unwrap();
        plant.set_carriage_friction(f);
        let e0 = plant.energy().total_j();
        let (mut worst, mut liftoffs) = (0.0f64, 0);
        for _ in 0..3000 {
            // 8 A in stance, nothing in flight.
            let in_stance = plant.state().phase == Phase::Stance;
            let r = plant.advance(8.0 * f64::from(u8::from(in_stance)), 1e-3);
            liftoffs += r
                .events()
                .filter(|e| matches!(e, PlantEvent::Liftoff { .. }))
                .count();
            worst = worst.max((plant.energy().total_j() - e0).abs());
        }
        (worst, liftoffs, plant.energy().f1_j)
    };
    let (drift, liftoffs, f1_j) = hop(Some(friction(1.3, 1.2)));
    assert!(drift < 1e-6, "energy drift {drift} J");
    assert!(liftoffs >= 3, "only {liftoffs} hops");
    let (_, _, coulomb_f1_j) = hop(None);
    assert!(
        f1_j > 0.0 && (f1_j - coulomb_f1_j).abs() > 1e-4,
        "{f1_j} vs {coulomb_f1_j}"
    );
}
