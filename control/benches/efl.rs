//! One EFL step (the command from a state and a reference) of the paper's fourth-order law and
//! of the fifth-order law with the drive's current (docs/model.md §5). Criterion prints the
//! medians.

use control::HopperConfig;
use control::efl::{Efl, EflOrder, EflState, LegReference};
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

fn efl_step(c: &mut Criterion) {
    let cfg = HopperConfig::HOPPER_C;
    let Ok(four) = Efl::new(&cfg.model, &cfg.efl, false) else {
        return;
    };
    let Ok(five) = four.with_order(&cfg.efl, EflOrder::Five, 1000.0) else {
        return;
    };
    let x = EflState {
        la_m: 0.03,
        l_m: cfg.model.l0_m - 0.06,
        dla_m_per_s: 0.2,
        dl_m_per_s: -0.4,
    };
    let r = LegReference {
        derivatives: [cfg.model.l0_m - 0.058, -0.38, 12.0, 150.0, 900.0],
    };
    let mut group = c.benchmark_group("efl_step");
    for (name, efl) in [("fourth_order", four), ("fifth_order", five)] {
        group.bench_function(name, |b| {
            b.iter(|| efl.command_with_current(black_box(&x), black_box(8.0), black_box(&r)))
        });
    }
    group.finish();
}

criterion_group!(benches, efl_step);
criterion_main!(benches);
