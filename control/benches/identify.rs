//! One estimator update per sample (`control::identify`), on a carriage sliding back and forth
//! under a varying current, so that most samples are regressed and windows are folded in.
//! Criterion prints the median.

use control::ModelParams;
use control::identify::{DriveTiming, Estimator, EstimatorParams, IdentSample, MeanCurrent};
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

/// A second of samples: the carriage on a sinusoid with reversals, the leg compressing.
fn samples() -> Vec<IdentSample> {
    let p = ModelParams::HOPPER_C;
    (0..1000)
        .map(|k| {
            let t = k as f64 * 0.001;
            IdentSample {
                la_m: 0.05 + 0.02 * (9.0 * t).sin(),
                l_m: p.l0_m - 0.01 * (1.0 - (5.0 * t).cos()),
                current_a: 4.5 + 0.8 * (7.0 * t).sin(),
                mean_current_a: None,
            }
        })
        .collect()
}

fn bench_update(c: &mut Criterion) {
    let Ok(mut e) = Estimator::new(&ModelParams::HOPPER_C, EstimatorParams::DEFAULT, 0.001) else {
        return;
    };
    let data = samples();
    let mut k = 0;
    c.bench_function("identify_update", |b| {
        b.iter(|| {
            k = (k + 1) % data.len();
            black_box(e.update(black_box(&data[k])))
        })
    });
}

/// The same with each period's mean current modelled from the commands (`MeanCurrent`, robot.toml's
/// drive timing), as the study and hopper-planner feed it.
fn bench_update_mean(c: &mut Criterion) {
    let Ok(mut e) = Estimator::new(&ModelParams::HOPPER_C, EstimatorParams::DEFAULT, 0.001) else {
        return;
    };
    let timing = DriveTiming {
        current_bandwidth_rad_per_s: 1000.0,
        command_latency_s: 0.000625,
        position_age_s: 0.000125,
        pll_bandwidth_rad_per_s: 1000.0,
        pll_rate_hz: 8000.0,
    };
    let Ok(mut current) = MeanCurrent::new(timing, 0.001) else {
        return;
    };
    let data = samples();
    let mut k = 0;
    c.bench_function("identify_update_mean_current", |b| {
        b.iter(|| {
            k = (k + 1) % data.len();
            let s = &data[k];
            let mean = current.next(black_box(s.current_a), Some(s.current_a));
            black_box(e.update(black_box(&IdentSample {
                mean_current_a: Some(mean),
                ..*s
            })))
        })
    });
}

criterion_group!(benches, bench_update, bench_update_mean);
criterion_main!(benches);
