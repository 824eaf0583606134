//! The eigen-decomposition of each kind of stance mode, computed once per parameter set.
//!
//! A kind is an LTI system x' = A x + b whose A depends only on the parameters. With A = V Λ V⁻¹ and
//! modal coordinates z = V⁻¹ x, each non-zero eigenvalue gives z_j(τ) = (z_j0 + c_j/λ_j) e^{λ_j τ} − c_j/λ_j
//! (c = V⁻¹ b) and the zero eigenvalue of the 4-D kind gives z_0(τ) = z_00 + c_0 τ: the `A + B t` terms.
//! Complex-conjugate pairs are folded into real form e^{στ}(P cos ωτ + Q sin ωτ).
//!
//! With the current loop a piece is also forced by b_e·e^{μτ} (μ = −ω_c, b_e the current's
//! deviation from its command, through γ/m_e): each modal coordinate gains
//! q_j(e^{μτ} − e^{λ_j τ}), q_j = c_ej/(μ − λ_j), and the zero eigenvalue (c_e0/μ)(e^{μτ} − 1)
//! (docs/model.md §5). μ must not be an eigenvalue (resonance: the form would need τ·e^{μτ}).

use nalgebra::{Matrix3, Matrix4};
use num_complex::Complex64;

use super::StanceError;
use super::signal::{Basis, NB, Signal, StepFactors};
use crate::params::ModelParams;

/// Event bracketing steps by this many radians of the fastest eigenvalue of a kind.
const STEP_RADIANS: f64 = 1.0;
/// Newton iterations that polish the companion-matrix eigenvalues.
const POLISH_ITERATIONS: usize = 4;
/// An eigenvalue whose imaginary part is below this fraction of its modulus is real.
const REAL_TOLERANCE: f64 = 1e-9;
/// Eigenvalues closer than this fraction of the largest are a defective (repeated) pair.
const DISTINCT_TOLERANCE: f64 = 1e-7;
/// Largest accepted condition number ‖V‖·‖V⁻¹‖ of the eigenvector matrix.
const MAX_CONDITION: f64 = 1e10;

/// How an eigenvalue enters the real-form basis.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Slot {
    /// λ = 0 (the translation of the 4-D kind): constant and linear terms.
    Zero,
    /// A real eigenvalue in basis slot 2 + i.
    Real(usize),
    /// The member of a complex pair with ω > 0: gives the cos/sin slots.
    PairPositive,
    /// Its conjugate: folded into the positive member.
    PairNegative,
    /// Padding of a 2-D kind.
    Unused,
}

/// One kind of mode, decomposed.
#[derive(Debug, Clone)]
pub(crate) struct Kind {
    dim: usize,
    lambda: [Complex64; 4],
    slot: [Slot; 4],
    v: [[Complex64; 4]; 4],
    vinv: [[Complex64; 4]; 4],
    pub basis: Basis,
    pub step: StepFactors,
    /// The real linear map [x0, b, b_e] → [La or x coefficients, L coefficients] that
    /// [`Kind::positions_complex`] computes, tabulated once (column-major) so a piece costs at most
    /// 16×7 multiply-adds.
    response: [[f64; 2 * NB]; 12],
}

/// The three kinds of moving modes of a parameter set.
#[derive(Debug, Clone)]
pub(crate) struct Kinds {
    /// Carriage sliding and leg moving, x = [La, L, dLa, dL].
    pub free: Kind,
    /// Carriage held, x = [L, dL].
    pub carriage_held: Kind,
    /// Leg stuck, carriage sliding, x = [La, dLa].
    pub leg_held: Kind,
}

impl Kinds {
    /// `lag` is μ = −ω_c of the current loop, 0 without one.
    pub fn new(p: &ModelParams, lag: f64) -> Result<Kinds, StanceError> {
        Ok(Kinds {
            free: Kind::free(p, lag)?,
            carriage_held: Kind::oscillator(
                p.ms_kg,
                p.b2_n_s_per_m,
                p.k_n_per_m,
                "leg oscillator",
                lag,
            )?,
            leg_held: Kind::oscillator(
                p.me_kg,
                p.b1_n_s_per_m,
                p.k_n_per_m,
                "carriage oscillator",
                lag,
            )?,
        })
    }
}

const ZERO: Complex64 = Complex64::new(0.0, 0.0);
const ONE: Complex64 = Complex64::new(1.0, 0.0);

impl Kind {
    /// The 4-D kind: both masses move.
    fn free(p: &ModelParams, lag: f64) -> Result<Kind, StanceError> {
        let (me, ms, k, b1, b2) = (
            p.me_kg,
            p.ms_kg,
            p.k_n_per_m,
            p.b1_n_s_per_m,
            p.b2_n_s_per_m,
        );
        if b1 + b2 <= 0.0 {
            return Err(StanceError::Degenerate {
                what: "b1 + b2 = 0 makes the zero eigenvalue of the sliding mode defective (no damping at all)",
            });
        }
        // Monic cubic λ³ + a2 λ² + a1 λ + a0 of the non-zero eigenvalues.
        let m = me * ms;
        let cubic = [
            k * (b1 + b2) / m,
            (k * (me + ms) + b1 * b2) / m,
            (me * b2 + ms * b1) / m,
        ];
        let companion = Matrix3::new(
            -cubic[2], -cubic[1], -cubic[0], //
            1.0, 0.0, 0.0, //
            0.0, 1.0, 0.0,
        );
        let eig = companion.complex_eigenvalues();
        let mut roots = [eig[0], eig[1], eig[2]];
        for r in roots.iter_mut() {
            *r = polish_cubic_root(&cubic, *r);
        }
        let (roots, slots) = classify(&roots, "sliding-mode eigenvalues")?;
        let mut lambda = [ZERO; 4];
        let mut slot = [Slot::Zero; 4];
        let mut v = [[ZERO; 4]; 4];
        // Column 0: the translation [1, 1, 0, 0].
        v[0][0] = ONE;
        v[1][0] = ONE;
        for j in 0..3 {
            let l = roots[j];
            let phi = [Complex64::new(k, 0.0), l * l * me + l * b1 + k];
            let col = [phi[0], phi[1], l * phi[0], l * phi[1]];
            let norm = col.iter().map(|c| c.norm_sqr()).sum::<f64>().sqrt();
            for (i, c) in col.iter().enumerate() {
                v[i][j + 1] = *c / norm;
            }
            lambda[j + 1] = l;
            slot[j + 1] = slots[j];
        }
        // The slowest real eigenvalue (sorted first) goes into the ψ slot, see `signal`.
        Kind::assemble(4, lambda, slot, v, true, lag)
    }

    /// A 2-D kind m·x'' = −k·x − b·x' + F in (x, x').
    fn oscillator(
        m: f64,
        b: f64,
        k: f64,
        name: &'static str,
        lag: f64,
    ) -> Result<Kind, StanceError> {
        let disc = b * b - 4.0 * m * k;
        if disc.abs() <= 1e-12 * (b * b + 4.0 * m * k) {
            return Err(StanceError::Degenerate {
                what: if name == "leg oscillator" {
                    "the held-carriage leg oscillator is critically damped (b2² = 4·ms·k): repeated eigenvalue"
                } else {
                    "the stuck-leg carriage oscillator is critically damped (b1² = 4·me·k): repeated eigenvalue"
                },
            });
        }
        let roots = if disc < 0.0 {
            let (s, w) = (-b / (2.0 * m), (-disc).sqrt() / (2.0 * m));
            [Complex64::new(s, w), Complex64::new(s, -w)]
        } else {
            // Numerically stable pair of real roots.
            let q = -0.5 * (b + disc.sqrt());
            [Complex64::new(q / m, 0.0), Complex64::new(k / q, 0.0)]
        };
        let mut lambda = [ZERO; 4];
        let mut slot = [Slot::Unused; 4];
        let mut v = [[ZERO; 4]; 4];
        for (j, l) in roots.iter().enumerate() {
            let norm = (1.0 + l.norm_sqr()).sqrt();
            v[0][j] = ONE / norm;
            v[1][j] = *l / norm;
            lambda[j] = *l;
        }
        if disc < 0.0 {
            slot[0] = Slot::PairPositive;
            slot[1] = Slot::PairNegative;
        } else {
            slot[0] = Slot::Real(0);
            slot[1] = Slot::Real(1);
        }
        // Padding so that the 4×4 inverse is well defined.
        v[2][2] = ONE;
        v[3][3] = ONE;
        Kind::assemble(2, lambda, slot, v, false, lag)
    }

    fn assemble(
        dim: usize,
        lambda: [Complex64; 4],
        slot: [Slot; 4],
        v: [[Complex64; 4]; 4],
        psi: bool,
        lag: f64,
    ) -> Result<Kind, StanceError> {
        let vm = Matrix4::from_fn(|i, j| v[i][j]);
        let inv = vm.try_inverse().ok_or(StanceError::Degenerate {
            what: "the eigenvector matrix of a stance mode is singular",
        })?;
        let condition = vm.norm() * inv.norm();
        if !(condition.is_finite() && condition < MAX_CONDITION) {
            return Err(StanceError::Degenerate {
                what: "the eigenvector matrix of a stance mode is ill-conditioned (nearly repeated eigenvalues)",
            });
        }
        let mut vinv = [[ZERO; 4]; 4];
        for (i, row) in vinv.iter_mut().enumerate() {
            for (j, x) in row.iter_mut().enumerate() {
                *x = inv[(i, j)];
            }
        }
        let mut basis = Basis {
            psi,
            lag,
            ..Basis::STATIC
        };
        // The bracketing step follows the mode's own eigenvalues: the current's term is monotone
        // and its fast start is covered by the dip check's error bound, which includes it.
        let mut fastest: f64 = 0.0;
        for j in 0..dim {
            if lag != 0.0 && (lambda[j] - lag).norm() <= DISTINCT_TOLERANCE * lag.abs() {
                return Err(StanceError::Degenerate {
                    what: "the current loop's rate equals an eigenvalue of a stance mode (resonance)",
                });
            }
            fastest = fastest.max(lambda[j].norm());
            match slot[j] {
                Slot::Real(s) => {
                    basis.real[s] = lambda[j].re;
                    basis.n_real = basis.n_real.max(s + 1);
                }
                Slot::PairPositive => {
                    basis.has_pair = true;
                    basis.sigma = lambda[j].re;
                    basis.omega = lambda[j].im;
                }
                _ => {}
            }
        }
        let step = basis.step_factors(STEP_RADIANS / fastest);
        let mut kind = Kind {
            dim,
            lambda,
            slot,
            v,
            vinv,
            basis,
            step,
            response: [[0.0; 2 * NB]; 12],
        };
        for col in 0..12 {
            let mut input = [[0.0; 4]; 3];
            input[col / 4][col % 4] = 1.0;
            let [x0, b, b_lag] = input;
            let sig = kind.positions_complex(&x0, &b, &b_lag);
            for row in 0..2 * NB {
                kind.response[col][row] = sig[row / NB].0[row % NB];
            }
        }
        Ok(kind)
    }

    /// The position signals of the kind's first `dim/2` coordinates (τ from the piece start) for a
    /// start state `x0`, a constant forcing `b` and the current loop's forcing `b_lag`·e^{μτ} (all in
    /// this kind's coordinates; entries past `dim` are ignored). For the 2-D kinds only `[0]` is
    /// meaningful.
    pub fn positions(&self, x0: &[f64; 4], b: &[f64; 4], b_lag: &[f64; 4]) -> [Signal; 2] {
        let input = [
            x0[0], x0[1], x0[2], x0[3], b[0], b[1], b[2], b[3], b_lag[0], b_lag[1], b_lag[2],
            b_lag[3],
        ];
        // Column-wise axpy over the non-zero inputs (a piece has at most six).
        let mut acc = [0.0; 2 * NB];
        for (col, x) in self.response.iter().zip(input) {
            if x != 0.0 {
                for (a, m) in acc.iter_mut().zip(col) {
                    *a += m * x;
                }
            }
        }
        let mut out = [Signal::default(); 2];
        out[0].0.copy_from_slice(&acc[..NB]);
        out[1].0.copy_from_slice(&acc[NB..]);
        out
    }

    /// [`Kind::positions`] from the modal decomposition (complex arithmetic).
    fn positions_complex(&self, x0: &[f64; 4], b: &[f64; 4], b_lag: &[f64; 4]) -> [Signal; 2] {
        let n = self.dim;
        let mut z0 = [ZERO; 4];
        let mut c = [ZERO; 4];
        let mut c_lag = [ZERO; 4];
        for j in 0..n {
            for i in 0..n {
                z0[j] += self.vinv[j][i] * x0[i];
                c[j] += self.vinv[j][i] * b[i];
                c_lag[j] += self.vinv[j][i] * b_lag[i];
            }
        }
        let mut out = [Signal::default(); 2];
        for (row, sig) in out.iter_mut().enumerate().take(n / 2) {
            let mut s = [0.0; NB];
            for j in 0..n {
                let vij = self.v[row][j];
                match self.slot[j] {
                    Slot::Zero => {
                        s[0] += (vij * z0[j]).re;
                        s[1] += (vij * c[j]).re;
                    }
                    Slot::Real(0) if self.basis.psi => {
                        // z(τ) = z0 e^{λτ} + c (e^{λτ} − 1)/λ = z0 + (λ z0 + c)(τ + λ ψ(τ)).
                        let w = vij * (self.lambda[j] * z0[j] + c[j]);
                        s[0] += (vij * z0[j]).re;
                        s[1] += w.re;
                        s[2] += (self.lambda[j] * w).re;
                    }
                    Slot::Real(r) => {
                        let p = c[j] / self.lambda[j];
                        s[0] -= (vij * p).re;
                        s[2 + r] += (vij * (z0[j] + p)).re;
                    }
                    Slot::PairPositive => {
                        let p = c[j] / self.lambda[j];
                        s[0] -= 2.0 * (vij * p).re;
                        let w = vij * (z0[j] + p);
                        s[5] += 2.0 * w.re;
                        s[6] -= 2.0 * w.im;
                    }
                    Slot::PairNegative | Slot::Unused => {}
                }
                self.add_lag_response(&mut s, j, vij, c_lag[j]);
            }
            *sig = Signal(s);
        }
        out
    }
}

impl Kind {
    /// Adds to `s` modal coordinate j's response to c_lag·e^{μτ} from rest, times its eigenvector
    /// entry `vij`: q(e^{μτ} − e^{λτ}), q = c_lag/(μ − λ), with e^{λτ} in the basis' own form.
    fn add_lag_response(&self, s: &mut [f64; NB], j: usize, vij: Complex64, c_lag: Complex64) {
        let mu = self.basis.lag;
        if mu == 0.0 || c_lag == ZERO {
            return;
        }
        let l = self.lambda[j];
        let w = vij * c_lag / (mu - l);
        match self.slot[j] {
            Slot::Zero => {
                // (c/μ)(e^{μτ} − 1): the same with λ = 0.
                s[0] -= w.re;
                s[LAG] += w.re;
            }
            Slot::Real(0) if self.basis.psi => {
                // e^{λτ} = 1 + λτ + λ²ψ(τ).
                s[0] -= w.re;
                s[1] -= (w * l).re;
                s[2] -= (w * l * l).re;
                s[LAG] += w.re;
            }
            Slot::Real(r) => {
                s[2 + r] -= w.re;
                s[LAG] += w.re;
            }
            Slot::PairPositive => {
                // Both members: 2·Re(w·e^{λτ}) = e^{στ}(2 w.re cos ωτ − 2 w.im sin ωτ).
                s[5] -= 2.0 * w.re;
                s[6] += 2.0 * w.im;
                s[LAG] += 2.0 * w.re;
            }
            Slot::PairNegative | Slot::Unused => {}
        }
    }
}

/// The basis slot of the current loop's e^{μτ}.
const LAG: usize = NB - 1;

/// Newton on the monic cubic `λ³ + a2 λ² + a1 λ + a0` (`a = [a0, a1, a2]`) from a companion-matrix
/// estimate.
fn polish_cubic_root(a: &[f64; 3], mut l: Complex64) -> Complex64 {
    for _ in 0..POLISH_ITERATIONS {
        let p = ((l + a[2]) * l + a[1]) * l + a[0];
        let dp = (l * 3.0 + 2.0 * a[2]) * l + a[1];
        if dp.norm() == 0.0 {
            break;
        }
        l -= p / dp;
    }
    l
}

/// Sorts the cubic's roots into real ones and at most one conjugate pair, exactly conjugate.
fn classify(
    roots: &[Complex64; 3],
    what: &'static str,
) -> Result<([Complex64; 3], [Slot; 3]), StanceError> {
    let scale = roots.iter().map(|r| r.norm()).fold(0.0, f64::max);
    for i in 0..3 {
        for j in i + 1..3 {
            if (roots[i] - roots[j]).norm() <= DISTINCT_TOLERANCE * scale {
                let _ = what;
                return Err(StanceError::Degenerate {
                    what: "the sliding mode has a repeated eigenvalue (defective state matrix)",
                });
            }
        }
    }
    let mut out = [ZERO; 3];
    let mut slots = [Slot::Unused; 3];
    let mut n_real = 0;
    let mut k = 0;
    // Real roots slowest first: the slowest takes the ψ slot of the 4-D kind.
    let mut sorted = *roots;
    sorted.sort_by(|a, b| a.norm().total_cmp(&b.norm()));
    for r in sorted.iter() {
        if r.im.abs() <= REAL_TOLERANCE * r.norm() {
            out[k] = Complex64::new(r.re, 0.0);
            slots[k] = Slot::Real(n_real);
            n_real += 1;
            k += 1;
        }
    }
    if let Some(r) = roots.iter().find(|r| r.im > REAL_TOLERANCE * r.norm()) {
        out[k] = *r;
        slots[k] = Slot::PairPositive;
        out[k + 1] = r.conj();
        slots[k + 1] = Slot::PairNegative;
        k += 2;
    }
    if k != 3 {
        return Err(StanceError::Degenerate {
            what: "the sliding-mode eigenvalues are not one real + a pair or three real",
        });
    }
    Ok((out, slots))
}
