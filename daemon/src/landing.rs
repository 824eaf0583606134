//! The controlled landing on `Stop`: instead of zero current and the drives idle at once, the
//! robot is brought down to rest on its foot, then stopped.
//!
//! Why: on Hopper C the current only pushes (u ≥ 0), so the one thing a stop can do wrong is drop
//! the current mid-stance with the spring wound up: the spring then throws the carriage into its
//! home stop, and the hop goes on with the drives idle (the robot falls from its apex with
//! nobody in control). The landing keeps the drives in closed loop and replaces the stance law
//! by a **one-sided brake on the carriage**: `u = clamp(−b·L̇a / γ, 0, u_max)`. It never pushes
//! the carriage out (no energy in), and brakes it whenever it returns towards its home stop, so
//! the energy stored in the spring goes into the brake instead of the next flight, and the
//! carriage reaches its stop slowly. From then on each stance is passive (the carriage rests on
//! its stop) and loses the foot's impact, the lift-off drag and the leg's friction: the apex
//! decays over the next stances until the robot stands on its foot. Once it has stood still for
//! [`crate::phase::LAUNCH_AFTER_REST_CYCLES`] the phase machine stops it as before (zero
//! current, drives idle, `Stopped` latched, its value the landing's duration in seconds).
//!
//! Bounded: after `safety.landing_timeout_s` (default [`DEFAULT_LANDING_TIMEOUT_S`]) it stops at
//! once (`LandingTimeout`: a robot hanging on its rail never stands). Never used for faults: a
//! fault still zeroes the current in its detecting cycle. A second `Stop` stops at once.

use control::controller::CurrentCommand;

/// The brake's damping, N·s/m of carriage speed towards the home stop (assumed: a carriage
/// returning at 1 m/s, the speed the unbraked spring gives it from mid-travel, takes ≈ 3.9 A).
pub const BRAKE_N_S_PER_M: f64 = 200.0;
/// The most current the brake asks for (A; also within the configured limits).
pub const BRAKE_CURRENT_MAX_A: f64 = 5.0;
/// How long a landing may take before the robot is stopped at once (s).
pub const DEFAULT_LANDING_TIMEOUT_S: f64 = 15.0;

/// The landing's current law on the believed model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Brake {
    gamma_n_per_a: f64,
    u_max_a: f64,
}

impl Brake {
    /// γ of the believed model; `u_max_a` the configured upper limit (the brake takes the
    /// lower of it and [`BRAKE_CURRENT_MAX_A`]).
    pub fn new(gamma_n_per_a: f64, u_max_a: f64) -> Self {
        Self {
            gamma_n_per_a,
            u_max_a: u_max_a.clamp(0.0, BRAKE_CURRENT_MAX_A),
        }
    }

    /// The current for a carriage moving at `dla_m_per_s` (positive: away from its home stop).
    /// A non-finite speed gives 0 A (the estimator's fault path handles the estimate).
    pub fn command(&self, dla_m_per_s: f64) -> CurrentCommand {
        let wanted = -BRAKE_N_S_PER_M * dla_m_per_s / self.gamma_n_per_a;
        if !wanted.is_finite() {
            return CurrentCommand::default();
        }
        let u_a = wanted.clamp(0.0, self.u_max_a);
        CurrentCommand {
            u_a,
            saturated: wanted > self.u_max_a,
            ..CurrentCommand::default()
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)
mod tests {
    use super::*;

    #[test]
    fn the_brake_only_resists_a_return_and_is_bounded() {
        let b = Brake::new(51.1, 20.0);
        assert_eq!(b.command(0.3).u_a, 0.0, "never pushes the carriage out");
        assert_eq!(b.command(0.0).u_a, 0.0);
        let u = b.command(-0.5).u_a;
        assert!((u - 100.0 / 51.1).abs() < 1e-12, "{u}");
        let fast = b.command(-10.0);
        assert_eq!(fast.u_a, BRAKE_CURRENT_MAX_A);
        assert!(fast.saturated);
        assert_eq!(Brake::new(51.1, 3.0).command(-10.0).u_a, 3.0);
        assert_eq!(b.command(f64::NAN).u_a, 0.0);
    }
}
