//! One analytic stance solve from a typical touchdown (apex 0.65 m, ground 0) at 2, 6 and 18 A.
//! Goal: ≤ 2 µs median.
//!
//! Two ways in: `solve` returns a fresh `StanceSolution` (an 8 KB value the caller receives), and
//! `solve_into` fills one the caller keeps, as the FF search over u does in its hot path.

use std::hint::black_box;

use control::ModelParams;
use control::flight::touchdown_from_apex;
use control::stance::StanceModel;
use criterion::{Criterion, criterion_group, criterion_main};

fn stance_solve(c: &mut Criterion) {
    let p = ModelParams::HOPPER_C;
    let model = StanceModel::new(&p).expect("Table I parameters are valid");
    let td = touchdown_from_apex(&p, 0.65, 0.0).expect("apex above the leg length");
    let mut group = c.benchmark_group("stance_solve_apex_0.65");
    for u in [2.0, 6.0, 18.0] {
        group.bench_function(format!("u_{u}A"), |b| {
            b.iter(|| {
                let sol = model
                    .solve(black_box(&td), black_box(u))
                    .expect("typical stance lifts off");
                black_box(sol.liftoff_velocity_m_s())
            })
        });
    }
    group.finish();
    let mut group = c.benchmark_group("stance_solve_into_apex_0.65");
    let mut sol = model.solve(&td, 6.0).expect("typical stance lifts off");
    for u in [2.0, 6.0, 18.0] {
        group.bench_function(format!("u_{u}A"), |b| {
            b.iter(|| {
                model
                    .solve_into(black_box(&td), black_box(u), &mut sol)
                    .expect("typical stance lifts off");
                black_box(sol.liftoff_velocity_m_s())
            })
        });
    }
    group.finish();
    c.bench_function("stance_model_new", |b| {
        b.iter(|| StanceModel::new(black_box(&p)).expect("valid"))
    });
}

criterion_group!(benches, stance_solve);
criterion_main!(benches);
