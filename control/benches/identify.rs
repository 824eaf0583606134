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

/// robot.toml's drive timing as hopper-planner feeds `MeanCurrent` by default: a 1000 rad/s
/// current loop, the command 0.75 ms into the period on the positions' clock (0.625 ms of
/// latency, ODrive's 0.125 ms estimate age), the encoders' 1000 rad/s PLL at 8 kHz.
fn robot_timing() -> DriveTiming {
    DriveTiming::published(1000.0, 0.00075, 1000.0)
}

/// One update with each period's mean current (`MeanCurrent` on [`robot_timing`]) on `data`,
/// each sample with the command sent at it and the drive's measured current as its
/// `current_a`.
fn bench_on_mean(c: &mut Criterion, name: &str, data: &[(IdentSample, f64)]) {
    let Ok(mut e) = Estimator::new(&ModelParams::HOPPER_C, EstimatorParams::DEFAULT, 0.001) else {
        return;
    };
    let Ok(mut current) = MeanCurrent::new(robot_timing(), 0.001) else {
        return;
    };
    let mut k = 0;
    c.bench_function(name, |b| {
        b.iter(|| {
            k = (k + 1) % data.len();
            let (s, u_a) = &data[k];
            let mean = current.next(black_box(*u_a), Some(s.current_a));
            black_box(e.update(black_box(&IdentSample {
                mean_current_a: Some(mean),
                ..*s
            })))
        })
    });
    let (placed, missed) = current.placed_and_missed();
    eprintln!("{name}: {placed} commands placed, {missed} missed");
}

/// The same with each period's mean current modelled from the commands, which follow the
/// current too slowly to be placed in time.
fn bench_update_mean(c: &mut Criterion) {
    let data: Vec<_> = samples().into_iter().map(|s| (s, s.current_a)).collect();
    bench_on_mean(c, "identify_update_mean_current", &data);
}

/// A second of commands jumping by ±1 A every period (the EFL's case) and the drive's current
/// under them (a 1000 rad/s loop, each command arriving 0.75 ms into its period), so that
/// `MeanCurrent` places every command's arrival from the measured current, through the PLL.
fn bench_update_placed(c: &mut Criterion) {
    let (w, dt, lead) = (1000.0f64, 0.001, 0.00075);
    let (mut i, mut held) = (4.5f64, 4.5f64);
    let data: Vec<_> = samples()
        .into_iter()
        .enumerate()
        .map(|(k, s)| {
            let u = s.current_a + if k % 2 == 0 { 1.0 } else { -1.0 };
            let out = (IdentSample { current_a: i, ..s }, u);
            let switch = held + (i - held) * (-w * lead).exp();
            i = u + (switch - u) * (-w * (dt - lead)).exp();
            held = u;
            out
        })
        .collect();
    bench_on_mean(c, "identify_update_placed", &data);
}

criterion_group!(
    benches,
    bench_update,
    bench_update_mean,
    bench_update_placed
);
criterion_main!(benches);
