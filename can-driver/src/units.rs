//! Unit conversion at the bus edge: drive revolutions ↔ model metres through the screw lead,
//! amperes ↔ newton-metres through the torque constant, with the encoder's offset and sign.
//!
//! Convention (the same as `config/can.toml`): `x_m = sign · lead · rev + offset`,
//! `v_m_per_s = sign · lead · rev_per_s`, `torque_nm = sign · kt · current_a`.

use thiserror::Error;

/// One axis's conversion constants, validated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisUnits {
    lead_m_per_rev: f64,
    torque_constant_nm_per_a: f64,
    offset_m: f64,
    sign: f64,
}

/// A conversion constant that cannot be used.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
pub enum UnitsError {
    #[error("lead_m_per_rev must be finite and > 0, got {0}")]
    Lead(f64),
    #[error("torque_constant_nm_per_a must be finite and > 0, got {0}")]
    TorqueConstant(f64),
    #[error("offset_m must be finite, got {0}")]
    Offset(f64),
    #[error("sign must be +1 or -1, got {0}")]
    Sign(f64),
}

impl AxisUnits {
    /// Checks every constant; for a pure encoder pass any positive torque constant (unused).
    pub fn new(
        lead_m_per_rev: f64,
        torque_constant_nm_per_a: f64,
        offset_m: f64,
        sign: f64,
    ) -> Result<Self, UnitsError> {
        if !(lead_m_per_rev.is_finite() && lead_m_per_rev > 0.0) {
            return Err(UnitsError::Lead(lead_m_per_rev));
        }
        if !(torque_constant_nm_per_a.is_finite() && torque_constant_nm_per_a > 0.0) {
            return Err(UnitsError::TorqueConstant(torque_constant_nm_per_a));
        }
        if !offset_m.is_finite() {
            return Err(UnitsError::Offset(offset_m));
        }
        if sign != 1.0 && sign != -1.0 {
            return Err(UnitsError::Sign(sign));
        }
        Ok(Self {
            lead_m_per_rev,
            torque_constant_nm_per_a,
            offset_m,
            sign,
        })
    }

    pub fn m_from_rev(&self, rev: f64) -> f64 {
        self.sign * self.lead_m_per_rev * rev + self.offset_m
    }

    pub fn rev_from_m(&self, x_m: f64) -> f64 {
        (x_m - self.offset_m) / (self.sign * self.lead_m_per_rev)
    }

    pub fn m_per_s_from_rev_per_s(&self, rev_per_s: f64) -> f64 {
        self.sign * self.lead_m_per_rev * rev_per_s
    }

    pub fn rev_per_s_from_m_per_s(&self, v_m_per_s: f64) -> f64 {
        v_m_per_s / (self.sign * self.lead_m_per_rev)
    }

    /// The motor torque a drive must be commanded to produce the model's current.
    pub fn torque_nm_from_current_a(&self, current_a: f64) -> f64 {
        self.sign * self.torque_constant_nm_per_a * current_a
    }

    pub fn current_a_from_torque_nm(&self, torque_nm: f64) -> f64 {
        torque_nm / (self.sign * self.torque_constant_nm_per_a)
    }

    /// A drive's measured motor current (Iq, in the motor's sense) in the model's sense.
    pub fn model_current_a_from_iq_a(&self, iq_a: f64) -> f64 {
        self.sign * iq_a
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)
mod tests {
    use super::*;

    #[test]
    fn bad_constants_are_refused() {
        assert_eq!(
            AxisUnits::new(0.0, 1.0, 0.0, 1.0),
            Err(UnitsError::Lead(0.0))
        );
        assert!(matches!(
            AxisUnits::new(f64::NAN, 1.0, 0.0, 1.0),
            Err(UnitsError::Lead(_))
        ));
        assert_eq!(
            AxisUnits::new(0.01, -1.0, 0.0, 1.0),
            Err(UnitsError::TorqueConstant(-1.0))
        );
        assert!(matches!(
            AxisUnits::new(0.01, 1.0, f64::INFINITY, 1.0),
            Err(UnitsError::Offset(_))
        ));
        assert_eq!(
            AxisUnits::new(0.01, 1.0, 0.0, 0.5),
            Err(UnitsError::Sign(0.5))
        );
    }

    #[test]
    fn conversions_invert_and_honour_sign_and_offset() {
        let u = AxisUnits::new(0.05, 0.08, 1.0, -1.0).unwrap();
        // One revolution forward with sign −1 moves 5 cm down from the 1 m offset.
        assert!((u.m_from_rev(1.0) - 0.95).abs() < 1e-12);
        for x in [-2.0, 0.0, 0.3, 1.7] {
            assert!((u.m_from_rev(u.rev_from_m(x)) - x).abs() < 1e-12);
            assert!((u.m_per_s_from_rev_per_s(u.rev_per_s_from_m_per_s(x)) - x).abs() < 1e-12);
            assert!((u.current_a_from_torque_nm(u.torque_nm_from_current_a(x)) - x).abs() < 1e-12);
        }
        assert!((u.torque_nm_from_current_a(2.0) + 0.16).abs() < 1e-12);
    }
}
