//! Flight maps: apex to touchdown state, lift-off velocity to next apex (docs/hopper-model.md §2.6–§2.9).
//!
//! Flight is ballistic for the whole robot (m_s + m_f). With u = 0 in flight the spring pushes the
//! carriage back to its home stop (docs/hopper-model.md §2.8), so every touchdown starts with the carriage at home
//! and at rest. Touchdown is inelastic for the foot; the sprung mass keeps its velocity. At lift-off
//! the rod drags the foot along and momentum is conserved: v+ = m_s v− / (m_s + m_f).

use crate::params::ModelParams;
use crate::stance_state::StanceState;

/// Why a flight map refused its input.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum FlightError {
    /// A number that must be finite is not.
    #[error("{what} must be a finite number, got {value}")]
    NotFinite { what: &'static str, value: f64 },
    /// The apex is below the height at which the foot touches the ground, so there is no fall.
    #[error(
        "apex {apex_m} m is below ground {ground_m} m + leg length L0 {l0_m} m: the foot cannot touch down from there"
    )]
    ApexBelowTouchdown {
        apex_m: f64,
        ground_m: f64,
        l0_m: f64,
    },
}

/// The stance state at touchdown after falling from `apex_m` onto ground at `ground_m` (world frame).
///
/// The hip falls from the apex to `ground + L0`: L = L0, dL = −sqrt(2 g (apex − ground − L0)); the
/// carriage is at its home stop at rest (La = 0, dLa = 0). An apex exactly at `ground + L0` gives dL = 0.
pub fn touchdown_from_apex(
    p: &ModelParams,
    apex_m: f64,
    ground_m: f64,
) -> Result<StanceState, FlightError> {
    if !apex_m.is_finite() {
        return Err(FlightError::NotFinite {
            what: "apex height",
            value: apex_m,
        });
    }
    if !ground_m.is_finite() {
        return Err(FlightError::NotFinite {
            what: "ground height",
            value: ground_m,
        });
    }
    let fall_m = apex_m - ground_m - p.l0_m;
    if fall_m < 0.0 {
        return Err(FlightError::ApexBelowTouchdown {
            apex_m,
            ground_m,
            l0_m: p.l0_m,
        });
    }
    Ok(StanceState {
        la_m: 0.0,
        l_m: p.l0_m,
        dla_m_per_s: 0.0,
        dl_m_per_s: -(2.0 * p.g_m_per_s2 * fall_m).sqrt(),
    })
}

/// The lift-off velocity of the whole robot after the rod has dragged the foot along (docs/hopper-model.md §2.7):
/// v+ = m_s v / (m_s + m_f) = (1 − ρ) v.
pub fn velocity_after_liftoff(p: &ModelParams, liftoff_dl_m_per_s: f64) -> f64 {
    p.ms_kg * liftoff_dl_m_per_s / (p.ms_kg + p.mf_kg)
}

/// The next apex (world frame) after a lift-off with sprung-mass velocity `liftoff_dl_m_per_s`
/// (dL just before the rod hits its stop) from ground at `ground_m`:
/// apex = ground + L0 + v+² / (2 g) with v+ from [`velocity_after_liftoff`].
///
/// A lift-off velocity ≤ 0 means the robot does not leave the ground: the result is `ground + L0`.
/// A non-finite input gives a non-finite result.
pub fn apex_after_liftoff(p: &ModelParams, ground_m: f64, liftoff_dl_m_per_s: f64) -> f64 {
    if liftoff_dl_m_per_s.is_nan() {
        return f64::NAN;
    }
    let v_plus = velocity_after_liftoff(p, liftoff_dl_m_per_s.max(0.0));
    ground_m + p.l0_m + v_plus * v_plus / (2.0 * p.g_m_per_s2)
}
