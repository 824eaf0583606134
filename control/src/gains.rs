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
