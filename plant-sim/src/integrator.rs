//! The classical fixed-step Runge–Kutta 4 step, on a fixed-size state (no allocation).
//!
//! The hybrid plant integrates one smooth mode at a time, so a single-step method of order 4
//! with a small step is accurate to far below the cross-check tolerances (a test halves the step
//! and checks the lift-off velocity moves by < 1e-9 m/s). Event times are found by re-integrating
//! one step of shorter length from the step start (`locate_event`), so the same function serves as
//! the dense output.

use crate::dynamics::{Guard, ModeField};

/// One RK4 step of length `h` from `x` for `ẋ = f(x)` (autonomous: the input is held constant).
pub(crate) fn rk4_step<const N: usize>(
    f: impl Fn(&[f64; N]) -> [f64; N],
    x: &[f64; N],
    h: f64,
) -> [f64; N] {
    let k1 = f(x);
    let k2 = f(&axpy(x, 0.5 * h, &k1));
    let k3 = f(&axpy(x, 0.5 * h, &k2));
    let k4 = f(&axpy(x, h, &k3));
    let mut out = *x;
    for i in 0..N {
        out[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
    out
}

/// Event times are bisected down to this bracket width.
pub(crate) const EVENT_TIME_TOL_S: f64 = 1e-14;
/// Bisection from a 1e-4 s step to 1e-14 s takes ≈ 33 halvings; the cap only guards odd steps.
const MAX_BISECTIONS: usize = 80;
/// After this many events in a row at zero elapsed time, one step is taken without the
/// immediate-event check, so that a degenerate state can never hang the simulation.
const MAX_INSTANT_EVENTS: usize = 16;

/// The state after re-integrating one step of length `h` from `x0` in `field` (the dense output).
pub(crate) fn reintegrate<const N: usize>(
    field: &impl ModeField<N>,
    x0: &[f64; N],
    h: f64,
) -> [f64; N] {
    if h == 0.0 {
        return *x0;
    }
    rk4_step(|x| field.deriv(x), x0, h)
}

/// The first guard of `field` to fire within a step of length `h` from `x0`, its time from the
/// step start and the state there (just past the switching surface). `check_now` looks for a
/// guard already fired at `x0` first (off after [`MAX_INSTANT_EVENTS`] instant events in a row).
fn locate_event<const N: usize>(
    field: &impl ModeField<N>,
    x0: &[f64; N],
    h: f64,
    check_now: bool,
) -> Option<(Guard, f64, [f64; N])> {
    let (guards, n) = field.guards();
    let guards = &guards[..n];
    let fires = |g: &Guard, x: &[f64; N]| field.guard_value(*g, x) > 0.0;
    if check_now && let Some(g) = guards.iter().find(|g| fires(g, x0)) {
        return Some((*g, 0.0, *x0));
    }
    let x1 = reintegrate(field, x0, h);
    if !guards.iter().any(|g| fires(g, &x1)) {
        return None;
    }
    // Bisect for the earliest time at which any guard has fired.
    let (mut lo, mut hi, mut x_hi) = (0.0, h, x1);
    for _ in 0..MAX_BISECTIONS {
        if hi - lo <= EVENT_TIME_TOL_S {
            break;
        }
        let mid = 0.5 * (lo + hi);
        let x_mid = reintegrate(field, x0, mid);
        if guards.iter().any(|g| fires(g, &x_mid)) {
            (hi, x_hi) = (mid, x_mid);
        } else {
            lo = mid;
        }
    }
    let guard = guards.iter().find(|g| fires(g, &x_hi))?;
    Some((*guard, hi, x_hi))
}

/// The smooth part of one hybrid step, the same for both plants: from (`t_s`, `x`) at most
/// `step_s` and not past `t_end_s`, cut at the first event of `field`; returns the fired guard,
/// whose jump map the caller applies. `instant_events` counts events at zero elapsed time in a
/// row (see [`MAX_INSTANT_EVENTS`]).
pub(crate) fn step_to_event<const N: usize>(
    field: &impl ModeField<N>,
    x: &mut [f64; N],
    t_s: &mut f64,
    instant_events: &mut usize,
    step_s: f64,
    t_end_s: f64,
) -> Option<Guard> {
    let (t0_s, x0) = (*t_s, *x);
    let remaining = t_end_s - t0_s;
    let h = remaining.min(step_s);
    match locate_event(field, &x0, h, *instant_events < MAX_INSTANT_EVENTS) {
        Some((guard, tau, x_event)) => {
            *instant_events = if tau == 0.0 { *instant_events + 1 } else { 0 };
            *x = x_event;
            *t_s = t0_s + tau;
            Some(guard)
        }
        None => {
            *instant_events = 0;
            *x = reintegrate(field, &x0, h);
            *t_s = if h == remaining { t_end_s } else { t0_s + h };
            None
        }
    }
}

/// x + a·y.
fn axpy<const N: usize>(x: &[f64; N], a: f64, y: &[f64; N]) -> [f64; N] {
    let mut out = *x;
    for i in 0..N {
        out[i] += a * y[i];
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_for_a_quartic() {
        // ẋ = (1, 4t³) with x0 = t: RK4 integrates polynomials of degree ≤ 3 in t exactly
        // (Simpson's rule), so x1 after one step of 0.5 from t = 0.25 is t⁴ evaluated exactly.
        let f = |x: &[f64; 2]| [1.0, 4.0 * x[0].powi(3)];
        let x = rk4_step(f, &[0.25, 0.25f64.powi(4)], 0.5);
        assert_eq!(x[0], 0.75);
        assert!((x[1] - 0.75f64.powi(4)).abs() < 1e-15);
    }

    #[test]
    fn fourth_order_on_the_exponential() {
        // ẋ = x: the error of 1/h steps to t = 1 must drop ≈ 16× when h halves.
        let f = |x: &[f64; 1]| [x[0]];
        let err = |n: usize| {
            let h = 1.0 / n as f64;
            let mut x = [1.0];
            for _ in 0..n {
                x = rk4_step(f, &x, h);
            }
            (x[0] - std::f64::consts::E).abs()
        };
        let ratio = err(20) / err(40);
        assert!((14.0..18.0).contains(&ratio), "ratio {ratio}");
    }
}
