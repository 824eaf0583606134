//! The exponential basis of one LTI mode and the signals (La, L, event functions) built on it.
//!
//! A signal is `c0 + c1·τ + Σ_j r_j e^{λ_j τ} + e^{στ}(P cos ωτ + Q sin ωτ)` with at most three real
//! non-zero eigenvalues and at most one complex pair (the 4-D kind has the zero eigenvalue plus a cubic's
//! roots; the 2-D kinds a quadratic's). Coefficients live in a fixed `[f64; 7]` in the order
//! `[1, τ, e^{λ0 τ}, e^{λ1 τ}, e^{λ2 τ}, e^{στ}cos ωτ, e^{στ}sin ωτ]`, so evaluating any signal is a dot
//! product with the basis values, which cost one exp per real eigenvalue and one exp + sin/cos per pair.
//!
//! In the 4-D kind the slowest real eigenvalue λ0 sits next to the zero eigenvalue of the
//! translation; in the plain exponential form their terms are large and cancel (the particular
//! solution along that mode is ~ acceleration/λ0²). So that kind uses, in slot 2,
//! ψ(τ) = (e^{λ0 τ} − 1 − λ0 τ)/λ0² ≈ τ²/2 instead of e^{λ0 τ}: the same function space with
//! coefficients of physical size (`psi = true`). ψ' = τ + λ0 ψ and ψ(τ + h) = e^{λ0 h}ψ(τ) + ψ(h) + τ ψ'(h).
//!
//! With the drive's first-order current loop in the model (docs/model.md §5) the current's
//! approach to its command, (i − u)·e^{−ω_c τ}, forces every mode: slot 7 holds e^{μτ}, μ = −ω_c
//! (`lag`; 0 and a zero coefficient without the loop, so a loop-less signal is the 7-slot one
//! with an exact +0 added).

use num_complex::Complex64;

/// Number of basis functions.
pub(crate) const NB: usize = 8;
const SLOT_REAL: usize = 2;
const SLOT_COS: usize = 5;
const SLOT_SIN: usize = 6;
/// The current loop's e^{μτ}.
const SLOT_LAG: usize = 7;

/// The eigenvalues a mode's signals are built from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Basis {
    pub n_real: usize,
    pub real: [f64; 3],
    pub has_pair: bool,
    pub sigma: f64,
    pub omega: f64,
    /// Slot 2 holds ψ(λ0, τ) instead of e^{λ0 τ} (see the module docs).
    pub psi: bool,
    /// μ = −ω_c of the current loop's slot 7; 0 without a current loop (slot unused).
    pub lag: f64,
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
        psi: false,
        lag: 0.0,
    };

    /// `values(0.0)` without evaluating anything: ψ(0) = 0, every exponential 1 (unused slots
    /// have zero coefficients, so their value does not matter).
    pub fn values_at_zero(&self) -> [f64; NB] {
        let mut v = [1.0; NB];
        v[1] = 0.0;
        v[SLOT_SIN] = 0.0;
        if self.psi {
            v[SLOT_REAL] = 0.0;
        }
        v
    }

    /// The basis functions at local time τ.
    #[inline]
    pub fn values(&self, tau: f64) -> [f64; NB] {
        let mut v = [0.0; NB];
        v[0] = 1.0;
        v[1] = tau;
        let first_exp = if self.psi {
            v[SLOT_REAL] = psi(self.real[0], tau);
            1
        } else {
            0
        };
        for j in first_exp..self.n_real {
            v[SLOT_REAL + j] = (self.real[j] * tau).exp();
        }
        if self.has_pair {
            let e = (self.sigma * tau).exp();
            let (s, c) = (self.omega * tau).sin_cos();
            v[SLOT_COS] = e * c;
            v[SLOT_SIN] = e * s;
        }
        if self.lag != 0.0 {
            v[SLOT_LAG] = (self.lag * tau).exp();
        }
        v
    }

    /// The largest |λ|² of the basis (the squared rate of its fastest term).
    #[inline]
    fn fastest_rate_squared(&self) -> f64 {
        let mut r: f64 = 0.0;
        for l in &self.real[..self.n_real] {
            r = r.max(l * l);
        }
        if self.has_pair {
            r = r.max(self.sigma * self.sigma + self.omega * self.omega);
        }
        r.max(self.lag * self.lag)
    }

    /// Whether [`Basis::values_near`] takes a shift of `delta` by series.
    #[inline]
    pub fn is_near(&self, delta: f64) -> bool {
        delta * delta * self.fastest_rate_squared() <= SHIFT_MAX_RADIANS * SHIFT_MAX_RADIANS
    }

    /// `values(tau0 + delta)` from `v0 = values(tau0)` without exp or sin/cos when the shift is
    /// tiny (|λ·δ| ≤ [`SHIFT_MAX_RADIANS`] for every eigenvalue), as in the last steps of an event
    /// refinement: e^{λ(τ0+δ)} = e^{λτ0}(1 + expm1(λδ)) with expm1, sin and cos by their Taylor
    /// series, which at that size are exact to rounding. Otherwise evaluates afresh.
    #[inline]
    pub fn values_near(&self, v0: &[f64; NB], tau0: f64, delta: f64) -> [f64; NB] {
        if !self.is_near(delta) {
            return self.values(tau0 + delta);
        }
        let tau = tau0 + delta;
        let mut v = *v0;
        v[1] = tau;
        let first_exp = if self.psi {
            // ψ(τ0 + δ) = e^{λδ}ψ(τ0) + ψ(δ) + τ0·ψ'(δ), ψ'(δ) = δ + λψ(δ).
            let l = self.real[0];
            let psi_d = small_psi(l, delta);
            v[SLOT_REAL] = v0[SLOT_REAL]
                + v0[SLOT_REAL] * small_expm1(l * delta)
                + psi_d
                + tau0 * (delta + l * psi_d);
            1
        } else {
            0
        };
        for j in first_exp..self.n_real {
            let i = SLOT_REAL + j;
            v[i] = v0[i] + v0[i] * small_expm1(self.real[j] * delta);
        }
        if self.has_pair {
            let e = 1.0 + small_expm1(self.sigma * delta);
            let (s, c) = small_sin_cos(self.omega * delta);
            let (ec, es) = (e * c, e * s);
            v[SLOT_COS] = v0[SLOT_COS] * ec - v0[SLOT_SIN] * es;
            v[SLOT_SIN] = v0[SLOT_SIN] * ec + v0[SLOT_COS] * es;
        }
        if self.lag != 0.0 {
            v[SLOT_LAG] = v0[SLOT_LAG] + v0[SLOT_LAG] * small_expm1(self.lag * delta);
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
        let (psi_h, dpsi_h) = if self.psi {
            let l = self.real[0];
            (psi(l, h), h + l * psi(l, h))
        } else {
            (0.0, 0.0)
        };
        StepFactors {
            h,
            real,
            cos: e * c,
            sin: e * s,
            lag: (self.lag * h).exp(),
            psi: self.psi,
            psi_h,
            dpsi_h,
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
        if self.psi {
            // (C ψ)' = C τ + λ0 C ψ.
            d[1] = c[SLOT_REAL];
        }
        if self.has_pair {
            let (p, q) = (c[SLOT_COS], c[SLOT_SIN]);
            d[SLOT_COS] = self.sigma * p + self.omega * q;
            d[SLOT_SIN] = self.sigma * q - self.omega * p;
        }
        d[SLOT_LAG] = self.lag * c[SLOT_LAG];
        Signal(d)
    }

    /// An upper bound of |s⁗(τ)| over [a, b] from the basis values at both ends (every term is
    /// an exponential, so its modulus is largest at one end). Bounds the error of cubic Hermite
    /// interpolation: |s − H| ≤ (b − a)⁴/384 · max|s⁗|.
    pub fn fourth_derivative_bound(&self, s: &Signal, va: &[f64; NB], vb: &[f64; NB]) -> f64 {
        let c = &s.0;
        let mut bound = 0.0;
        for j in 0..self.n_real {
            let l = self.real[j];
            let (ea, eb) = if j == 0 && self.psi {
                // e^{λτ} = 1 + λτ + λ²ψ; (Cψ)⁗ = C λ² e^{λτ} = C λ⁴ (e^{λτ}/λ²).
                let e = |v: &[f64; NB]| 1.0 + l * v[1] + l * l * v[SLOT_REAL];
                (e(va) / (l * l), e(vb) / (l * l))
            } else {
                (va[SLOT_REAL + j], vb[SLOT_REAL + j])
            };
            bound += c[SLOT_REAL + j].abs() * l.powi(4) * ea.abs().max(eb.abs());
        }
        if self.has_pair {
            let amp = (c[SLOT_COS] * c[SLOT_COS] + c[SLOT_SIN] * c[SLOT_SIN]).sqrt();
            let mu4 = (self.sigma * self.sigma + self.omega * self.omega).powi(2);
            let ea = (va[SLOT_COS] * va[SLOT_COS] + va[SLOT_SIN] * va[SLOT_SIN]).sqrt();
            let eb = (vb[SLOT_COS] * vb[SLOT_COS] + vb[SLOT_SIN] * vb[SLOT_SIN]).sqrt();
            bound += amp * mu4 * ea.max(eb);
        }
        let lag4 = self.lag.powi(4);
        bound + c[SLOT_LAG].abs() * lag4 * va[SLOT_LAG].abs().max(vb[SLOT_LAG].abs())
    }

    /// The signal as complex terms `a · τ^n · ψ^p · e^{μ τ}` (p ∈ {0, 1}); at most 8 terms.
    fn terms(&self, s: &Signal) -> ([Term; NB], usize) {
        let c = &s.0;
        let zero = Complex64::new(0.0, 0.0);
        let mut out = [Term {
            a: zero,
            n: 0,
            psi: 0,
            mu: zero,
        }; NB];
        let mut k = 0;
        let mut push = |a: Complex64, n: u32, psi: u32, mu: Complex64| {
            if a != zero {
                out[k] = Term { a, n, psi, mu };
                k += 1;
            }
        };
        let re = |x: f64| Complex64::new(x, 0.0);
        push(re(c[0]), 0, 0, zero);
        push(re(c[1]), 1, 0, zero);
        for j in 0..self.n_real {
            if j == 0 && self.psi {
                push(re(c[SLOT_REAL]), 0, 1, zero);
            } else {
                push(re(c[SLOT_REAL + j]), 0, 0, re(self.real[j]));
            }
        }
        if self.has_pair {
            // e^{στ}(P cos ωτ + Q sin ωτ) = ½(P − iQ)e^{μτ} + ½(P + iQ)e^{μ̄τ}, μ = σ + iω.
            let (p, q) = (c[SLOT_COS], c[SLOT_SIN]);
            let mu = Complex64::new(self.sigma, self.omega);
            push(Complex64::new(0.5 * p, -0.5 * q), 0, 0, mu);
            push(Complex64::new(0.5 * p, 0.5 * q), 0, 0, mu.conj());
        }
        push(re(c[SLOT_LAG]), 0, 0, re(self.lag));
        (out, k)
    }

    /// ∫₀ᵀ a(τ)·b(τ) dτ in closed form (products of exponentials, powers and ψ integrate exactly).
    pub fn integral_of_product(&self, a: &Signal, b: &Signal, t: f64) -> f64 {
        let (ta, na) = self.terms(a);
        let (tb, nb) = self.terms(b);
        let l0 = self.real[0];
        let mut sum = Complex64::new(0.0, 0.0);
        for x in &ta[..na] {
            for y in &tb[..nb] {
                let (n, mu) = (x.n + y.n, x.mu + y.mu);
                let integral = match x.psi + y.psi {
                    0 => integral_power_exp(n, mu, t),
                    1 => integral_power_psi_exp(n, l0, mu, t),
                    _ => integral_power_psi2(n, l0, t),
                };
                sum += x.a * y.a * integral;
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
    lag: f64,
    psi: bool,
    psi_h: f64,
    dpsi_h: f64,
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
        if self.psi {
            w[SLOT_REAL] += self.psi_h + v[1] * self.dpsi_h;
        }
        // (c + i s)·(C + i S): rotation and decay of the pair.
        w[SLOT_COS] = v[SLOT_COS] * self.cos - v[SLOT_SIN] * self.sin;
        w[SLOT_SIN] = v[SLOT_SIN] * self.cos + v[SLOT_COS] * self.sin;
        w[SLOT_LAG] = v[SLOT_LAG] * self.lag;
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
            + c[7] * v[7]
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

    /// a·self + c (the [`Signal::combine`] with no second signal).
    pub fn affine(&self, a: f64, c: f64) -> Signal {
        self.combine(a, &Signal::default(), 0.0, c)
    }

    /// The coefficient of the current loop's e^{μτ} (0 without a loop).
    pub fn lag_coefficient(&self) -> f64 {
        self.0[SLOT_LAG]
    }

    /// Σ |coefficients|: the scale of the signal's terms (rounding of an evaluation is ~ε times it).
    pub fn magnitude(&self) -> f64 {
        self.0.iter().map(|c| c.abs()).sum()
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
    psi: u32,
    mu: Complex64,
}

/// Largest |λ·δ| for which [`Basis::values_near`] uses its series.
const SHIFT_MAX_RADIANS: f64 = 1e-3;

/// e^z − 1 for |z| ≤ [`SHIFT_MAX_RADIANS`]: Taylor to z⁵/5! (remainder < z⁶/6! ≤ 1.4e-21).
#[inline]
fn small_expm1(z: f64) -> f64 {
    z * (1.0 + z * (0.5 + z * (1.0 / 6.0 + z * (1.0 / 24.0 + z * (1.0 / 120.0)))))
}

/// (sin z, cos z) for |z| ≤ [`SHIFT_MAX_RADIANS`]: Taylor to z⁵/5! and z⁶/6! (remainders < 1.4e-21).
#[inline]
fn small_sin_cos(z: f64) -> (f64, f64) {
    let z2 = z * z;
    let sin = z * (1.0 - z2 * (1.0 / 6.0 - z2 * (1.0 / 120.0)));
    let cos = 1.0 - z2 * (0.5 - z2 * (1.0 / 24.0 - z2 * (1.0 / 720.0)));
    (sin, cos)
}

/// ψ(λ, δ) for |λδ| ≤ [`SHIFT_MAX_RADIANS`]: δ² Σ_{m=2}^{6} (λδ)^{m−2}/m! (remainder < 2e-19
/// relative).
#[inline]
fn small_psi(l: f64, delta: f64) -> f64 {
    let x = l * delta;
    let s = 0.5 + x * (1.0 / 6.0 + x * (1.0 / 24.0 + x * (1.0 / 120.0 + x * (1.0 / 720.0))));
    s * delta * delta
}

/// ψ(λ, τ) = (e^{λτ} − 1 − λτ)/λ² = Σ_{m≥2} λ^{m−2} τ^m / m!, without cancellation.
#[inline]
pub(crate) fn psi(l: f64, tau: f64) -> f64 {
    let x = l * tau;
    if x.abs() < 0.1 {
        // Σ_{m≥2} x^{m−2}/m!, Horner; terms to 1/11! reach 1e-17 relative for |x| < 0.1.
        const INV_FACT: [f64; 10] = [
            1.0 / 2.0,
            1.0 / 6.0,
            1.0 / 24.0,
            1.0 / 120.0,
            1.0 / 720.0,
            1.0 / 5040.0,
            1.0 / 40320.0,
            1.0 / 362880.0,
            1.0 / 3628800.0,
            1.0 / 39916800.0,
        ];
        let mut s = 0.0;
        for c in INV_FACT.iter().rev() {
            s = s * x + c;
        }
        s * tau * tau
    } else {
        (x.exp_m1() - x) / (l * l)
    }
}

/// ∫₀ᵀ τⁿ e^{μτ} dτ, by its entire series for |μT| ≤ 8 (cancellation ≤ e^8·ε) and by the stable
/// forward recursion I_n = (Tⁿ e^{μT} − n I_{n−1}) / μ beyond.
pub(crate) fn integral_power_exp(n: u32, mu: Complex64, t: f64) -> Complex64 {
    let z = mu * t;
    if z.norm() <= 8.0 {
        // T^{n+1} Σ_k z^k / (k! (n + k + 1)); 8^k/k! < 1e-17 from k = 50.
        let mut sum = Complex64::new(0.0, 0.0);
        let mut zk = Complex64::new(1.0, 0.0);
        for k in 0..64u32 {
            sum += zk / f64::from(n + k + 1);
            zk = zk * z / f64::from(k + 1);
        }
        sum * t.powi(n as i32 + 1)
    } else {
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

/// ∫₀ᵀ τⁿ ψ(λ, τ) e^{μτ} dτ. For small |λT| by ψ's series Σ_{m≥2} λ^{m−2}/m! ∫τ^{n+m}e^{μτ};
/// otherwise by the divided difference [F_n(μ + λ) − F_n(μ) − λ F_{n+1}(μ)] / λ².
pub(crate) fn integral_power_psi_exp(n: u32, l: f64, mu: Complex64, t: f64) -> Complex64 {
    if (l * t).abs() < 0.5 && (mu * t).norm() <= 8.0 {
        let mut sum = Complex64::new(0.0, 0.0);
        let mut coef = 0.5; // λ^{m−2}/m! at m = 2
        for m in 2..22u32 {
            sum += integral_power_exp(n + m, mu, t) * coef;
            coef *= l / f64::from(m + 1);
        }
        sum
    } else {
        let lc = Complex64::new(l, 0.0);
        (integral_power_exp(n, mu + lc, t)
            - integral_power_exp(n, mu, t)
            - integral_power_exp(n + 1, mu, t) * l)
            / (l * l)
    }
}

/// ∫₀ᵀ τⁿ ψ(λ, τ)² dτ. ψ² = Σ_{m≥4} (2^m − 2m − 2)/m! λ^{m−4} τ^m, used for |λT| ≤ 2; beyond, the
/// expansion of ψ² in exponentials (cancellation ≤ 1/(λT)⁴).
pub(crate) fn integral_power_psi2(n: u32, l: f64, t: f64) -> Complex64 {
    let x = l * t;
    if x.abs() <= 2.0 {
        let mut sum = 0.0;
        let mut fact = 24.0; // m!
        let mut xm = 1.0; // x^{m−4}
        for m in 4..64u32 {
            let c = (2f64.powi(m as i32) - 2.0 * f64::from(m) - 2.0) / fact;
            sum += c * xm / f64::from(n + m + 1);
            fact *= f64::from(m + 1);
            xm *= x;
        }
        Complex64::new(sum * t.powi(n as i32 + 5), 0.0)
    } else {
        let f = |k: u32, m: f64| integral_power_exp(k, Complex64::new(m, 0.0), t);
        (f(n, 2.0 * l) - f(n, l) * 2.0 - f(n + 1, l) * (2.0 * l)
            + f(n, 0.0)
            + f(n + 1, 0.0) * (2.0 * l)
            + f(n + 2, 0.0) * (l * l))
            / (l * l * l * l)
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
            psi: false,
            lag: 0.0,
        }
    }

    fn psi_basis() -> Basis {
        Basis {
            psi: true,
            ..pair_basis()
        }
    }

    fn simpson(f: impl Fn(f64) -> f64, t: f64) -> f64 {
        let n = 20_000;
        let h = t / n as f64;
        let mut s = f(0.0) + f(t);
        for i in 1..n {
            s += f(i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
        }
        s * h / 3.0
    }

    /// The ψ basis with a current loop at 1000 rad/s in slot 7.
    fn lag_basis() -> Basis {
        Basis {
            lag: -1000.0,
            ..psi_basis()
        }
    }

    #[test]
    fn lag_basis_derivative_step_and_integral_are_exact() {
        let b = lag_basis();
        let s = Signal([0.1, 0.2, -3.0, 0.0, 0.0, 0.05, -0.02, 1e-4]);
        assert_derivative_matches_finite_difference(&b, &s);
        assert_steps_match_fresh_values(&b);
        let y = Signal([-0.4, 0.5, 0.7, 0.0, 0.0, -0.1, 0.3, -2e-3]);
        for t in [0.004, 0.2] {
            let exact = b.integral_of_product(&s, &y, t);
            let num = simpson(|tau| s.at(&b.values(tau)) * y.at(&b.values(tau)), t);
            assert!(
                (exact - num).abs() < 1e-11 * (1.0 + num.abs()),
                "T {t}: {exact} vs {num}"
            );
        }
        // The lag slot's term is the one exponential of the signal's fourth derivative here.
        let (va, vb) = (b.values(0.0), b.values(0.001));
        let lag_only = Signal([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1e-4]);
        let bound = b.fourth_derivative_bound(&lag_only, &va, &vb);
        assert!((bound - 1e-4 * 1e12).abs() < 1e-3, "{bound}");
    }

    #[test]
    fn psi_series_and_closed_form_agree_at_the_switch() {
        for l in [-0.3f64, 2.0] {
            let tau = 0.1 / l.abs() * (1.0 - 1e-9);
            let below = psi(l, tau);
            let direct = ((l * tau).exp_m1() - l * tau) / (l * l);
            assert!(
                (below - direct).abs() < 1e-12 * direct.abs(),
                "{below} vs {direct}"
            );
        }
    }

    /// The basis' derivative of `s` against a central finite difference at t = 0.17.
    fn assert_derivative_matches_finite_difference(b: &Basis, s: &Signal) {
        let d = b.derivative(s);
        let (t, h) = (0.17, 1e-6);
        let fd = (s.at(&b.values(t + h)) - s.at(&b.values(t - h))) / (2.0 * h);
        assert!(
            (fd - d.at(&b.values(t))).abs() < 1e-7,
            "fd {fd} vs {}",
            d.at(&b.values(t))
        );
    }

    /// 20 steps of 13 ms by the step factors against the values computed afresh.
    fn assert_steps_match_fresh_values(b: &Basis) {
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
    fn psi_basis_derivative_and_step_are_exact() {
        let b = psi_basis();
        let s = Signal([0.1, 0.2, -3.0, 0.0, 0.0, 0.05, -0.02, 0.0]);
        assert_derivative_matches_finite_difference(&b, &s);
        assert_steps_match_fresh_values(&b);
    }

    #[test]
    fn psi_product_integrals_match_simpson() {
        // Long and short intervals exercise both branches of each ψ integral.
        for (l, t) in [(-0.3, 0.9), (-4.0, 0.9), (-0.3, 0.05)] {
            let b = Basis {
                real: [l, 0.0, 0.0],
                ..psi_basis()
            };
            let x = Signal([0.1, 0.2, -3.0, 0.0, 0.0, 0.05, -0.02, 0.0]);
            let y = Signal([-0.4, 0.5, 0.7, 0.0, 0.0, -0.1, 0.3, 0.0]);
            let exact = b.integral_of_product(&x, &y, t);
            let num = simpson(|tau| x.at(&b.values(tau)) * y.at(&b.values(tau)), t);
            assert!(
                (exact - num).abs() < 1e-11 * (1.0 + num.abs()),
                "λ {l} T {t}: {exact} vs {num}"
            );
        }
    }

    #[test]
    fn derivative_matches_finite_difference() {
        let s = Signal([0.1, 0.2, -0.3, 0.0, 0.0, 0.05, -0.02, 0.0]);
        assert_derivative_matches_finite_difference(&pair_basis(), &s);
    }

    #[test]
    fn step_factors_advance_like_fresh_values() {
        assert_steps_match_fresh_values(&pair_basis());
    }

    #[test]
    fn values_near_matches_fresh_values() {
        // Shifts from rounding size to past the series' range (where it evaluates afresh), both
        // signs, on the ψ basis and on the plain one.
        for b in [pair_basis(), psi_basis(), lag_basis()] {
            let tau0 = 0.137;
            let v0 = b.values(tau0);
            for delta in [1e-15, -3e-12, 5e-9, -2e-6, 3.9e-5, -4.1e-5, 1e-3] {
                let near = b.values_near(&v0, tau0, delta);
                let fresh = b.values(tau0 + delta);
                // A rotating pair's components are exact to rounding of its amplitude.
                let amplitude = fresh[SLOT_COS].hypot(fresh[SLOT_SIN]);
                for i in 0..NB {
                    let scale = if i >= SLOT_COS {
                        amplitude
                    } else {
                        fresh[i].abs()
                    };
                    assert!(
                        (near[i] - fresh[i]).abs() <= 4.0 * f64::EPSILON * scale,
                        "ψ {} δ {delta} slot {i}: {} vs {}",
                        b.psi,
                        near[i],
                        fresh[i]
                    );
                }
            }
        }
    }

    #[test]
    fn product_integral_matches_simpson() {
        let b = pair_basis();
        let x = Signal([0.1, 0.2, -0.3, 0.0, 0.0, 0.05, -0.02, 0.0]);
        let y = Signal([-0.4, 0.0, 0.7, 0.0, 0.0, -0.1, 0.3, 0.0]);
        let t = 0.9;
        let num = simpson(|tau| x.at(&b.values(tau)) * y.at(&b.values(tau)), t);
        let exact = b.integral_of_product(&x, &y, t);
        assert!((exact - num).abs() < 1e-12, "{exact} vs {num}");
    }

    #[test]
    fn power_exp_integral_is_continuous_across_series_switch() {
        for n in 0..3 {
            let t = 1.0;
            let below = integral_power_exp(n, Complex64::new(7.999_999_9, 0.0), t);
            let above = integral_power_exp(n, Complex64::new(8.000_000_1, 0.0), t);
            assert!(
                (below - above).norm() < 1e-6 * below.norm(),
                "n={n}: {below} vs {above}"
            );
        }
    }
}
