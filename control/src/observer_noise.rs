//! The observer's gains from a description of its sensors: for each encoder the noise of its
//! reading (the count's quantisation, q²/12, plus any additive noise), and one process noise,
//! the acceleration the observer's model leaves unexplained; from them the steady-state Kalman
//! gain of each channel's position/rate correction at the control period (docs/realism.md,
//! "The observer's gains from the sensors").
//!
//! Each channel is a double integrator between samples, its acceleration the model's plus an
//! unmodelled one held over the sample period, white, of standard deviation σa; the reading is
//! the position with white noise of variance R. The steady-state Kalman filter of that model is
//! the α–β filter with α and β given by the tracking index λ = σa·T²/√R alone (Kalata's closed
//! form, [`steady_state_gains`]); [`riccati_gains`] iterates the Riccati equation instead, the
//! check of the closed form.
//!
//! Pure and allocation-free; used once, when an observer is built.

use crate::observer::{ChannelGains, ObserverError, ObserverParams};
use nalgebra::{Matrix1x2, Matrix2, Vector2};

/// The process noise assumed when no other is given, m/s²: the standard deviation of the
/// acceleration the observer's model misses (docs/realism.md, "The observer's gains from the
/// sensors", for how it was chosen).
pub const ASSUMED_PROCESS_NOISE_M_PER_S2: f64 = 1.0;

/// One encoder's reading: its count and the standard deviation of its additive noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChannelNoise {
    /// Travel per count, m (0: not quantised).
    pub count_m: f64,
    /// Standard deviation of the noise added before counting, m.
    pub noise_m: f64,
}

impl ChannelNoise {
    /// The reading's variance about the true position, m²: a count's rounding error is uniform
    /// over ±q/2 (variance q²/12) and independent of the additive noise.
    pub fn variance_m2(&self) -> f64 {
        self.count_m * self.count_m / 12.0 + self.noise_m * self.noise_m
    }
}

/// What the observer's gains are derived from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorNoise {
    /// The carriage's motor encoder through the screw.
    pub carriage: ChannelNoise,
    /// The rod's linear encoder (the leg length in stance).
    pub leg: ChannelNoise,
    /// The boom's height encoder (the hip in flight).
    pub hip: ChannelNoise,
    /// Standard deviation of the unmodelled acceleration, m/s² (> 0), the same on every channel.
    pub process_noise_m_per_s2: f64,
}

impl SensorNoise {
    /// Every value finite and ≥ 0, the process noise > 0; else the first key that is not.
    pub fn check(&self) -> Result<(), ObserverError> {
        let bad = |name, value, rule| Err(ObserverError::Param { name, value, rule });
        for (name, v) in [
            ("carriage_count_m", self.carriage.count_m),
            ("carriage_noise_m", self.carriage.noise_m),
            ("leg_count_m", self.leg.count_m),
            ("leg_noise_m", self.leg.noise_m),
            ("body_count_m", self.hip.count_m),
            ("body_noise_m", self.hip.noise_m),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(name, v, "finite and >= 0");
            }
        }
        let s = self.process_noise_m_per_s2;
        if !(s.is_finite() && s > 0.0) {
            return bad("process_noise_m_per_s2", s, "finite and > 0");
        }
        Ok(())
    }

    /// The observer's parameters for a control period `dt_s`: each channel's steady-state
    /// Kalman gains, the drive's current loop at `current_bandwidth_rad_per_s`, no look-ahead.
    pub fn params(
        &self,
        dt_s: f64,
        current_bandwidth_rad_per_s: f64,
    ) -> Result<ObserverParams, ObserverError> {
        self.check()?;
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return Err(ObserverError::Param {
                name: "dt_s",
                value: dt_s,
                rule: "finite and > 0",
            });
        }
        let s = self.process_noise_m_per_s2;
        let gains = |c: &ChannelNoise| steady_state_gains(c.variance_m2(), s, dt_s);
        Ok(ObserverParams {
            carriage: gains(&self.carriage),
            leg: gains(&self.leg),
            hip: gains(&self.hip),
            current_bandwidth_rad_per_s,
            predict_ahead_s: 0.0,
        })
    }
}

/// The steady-state Kalman gain of one channel, closed form: readings of variance
/// `measurement_variance_m2` every `dt_s`, an unmodelled acceleration of standard deviation
/// `process_noise_m_per_s2` held over each period. With the tracking index
/// λ = σa·T²/√R and r = 4 / (4 + λ + √(λ² + 8λ)) (the root in (0, 1] of the Riccati equation's
/// characteristic polynomial), α = 1 − r² and β = 2·(1 − r)²; the rate gain is β/T. Exact
/// readings (R = 0) give α = 1, β = 2. For positive, finite σa and T.
pub fn steady_state_gains(
    measurement_variance_m2: f64,
    process_noise_m_per_s2: f64,
    dt_s: f64,
) -> ChannelGains {
    let lambda = process_noise_m_per_s2 * dt_s * dt_s / measurement_variance_m2.sqrt();
    let r = if lambda.is_infinite() {
        0.0
    } else {
        4.0 / (4.0 + lambda + (lambda * lambda + 8.0 * lambda).sqrt())
    };
    ChannelGains {
        position_gain: 1.0 - r * r,
        rate_gain_per_s: 2.0 * (1.0 - r) * (1.0 - r) / dt_s,
    }
}

/// The same gain by `iterations` steps of the discrete Riccati equation from an uninformed start
/// (P = 1 m², 1 m²/s²): P⁻ = F·P·Fᵀ + Q, K = P⁻·Hᵀ/(H·P⁻·Hᵀ + R), P = (I − K·H)·P⁻, with
/// F = [[1, T], [0, 1]], Q = σa²·G·Gᵀ, G = [T²/2, T]ᵀ, H = [1, 0]. The gain of the last step.
pub fn riccati_gains(
    measurement_variance_m2: f64,
    process_noise_m_per_s2: f64,
    dt_s: f64,
    iterations: usize,
) -> ChannelGains {
    let t = dt_s;
    let f = Matrix2::new(1.0, t, 0.0, 1.0);
    let g = Vector2::new(0.5 * t * t, t);
    let q = g * g.transpose() * (process_noise_m_per_s2 * process_noise_m_per_s2);
    let h = Matrix1x2::new(1.0, 0.0);
    let mut p = Matrix2::identity();
    let mut k = Vector2::zeros();
    for _ in 0..iterations {
        let prior = f * p * f.transpose() + q;
        let s = (h * prior * h.transpose())[(0, 0)] + measurement_variance_m2;
        k = prior * h.transpose() / s;
        p = (Matrix2::identity() - k * h) * prior;
    }
    ChannelGains {
        position_gain: k[0],
        rate_gain_per_s: k[1],
    }
}
