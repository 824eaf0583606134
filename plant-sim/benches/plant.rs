//! Speed of the numerical plant: one 1 ms control period of `Plant::advance` (10 RK4 steps plus
//! events), on the rigid ground and on a compliant floor, one numerical stance, one whole
//! numerical hop.

#![allow(clippy::unwrap_used)] // benchmarks may unwrap: a panic is the failure report

use std::hint::black_box;

use control::ModelParams;
use criterion::{Criterion, criterion_group, criterion_main};
use plant_sim::{GroundContact, Phase, Plant, StepReport, Terrain, hop, simulate_stance};

const P: ModelParams = ModelParams::HOPPER_C;

/// One 1 ms period of hopping: 6 A in stance, 0 in flight.
fn hopping_period(plant: &mut Plant) -> StepReport {
    let u = if plant.state().phase == Phase::Stance {
        6.0
    } else {
        0.0
    };
    black_box(plant.advance(black_box(u), 1e-3))
}

fn bench_plant(c: &mut Criterion) {
    let mut plant = Plant::new(P, Terrain::new(1, 0.01).unwrap(), 0.7).unwrap();
    c.bench_function("plant_advance_1ms", |b| {
        b.iter(|| hopping_period(&mut plant))
    });
    // The same on robot.toml's compliant floor (kg 1.5e5 N/m, cg 150 N·s/m).
    let mut on_floor = Plant::new(P, Terrain::new(1, 0.01).unwrap(), 0.7).unwrap();
    on_floor
        .set_ground_contact(GroundContact {
            stiffness_n_per_m: 1.5e5,
            damping_n_s_per_m: 150.0,
        })
        .unwrap();
    c.bench_function("plant_advance_1ms_ground", |b| {
        b.iter(|| hopping_period(&mut on_floor))
    });
    let td = [0.0, P.l0_m, 0.0, -1.7];
    c.bench_function("simulate_stance", |b| {
        b.iter(|| simulate_stance(&P, black_box(td), black_box(6.0), None).unwrap())
    });
    c.bench_function("hop_numeric", |b| {
        b.iter(|| hop(&P, black_box(0.7), 0.0, black_box(6.0)).unwrap())
    });
}

criterion_group!(benches, bench_plant);
criterion_main!(benches);
