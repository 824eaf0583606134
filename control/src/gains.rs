//! EFL gains of eq. (15): the closed-loop error polynomial
//! `s⁴ + Kddd·s³ + Kdd·s² + Kd·s + Kp = (s² + 2ζω_n·s + ω_n²)(s + p3)(s + p4)`.
//!
//! The dominant complex pair sets the settling of the leg-length error; the two fast real poles
//! only make the fourth-order loop realisable.

use crate::params::EflParams;
use thiserror::Error;

/// Why a set of pole parameters cannot give a stable fourth-order loop.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum GainError {
    #[error("EFL {name} must be finite and > 0, got {value}")]
    NotPositive { name: &'static str, value: f64 },
    #[error("EFL damping ratio zeta must be in (0, 1) for a complex pole pair, got {0}")]
    Damping(f64),
}

/// The four feedback gains of eq. (14), on the errors of L, L', L'' and L'''.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EflGains {
    /// On L_ref − L (1/s⁴).
    pub kp: f64,
    /// On L'_ref − L' (1/s³).
    pub kd: f64,
    /// On L''_ref − L'' (1/s²).
    pub kdd: f64,
    /// On L'''_ref − L''' (1/s).
    pub kddd: f64,
}

impl EflGains {
    /// Gains of eq. (15) from ω_n, ζ, p3 and p4 (the smoothing μ is not used here).
    pub fn from_poles(p: &EflParams) -> Result<Self, GainError> {
        for (name, value) in [
            ("omega_n_rad_per_s", p.omega_n_rad_per_s),
            ("p3_rad_per_s", p.p3_rad_per_s),
            ("p4_rad_per_s", p.p4_rad_per_s),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(GainError::NotPositive { name, value });
            }
        }
        if !(p.zeta > 0.0 && p.zeta < 1.0) {
            return Err(GainError::Damping(p.zeta));
        }
        let (w, z, p3, p4) = (p.omega_n_rad_per_s, p.zeta, p.p3_rad_per_s, p.p4_rad_per_s);
        Ok(Self {
            kp: p3 * p4 * w * w,
            kd: (p3 + p4) * w * w + 2.0 * p3 * p4 * z * w,
            kdd: w * w + 2.0 * z * (p3 + p4) * w + p3 * p4,
            kddd: p3 + p4 + 2.0 * z * w,
        })
    }

    /// Coefficients of the monic characteristic polynomial, highest power first after the
    /// leading 1: `[Kddd, Kdd, Kd, Kp]`.
    pub fn characteristic(&self) -> [f64; 4] {
        [self.kddd, self.kdd, self.kd, self.kp]
    }
}

/// The five gains of the fifth-order EFL (docs/model.md §5), on the errors of L … L'''': the
/// closed-loop error polynomial is eq. (15)'s times (s + p5),
/// `s⁵ + k4·s⁴ + k3·s³ + k2·s² + k1·s + k0 = (s² + 2ζω_n·s + ω_n²)(s + p3)(s + p4)(s + p5)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EflGains5 {
    /// `[k0, k1, k2, k3, k4]`: k_i multiplies L_ref⁽ⁱ⁾ − L⁽ⁱ⁾.
    pub k: [f64; 5],
}

impl EflGains5 {
    /// Eq. (15)'s poles and a fifth real pole at −`p5_rad_per_s`.
    pub fn from_poles(p: &EflParams, p5_rad_per_s: f64) -> Result<Self, GainError> {
        let g = EflGains::from_poles(p)?;
        if !(p5_rad_per_s.is_finite() && p5_rad_per_s > 0.0) {
            return Err(GainError::NotPositive {
                name: "p5_rad_per_s",
                value: p5_rad_per_s,
            });
        }
        // (s⁴ + a3 s³ + a2 s² + a1 s + a0)(s + p5), coefficient by coefficient.
        let [a3, a2, a1, a0] = g.characteristic();
        let p5 = p5_rad_per_s;
        Ok(Self {
            k: [p5 * a0, a0 + p5 * a1, a1 + p5 * a2, a2 + p5 * a3, a3 + p5],
        })
    }

    /// Coefficients of the monic characteristic polynomial, highest power first after the
    /// leading 1: `[k4, k3, k2, k1, k0]`.
    pub fn characteristic(&self) -> [f64; 5] {
        let [k0, k1, k2, k3, k4] = self.k;
        [k4, k3, k2, k1, k0]
    }
}
