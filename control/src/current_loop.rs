//! The drive's current loop as the controllers model it (docs/model.md §5): a first-order lag
//! di/dt = ω_c(u − i) from the commanded current u to the actuator's current i, and the options
//! that say which controller parts model it.
//!
//! Why a module of its own: the state observer predicts with the lag, hopperd's cycle and the
//! studies keep the lag of the commands they sent when there is no observer, and the FF and
//! the fifth-order EFL are built on its bandwidth: one formula and one set of options for all.

use crate::efl::EflOrder;

/// Whether `omega_c_rad_per_s` is a current-loop bandwidth: > 0 (infinite: no loop), not NaN.
pub fn is_bandwidth(omega_c_rad_per_s: f64) -> bool {
    omega_c_rad_per_s > 0.0
}

/// The current after holding the command `u_a` for `h_s` from `i_a`, exact for a first-order
/// loop of bandwidth `omega_c_rad_per_s` (infinite: the command at once).
pub fn lag_step_a(i_a: f64, u_a: f64, omega_c_rad_per_s: f64, h_s: f64) -> f64 {
    let k = if omega_c_rad_per_s.is_infinite() {
        1.0
    } else {
        1.0 - (-omega_c_rad_per_s * h_s).exp()
    };
    i_a + k * (u_a - i_a)
}

/// The lag model of the commands a loop sent: its estimate of the actuator's current when no
/// observer estimates it. Pure, `Copy`, allocation-free.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandLag {
    omega_c_rad_per_s: f64,
    i_a: f64,
}

impl CommandLag {
    /// At rest (0 A) with the loop's bandwidth.
    pub fn new(omega_c_rad_per_s: f64) -> Self {
        CommandLag {
            omega_c_rad_per_s,
            i_a: 0.0,
        }
    }

    /// The command `u_a` was held for `h_s`: in the observer's prediction substeps, so that
    /// this is bit for bit the observer's current (`Observer::current_a`) and `hopper replay`
    /// can re-run the fifth-order law from the commands recorded.
    pub fn hold(&mut self, u_a: f64, h_s: f64) {
        let h = h_s / crate::observer::PREDICTION_SUBSTEPS as f64;
        for _ in 0..crate::observer::PREDICTION_SUBSTEPS {
            self.i_a = lag_step_a(self.i_a, u_a, self.omega_c_rad_per_s, h);
        }
    }

    /// The modelled actuator current, A.
    pub fn current_a(&self) -> f64 {
        self.i_a
    }
}

/// The EFL order the studies and hopperd use unless told otherwise, chosen by measurement: the
/// fifth, which on config/realism/robot.toml takes EFL from 5.61 % to 0.759 % and FF+EFL from
/// 0.886 % to 0.835 % (docs/realism.md). On a robot whose drive has no current loop (the
/// idealised one) the controller believes an infinite bandwidth, and the fifth-order law is
/// the paper's fourth-order one bit for bit.
pub const DEFAULT_EFL_ORDER: EflOrder = EflOrder::Five;
/// Whether the FF models the current loop unless told otherwise, chosen by measurement: with the
/// learned foot sink and the receding FF it does worse on config/realism/robot.toml than the
/// FF on the instant current (FF 2.35 % against 1.57 %, FF+EFL 1.01 % against 0.89 %; over 200
/// Monte Carlo robots FF's median 1.94 % against 1.67 %, FF+EFL's the same), and its plan costs
/// ≈ 40 % more arithmetic, an extra piece in every stance (docs/realism.md).
pub const DEFAULT_FF_CURRENT_LOOP: bool = false;

/// Which parts of a controller model the drive's current loop, and its bandwidth. The default
/// is the paper's controller: the current acts at once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurrentLoopUse {
    /// The drive's current-loop bandwidth the controller believes, rad/s (> 0; infinite: none).
    pub omega_c_rad_per_s: f64,
    /// The FF plans on the stance solution with the lagged current.
    pub ff: bool,
    /// The EFL linearises L to its 4th derivative (the paper's) or, with the loop, its 5th.
    pub efl_order: EflOrder,
}

impl CurrentLoopUse {
    /// The paper's controllers.
    pub const NONE: CurrentLoopUse = CurrentLoopUse {
        omega_c_rad_per_s: f64::INFINITY,
        ff: false,
        efl_order: EflOrder::Four,
    };

    /// The bandwidth the FF plans with (infinite when its option is off).
    pub fn ff_omega_c_rad_per_s(&self) -> f64 {
        if self.ff {
            self.omega_c_rad_per_s
        } else {
            f64::INFINITY
        }
    }
}

impl Default for CurrentLoopUse {
    fn default() -> Self {
        Self::NONE
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_lag_step_is_exact_and_infinite_bandwidth_is_the_command() {
        // Two half steps are one whole step: the exponential's semigroup property.
        let half = lag_step_a(lag_step_a(2.0, 10.0, 1000.0, 5e-4), 10.0, 1000.0, 5e-4);
        let whole = lag_step_a(2.0, 10.0, 1000.0, 1e-3);
        assert!((half - whole).abs() < 1e-13, "{half} vs {whole}");
        let want = 10.0 - 8.0 * (-1.0f64).exp();
        assert!((whole - want).abs() < 1e-13, "{whole} vs {want}");
        assert_eq!(lag_step_a(2.0, 10.0, f64::INFINITY, 1e-3), 10.0);
        let mut lag = CommandLag::new(1000.0);
        lag.hold(10.0, 1e-3);
        assert!((lag.current_a() - 10.0 * (1.0 - (-1.0f64).exp())).abs() < 1e-13);
    }
}
