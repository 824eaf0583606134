//! One update of the state observer (`control::observer`), as hopperd makes it each cycle: in
//! flight (the ballistic prediction) and in stance (the smoothed stance model, RK4 over 4
//! substeps, with the drive's first-order current). Goal (issue 13): ≤ 2 µs median.

use std::hint::black_box;

use control::HopperConfig;
use control::efl::SmoothedModel;
use control::observer::{Observer, ObserverParams, Reading};
use criterion::{Criterion, criterion_group, criterion_main};

fn observer_update(c: &mut Criterion) {
    let cfg = HopperConfig::HOPPER_C;
    let model = SmoothedModel::new(&cfg.model, cfg.efl.mu_m_per_s).expect("Hopper C is valid");
    let flight = Reading {
        la_m: 0.0,
        l_m: cfg.model.l0_m,
        hip_y_m: 0.7,
    };
    let stance = Reading {
        la_m: 0.01,
        l_m: cfg.model.l0_m - 0.02,
        hip_y_m: cfg.model.l0_m - 0.02,
    };
    let mut group = c.benchmark_group("observer_update");
    for (name, reading, in_stance) in [("flight", flight, false), ("stance", stance, true)] {
        let mut o = Observer::new(model, ObserverParams::DEFAULT, 1e-3, &reading, in_stance)
            .expect("default gains are valid");
        group.bench_function(name, |b| {
            b.iter(|| black_box(o.update(black_box(&reading), black_box(6.0), in_stance)))
        });
    }
    group.finish();
}

criterion_group!(benches, observer_update);
criterion_main!(benches);
