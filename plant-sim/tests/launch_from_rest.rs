//! A start from standstill on the numerical plant: `Plant::at_rest` stays at rest without a
//! current (the static compression is the one control::launch computes), and the FF plan of a
//! launch from that state (control::launch::plan_launch) takes the plant to its planned apex.
//! The plan and the plant share no code, so each checks the other.

#![allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report

use control::HopperConfig;
use control::ff::{Reach, SearchMethod};
use control::launch::{plan_launch, rest_state, static_compression_m};
use plant_sim::{Plant, PlantEvent, Terrain};

const C: HopperConfig = HopperConfig::HOPPER_C;
const DT_S: f64 = 1e-3;

fn flat_rest() -> Plant {
    Plant::at_rest(C.model, Terrain::new(1, 0.0).unwrap()).unwrap()
}

#[test]
fn at_rest_without_current_the_plant_stays_put() {
    let mut plant = flat_rest();
    let y0 = plant.state().hip_y_m;
    assert!((y0 - (C.model.l0_m - static_compression_m(&C.model))).abs() < 1e-12);
    for _ in 0..1000 {
        let r = plant.advance(0.0, DT_S);
        assert_eq!(r.events().count(), 0, "an event at rest");
    }
    let s = plant.state();
    assert!(
        (s.hip_y_m - y0).abs() < 1e-9 && s.la_m.abs() < 1e-12,
        "{s:?}"
    );
}

/// Holds `u_a` until the first apex; its height.
fn first_apex_m(plant: &mut Plant, u_a: f64) -> f64 {
    for _ in 0..5000 {
        if let Some(h) = plant.advance(u_a, DT_S).events().find_map(|e| match e {
            PlantEvent::Apex { height_m, .. } => Some(height_m),
            _ => None,
        }) {
            return h;
        }
    }
    panic!("no apex within 5 s at {u_a} A");
}

#[test]
fn the_planned_launch_reaches_its_apex_on_the_plant() {
    let rest = rest_state(&C.model);
    for target_m in [0.545, 0.55, 0.558] {
        let plan = plan_launch(
            &C.model,
            C.limits,
            SearchMethod::Table,
            &rest,
            0.0,
            target_m,
        )
        .unwrap();
        assert_eq!(plan.reach, Reach::Reached, "{target_m}");
        let apex_m = first_apex_m(&mut flat_rest(), plan.u_ff_a);
        eprintln!(
            "launch to {target_m} m: u_ff {:.4} A, plant apex {apex_m:.9} m",
            plan.u_ff_a
        );
        assert!((apex_m - target_m).abs() < 1e-6, "{target_m}: {apex_m}");
    }
}
