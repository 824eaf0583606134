//! The drive's current loop: the actual current follows the command with a first-order lag
//! (ODrive's current controller, tuned to `current_control_bandwidth`), within the drive's
//! limit; the force it makes is off the believed γ by the torque constant and the ball screw.

/// The drive's current loop and what turns its current into force.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveEffects {
    pub enabled: bool,
    /// Bandwidth of the lag from commanded to actual current, rad/s.
    pub current_bandwidth_rad_per_s: f64,
    /// The drive's own current limit: |i| is clamped to it, amperes.
    pub current_limit_a: f64,
    /// Actual / nominal motor torque constant kt.
    pub torque_constant_ratio: f64,
    /// Ball-screw efficiency η: the force is η · 2π · kt / lead · i, where the believed
    /// γ = 2π · kt / lead is the lossless screw's.
    pub screw_efficiency: f64,
}

impl DriveEffects {
    pub const IDEAL: DriveEffects = DriveEffects {
        enabled: false,
        current_bandwidth_rad_per_s: f64::INFINITY,
        current_limit_a: f64::INFINITY,
        torque_constant_ratio: 1.0,
        screw_efficiency: 1.0,
    };

    /// Actual force per ampere over the believed γ.
    pub fn force_ratio(&self) -> f64 {
        self.torque_constant_ratio * self.screw_efficiency
    }
}

/// One drive's current loop, stepped at the drive's rate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurrentLoop {
    effects: DriveEffects,
    i_a: f64,
}

impl CurrentLoop {
    pub fn new(effects: DriveEffects) -> Self {
        CurrentLoop { effects, i_a: 0.0 }
    }

    /// The actual current now, amperes.
    pub fn current_a(&self) -> f64 {
        self.i_a
    }

    /// Holds the command `u_a` for `h_s` and returns the current the believed model must be given
    /// for the same mean force over the step: the force ratio times the mean actual current.
    /// The lag is integrated exactly, i(t) = u + (i₀ − u)·e^{−ωt}, so the step size only sets
    /// how finely the force is held, not the current's path. Off: `u_a` itself, which is then
    /// the actual current.
    pub fn hold(&mut self, u_a: f64, h_s: f64) -> f64 {
        let e = &self.effects;
        if !e.enabled {
            // An ideal loop: the current is the command, at once.
            self.i_a = u_a;
            return u_a;
        }
        let u = u_a.clamp(-e.current_limit_a, e.current_limit_a);
        let x = e.current_bandwidth_rad_per_s * h_s;
        let i0 = self.i_a;
        // (1 − e^{−x})/x, the mean of e^{−ωt} over the step; 1 for an instantaneous loop.
        let (decay, mean_decay) = if x.is_finite() && x > 0.0 {
            ((-x).exp(), -(-x).exp_m1() / x)
        } else {
            (0.0, 0.0)
        };
        self.i_a = u + (i0 - u) * decay;
        e.force_ratio() * (u + (i0 - u) * mean_decay)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report
mod tests {
    use super::*;

    fn on(bandwidth: f64) -> DriveEffects {
        DriveEffects {
            enabled: true,
            current_bandwidth_rad_per_s: bandwidth,
            ..DriveEffects::IDEAL
        }
    }

    #[test]
    fn a_step_reaches_63_percent_at_one_over_the_bandwidth() {
        let w = 1000.0;
        let mut c = CurrentLoop::new(on(w));
        let n = 100;
        for _ in 0..n {
            c.hold(10.0, 1.0 / w / n as f64);
        }
        let want = 10.0 * (1.0 - (-1.0f64).exp());
        assert!((c.current_a() - want).abs() < 1e-12, "{}", c.current_a());
        // The step size does not change the current's path.
        let mut one = CurrentLoop::new(on(w));
        one.hold(10.0, 1.0 / w);
        assert!((one.current_a() - want).abs() < 1e-12);
    }

    #[test]
    fn the_held_current_is_the_mean_force_over_the_step() {
        let (w, h) = (1000.0, 1e-3);
        let mut c = CurrentLoop::new(DriveEffects {
            torque_constant_ratio: 0.9,
            screw_efficiency: 0.8,
            ..on(w)
        });
        let held = c.hold(5.0, h);
        // ∫₀ʰ 5(1 − e^{−ωt}) dt / h, times 0.72, by the midpoint rule on a fine grid.
        let n = 100_000;
        let mean: f64 = (0..n)
            .map(|k| 5.0 * (1.0 - (-w * (k as f64 + 0.5) * h / n as f64).exp()))
            .sum::<f64>()
            / n as f64;
        assert!(
            (held - 0.72 * mean).abs() < 1e-9,
            "{held} vs {}",
            0.72 * mean
        );
    }

    #[test]
    fn the_drive_limit_clamps_and_off_passes_the_command_through() {
        let mut c = CurrentLoop::new(DriveEffects {
            current_limit_a: 15.0,
            ..on(f64::INFINITY)
        });
        assert_eq!(c.hold(20.0, 1e-4), 15.0);
        assert_eq!(c.hold(-20.0, 1e-4), -15.0);
        let mut off = CurrentLoop::new(DriveEffects::IDEAL);
        assert_eq!(off.hold(123.0, 1e-4), 123.0);
        assert_eq!(off.current_a(), 123.0);
    }
}
