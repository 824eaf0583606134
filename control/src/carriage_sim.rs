//! The carriage equation of docs/model.md §4 integrated forward, without stops,
//!
//! ```text
//! me·La'' = k(L − La − L0 − c) − b1·La' + γ·i − f1·sgn(La')
//! ```
//!
//! under a leg length and a current given as functions of time (RK4 at 10 µs): samples of a
//! carriage whose γ, b1 and f1 are known, the data the estimator's tests (control's and
//! hopper-planner's) check it against.

use crate::params::ModelParams;

/// Hopper C with γ, b1, f1 = `theta`: the carriage of known actuator parameters.
pub fn hopper_c_with(theta: [f64; 3]) -> ModelParams {
    ModelParams {
        gamma_n_per_a: theta[0],
        b1_n_s_per_m: theta[1],
        f1_n: theta[2],
        ..ModelParams::HOPPER_C
    }
}

/// Leg length and current at time t (a `drive` for [`simulate`]): the leg compresses and
/// extends, the current wanders, so that the carriage slides back and forth under a varying
/// current — data that separate γ, b1 and f1.
pub fn wandering_drive(t: f64) -> (f64, f64) {
    let p = ModelParams::HOPPER_C;
    let l = p.l0_m - 0.01 * (1.0 - (5.0 * t).cos());
    let i = 4.5 + 0.8 * (7.0 * t).sin() + 0.4 * (2.3 * t).sin();
    (l, i)
}

/// RK4 step.
const STEP_S: f64 = 1e-5;

/// One sample: the time, the carriage and leg positions, and the current at that time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CarriageSample {
    pub t_s: f64,
    pub la_m: f64,
    pub l_m: f64,
    pub current_a: f64,
}

/// `seconds` of samples `dt_s` apart of the carriage of `m` starting at rest at `la0_m`, with the
/// leg length and current `drive(t)` = (L, i).
pub fn simulate(
    m: &ModelParams,
    la0_m: f64,
    seconds: f64,
    dt_s: f64,
    drive: impl Fn(f64) -> (f64, f64),
) -> Vec<CarriageSample> {
    let accel = |t: f64, la: f64, dla: f64| {
        let (l, i) = drive(t);
        (m.k_n_per_m * (l - la - m.l0_m - m.c_m) - m.b1_n_s_per_m * dla + m.gamma_n_per_a * i
            - m.f1_n * dla.signum())
            / m.me_kg
    };
    let per_sample = (dt_s / STEP_S).round().max(1.0) as usize;
    let h = dt_s / per_sample as f64;
    let (mut la, mut dla, mut t) = (la0_m, 0.0, 0.0);
    let n = (seconds / dt_s) as usize;
    let mut out = Vec::with_capacity(n);
    for _ in 0..n {
        let (l, i) = drive(t);
        out.push(CarriageSample {
            t_s: t,
            la_m: la,
            l_m: l,
            current_a: i,
        });
        for _ in 0..per_sample {
            let k1 = (dla, accel(t, la, dla));
            let k2 = (
                dla + h / 2.0 * k1.1,
                accel(t + h / 2.0, la + h / 2.0 * k1.0, dla + h / 2.0 * k1.1),
            );
            let k3 = (
                dla + h / 2.0 * k2.1,
                accel(t + h / 2.0, la + h / 2.0 * k2.0, dla + h / 2.0 * k2.1),
            );
            let k4 = (dla + h * k3.1, accel(t + h, la + h * k3.0, dla + h * k3.1));
            la += h / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0);
            dla += h / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1);
            t += h;
        }
    }
    out
}
