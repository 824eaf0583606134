//! The exponential basis of one LTI mode and the signals (La, L, event functions) built on it.
//!
//! A signal is `c0 + c1·τ + Σ_j r_j e^{λ_j τ} + e^{στ}(P cos ωτ + Q sin ωτ)` with at most three real
//! non-zero eigenvalues and at most one complex pair (the 4-D kind has the zero eigenvalue plus a cubic's
//! roots; the 2-D kinds a quadratic's). Coefficients live in a fixed `[f64; 7]` in the order
//! `[1, τ, e^{λ0 τ}, e^{λ1 τ}, e^{λ2 τ}, e^{στ}cos ωτ, e^{στ}sin ωτ]`, so evaluating any signal is a dot
//! product with the basis values, which cost one exp per real eigenvalue and one exp + sin/cos per pair.

use num_complex::Complex64;

/// Number of basis functions.
pub(crate) const NB: usize = 7;
const SLOT_REAL: usize = 2;
const SLOT_COS: usize = 5;
const SLOT_SIN: usize = 6;

/// The eigenvalues a mode's signals are built from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Basis {
    pub n_real: usize,
    pub real: [f64; 3],
    pub has_pair: bool,
    pub sigma: f64,
    pub omega: f64,
}

/// Coefficients on a [`Basis`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct Signal(pub [f64; NB]);

impl Basis {
    /// A basis with no dynamics (every signal is constant).
    pub const STATIC: Basis = Basis {
        n_real: 0,
        real: [0.0; 3],
        has_pair: false,
        sigma: 0.0,
        omega: 0.0,
    };

    /// The basis functions at local time τ.
    #[inline]
    pub fn values(&self, tau: f64) -> [f64; NB] {
        let mut v = [0.0; NB];
        v[0] = 1.0;
        v[1] = tau;
        for j in 0..self.n_real {
            v[SLOT_REAL + j] = (self.real[j] * tau).exp();
        }
        if self.has_pair {
            let e = (self.sigma * tau).exp();
            let (s, c) = (self.omega * tau).sin_cos();
            v[SLOT_COS] = e * c;
            v[SLOT_SIN] = e * s;
        }
        v
    }

    /// Multipliers that advance basis values by a fixed step h: `values(τ + h)` equals
    /// `advance(values(τ), step)` up to rounding. Used to bracket events cheaply.
    pub fn step_factors(&self, h: f64) -> StepFactors {
        let mut real = [0.0; 3];
        for (f, l) in real.iter_mut().zip(&self.real).take(self.n_real) {
            *f = (l * h).exp();
        }
        let e = (self.sigma * h).exp();
        let (s, c) = (self.omega * h).sin_cos();
        StepFactors {
            h,
            real,
            cos: e * c,
            sin: e * s,
        }
    }

    /// The derivative of a signal, exactly.
    #[inline]
    pub fn derivative(&self, s: &Signal) -> Signal {
        let c = &s.0;
        let mut d = [0.0; NB];
        d[0] = c[1];
        for j in 0..self.n_real {
            d[SLOT_REAL + j] = self.real[j] * c[SLOT_REAL + j];
        }
        if self.has_pair {
            let (p, q) = (c[SLOT_COS], c[SLOT_SIN]);
            d[SLOT_COS] = self.sigma * p + self.omega * q;
            d[SLOT_SIN] = self.sigma * q - self.omega * p;
        }
        Signal(d)
    }

    /// The signal as complex exponential terms `a · τ^n · e^{μ τ}`; at most 7 terms.
    fn terms(&self, s: &Signal) -> ([Term; NB], usize) {
        let c = &s.0;
        let zero = Complex64::new(0.0, 0.0);
        let mut out = [Term {
            a: zero,
            n: 0,
            mu: zero,
        }; NB];
        let mut k = 0;
        let mut push = |a: Complex64, n: u32, mu: Complex64| {
            if a != zero {
                out[k] = Term { a, n, mu };
                k += 1;
            }
        };
        push(Complex64::new(c[0], 0.0), 0, zero);
        push(Complex64::new(c[1], 0.0), 1, zero);
        for j in 0..self.n_real {
            push(
                Complex64::new(c[SLOT_REAL + j], 0.0),
                0,
                Complex64::new(self.real[j], 0.0),
            );
        }
        if self.has_pair {
            // e^{στ}(P cos ωτ + Q sin ωτ) = ½(P − iQ)e^{μτ} + ½(P + iQ)e^{μ̄τ}, μ = σ + iω.
            let (p, q) = (c[SLOT_COS], c[SLOT_SIN]);
            let mu = Complex64::new(self.sigma, self.omega);
            push(Complex64::new(0.5 * p, -0.5 * q), 0, mu);
            push(Complex64::new(0.5 * p, 0.5 * q), 0, mu.conj());
        }
        (out, k)
    }

    /// ∫₀ᵀ a(τ)·b(τ) dτ in closed form (products of exponentials integrate exactly).
    pub fn integral_of_product(&self, a: &Signal, b: &Signal, t: f64) -> f64 {
        let (ta, na) = self.terms(a);
        let (tb, nb) = self.terms(b);
        let mut sum = Complex64::new(0.0, 0.0);
        for x in &ta[..na] {
            for y in &tb[..nb] {
                sum += x.a * y.a * integral_power_exp(x.n + y.n, x.mu + y.mu, t);
            }
        }
        sum.re
    }
}

/// See [`Basis::step_factors`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct StepFactors {
    pub h: f64,
    real: [f64; 3],
    cos: f64,
    sin: f64,
}

impl StepFactors {
    /// Basis values at τ + h from those at τ.
    #[inline]
    pub fn advance(&self, v: &[f64; NB]) -> [f64; NB] {
        let mut w = *v;
        w[1] = v[1] + self.h;
        for j in 0..3 {
            w[SLOT_REAL + j] = v[SLOT_REAL + j] * self.real[j];
        }
        // (c + i s)·(C + i S): rotation and decay of the pair.
        w[SLOT_COS] = v[SLOT_COS] * self.cos - v[SLOT_SIN] * self.sin;
        w[SLOT_SIN] = v[SLOT_SIN] * self.cos + v[SLOT_COS] * self.sin;
        w
    }
}

impl Signal {
    /// A constant signal.
    pub fn constant(c: f64) -> Signal {
        let mut s = [0.0; NB];
        s[0] = c;
        Signal(s)
    }

    /// The value at the given basis values.
    #[inline]
    pub fn at(&self, v: &[f64; NB]) -> f64 {
        let c = &self.0;
        c[0] * v[0]
            + c[1] * v[1]
            + c[2] * v[2]
            + c[3] * v[3]
            + c[4] * v[4]
            + c[5] * v[5]
            + c[6] * v[6]
    }

    /// `self·a + other·b + c`: event functions are linear combinations of La, L and their derivatives.
    pub fn combine(&self, a: f64, other: &Signal, b: f64, c: f64) -> Signal {
        let mut s = [0.0; NB];
        for (i, si) in s.iter_mut().enumerate() {
            *si = a * self.0[i] + b * other.0[i];
        }
        s[0] += c;
        Signal(s)
    }

    /// `self·a`.
    pub fn scaled(&self, a: f64) -> Signal {
        self.combine(a, &Signal::default(), 0.0, 0.0)
    }
}

#[derive(Debug, Clone, Copy)]
struct Term {
    a: Complex64,
    n: u32,
    mu: Complex64,
}

/// ∫₀ᵀ τⁿ e^{μτ} dτ for n ≤ 2 (any n works), without cancellation for small |μT|.
pub(crate) fn integral_power_exp(n: u32, mu: Complex64, t: f64) -> Complex64 {
    let z = mu * t;
    if z.norm() < 1.0 {
        // T^{n+1} Σ_m z^m / (m! (n + m + 1)): terms fall below 1e-17 relative by m = 20.
        let mut sum = Complex64::new(0.0, 0.0);
        let mut zm = Complex64::new(1.0, 0.0);
        for m in 0..24u32 {
            sum += zm / f64::from(n + m + 1);
            zm = zm * z / f64::from(m + 1);
        }
        sum * t.powi(n as i32 + 1)
    } else {
        // I_n = (Tⁿ e^{μT} − n I_{n−1}) / μ, I_0 = (e^{μT} − 1)/μ.
        let e = z.exp();
        let mut i = (e - 1.0) / mu;
        let mut tn = 1.0;
        for m in 1..=n {
            tn *= t;
            i = (e * tn - f64::from(m) * i) / mu;
        }
        i
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pair_basis() -> Basis {
        Basis {
            n_real: 1,
            real: [-0.3, 0.0, 0.0],
            has_pair: true,
            sigma: -0.2,
            omega: 25.0,
        }
    }

    #[test]
    fn derivative_matches_finite_difference() {
        let b = pair_basis();
        let s = Signal([0.1, 0.2, -0.3, 0.0, 0.0, 0.05, -0.02]);
        let d = b.derivative(&s);
        let (t, h) = (0.17, 1e-6);
        let fd = (s.at(&b.values(t + h)) - s.at(&b.values(t - h))) / (2.0 * h);
        assert!(
            (fd - d.at(&b.values(t))).abs() < 1e-7,
            "fd {fd} vs {}",
            d.at(&b.values(t))
        );
    }

    #[test]
    fn step_factors_advance_like_fresh_values() {
        let b = pair_basis();
        let f = b.step_factors(0.013);
        let mut v = b.values(0.0);
        for _ in 0..20 {
            v = f.advance(&v);
        }
        let w = b.values(20.0 * 0.013);
        for i in 0..NB {
            assert!(
                (v[i] - w[i]).abs() < 1e-13,
                "slot {i}: {} vs {}",
                v[i],
                w[i]
            );
        }
    }

    #[test]
    fn product_integral_matches_simpson() {
        let b = pair_basis();
        let x = Signal([0.1, 0.2, -0.3, 0.0, 0.0, 0.05, -0.02]);
        let y = Signal([-0.4, 0.0, 0.7, 0.0, 0.0, -0.1, 0.3]);
        let t = 0.9;
        let n = 20_000;
        let h = t / n as f64;
        let f = |tau: f64| x.at(&b.values(tau)) * y.at(&b.values(tau));
        let mut simpson = f(0.0) + f(t);
        for i in 1..n {
            simpson += f(i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
        }
        simpson *= h / 3.0;
        let exact = b.integral_of_product(&x, &y, t);
        assert!((exact - simpson).abs() < 1e-12, "{exact} vs {simpson}");
    }

    #[test]
    fn power_exp_integral_is_continuous_across_series_switch() {
        for n in 0..3 {
            let t = 1.0;
            let below = integral_power_exp(n, Complex64::new(0.999_999_9, 0.0), t);
            let above = integral_power_exp(n, Complex64::new(1.000_000_1, 0.0), t);
            assert!((below - above).norm() < 1e-6, "n={n}: {below} vs {above}");
        }
    }
}
