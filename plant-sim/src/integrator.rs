//! The classical fixed-step Runge–Kutta 4 step, on a fixed-size state (no allocation).
//!
//! The hybrid plant integrates one smooth mode at a time, so a single-step method of order 4
//! with a small step is accurate to far below the cross-check tolerances (a test halves the step
//! and checks the lift-off velocity moves by < 1e-9 m/s). Event times are found by re-integrating
//! one step of shorter length from the step start (see `hybrid`), so the same function serves as
//! the dense output.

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
