//! Online identification of the actuator and the leg spring: the force constant γ, the viscous
//! friction b1, the Coulomb friction f1 and the spring rate k of the carriage equation, from what
//! the robot measures.
//!
//! The regression (docs/model.md §4): the carriage equation
//!
//! ```text
//! me·La'' = γ·i − b1·La' − f1·sgn(La') + k·(L − La − L0 − c)
//! ```
//!
//! is linear in θ = [γ, b1, f1, k]. Both sides go through the same stable low-pass
//! H(s) = λ²/(s + λ)², so that La'' and La' are never differentiated numerically: H·La'' is
//! s²H applied to the position, a filter output. The equation holds only while the carriage
//! slides between its stops (at a stop the stop's force enters, at rest the friction is
//! anything up to breakaway), so the filters run over *segments*: from a sample where the
//! carriage slides, off the stops, to the first where it no longer does. Each segment starts
//! the filters from zero on the position's change since the segment began (the initial speed
//! enters as a known term), which makes the filtered equation exact for that segment.
//!
//! The least squares are kept in information form. A *window* of segments sums φφᵀ and φ·y;
//! once the window alone determines every direction of θ (the excitation check: the smallest
//! eigenvalue of its scaled information matrix above a bound), it is folded into the estimate
//! with forgetting, and the window starts again. A window that cannot separate the parameters
//! (a stroke out under a constant current: γ·i and f1 collinear) is never folded in alone, so
//! forgetting never winds the covariance up in a direction the data do not see; nor is a window
//! without stance samples (the leg compressed): in flight the spring's deflection −(La + c) moves
//! only with the carriage itself, so k would be told apart from the carriage's own dynamics and
//! the constants c and L0, not from the leg. The current's filter takes each period's exact
//! mean current as a constant over the period when it is given ([`MeanCurrent`]: the
//! commands, their latency and the drive's first-order loop; through the encoders' PLL when
//! the positions come through one, so that both sides of the equation have seen it), else the
//! straight line between two samples' currents. The result is
//! projected onto the physical bounds; an estimate far outside them or a covariance that is
//! no longer finite and positive definite resets the estimate to the config's values, with the
//! reason kept.
//!
//! Pure and allocation-free: one [`Estimator::update`] per control sample.

use crate::params::ModelParams;
use nalgebra::{Matrix2, Matrix2x3, SMatrix, SVector, Vector2, Vector3};
use thiserror::Error;

/// How many parameters θ holds.
pub const N_PARAMS: usize = 4;
/// The identified parameters, in the order of θ.
pub const PARAM_NAMES: [&str; N_PARAMS] = ["gamma_n_per_a", "b1_n_s_per_m", "f1_n", "k_n_per_m"];

type Mat = SMatrix<f64, N_PARAMS, N_PARAMS>;
type Vec4 = SVector<f64, N_PARAMS>;

/// How the estimator filters, gates and weighs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatorParams {
    /// The low-pass H(s) = λ²/(s + λ)² both sides of the regression go through, λ in rad/s.
    pub filter_rad_per_s: f64,
    /// Fraction of the estimate's information kept when an excited window is folded in, (0, 1].
    pub forgetting: f64,
    /// Prior standard deviation of γ, b1 and f1 around the config's value: the spread of the
    /// belief, which must cover how far off a config may be (the robustness grid's b1 runs to
    /// 30 N·s/m), or it holds the first estimates back towards a wrong start.
    pub prior_std: [f64; 3],
    /// Prior standard deviation of k, as a fraction of the config's k.
    pub k_prior_rel_std: f64,
    /// The equation error's scale in N: weighs the data against the prior.
    pub equation_noise_n: f64,
    /// Excitation check: a window is folded in when its information alone gives every
    /// parameter, in units of `scale`, a standard deviation below this.
    pub max_window_rel_std: f64,
    /// The carriage slides when |La'| exceeds this (below it the friction is stick or Stribeck).
    pub sliding_speed_m_per_s: f64,
    /// Samples within this of a stop are not used (the stop's force is not in the equation).
    pub stop_margin_m: f64,
    /// Samples of each segment not regressed while the filters fill; at least 2, the samples
    /// the segment's initial rate is taken over.
    pub settle_samples: u32,
    /// A sample is a stance sample when the leg is compressed by more than this (L < L0 − it).
    pub stance_compression_m: f64,
    /// Excitation check: a window is folded in only with at least this many stance samples
    /// regressed (k is told apart from the carriage's own motion by the leg's, in stance).
    pub min_stance_samples: u32,
    /// How much older the positions are than the current (the drives' estimate frames carry a
    /// state this old, the current is the loop's now): a sample's current (without
    /// [`IdentSample::mean_current_a`]) is taken this far back, linearly between samples, so
    /// that both sides of the equation are at one time. In [0, period].
    pub position_age_s: f64,
    /// A window not excited after this many samples is dropped.
    pub max_window_samples: u32,
    /// Physical bounds [min, max] of γ, b1 and f1; the estimate is projected onto them.
    pub bounds: [[f64; 2]; 3],
    /// Bounds of k as fractions [min, max] of the config's k.
    pub k_bounds_ratio: [f64; 2],
    /// An unprojected estimate outside its bounds by more than this fraction of their width
    /// resets the estimate; an excited window whose own solution is outside them by more is
    /// refused (its data broke the equation: a lost command frame leaves the drive on the last
    /// command while the model of the current follows the new one).
    pub reset_margin: f64,
    /// At most this many such windows in a row are refused; the next is folded in, so that
    /// data that keep saying the robot is outside the bounds (a wrong config, a drive
    /// misreporting its current) reset the estimate with their reason rather than be refused
    /// for ever. 0: none refused.
    pub max_refused_in_a_row: u32,
    /// Samples beyond these are skipped as out of range: |current|, |La'| (from the positions).
    pub max_current_a: f64,
    pub max_speed_m_per_s: f64,
}

impl EstimatorParams {
    /// Settings for Hopper C's 1 kHz loop (docs/model.md §4 gives the reasons).
    pub const DEFAULT: EstimatorParams = EstimatorParams {
        filter_rad_per_s: 40.0,
        forgetting: 0.5,
        prior_std: [10.0, 20.0, 2.0],
        k_prior_rel_std: 0.05,
        equation_noise_n: 2.0,
        max_window_rel_std: 0.1,
        sliding_speed_m_per_s: 0.02,
        stop_margin_m: 0.0005,
        settle_samples: 5,
        stance_compression_m: 0.002,
        min_stance_samples: 20,
        position_age_s: 0.0,
        max_window_samples: 5000,
        bounds: [[10.0, 100.0], [0.0, 40.0], [0.0, 10.0]],
        k_bounds_ratio: [0.8, 1.2],
        reset_margin: 0.5,
        max_refused_in_a_row: 1,
        max_current_a: 120.0,
        max_speed_m_per_s: 20.0,
    };

    fn check(&self) -> Result<(), IdentError> {
        let p = self;
        let positive = |name, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(IdentError::Param {
                    name,
                    value: v,
                    rule: "finite and > 0",
                })
            }
        };
        positive("filter_rad_per_s", p.filter_rad_per_s)?;
        positive("equation_noise_n", p.equation_noise_n)?;
        positive("max_window_rel_std", p.max_window_rel_std)?;
        positive("sliding_speed_m_per_s", p.sliding_speed_m_per_s)?;
        positive("max_current_a", p.max_current_a)?;
        positive("max_speed_m_per_s", p.max_speed_m_per_s)?;
        for s in p.prior_std {
            positive("prior_std", s)?;
        }
        positive("k_prior_rel_std", p.k_prior_rel_std)?;
        if p.settle_samples < 2 {
            return Err(IdentError::Param {
                name: "settle_samples",
                value: f64::from(p.settle_samples),
                rule: ">= 2 (the initial rate's central difference needs two samples after the start)",
            });
        }
        if !(p.stance_compression_m.is_finite() && p.stance_compression_m >= 0.0) {
            return Err(IdentError::Param {
                name: "stance_compression_m",
                value: p.stance_compression_m,
                rule: "finite and >= 0",
            });
        }
        let [k_lo, k_hi] = p.k_bounds_ratio;
        if !(k_lo.is_finite()
            && k_hi.is_finite()
            && k_lo > 0.0
            && k_lo <= 1.0
            && k_hi >= 1.0
            && k_hi > k_lo)
        {
            return Err(IdentError::Param {
                name: "k_bounds_ratio",
                value: k_lo,
                rule: "finite, 0 < min <= 1 <= max, min < max",
            });
        }
        if !(p.forgetting > 0.0 && p.forgetting <= 1.0) {
            return Err(IdentError::Param {
                name: "forgetting",
                value: p.forgetting,
                rule: "in (0, 1]",
            });
        }
        if !(p.stop_margin_m.is_finite() && p.stop_margin_m >= 0.0) {
            return Err(IdentError::Param {
                name: "stop_margin_m",
                value: p.stop_margin_m,
                rule: "finite and >= 0",
            });
        }
        if !(p.reset_margin.is_finite() && p.reset_margin >= 0.0) {
            return Err(IdentError::Param {
                name: "reset_margin",
                value: p.reset_margin,
                rule: "finite and >= 0",
            });
        }
        for [lo, hi] in p.bounds {
            if !(lo.is_finite() && hi.is_finite() && lo >= 0.0 && hi > lo) {
                return Err(IdentError::Param {
                    name: "bounds",
                    value: lo,
                    rule: "finite, 0 <= min < max",
                });
            }
        }
        Ok(())
    }

    /// The bounds [min, max] of every parameter of θ for a robot believed to be `model`: γ, b1
    /// and f1 absolute, k the config's k times `k_bounds_ratio`.
    pub fn bounds_for(&self, model: &ModelParams) -> [[f64; 2]; N_PARAMS] {
        let [g, b, f] = self.bounds;
        let k = self.k_bounds_ratio.map(|r| r * model.k_n_per_m);
        [g, b, f, k]
    }

    /// The prior standard deviations of θ around `model`.
    fn prior_std_for(&self, model: &ModelParams) -> [f64; N_PARAMS] {
        let [g, b, f] = self.prior_std;
        [g, b, f, self.k_prior_rel_std * model.k_n_per_m]
    }
}

/// θ of `m`: its γ, b1, f1 and k.
pub fn theta_of(m: &ModelParams) -> [f64; N_PARAMS] {
    [m.gamma_n_per_a, m.b1_n_s_per_m, m.f1_n, m.k_n_per_m]
}

/// `m` with γ, b1, f1 and k replaced by `theta`.
pub fn with_theta(m: &ModelParams, theta: [f64; N_PARAMS]) -> ModelParams {
    let [gamma_n_per_a, b1_n_s_per_m, f1_n, k_n_per_m] = theta;
    ModelParams {
        gamma_n_per_a,
        b1_n_s_per_m,
        f1_n,
        k_n_per_m,
        ..*m
    }
}

#[derive(Debug, Clone, PartialEq, Error)]
pub enum IdentError {
    #[error("estimator: {name} must be {rule}, got {value}")]
    Param {
        name: &'static str,
        value: f64,
        rule: &'static str,
    },
    #[error(
        "estimator: the config's {name} = {value} is outside the estimator's bounds [{min}, {max}]"
    )]
    StartOutOfBounds {
        name: &'static str,
        value: f64,
        min: f64,
        max: f64,
    },
    #[error("estimator: control period must be finite and in (0, 0.1] s, got {0}")]
    Period(f64),
    /// The command's latency with the positions' age reaches past the period the mean current
    /// is taken over.
    #[error(
        "estimator: command_latency_s + position_age_s (the lead, {lead_s} s) must be at most the control period ({period_s} s)"
    )]
    LeadBeyondPeriod { lead_s: f64, period_s: f64 },
}

/// One control sample as the estimator reads it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IdentSample {
    /// Carriage position. Its rate (for the friction's sign and whether it slides) is the
    /// positions' difference over the period, not the drive's PLL velocity: that lags an
    /// accelerating carriage by 2a/bandwidth (≈ 0.08 m/s on Hopper C), which would give the
    /// friction the wrong sign for a millisecond after every reversal.
    pub la_m: f64,
    /// Leg length L (L0 in flight).
    pub l_m: f64,
    /// The current in the actuator at the sample (the drive's measured Iq, or a model of the
    /// command's); the regression takes it linearly between samples, `position_age_s` back,
    /// unless `mean_current_a` is given.
    pub current_a: f64,
    /// The current's exact mean over the period these positions end, from the last sample's
    /// positions to these ([`MeanCurrent`]), through the encoders' PLL when the positions come
    /// through one: the regression then takes the current as this constant over the period
    /// (and `current_a` is only checked for range).
    pub mean_current_a: Option<f64>,
}

impl IdentSample {
    /// A sample whose current is known only at the sample (taken linearly between samples).
    pub fn at(la_m: f64, l_m: f64, current_a: f64) -> Self {
        Self {
            la_m,
            l_m,
            current_a,
            mean_current_a: None,
        }
    }
}

/// ODrive's encoder PLL bandwidth by default (`encoder.config.bandwidth`), rad/s: what
/// config/realism/robot.toml's drives run.
pub const ODRIVE_PLL_BANDWIDTH_RAD_PER_S: f64 = 1000.0;
/// The rate ODrive v3.6 runs its encoder PLL at (its control loop's), Hz.
pub const ODRIVE_PLL_RATE_HZ: f64 = 8000.0;
/// How much older an ODrive's encoder estimate is than its frame: one step of that loop (as
/// config/realism/robot.toml's `sensing.estimate_age_s` assumes), s.
pub const ODRIVE_ESTIMATE_AGE_S: f64 = 1.0 / ODRIVE_PLL_RATE_HZ;

/// When the commands reach the actuator and how its current follows them: what
/// [`MeanCurrent`] models the current between samples with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveTiming {
    /// The drive's current loop, first order, rad/s (infinite: the current is the command).
    pub current_bandwidth_rad_per_s: f64,
    /// From a sample (where its command is sent) to the command reaching the current loop, s.
    pub command_latency_s: f64,
    /// How much older the sample's positions are than the sample (the drives' estimates), s.
    /// The mean is taken over the positions' period; `command_latency_s + position_age_s`
    /// must not exceed the control period.
    pub position_age_s: f64,
    /// The bandwidth of the drives' encoder PLL the positions come through, rad/s (ODrive's
    /// `encoder.config.bandwidth`; infinite: the positions are the truth's). The positions are
    /// the PLL's P(s) = (2ω·s + ω²)/(s + ω)² of the carriage's, so the mean current is taken
    /// through the same P: every term of the regressed equation has then been through it.
    pub pll_bandwidth_rad_per_s: f64,
    /// The rate the drives run that PLL at, Hz (ODrive v3.6: 8 kHz, its loop's rate).
    pub pll_rate_hz: f64,
}

impl DriveTiming {
    /// A drive whose current is the command, at once, on positions of the sample's time.
    pub const IDEAL: DriveTiming = DriveTiming {
        current_bandwidth_rad_per_s: f64::INFINITY,
        command_latency_s: 0.0,
        position_age_s: 0.0,
        pll_bandwidth_rad_per_s: f64::INFINITY,
        pll_rate_hz: ODRIVE_PLL_RATE_HZ,
    };

    /// The timing hopper-planner knows from hopper/state and its flags: a first-order loop of
    /// `current_bandwidth_rad_per_s`, the commands reaching it `lead_s` after their sample on
    /// the positions' clock, of which the positions' age is an ODrive's
    /// ([`ODRIVE_ESTIMATE_AGE_S`], at most the lead), through an encoder PLL of
    /// `pll_bandwidth_rad_per_s` at ODrive's rate. For the current modelled from the commands
    /// only the lead counts; the age places the drive's measured current (Iq, now) on the
    /// positions' clock.
    pub fn published(
        current_bandwidth_rad_per_s: f64,
        lead_s: f64,
        pll_bandwidth_rad_per_s: f64,
    ) -> DriveTiming {
        let age_s = ODRIVE_ESTIMATE_AGE_S.min(lead_s.max(0.0));
        DriveTiming {
            current_bandwidth_rad_per_s,
            command_latency_s: lead_s - age_s,
            position_age_s: age_s,
            pll_bandwidth_rad_per_s,
            pll_rate_hz: ODRIVE_PLL_RATE_HZ,
        }
    }

    /// From a command's sending to its reaching the current loop, on the positions' clock.
    pub fn lead_s(&self) -> f64 {
        self.command_latency_s + self.position_age_s
    }
}

/// Each period's exact mean current in the actuator, for the estimator's regression
/// ([`IdentSample::mean_current_a`]): the commands are held over a period and each reaches a
/// first-order current loop `command_latency_s` after the sample that sent it, so between
/// two samples the current is two exponentials (towards the command before, then towards the
/// new one), which a straight line between the samples' currents misses by a fraction of a
/// period's delay. The period is the positions' (`position_age_s` before the samples). It
/// starts from the current measured at the last sample (the drive's Iq) when there is one,
/// else from its own model of it (the current modelled from the commands alone). With an
/// encoder PLL in the timing the mean is of the current through that PLL, sampled at the
/// drive's steps as the positions are (docs/model.md §4).
///
/// With the drive's measured current, each command's arrival is *placed*, not assumed: the
/// current at the period's end is a known, monotonic function of when the new command reached
/// the loop, so the measurement gives that time in closed form. The bus's jitter (robot.toml:
/// 0–0.25 ms per command) is then no error: unplaced, it was the largest left under the EFL,
/// whose command moves by amperes every period (docs/model.md §4). A measurement saying the
/// command never arrived in its period (a lost frame) keeps the drive on the command before.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeanCurrent {
    timing: DriveTiming,
    dt_s: f64,
    /// The current at the start of the next period (the last sample's positions' time).
    start_a: f64,
    /// The command in effect there, and the one sent at the last sample (it reaches the loop
    /// `lead_s` into the next period).
    held_a: f64,
    sent_a: f64,
    /// The encoders' PLL over a period (None: no PLL), and its state [position, velocity] on
    /// the current (None: settled on the next period's start current).
    pll: Option<PllPeriod>,
    pll_x: Option<Vector2<f64>>,
    /// The PLL's period at arrivals `LEAD_GRID` evenly spaced over the period (0 to the whole
    /// period), for an arrival the measured current placed; None without a PLL.
    pll_at: Option<[PllPeriod; LEAD_GRID]>,
    /// Commands whose arrival the measured current placed, and those it found never arrived.
    placed: u64,
    missed: u64,
}

/// Arrivals the PLL's period is precomputed at, over the control period: ODrive v3.6's eight
/// drive steps a millisecond and both ends, where a command can take effect.
const LEAD_GRID: usize = 9;

/// A command differing from the one before by less than this is not placed in time: its
/// arrival moves the period's mean by at most this much, and the measured current's noise
/// would place it at random.
pub const MIN_STEP_TO_PLACE_A: f64 = 0.05;

/// When, within a period, the new command reached the current loop, by the measured current.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Arrival {
    /// This long into the period (on the positions' clock).
    At(f64),
    /// Not in this period: the command was lost.
    Missed,
}

impl MeanCurrent {
    /// For samples `dt_s` apart, at rest at 0 A.
    pub fn new(timing: DriveTiming, dt_s: f64) -> Result<Self, IdentError> {
        if !(dt_s.is_finite() && dt_s > 0.0 && dt_s <= 0.1) {
            return Err(IdentError::Period(dt_s));
        }
        let t = &timing;
        if t.current_bandwidth_rad_per_s.is_nan() || t.current_bandwidth_rad_per_s <= 0.0 {
            return Err(IdentError::Param {
                name: "current_bandwidth_rad_per_s",
                value: t.current_bandwidth_rad_per_s,
                rule: "> 0 (infinite: the current is the command)",
            });
        }
        for (name, value) in [
            ("command_latency_s", t.command_latency_s),
            ("position_age_s", t.position_age_s),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(IdentError::Param {
                    name,
                    value,
                    rule: "finite and >= 0",
                });
            }
        }
        if t.lead_s() > dt_s {
            return Err(IdentError::LeadBeyondPeriod {
                lead_s: t.lead_s(),
                period_s: dt_s,
            });
        }
        Ok(Self {
            timing,
            dt_s,
            start_a: 0.0,
            held_a: 0.0,
            sent_a: 0.0,
            pll: PllPeriod::for_timing(&timing, dt_s)?,
            pll_x: None,
            pll_at: PllPeriod::on_lead_grid(&timing, dt_s)?,
            placed: 0,
            missed: 0,
        })
    }

    pub fn timing(&self) -> &DriveTiming {
        &self.timing
    }

    /// The sample one period after the last: `commanded_a` is sent at it, `measured_a` is the
    /// current measured at it (None: modelled). Returns the mean current over the period from
    /// the last sample's positions to this one's.
    ///
    /// With `measured_a`, the last command's arrival is placed by it ([`MeanCurrent`]).
    pub fn next(&mut self, commanded_a: f64, measured_a: Option<f64>) -> f64 {
        let w = self.timing.current_bandwidth_rad_per_s;
        // Over the positions' age before this sample the command sent at the last one holds
        // (or, lost, the one before: the age is short against the period, left out).
        let end_measured_a =
            measured_a.map(|i| exp_back(i, self.sent_a, w, self.timing.position_age_s));
        let arrival = end_measured_a.and_then(|end_a| self.arrival(end_a));
        let lead = match arrival {
            Some(Arrival::At(t_s)) => t_s,
            Some(Arrival::Missed) => self.dt_s,
            None => self.timing.lead_s().min(self.dt_s),
        };
        let (switch_a, before) = exp_hold(self.start_a, self.held_a, w, lead);
        let (end_a, after) = exp_hold(switch_a, self.sent_a, w, self.dt_s - lead);
        let mean_a = match arrival {
            Some(_) => self.through_pll_at(lead, (before + after) / self.dt_s),
            None => self.through_pll((before + after) / self.dt_s),
        };
        self.start_a = end_measured_a.unwrap_or(end_a);
        // A command that never arrived leaves the drive on the one it held.
        match arrival {
            Some(Arrival::Missed) => self.missed += 1,
            Some(Arrival::At(_)) => {
                self.placed += 1;
                self.held_a = self.sent_a;
            }
            None => self.held_a = self.sent_a,
        }
        self.sent_a = commanded_a;
        mean_a
    }

    /// When the command sent at the last sample arrived, from the current `end_a` at the
    /// period's end: i(T) − u = (h − u)·e^(−w(T − t)) + (i₀ − h)·e^(−wT) for a switch at t from
    /// the held command h to the sent one u, from i₀. None where it cannot tell: an instant
    /// loop, a command too close to the one before, a measurement no switch time explains.
    fn arrival(&self, end_a: f64) -> Option<Arrival> {
        let w = self.timing.current_bandwidth_rad_per_s;
        let step_a = self.held_a - self.sent_a;
        if !w.is_finite() || step_a.abs() < MIN_STEP_TO_PLACE_A {
            return None;
        }
        let decay = (-w * self.dt_s).exp();
        let ratio = (end_a - self.sent_a - (self.start_a - self.held_a) * decay) / (step_a * decay);
        if !(ratio.is_finite() && ratio > 0.0) {
            return None;
        }
        let t_s = ratio.ln() / w;
        // Within half a drive step of the period's end it had no effect in the period: not
        // there (no switch at all is t = T exactly, which rounding puts either side of T).
        if t_s >= self.dt_s * (1.0 - 0.5 / (LEAD_GRID - 1) as f64) {
            Some(Arrival::Missed)
        } else {
            Some(Arrival::At(t_s.max(0.0)))
        }
    }

    /// How many commands' arrivals the measured current placed, and how many it found lost.
    pub fn placed_and_missed(&self) -> (u64, u64) {
        (self.placed, self.missed)
    }

    /// The period's mean current `mean_a` as the regression takes it: through the encoders'
    /// PLL when there is one (the period's current from its start, before `next` moves on).
    fn through_pll(&mut self, mean_a: f64) -> f64 {
        let Some(p) = self.pll.as_ref() else {
            return mean_a;
        };
        let (x, u) = self.pll_state_and_input();
        let (x_end, seen_a) = p.step(x, u);
        self.pll_x = Some(x_end);
        seen_a
    }

    /// The PLL's state at the period's start (at rest on the period's starting current before
    /// the first) and the period's input: the current at its start, the command held until the
    /// new one arrives, and the new one.
    fn pll_state_and_input(&self) -> (Vector2<f64>, Vector3<f64>) {
        let x = self
            .pll_x
            .unwrap_or_else(|| Vector2::new(self.start_a, 0.0));
        (x, Vector3::new(self.start_a, self.held_a, self.sent_a))
    }

    /// [`MeanCurrent::through_pll`] with the command arriving `lead_s` into the period, between
    /// the precomputed arrivals linearly (exact on them).
    fn through_pll_at(&mut self, lead_s: f64, mean_a: f64) -> f64 {
        let Some(grid) = self.pll_at.as_ref() else {
            return mean_a;
        };
        let (x, u) = self.pll_state_and_input();
        let pos = (lead_s / self.dt_s).clamp(0.0, 1.0) * (LEAD_GRID - 1) as f64;
        // `pos` is in [0, LEAD_GRID − 1]: the cast truncates to the grid point at or below.
        let j = (pos as usize).min(LEAD_GRID - 2);
        let frac = pos - j as f64;
        let (x0, m0) = grid[j].step(x, u);
        let (x1, m1) = grid[j + 1].step(x, u);
        self.pll_x = Some(x0 * (1.0 - frac) + x1 * frac);
        m0 * (1.0 - frac) + m1 * frac
    }

    /// The command sent at the last sample was in fact `sent_a` (lock-step's stack replaces a
    /// cycle's command after its sample went out: hopper/state's `u_prev_a`, with the next
    /// sample). Before [`MeanCurrent::next`]: the period it returns is the first that command
    /// acts on. A non-finite value changes nothing.
    pub fn resent(&mut self, sent_a: f64) {
        if sent_a.is_finite() {
            self.sent_a = sent_a;
        }
    }

    /// After a gap: the current is taken to have settled at `current_a`, and `commanded_a` is
    /// sent now.
    pub fn restart(&mut self, current_a: f64, commanded_a: f64) {
        self.start_a = current_a;
        self.held_a = current_a;
        self.sent_a = commanded_a;
        self.pll_x = None;
    }
}

/// Most drive steps per control period the PLL is run over.
const MAX_PLL_STEPS: f64 = 1000.0;

/// The drives' encoder PLL over one period of [`MeanCurrent`]'s current: the drive's own
/// recursion (ODrive's `Encoder::update`, plant-sim's `realism::sensing::Pll`: predict the
/// position by the velocity, correct both by kp = 2ω and ki = ω² times the error, once a drive
/// step) on each drive step's mean of the period's current — the two exponentials, not the
/// period's mean held: the command arrives late in the period (robot.toml: 0.75 ms into 1 ms),
/// and the held mean would put its change ≈ 0.4 ms early through the PLL. The steps' means are
/// linear in the period's start current, the command held and the one sent, so the period's
/// steps are one linear map of the PLL's state and those three, computed once. (The drive also
/// snaps a velocity below half a count's correction to 0: below the counts, left out.)
#[derive(Debug, Clone, Copy, PartialEq)]
struct PllPeriod {
    /// The state at the period's end: `state`·x + `inputs`·[start, held, sent].
    state: Matrix2<f64>,
    inputs: Matrix2x3<f64>,
    /// The PLL's output averaged over the period (its steps' outputs), the same way.
    mean_state: Vector2<f64>,
    mean_inputs: Vector3<f64>,
}

impl PllPeriod {
    /// The PLL `t` has at the period `dt_s` (None with an infinite bandwidth: no PLL).
    fn for_timing(t: &DriveTiming, dt_s: f64) -> Result<Option<Self>, IdentError> {
        let w = t.pll_bandwidth_rad_per_s;
        if w.is_nan() || w <= 0.0 {
            return Err(IdentError::Param {
                name: "pll_bandwidth_rad_per_s",
                value: w,
                rule: "> 0 (infinite: no PLL)",
            });
        }
        if w.is_infinite() {
            return Ok(None);
        }
        let steps = (t.pll_rate_hz * dt_s).round();
        if !(1.0..=MAX_PLL_STEPS).contains(&steps) {
            return Err(IdentError::Param {
                name: "pll_rate_hz",
                value: t.pll_rate_hz,
                rule: "finite, from one to 1000 steps per control period",
            });
        }
        // `steps` is a whole number in [1, 1000]: the cast is exact.
        Self::new(t, w, steps as u32, dt_s)
            .map(Some)
            .ok_or(IdentError::Param {
                name: "pll_bandwidth_rad_per_s",
                value: w,
                rule: "a loop its rate runs stably (bandwidth well below pll_rate_hz)",
            })
    }

    /// The PLL's period at each of [`LEAD_GRID`] arrivals over the period (None: no PLL).
    fn on_lead_grid(t: &DriveTiming, dt_s: f64) -> Result<Option<[Self; LEAD_GRID]>, IdentError> {
        let Some(nominal) = Self::for_timing(t, dt_s)? else {
            return Ok(None);
        };
        let mut grid = [nominal; LEAD_GRID];
        for (j, g) in grid.iter_mut().enumerate() {
            let at = DriveTiming {
                command_latency_s: dt_s * j as f64 / (LEAD_GRID - 1) as f64,
                position_age_s: 0.0,
                ..*t
            };
            if let Some(p) = Self::for_timing(&at, dt_s)? {
                *g = p;
            }
        }
        Ok(Some(grid))
    }

    fn new(t: &DriveTiming, w: f64, steps: u32, dt_s: f64) -> Option<Self> {
        let h = dt_s / f64::from(steps);
        let (kp, ki) = (2.0 * w, w * w);
        // p₁ = p + h·v, e = u − p₁; p ← p₁ + h·kp·e, v ← v + h·ki·e.
        let a = Matrix2::new(1.0 - h * kp, h * (1.0 - h * kp), -h * ki, 1.0 - h * h * ki);
        let b = Vector2::new(h * kp, h * ki);
        if !(a.determinant().abs() < 1.0 && a.trace().abs() < 1.0 + a.determinant()) {
            return None;
        }
        let bw = t.current_bandwidth_rad_per_s;
        let lead = t.lead_s().min(dt_s);
        // The current's integral from the period's start to `tau` (MeanCurrent's two
        // exponentials), exact.
        let area = |tau: f64, u: Vector3<f64>| {
            if tau <= lead {
                return exp_hold(u[0], u[1], bw, tau).1;
            }
            let (switch_a, before) = exp_hold(u[0], u[1], bw, lead);
            before + exp_hold(switch_a, u[2], bw, tau - lead).1
        };
        // The recursion is a sum of delays by whole drive steps, so the PLL's output averaged
        // over the period is exactly the average of its outputs on each step's mean current
        // (not on the current at the steps: that misses the current's kinks between them).
        let run = |x0: Vector2<f64>, u: Vector3<f64>| {
            let (mut x, mut sum) = (x0, 0.0);
            for j in 1..=steps {
                let step_mean = (area(f64::from(j) * h, u) - area(f64::from(j - 1) * h, u)) / h;
                x = a * x + b * step_mean;
                sum += x[0];
            }
            (x, sum / f64::from(steps))
        };
        let (zero2, zero3) = (Vector2::zeros(), Vector3::zeros());
        let state = [Vector2::x(), Vector2::y()].map(|e| run(e, zero3));
        let inputs = [Vector3::x(), Vector3::y(), Vector3::z()].map(|e| run(zero2, e));
        Some(Self {
            state: Matrix2::from_columns(&state.map(|r| r.0)),
            inputs: Matrix2x3::from_columns(&inputs.map(|r| r.0)),
            mean_state: Vector2::from(state.map(|r| r.1)),
            mean_inputs: Vector3::from(inputs.map(|r| r.1)),
        })
    }

    /// One period from the state `x` on the period's [start, held, sent] currents: the state
    /// at its end and the PLL's output averaged over it.
    fn step(&self, x: Vector2<f64>, u: Vector3<f64>) -> (Vector2<f64>, f64) {
        let mean = self.mean_state.dot(&x) + self.mean_inputs.dot(&u);
        (self.state * x + self.inputs * u, mean)
    }
}

/// A first-order loop of bandwidth `w` from `i0_a` holding `u_a` for `t_s`: the current at its
/// end and its integral, i(t) = u + (i₀ − u)·e^(−w·t) integrated exactly.
fn exp_hold(i0_a: f64, u_a: f64, w: f64, t_s: f64) -> (f64, f64) {
    if t_s <= 0.0 {
        return (i0_a, 0.0);
    }
    if !w.is_finite() {
        return (u_a, u_a * t_s);
    }
    let x = w * t_s;
    let decay = (-x).exp();
    let mean_decay = -(-x).exp_m1() / x;
    (
        u_a + (i0_a - u_a) * decay,
        t_s * (u_a + (i0_a - u_a) * mean_decay),
    )
}

/// The current `t_s` before it was `i_a`, the loop holding `u_a` over that time.
fn exp_back(i_a: f64, u_a: f64, w: f64, t_s: f64) -> f64 {
    if t_s <= 0.0 {
        return i_a;
    }
    if !w.is_finite() {
        return u_a;
    }
    u_a + (i_a - u_a) * (w * t_s).exp()
}

/// Why the estimate went back to the config's values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ResetReason {
    /// The unprojected estimate of parameter `param` (index into [`PARAM_NAMES`]) was `value`,
    /// outside its bounds by more than the reset margin (of the parameters outside, the one
    /// furthest in units of its bounds' width).
    OutOfBounds { param: usize, value: f64 },
    /// The covariance was no longer finite and positive definite.
    Covariance,
}

impl std::fmt::Display for ResetReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ResetReason::OutOfBounds { param, value } => write!(
                f,
                "{} estimated at {value}, far outside its bounds",
                PARAM_NAMES.get(*param).copied().unwrap_or("?")
            ),
            ResetReason::Covariance => f.write_str("covariance not finite and positive definite"),
        }
    }
}

/// The estimate and how far to trust it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    pub gamma_n_per_a: f64,
    pub b1_n_s_per_m: f64,
    pub f1_n: f64,
    pub k_n_per_m: f64,
    /// Standard deviation of each, from the covariance (same order).
    pub std: [f64; N_PARAMS],
    /// Windows folded in since the start (or the last reset).
    pub windows: u64,
    /// Samples regressed, skipped as bad (NaN, out of range), windows dropped unexcited, and
    /// excited windows refused because their own solution is far outside the bounds.
    pub samples_used: u64,
    pub samples_skipped: u64,
    pub windows_dropped: u64,
    pub windows_refused: u64,
    /// The last refused window's parameter furthest outside its bounds and its value there.
    pub last_refused: Option<ResetReason>,
    pub resets: u64,
    pub last_reset: Option<ResetReason>,
}

impl Estimate {
    /// `believed` with γ, b1, f1 and k replaced by the estimate.
    pub fn apply_to(&self, believed: &ModelParams) -> ModelParams {
        with_theta(believed, self.theta())
    }

    /// The estimate as θ = [γ, b1, f1, k].
    pub fn theta(&self) -> [f64; N_PARAMS] {
        [
            self.gamma_n_per_a,
            self.b1_n_s_per_m,
            self.f1_n,
            self.k_n_per_m,
        ]
    }
}

/// H(s) = λ²/(s + λ)² as a Tustin-discretised state-variable filter: x = [H·v, d/dt H·v].
#[derive(Debug, Clone, Copy)]
struct Svf {
    x: Vector2<f64>,
    last_v: f64,
}

/// The discrete filter's matrices, shared by every input.
#[derive(Debug, Clone, Copy)]
struct SvfCoeffs {
    a: Matrix2<f64>,
    b: Vector2<f64>,
    lambda: f64,
}

impl SvfCoeffs {
    fn new(lambda: f64, dt_s: f64) -> Option<Self> {
        let ac = Matrix2::new(0.0, 1.0, -lambda * lambda, -2.0 * lambda);
        let bc = Vector2::new(0.0, lambda * lambda);
        let i = Matrix2::identity();
        let inv = (i - ac * (dt_s / 2.0)).try_inverse()?;
        Some(Self {
            a: inv * (i + ac * (dt_s / 2.0)),
            b: inv * bc * (dt_s / 2.0),
            lambda,
        })
    }
}

impl Svf {
    /// Starts from rest on an input that is `v` at the segment's first sample: the restricted
    /// signal begins exactly there (a step to `v`, then linear between samples), so the first
    /// sample adds no area. Starting from 0 instead would put half a sample of every term's
    /// value before the segment, which the equation's two sides do not share (the carriage's
    /// acceleration at the start, me·La''·dt/2, is missing from the left).
    fn start(v: f64) -> Svf {
        Svf {
            x: Vector2::zeros(),
            last_v: v,
        }
    }

    fn step(&mut self, c: &SvfCoeffs, v: f64) {
        self.x = c.a * self.x + c.b * (self.last_v + v);
        self.last_v = v;
    }

    /// One period of an input that is `mean` over it, constant: the trapezoid's two sample
    /// values are both the period's mean, so the period's area is exact.
    fn step_mean(&mut self, c: &SvfCoeffs, mean: f64) {
        self.x = c.a * self.x + c.b * (2.0 * mean);
        self.last_v = mean;
    }

    /// H·v, s·H·v and s²·H·v at the last input.
    fn h(&self) -> f64 {
        self.x[0]
    }
    fn sh(&self) -> f64 {
        self.x[1]
    }
    fn s2h(&self, c: &SvfCoeffs) -> f64 {
        c.lambda * c.lambda * (self.last_v - self.x[0]) - 2.0 * c.lambda * self.x[1]
    }
}

/// The filters of one segment.
#[derive(Debug, Clone, Copy)]
struct Segment {
    /// La at the segment's start and its rate there: the backward difference at first, the
    /// five-point central one once the second sample after the start is in.
    la0_m: f64,
    dla0_m_per_s: f64,
    /// La at the two samples before the start (newest first) and at the one after it.
    la_around_m: [f64; 3],
    /// On La − La0, the spring's deflection, the current, sgn(La'), and a unit step (whose rate
    /// is the impulse response the initial speed enters through).
    dla: Svf,
    deflection: Svf,
    current: Svf,
    sign: Svf,
    step: Svf,
    samples: u32,
}

impl Segment {
    /// The initial rate from both sides of the start once the second sample after it is in:
    /// the five-point central difference, whose error is O(dt⁴·La⁽⁵⁾) where the backward
    /// difference's is dt²/3·La'''. That error enters every sample of the segment through the
    /// filter's impulse response, and under the EFL's currents, which swing by amperes each
    /// period through the drive's 1 ms current loop, La''' is large: on robot.toml the
    /// backward difference put FF+EFL's b1 10 % low over a whole run (docs/model.md §4).
    fn take_central_rate(&mut self, la_m: f64, dt_s: f64) {
        match self.samples {
            1 => self.la_around_m[2] = la_m,
            2 => {
                let [m1, m2, p1] = self.la_around_m;
                self.dla0_m_per_s = (-la_m + 8.0 * p1 - 8.0 * m1 + m2) / (12.0 * dt_s);
            }
            _ => {}
        }
    }
}

/// The online estimator of γ, b1, f1 and k.
#[derive(Debug, Clone)]
pub struct Estimator {
    p: EstimatorParams,
    model: ModelParams,
    coeffs: SvfCoeffs,
    /// Every parameter's bounds and prior information (from the config's k for k's).
    bounds: [[f64; 2]; N_PARAMS],
    prior: Mat,
    /// The config's values: the start and what a reset returns to.
    start: Vec4,
    theta: Vec4,
    /// Information matrix of θ (inverse covariance).
    info: Mat,
    /// The open window: Σ φφᵀ/σ², Σ φ·y/σ², its samples and the stance samples among them.
    window_info: Mat,
    window_rhs: Vec4,
    window_samples: u32,
    window_stance_samples: u32,
    /// Inconsistent windows refused since the last folded one.
    refused_in_a_row: u32,
    segment: Option<Segment>,
    /// The last two plausible samples' La, newest first, and how many of them there are (0
    /// after a bad sample): the rate's backward difference.
    last_la_m: [f64; 2],
    history: u8,
    /// The last plausible sample's current (`NaN` before one).
    last_current_a: f64,
    dt_s: f64,
    scale: Vec4,
    est: Estimate,
}

impl Estimator {
    /// Starts at the believed `model`'s γ, b1, f1 and k (which must lie within
    /// [`EstimatorParams::bounds_for`] `model`), for samples `dt_s` apart.
    pub fn new(model: &ModelParams, p: EstimatorParams, dt_s: f64) -> Result<Self, IdentError> {
        p.check()?;
        if !(dt_s.is_finite() && dt_s > 0.0 && dt_s <= 0.1) {
            return Err(IdentError::Period(dt_s));
        }
        if !(p.position_age_s >= 0.0 && p.position_age_s <= dt_s) {
            return Err(IdentError::Param {
                name: "position_age_s",
                value: p.position_age_s,
                rule: "in [0, the control period]",
            });
        }
        let bounds = p.bounds_for(model);
        let start = Vec4::from(theta_of(model));
        check_within(&bounds, &start)?;
        let coeffs = SvfCoeffs::new(p.filter_rad_per_s, dt_s).ok_or(IdentError::Param {
            name: "filter_rad_per_s",
            value: p.filter_rad_per_s,
            rule: "a filter the period can discretise",
        })?;
        let prior = Mat::from_diagonal(&Vec4::from(p.prior_std_for(model).map(|s| 1.0 / (s * s))));
        let mut e = Self {
            p,
            model: *model,
            coeffs,
            bounds,
            prior,
            start,
            theta: start,
            info: prior,
            window_info: Mat::zeros(),
            window_rhs: Vec4::zeros(),
            window_samples: 0,
            window_stance_samples: 0,
            refused_in_a_row: 0,
            segment: None,
            last_la_m: [0.0; 2],
            history: 0,
            last_current_a: f64::NAN,
            dt_s,
            scale: Vec4::from(bounds.map(|[_, hi]| hi)),
            est: Estimate {
                gamma_n_per_a: start[0],
                b1_n_s_per_m: start[1],
                f1_n: start[2],
                k_n_per_m: start[3],
                std: [0.0; N_PARAMS],
                windows: 0,
                samples_used: 0,
                samples_skipped: 0,
                windows_dropped: 0,
                windows_refused: 0,
                last_refused: None,
                resets: 0,
                last_reset: None,
            },
        };
        e.publish();
        Ok(e)
    }

    pub fn params(&self) -> &EstimatorParams {
        &self.p
    }

    /// Every parameter's bounds (k's from the config's k).
    pub fn bounds(&self) -> &[[f64; 2]; N_PARAMS] {
        &self.bounds
    }

    /// The same estimator starting its estimate at `believed`'s γ, b1, f1 and k (a saved
    /// estimate) instead of the config's, which stay what a reset returns to. `believed` must lie
    /// within the bounds too.
    pub fn starting_at(mut self, believed: &ModelParams) -> Result<Self, IdentError> {
        let theta = Vec4::from(theta_of(believed));
        check_within(&self.bounds, &theta)?;
        self.theta = theta;
        self.publish();
        Ok(self)
    }

    /// The samples stop being consecutive (lost samples, a restart of hopperd, the robot not
    /// hopping): the segment in progress ends and the rate starts again from the next sample.
    pub fn gap(&mut self) {
        self.history = 0;
        self.last_current_a = f64::NAN;
        self.end_segment();
    }

    /// The current estimate.
    pub fn estimate(&self) -> &Estimate {
        &self.est
    }

    /// One control sample. Returns whether it was regressed.
    pub fn update(&mut self, s: &IdentSample) -> bool {
        if !self.plausible(s) || self.repeated(s) {
            self.est.samples_skipped += 1;
            self.gap();
            return false;
        }
        // The second-order backward difference: the rate at this sample, not half a period
        // before it (that half period's a·dt/2 would enter through the segment's initial rate).
        let [l1, l2] = self.last_la_m;
        let rate = (self.history >= 2).then(|| (3.0 * s.la_m - 4.0 * l1 + l2) / (2.0 * self.dt_s));
        self.last_la_m = [s.la_m, l1];
        self.history = (self.history + 1).min(2);
        let aligned_a = self.aligned_current(s.current_a);
        let Some(dla_m_per_s) = rate.filter(|v| self.sliding(s, *v)) else {
            self.end_segment();
            return false;
        };
        let coeffs = self.coeffs;
        let deflection_m = self.deflection_m(s);
        let sign = dla_m_per_s.signum();
        let Some(seg) = self.segment.as_mut() else {
            self.segment = Some(Segment {
                la0_m: s.la_m,
                dla0_m_per_s: dla_m_per_s,
                la_around_m: [l1, l2, 0.0],
                dla: Svf::start(0.0),
                deflection: Svf::start(deflection_m),
                current: Svf::start(s.mean_current_a.unwrap_or(aligned_a)),
                sign: Svf::start(sign),
                step: Svf::start(1.0),
                samples: 0,
            });
            return false;
        };
        seg.dla.step(&coeffs, s.la_m - seg.la0_m);
        seg.deflection.step(&coeffs, deflection_m);
        match s.mean_current_a {
            Some(mean) => seg.current.step_mean(&coeffs, mean),
            None => seg.current.step(&coeffs, aligned_a),
        }
        seg.sign.step(&coeffs, sign);
        seg.step.step(&coeffs, 1.0);
        seg.samples += 1;
        seg.take_central_rate(s.la_m, self.dt_s);
        if seg.samples <= self.p.settle_samples {
            return false;
        }
        // me·H[La''] = γ·H[i] − b1·H[La'] − f1·H[sgn La'] + k·H[L − La − L0 − c].
        let me = self.model.me_kg;
        let h_acc = seg.dla.s2h(&coeffs) - seg.dla0_m_per_s * seg.step.sh();
        let y = me * h_acc;
        let phi = Vec4::new(
            seg.current.h(),
            -seg.dla.sh(),
            -seg.sign.h(),
            seg.deflection.h(),
        );
        let w = 1.0 / (self.p.equation_noise_n * self.p.equation_noise_n);
        self.window_info += phi * phi.transpose() * w;
        self.window_rhs += phi * (y * w);
        self.window_samples += 1;
        if s.l_m < self.model.l0_m - self.p.stance_compression_m {
            self.window_stance_samples += 1;
        }
        self.est.samples_used += 1;
        if self.window_samples > self.p.max_window_samples {
            self.drop_window();
        }
        true
    }

    /// A carriage reading that repeats the last one exactly, off the stops, where the one
    /// before differed: the carriage was moving, and a moving carriage's estimate never lands
    /// on the same value twice (the drives' PLL estimates are not counts), so the frame was
    /// lost and hopperd held the reading. The rate and the filters would take it as the
    /// carriage stopping dead. (The leg is not checked: its rod rests on its stop in flight and
    /// reads the same there, on the stack exactly.)
    fn repeated(&self, s: &IdentSample) -> bool {
        let [a1, a2] = self.last_la_m;
        self.history >= 2 && s.la_m == a1 && a1 != a2 && self.off_the_stops(s.la_m)
    }

    /// The current at the positions' time, `position_age_s` before this sample.
    fn aligned_current(&mut self, now_a: f64) -> f64 {
        let last = self.last_current_a;
        self.last_current_a = now_a;
        if last.is_nan() {
            return now_a;
        }
        now_a - (now_a - last) * self.p.position_age_s / self.dt_s
    }

    fn plausible(&self, s: &IdentSample) -> bool {
        let m = &self.model;
        let slack = 0.01;
        let mean_ok = s
            .mean_current_a
            .is_none_or(|m| m.is_finite() && m.abs() <= self.p.max_current_a);
        let finite = s.la_m.is_finite() && s.l_m.is_finite() && s.current_a.is_finite() && mean_ok;
        finite
            && s.la_m > -slack
            && s.la_m < m.la_max_m + slack
            && s.l_m > 0.0
            && s.l_m < m.l0_m + slack
            && s.current_a.abs() <= self.p.max_current_a
            && (self.history == 0
                || (s.la_m - self.last_la_m[0]).abs() <= self.p.max_speed_m_per_s * self.dt_s)
    }

    /// Sliding off both stops: where the carriage equation holds.
    fn sliding(&self, s: &IdentSample, dla_m_per_s: f64) -> bool {
        dla_m_per_s.abs() > self.p.sliding_speed_m_per_s && self.off_the_stops(s.la_m)
    }

    /// La more than `stop_margin_m` inside both stops.
    fn off_the_stops(&self, la_m: f64) -> bool {
        let margin = self.p.stop_margin_m;
        la_m > margin && la_m < self.model.la_max_m - margin
    }

    /// The spring's deflection L − La − L0 − c (its force is k times it).
    fn deflection_m(&self, s: &IdentSample) -> f64 {
        let m = &self.model;
        s.l_m - s.la_m - m.l0_m - m.c_m
    }

    /// The segment ends; its samples stay in the window, which is folded in if excited.
    fn end_segment(&mut self) {
        if self.segment.take().is_none() {
            return;
        }
        if self.window_samples == 0 || !self.excited() {
            return;
        }
        match self.inconsistent_window() {
            Some(why) if self.refused_in_a_row < self.p.max_refused_in_a_row => {
                self.clear_window();
                self.refused_in_a_row += 1;
                self.est.windows_refused += 1;
                self.est.last_refused = Some(why);
            }
            _ => {
                self.refused_in_a_row = 0;
                self.fold_window();
            }
        }
    }

    /// An excited window whose own least-squares solution is outside the bounds by more than
    /// the reset margin: its samples do not fit the carriage equation with any physical
    /// parameters (traced on robot.toml to a lost command frame), so
    /// folding it would only drag the estimate out and reset it.
    fn inconsistent_window(&self) -> Option<ResetReason> {
        let own = self.window_info.cholesky()?.solve(&self.window_rhs);
        match self.furthest_outside(&own) {
            (param, excess) if excess > self.p.reset_margin => Some(ResetReason::OutOfBounds {
                param,
                value: own[param],
            }),
            _ => None,
        }
    }

    /// The parameter of `theta` furthest outside its bounds, in units of their width, and how
    /// far (negative: inside).
    fn furthest_outside(&self, theta: &Vec4) -> (usize, f64) {
        (0..N_PARAMS)
            .map(|i| {
                let [lo, hi] = self.bounds[i];
                (i, (lo - theta[i]).max(theta[i] - hi) / (hi - lo))
            })
            .fold((0, f64::NEG_INFINITY), |a, b| if b.1 > a.1 { b } else { a })
    }

    /// Whether the window alone gives every scaled parameter a small enough deviation, with
    /// stance samples among its own (k's information from the leg's motion, not the carriage's).
    fn excited(&self) -> bool {
        if self.window_stance_samples < self.p.min_stance_samples {
            return false;
        }
        let s = Mat::from_diagonal(&self.scale);
        let scaled = s * self.window_info * s;
        let min_eig = scaled.symmetric_eigenvalues().min();
        let need = 1.0 / (self.p.max_window_rel_std * self.p.max_window_rel_std);
        min_eig.is_finite() && min_eig >= need
    }

    /// Information-form least squares with forgetting: the estimate's information decays by
    /// `forgetting`, the window's is added.
    fn fold_window(&mut self) {
        let old = self.info * self.p.forgetting;
        let info = old + self.window_info;
        let rhs = old * self.theta + self.window_rhs;
        self.clear_window();
        let Some(chol) = info.cholesky() else {
            self.reset(ResetReason::Covariance);
            return;
        };
        let raw = chol.solve(&rhs);
        if !raw.iter().all(|v| v.is_finite()) {
            self.reset(ResetReason::Covariance);
            return;
        }
        // The parameter furthest outside its bounds, in units of their width, names the reset.
        let (worst, excess) = self.furthest_outside(&raw);
        if excess > self.p.reset_margin {
            self.reset(ResetReason::OutOfBounds {
                param: worst,
                value: raw[worst],
            });
            return;
        }
        self.info = info;
        self.theta = self.project(raw);
        self.est.windows += 1;
        self.publish();
        if !self.covariance_bounded() {
            self.reset(ResetReason::Covariance);
        }
    }

    /// Every standard deviation finite and below its bounds' width.
    fn covariance_bounded(&self) -> bool {
        (0..N_PARAMS).all(|i| {
            let [lo, hi] = self.bounds[i];
            self.est.std[i].is_finite() && self.est.std[i] <= hi - lo
        })
    }

    fn project(&self, raw: Vec4) -> Vec4 {
        let mut t = raw;
        for (i, [lo, hi]) in self.bounds.iter().enumerate() {
            t[i] = t[i].clamp(*lo, *hi);
        }
        t
    }

    fn drop_window(&mut self) {
        self.clear_window();
        self.est.windows_dropped += 1;
    }

    fn clear_window(&mut self) {
        self.window_info = Mat::zeros();
        self.window_rhs = Vec4::zeros();
        self.window_samples = 0;
        self.window_stance_samples = 0;
    }

    /// Back to the config's values and the prior; the reason is kept in the estimate.
    pub fn reset(&mut self, why: ResetReason) {
        self.theta = self.start;
        self.info = self.prior;
        self.clear_window();
        self.segment = None;
        self.est.windows = 0;
        self.est.resets += 1;
        self.est.last_reset = Some(why);
        self.publish();
    }

    fn publish(&mut self) {
        self.est.gamma_n_per_a = self.theta[0];
        self.est.b1_n_s_per_m = self.theta[1];
        self.est.f1_n = self.theta[2];
        self.est.k_n_per_m = self.theta[3];
        let cov = self
            .info
            .try_inverse()
            .unwrap_or_else(|| Mat::from_element(f64::NAN));
        for i in 0..N_PARAMS {
            self.est.std[i] = cov[(i, i)].max(0.0).sqrt();
        }
    }
}

/// Every parameter of `theta` within `bounds`.
fn check_within(bounds: &[[f64; 2]; N_PARAMS], theta: &Vec4) -> Result<(), IdentError> {
    for (i, [lo, hi]) in bounds.iter().enumerate() {
        if !(theta[i] >= *lo && theta[i] <= *hi) {
            return Err(IdentError::StartOutOfBounds {
                name: PARAM_NAMES[i],
                value: theta[i],
                min: *lo,
                max: *hi,
            });
        }
    }
    Ok(())
}
