//! Sensing as the drives do it: each encoder's count (its resolution, optional additive noise),
//! the position and velocity estimates the drive's PLL makes from the counts at the drive's own
//! rate, and the age of the estimate when its frame leaves the drive.

use rand::Rng;
use rand_distr::{Distribution, Normal};

/// How the robot's encoders are read: carriage, leg compression and body height, and on the
/// planar robot the leg angle (the hip motor's encoder through its gear) and the boom's forward
/// position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensingEffects {
    pub enabled: bool,
    /// Travel per count of the actuator's encoder (motor counts through the screw lead), metres.
    pub carriage_count_m: f64,
    /// Resolution of the linear leg-compression encoder, metres.
    pub leg_count_m: f64,
    /// Travel per count of the body-height (boom) encoder, metres.
    pub body_count_m: f64,
    /// Leg-angle change per count of the hip motor's encoder through its gear, radians.
    pub leg_angle_count_rad: f64,
    /// Travel per count of the boom's forward (hip x) encoder, metres.
    pub boom_count_m: f64,
    /// Standard deviation of the additive noise on each reading, metres (0: none).
    pub carriage_noise_m: f64,
    pub leg_noise_m: f64,
    pub body_noise_m: f64,
    pub leg_angle_noise_rad: f64,
    pub boom_noise_m: f64,
    /// Bandwidth of the drives' encoder PLL, rad/s (ODrive: `encoder.config.bandwidth`).
    pub pll_bandwidth_rad_per_s: f64,
    /// How old an estimate is when its frame leaves the drive, seconds.
    pub estimate_age_s: f64,
}

impl SensingEffects {
    pub const IDEAL: SensingEffects = SensingEffects {
        enabled: false,
        carriage_count_m: 0.0,
        leg_count_m: 0.0,
        body_count_m: 0.0,
        leg_angle_count_rad: 0.0,
        boom_count_m: 0.0,
        carriage_noise_m: 0.0,
        leg_noise_m: 0.0,
        body_noise_m: 0.0,
        leg_angle_noise_rad: 0.0,
        boom_noise_m: 0.0,
        pll_bandwidth_rad_per_s: f64::INFINITY,
        estimate_age_s: 0.0,
    };
}

/// The reading of an encoder: `x_m` to the nearest count of `count_m` (exact with 0).
pub fn quantise(x_m: f64, count_m: f64) -> f64 {
    if count_m > 0.0 {
        (x_m / count_m).round() * count_m
    } else {
        x_m
    }
}

/// ODrive's encoder PLL (firmware `Encoder::update`): a second-order loop on the counts with
/// kp = 2·bandwidth and ki = kp²/4 (critically damped), its velocity snapped to 0 below half a
/// count's worth of one step's correction. Here on the reading in metres, not on whole counts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pll {
    kp: f64,
    ki: f64,
    count_m: f64,
    pub pos_m: f64,
    pub vel_m_per_s: f64,
}

impl Pll {
    pub fn new(bandwidth_rad_per_s: f64, count_m: f64, pos_m: f64) -> Self {
        let kp = 2.0 * bandwidth_rad_per_s;
        Pll {
            kp,
            ki: 0.25 * kp * kp,
            count_m,
            pos_m,
            vel_m_per_s: 0.0,
        }
    }

    /// One update of period `dt_s` with the reading `meas_m`.
    pub fn update(&mut self, meas_m: f64, dt_s: f64) {
        self.pos_m += dt_s * self.vel_m_per_s;
        let delta = meas_m - self.pos_m;
        self.pos_m += dt_s * self.kp * delta;
        self.vel_m_per_s += dt_s * self.ki * delta;
        if self.vel_m_per_s.abs() < 0.5 * dt_s * self.ki * self.count_m {
            self.vel_m_per_s = 0.0;
        }
    }
}

/// One axis: its reading and its drive's PLL. Positions are in the axis's own unit (metres, or
/// radians for the leg angle); the `_m` names of [`Pll`] and [`AxisEstimate`] are the linear
/// axes'.
#[derive(Debug, Clone, Copy)]
struct Axis {
    count_m: f64,
    noise: Option<Normal<f64>>,
    pll: Pll,
}

impl Axis {
    fn new(count_m: f64, noise_m: f64, bandwidth: f64, x0_m: f64) -> Self {
        Axis {
            count_m,
            noise: (noise_m > 0.0)
                .then(|| Normal::new(0.0, noise_m).ok())
                .flatten(),
            pll: Pll::new(bandwidth, count_m, quantise(x0_m, count_m)),
        }
    }

    fn update(&mut self, x_m: f64, dt_s: f64, rng: &mut impl Rng) {
        let noisy = x_m + self.noise.map_or(0.0, |n| n.sample(rng));
        self.pll.update(quantise(noisy, self.count_m), dt_s);
    }
}

/// An estimate as a drive reports it: position and velocity.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AxisEstimate {
    pub pos_m: f64,
    pub vel_m_per_s: f64,
}

/// How many encoders the planar robot has; the 1D robot reads the first [`AXES_1D`].
pub const AXES: usize = 5;
pub const AXES_1D: usize = 3;

/// The encoders' estimates at one drive step: carriage La, leg compression, body height, leg
/// angle θ (radians: an axis's position is in its own unit) and the boom's hip x.
pub type Estimates = [AxisEstimate; AXES];

/// Most drive steps an estimate may age (a ring of this many past estimates).
pub const MAX_AGE_STEPS: usize = 64;

/// The encoders with their PLLs, and the estimates of the last [`MAX_AGE_STEPS`] steps.
#[derive(Debug, Clone)]
pub struct Sensors {
    axes: [Axis; AXES],
    /// How many of the axes the robot has ([`AXES_1D`] or [`AXES`]): the others are not read,
    /// so that a 1D robot's noise and losses draw the same random numbers as before there were
    /// planar axes.
    used: usize,
    history: [Estimates; MAX_AGE_STEPS],
    next: usize,
    age_steps: usize,
}

impl Sensors {
    /// Started at the true readings `x0` (carriage, compression, body, leg angle, hip x), the
    /// PLLs at rest there; the first `used` axes are read. `age_steps` < [`MAX_AGE_STEPS`] (the
    /// profile's check).
    pub fn new(e: &SensingEffects, x0: [f64; AXES], used: usize, age_steps: usize) -> Self {
        let bw = e.pll_bandwidth_rad_per_s;
        let axes = [
            Axis::new(e.carriage_count_m, e.carriage_noise_m, bw, x0[0]),
            Axis::new(e.leg_count_m, e.leg_noise_m, bw, x0[1]),
            Axis::new(e.body_count_m, e.body_noise_m, bw, x0[2]),
            Axis::new(e.leg_angle_count_rad, e.leg_angle_noise_rad, bw, x0[3]),
            Axis::new(e.boom_count_m, e.boom_noise_m, bw, x0[4]),
        ];
        let first = axes.map(|a| AxisEstimate {
            pos_m: a.pll.pos_m,
            vel_m_per_s: 0.0,
        });
        Sensors {
            axes,
            used: used.min(AXES),
            history: [first; MAX_AGE_STEPS],
            next: 0,
            age_steps: age_steps.min(MAX_AGE_STEPS - 1),
        }
    }

    /// How many axes the robot has.
    pub fn used(&self) -> usize {
        self.used
    }

    /// One drive step on the true readings `x`.
    pub fn update(&mut self, x: [f64; AXES], dt_s: f64, rng: &mut impl Rng) {
        for (a, x_m) in self.axes.iter_mut().zip(x).take(self.used) {
            a.update(x_m, dt_s, rng);
        }
        self.history[self.next] = self.axes.map(|a| AxisEstimate {
            pos_m: a.pll.pos_m,
            vel_m_per_s: a.pll.vel_m_per_s,
        });
        self.next = (self.next + 1) % MAX_AGE_STEPS;
    }

    /// The estimates a frame sent now carries: those of `age_steps` drive steps ago.
    pub fn reported(&self) -> Estimates {
        let newest = (self.next + MAX_AGE_STEPS - 1) % MAX_AGE_STEPS;
        self.history[(newest + MAX_AGE_STEPS - self.age_steps) % MAX_AGE_STEPS]
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn a_quantised_reading_is_within_half_a_count() {
        let c = 1e-6;
        for k in 0..10_000 {
            let x = -0.01 + k as f64 * 2.345_678e-6;
            let q = quantise(x, c);
            assert!((q - x).abs() <= 0.5 * c * (1.0 + 1e-9), "{x} → {q}");
            assert!(
                ((q / c) - (q / c).round()).abs() < 1e-6,
                "{q} is not a whole count"
            );
        }
        assert_eq!(quantise(0.123, 0.0), 0.123);
    }

    #[test]
    fn the_pll_tracks_a_ramp_exactly_and_lags_an_acceleration_by_2a_over_the_bandwidth() {
        let (bw, dt) = (1000.0, 1.0 / 8000.0);
        // A constant velocity: no steady-state error in velocity.
        let mut p = Pll::new(bw, 0.0, 0.0);
        for k in 1..=8000 {
            p.update(0.3 * k as f64 * dt, dt);
        }
        assert!((p.vel_m_per_s - 0.3).abs() < 1e-9, "{}", p.vel_m_per_s);
        // A constant acceleration a: the velocity lags by kp·a/ki = 2a/bandwidth.
        let a = 5.0;
        let mut p = Pll::new(bw, 0.0, 0.0);
        let n = 8000;
        for k in 1..=n {
            let t = k as f64 * dt;
            p.update(0.5 * a * t * t, dt);
        }
        let lag = a * n as f64 * dt - p.vel_m_per_s;
        // The discrete loop adds half a step's worth (a·dt/2) to the continuous lag.
        let want = 2.0 * a / bw;
        assert!(
            (lag - want).abs() < 0.5 * a * dt + 1e-9,
            "lag {lag} vs {want}"
        );
    }

    #[test]
    fn the_pll_snaps_a_still_axis_to_zero_velocity() {
        let (bw, dt, c) = (1000.0, 1.0 / 8000.0, 1e-6);
        let mut p = Pll::new(bw, c, 0.0);
        for _ in 0..4000 {
            p.update(quantise(0.4e-6, c), dt);
        }
        assert_eq!(p.vel_m_per_s, 0.0);
    }

    #[test]
    fn a_report_is_as_old_as_set() {
        let dt = 1.0 / 8000.0;
        // kp·dt = 1 (bandwidth 1/(2 dt)): each step's position estimate is that step's reading.
        let e = SensingEffects {
            enabled: true,
            pll_bandwidth_rad_per_s: 0.5 / dt,
            ..SensingEffects::IDEAL
        };
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut s = Sensors::new(&e, [0.0; AXES], AXES_1D, 3);
        for k in 1..=10 {
            s.update([k as f64, 0.0, 0.0, 0.0, 0.0], dt, &mut rng);
        }
        assert!((s.reported()[0].pos_m - 7.0).abs() < 1e-9);
        let mut fresh = Sensors::new(&e, [0.0; AXES], AXES_1D, 0);
        fresh.update([2.5, 0.0, 0.0, 0.0, 0.0], dt, &mut rng);
        assert!((fresh.reported()[0].pos_m - 2.5).abs() < 1e-9);
    }
}
