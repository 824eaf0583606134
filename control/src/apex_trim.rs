//! The apex trim: what the robot's apexes miss by, learned hop to hop, and the apex the next
//! stance is aimed at so that it lands on its target.
//!
//! The FF plans each stance on the controllers' model, which has no compliant foot pad, a
//! nominal spring and a nominal force constant. On the robot as it is the apex then misses its
//! aim by an amount that is nearly a linear function of what the stance was asked to do
//! (measured on `robot.toml`, docs/realism.md "The apex trim"): a bias, a part proportional to
//! the apex change asked of the stance (the energy it must add or take out), a part
//! proportional to the clearance (the energy of the hop itself) and a part proportional to the
//! speed change asked of it, touchdown speed less lift-off speed (what the foot pad's damping
//! and the stance's friction take with the speeds, not with the energies). A spring 5 % stiffer
//! than believed, for one, makes every FF+EFL apex ≈ 7 % of its clearance too high. So after
//! each apex, with the fall f = previous apex − ground − L0 and the clearance
//! c = aimed − ground − L0, the miss
//!
//! ```text
//! e = achieved − aimed = θ0 + θ1·(aimed − previous apex) + θ2·c + θ3·(√f − √c)
//! ```
//!
//! (√h is a fall's speed over √2g; θ3 in √m) is one sample of a linear regression (recursive
//! least squares in information form, with forgetting towards a prior at zero, so the trim
//! fades out where the data stop), and the next stance is aimed where the fitted model lands on
//! the target: aimed + e(aimed) = target, by Newton from the root of its linear part.
//!
//! Each miss is weighed by its clearance c = aimed − ground − L0, its scatter taken as a share
//! of c ([`TrimParams::miss_scatter_of_clearance`]), as the AE weighs it: where the misses are
//! not linear in the regressors (a stiff spring's are not) the fit then takes out the low hops'
//! relative misses as well as the high ones', not the high hops' millimetres first.
//!
//! This is hop-to-hop learning on the outcome, not on a model of the pad: it takes out what is
//! systematic and leaves the scatter. It never acts on the idealised robot (the studies and
//! hopper-planner switch it on only with a realism profile / on the robot).
//!
//! Bad input is refused and counted: a miss that is not finite or larger than
//! [`TrimParams::max_miss_m`] (a fall, a stall, a misdetected apex) is not learned from. The
//! slopes are bounded to ±[`TrimParams::max_slope`] (θ3 to
//! ±[`TrimParams::max_speed_coefficient_sqrt_m`]) and the aim to within
//! [`TrimParams::max_trim_m`] of the target, so a wrong fit can never ask for a wild apex.
//! Pure and allocation-free: a 4×4 matrix and two vectors of state.

use nalgebra::{Matrix4, Vector4};
use thiserror::Error;

/// How the trim learns and how far it may move an aim.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrimParams {
    /// Fraction of the fit's information kept at each new apex, in (0, 1] (1: never forget).
    pub forgetting: f64,
    /// Prior standard deviations of θ0 (m), θ1 and θ2 (dimensionless) and θ3 (√m) around zero.
    pub prior_std: [f64; 4],
    /// The miss's scatter about the fitted model as a fraction of the hop's clearance (the
    /// aim above ground + L0): weighs the data against the prior, and each miss by its
    /// clearance. The AE counts a miss relative to its clearance, so a millimetre on a 3 cm
    /// hold weighs as much as five on a 15 cm hop.
    pub miss_scatter_of_clearance: f64,
    /// The clearance the scatter is taken at, at least, m (a hop aimed at the ground itself
    /// would otherwise weigh without bound).
    pub min_clearance_m: f64,
    /// A miss larger than this is not learned from, m.
    pub max_miss_m: f64,
    /// |θ1| and |θ2| are bounded to this (so 1 + θ1 + θ2 stays well away from zero).
    pub max_slope: f64,
    /// |θ3|, the miss per √m of the speed change, is bounded to this, √m.
    pub max_speed_coefficient_sqrt_m: f64,
    /// The aim stays within this of the target, m.
    pub max_trim_m: f64,
    /// A miss further from the fit's prediction than this many of its standard deviations
    /// (the fit's own and the scatter), and than [`TrimParams::outlier_floor_m`], is an
    /// outlier: not learned from (a frame lost at touchdown, the hops after an overshoot that
    /// the robot cannot take out at once — it removes no energy actively).
    pub outlier_sigmas: f64,
    /// The smallest innovation that counts as an outlier, m.
    pub outlier_floor_m: f64,
}

impl TrimParams {
    /// The defaults hopper-planner and the studies use: a 3 mm bias, 15 % slopes and 0.05 √m
    /// on the speed change a priori, the information of ≈ 20 hops kept (forgetting 0.95;
    /// [`TrimParams::identifying`] keeps ≈ 7 beside the identification), a scatter of 1 % of
    /// the clearance (at least 2 cm of it); misses beyond 5 cm refused, and those beyond 4 σ of
    /// the fit's prediction (at least 1 cm); slopes within ±0.3 (θ3 ±0.2 √m), aims within 3 cm
    /// of the target. Chosen by a sweep on `robot.toml` and its Monte Carlo robots
    /// (docs/realism.md "The apex trim"; the slopes' prior 0.05 until the Monte Carlo's tail
    /// was traced, 0.15 since: the misses are not linear over a run, and a looser prior lets
    /// the fit follow their local slope; the scatter 1 mm whatever the clearance until the fit
    /// was weighed as the AE weighs: a linear fit that cannot take out every miss then takes
    /// out the low hops' first; the speed change from the identification's grid, its Monte
    /// Carlo and twelve terrain seeds: docs/realism.md "The speed change").
    pub const DEFAULT: TrimParams = TrimParams {
        forgetting: 0.95,
        prior_std: [0.003, 0.15, 0.15, 0.05],
        miss_scatter_of_clearance: 0.01,
        min_clearance_m: 0.02,
        max_miss_m: 0.05,
        max_slope: 0.3,
        max_speed_coefficient_sqrt_m: 0.2,
        max_trim_m: 0.03,
        outlier_sigmas: 4.0,
        outlier_floor_m: 0.01,
    };

    /// These parameters for a controller whose model the identification rebuilds hop by hop:
    /// the information of ≈ 7 hops kept (forgetting 0.85). Each rebuild changes what the model
    /// misses by, so the misses of the hops before describe a model that is gone; a memory
    /// shorter than the estimate's settling follows it (docs/realism.md "The speed change":
    /// on the grid FF+EFL's hops beyond 0.5 % from hop 6 23 → 9, the 200 identifying robots'
    /// worst FF+EFL 2.62 → 1.79 %), where a model that stays put does better averaging the
    /// scatter over 20 hops.
    pub fn identifying(self) -> TrimParams {
        TrimParams {
            forgetting: IDENTIFYING_FORGETTING,
            ..self
        }
    }

    fn validate(&self) -> Result<(), TrimError> {
        let positive = |name: &'static str, value: f64| {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                Err(TrimError {
                    name,
                    value,
                    rule: "finite and > 0",
                })
            }
        };
        if !(self.forgetting.is_finite() && self.forgetting > 0.0 && self.forgetting <= 1.0) {
            return Err(TrimError {
                name: "forgetting",
                value: self.forgetting,
                rule: "in (0, 1]",
            });
        }
        for (name, v) in [
            "prior_std[0]",
            "prior_std[1]",
            "prior_std[2]",
            "prior_std[3]",
        ]
        .into_iter()
        .zip(self.prior_std)
        {
            positive(name, v)?;
        }
        positive("miss_scatter_of_clearance", self.miss_scatter_of_clearance)?;
        positive("min_clearance_m", self.min_clearance_m)?;
        positive("max_miss_m", self.max_miss_m)?;
        positive("max_trim_m", self.max_trim_m)?;
        positive(
            "max_speed_coefficient_sqrt_m",
            self.max_speed_coefficient_sqrt_m,
        )?;
        positive("outlier_sigmas", self.outlier_sigmas)?;
        positive("outlier_floor_m", self.outlier_floor_m)?;
        if !(self.max_slope.is_finite() && self.max_slope > 0.0 && self.max_slope < 0.5) {
            return Err(TrimError {
                name: "max_slope",
                value: self.max_slope,
                rule: "in (0, 0.5)",
            });
        }
        Ok(())
    }
}

/// A trim parameter out of its range.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
#[error("apex trim: {name} must be {rule}, got {value}")]
pub struct TrimError {
    pub name: &'static str,
    pub value: f64,
    pub rule: &'static str,
}

/// What a stance was aimed at, from where: the regressors of its miss.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aim {
    /// The apex the stance was planned to (world frame), m.
    pub aimed_m: f64,
    /// The apex the hop started from (world frame), m.
    pub previous_apex_m: f64,
    /// The ground the stance was planned on plus the leg's rest length L0, m.
    pub ground_plus_l0_m: f64,
}

impl Aim {
    fn regressors(&self) -> Vector4<f64> {
        let fall_m = self.previous_apex_m - self.ground_plus_l0_m;
        let clearance_m = self.aimed_m - self.ground_plus_l0_m;
        Vector4::new(
            1.0,
            self.aimed_m - self.previous_apex_m,
            clearance_m,
            speed_sqrt_m(fall_m) - speed_sqrt_m(clearance_m),
        )
    }
}

/// The learned model of the apex's miss.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ApexTrim {
    p: TrimParams,
    prior_info: Matrix4<f64>,
    info: Matrix4<f64>,
    rhs: Vector4<f64>,
    theta: Vector4<f64>,
    learned: u64,
    refused: u64,
}

impl ApexTrim {
    /// Nothing learned yet: every aim is its target.
    pub fn new(p: TrimParams) -> Result<ApexTrim, TrimError> {
        p.validate()?;
        let prior_info = Matrix4::from_diagonal(&Vector4::from_iterator(
            p.prior_std.iter().map(|s| 1.0 / (s * s)),
        ));
        Ok(ApexTrim {
            p,
            prior_info,
            info: prior_info,
            rhs: Vector4::zeros(),
            theta: Vector4::zeros(),
            learned: 0,
            refused: 0,
        })
    }

    /// The fitted [θ0 (m), θ1, θ2, θ3 (√m)].
    pub fn theta(&self) -> [f64; 4] {
        [self.theta[0], self.theta[1], self.theta[2], self.theta[3]]
    }

    /// (apexes learned from, apexes refused).
    pub fn counts(&self) -> (u64, u64) {
        (self.learned, self.refused)
    }

    /// The apex to plan a stance to so that, by the fitted model, it lands on `target_m`; the
    /// hop starts from `previous_apex_m` and the stance is planned on `ground_plus_l0_m`. A
    /// non-finite input gives the target back unchanged.
    pub fn aim_m(&self, target_m: f64, previous_apex_m: f64, ground_plus_l0_m: f64) -> f64 {
        let [t0, t1, t2, t3] = self.theta();
        let aim_at = |aimed_m| Aim {
            aimed_m,
            previous_apex_m,
            ground_plus_l0_m,
        };
        // The fitted model is linear in the aim but for the lift-off speed's √clearance: Newton
        // on aimed + miss(aimed) = target from the root with that term frozen at the target,
        // which its small slope (|θ3|/2√c ≪ 1 + θ1 + θ2) makes converge in two steps.
        let frozen = t3 * aim_at(target_m).regressors()[3];
        let mut aimed = (target_m - t0 - frozen + t1 * previous_apex_m + t2 * ground_plus_l0_m)
            / (1.0 + t1 + t2);
        for _ in 0..AIM_NEWTON_STEPS {
            let residual = aimed + self.miss_m(&aim_at(aimed)) - target_m;
            // The speed change's regressor falls with the aim as √c rises.
            let slope = 1.0 + t1 + t2 - t3 * speed_slope_per_sqrt_m(aimed - ground_plus_l0_m);
            // A fit whose aim barely moves its landing (never within the slopes' bounds): keep
            // the step before.
            if slope.is_nan() || slope <= 0.5 {
                break;
            }
            aimed -= residual / slope;
        }
        if !aimed.is_finite() {
            return target_m;
        }
        aimed.clamp(target_m - self.p.max_trim_m, target_m + self.p.max_trim_m)
    }

    /// One hop's outcome: the stance `aim`ed as given reached `achieved_m`. Returns whether it
    /// was learned from.
    pub fn on_apex(&mut self, aim: &Aim, achieved_m: f64) -> bool {
        let miss_m = achieved_m - aim.aimed_m;
        let phi = aim.regressors();
        let in_range = miss_m.is_finite() && miss_m.abs() <= self.p.max_miss_m;
        if !in_range || !phi.iter().all(|v| v.is_finite()) {
            self.refused += 1;
            return false;
        }
        if self.is_outlier(&phi, miss_m) {
            self.refused += 1;
            return false;
        }
        let sd_m = self.scatter_m(&phi);
        let w = 1.0 / (sd_m * sd_m);
        let keep = self.p.forgetting;
        // Forgetting towards the prior (at θ = 0): the information never falls below the
        // prior's, so a run of unexciting hops cannot wind the fit up.
        self.info = self.info * keep + self.prior_info * (1.0 - keep) + phi * phi.transpose() * w;
        self.rhs = self.rhs * keep + phi * (miss_m * w);
        let Some(chol) = self.info.cholesky() else {
            self.refused += 1;
            return false;
        };
        let raw = chol.solve(&self.rhs);
        if !raw.iter().all(|v| v.is_finite()) {
            self.refused += 1;
            return false;
        }
        let (s, v) = (self.p.max_slope, self.p.max_speed_coefficient_sqrt_m);
        self.theta = Vector4::new(
            raw[0],
            raw[1].clamp(-s, s),
            raw[2].clamp(-s, s),
            raw[3].clamp(-v, v),
        );
        self.learned += 1;
        true
    }

    /// The scatter of a miss at regressors `phi`, m: a share of its clearance.
    fn scatter_m(&self, phi: &Vector4<f64>) -> f64 {
        self.p.miss_scatter_of_clearance * phi[2].abs().max(self.p.min_clearance_m)
    }

    /// The fitted model's miss of a stance aimed as `aim`, m.
    fn miss_m(&self, aim: &Aim) -> f64 {
        self.theta.dot(&aim.regressors())
    }

    /// Whether `miss_m` at regressors `phi` is too far from the fit's prediction to learn from.
    fn is_outlier(&self, phi: &Vector4<f64>, miss_m: f64) -> bool {
        let Some(chol) = self.info.cholesky() else {
            return true;
        };
        let fit_var = phi.dot(&chol.solve(phi));
        let sd_m = self.scatter_m(phi);
        let var = fit_var + sd_m * sd_m;
        let gate = (self.p.outlier_sigmas * var.sqrt()).max(self.p.outlier_floor_m);
        let innovation = miss_m - self.theta.dot(phi);
        !innovation.is_finite() || innovation.abs() > gate
    }
}

/// The speed a body falling `h_m` reaches, over √2g: √h, in √m (h at least
/// [`SPEED_FLOOR_M`], so a hop aimed at or below the ground has a finite slope).
fn speed_sqrt_m(h_m: f64) -> f64 {
    h_m.max(SPEED_FLOOR_M).sqrt()
}

/// d[`speed_sqrt_m`]/dh at `h_m`, 1/√m (0 on the floor, where the speed does not move).
fn speed_slope_per_sqrt_m(h_m: f64) -> f64 {
    if h_m > SPEED_FLOOR_M {
        0.5 / h_m.sqrt()
    } else {
        0.0
    }
}

/// [`TrimParams::identifying`]'s forgetting.
const IDENTIFYING_FORGETTING: f64 = 0.85;

/// The smallest height a speed is taken from, m.
const SPEED_FLOOR_M: f64 = 0.002;

/// Newton steps of the aim (each from a residual of a few µm at most: two make it exact).
const AIM_NEWTON_STEPS: usize = 3;

/// The slowest fall [`fallen_from_m`] takes for one from a flight, m/s (a fall of ≈ 5 mm): a
/// launch from rest "touches down" standing.
pub const MIN_FALL_M_PER_S: f64 = 0.3;

/// The height a body at `y_m` falling at `dy_m_per_s` fell from, ballistic under `g_m_per_s2`:
/// y + ẏ²/2g. From the touchdown state, where the first hop started. NaN (unknown) unless it
/// falls faster than [`MIN_FALL_M_PER_S`]: a stance begun from rest had no flight before it.
pub fn fallen_from_m(y_m: f64, dy_m_per_s: f64, g_m_per_s2: f64) -> f64 {
    if dy_m_per_s.is_nan() || dy_m_per_s >= -MIN_FALL_M_PER_S {
        return f64::NAN;
    }
    y_m + dy_m_per_s * dy_m_per_s / (2.0 * g_m_per_s2)
}

/// The trim as a controller runs it hop by hop: the last apex seen (where the next hop starts),
/// and the aim of the stance planned last, keyed by its stance, until that stance's apex
/// teaches the trim. The in-process loop and hopper-planner share it, so they learn alike.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HopTrim {
    trim: ApexTrim,
    /// The believed leg rest length L0 (the clearance regressor's offset).
    l0_m: f64,
    /// The last apex seen: where the hop in progress started.
    previous_apex_m: Option<f64>,
    /// The stance planned last and what it was aimed at.
    aim: Option<(u64, Aim)>,
}

impl HopTrim {
    /// A trim with `p`, on a leg of rest length `l0_m`.
    pub fn new(p: TrimParams, l0_m: f64) -> Result<HopTrim, TrimError> {
        Ok(HopTrim {
            trim: ApexTrim::new(p)?,
            l0_m,
            previous_apex_m: None,
            aim: None,
        })
    }

    pub fn trim(&self) -> &ApexTrim {
        &self.trim
    }

    /// The apex to plan stance `stance` to, on `ground_m`, for `target_m`; the aim is kept for
    /// that stance's apex. The hop started at the last apex seen, or before any (the first
    /// hop: hopperd reports no apex for the start) at `fallen_from_m`, the height its touchdown
    /// state fell from ([`fallen_from_m`]): aimed at the target, the first hop teaches the trim
    /// too. With neither (`fallen_from_m` not finite): the target, and nothing to learn.
    pub fn aim_m(&mut self, stance: u64, target_m: f64, ground_m: f64, fallen_from_m: f64) -> f64 {
        let Some(previous_apex_m) = self.previous_apex_m else {
            self.aim = fallen_from_m.is_finite().then_some((
                stance,
                Aim {
                    aimed_m: target_m,
                    previous_apex_m: fallen_from_m,
                    ground_plus_l0_m: ground_m + self.l0_m,
                },
            ));
            return target_m;
        };
        let ground_plus_l0_m = ground_m + self.l0_m;
        let aimed_m = self.trim.aim_m(target_m, previous_apex_m, ground_plus_l0_m);
        let aim = Aim {
            aimed_m,
            previous_apex_m,
            ground_plus_l0_m,
        };
        self.aim = Some((stance, aim));
        aimed_m
    }

    /// The apex after stance `stance`, at `y_m`: the trim learns from that stance's aim, and the
    /// next hop starts here.
    pub fn on_apex(&mut self, stance: u64, y_m: f64) {
        if let Some((id, aim)) = self.aim.take()
            && id == stance
        {
            self.trim.on_apex(&aim, y_m);
        }
        self.previous_apex_m = Some(y_m);
    }

    /// The hop in progress teaches nothing (a fault, a disarm).
    pub fn forget_aim(&mut self) {
        self.aim = None;
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report
mod tests {
    use super::*;

    /// A robot whose apex misses what it was aimed at by `bias + g1·Δ + g2·c + g3·(√f − √c)`.
    fn robot(aim: &Aim, theta: [f64; 4]) -> f64 {
        aim.aimed_m + Vector4::from(theta).dot(&aim.regressors())
    }

    /// The default trim with θ3 held at zero by its prior: the three regressors before the
    /// speed change.
    fn without_speed_change() -> TrimParams {
        let [bias, change, clearance, _] = TrimParams::DEFAULT.prior_std;
        TrimParams {
            prior_std: [bias, change, clearance, 1e-9],
            ..TrimParams::DEFAULT
        }
    }

    fn schedule(n: usize) -> impl Iterator<Item = (f64, f64)> {
        // Targets between 0.6 and 0.78 m, ground within ±1 cm: deterministic, not periodic.
        (0..n).map(|i| {
            let x = (i as f64 * 0.618_034).fract();
            let y = (i as f64 * 0.414_214).fract();
            (0.6 + 0.18 * x, 0.534 + 0.02 * (y - 0.5))
        })
    }

    #[test]
    fn nothing_learned_aims_at_the_target() {
        let t = ApexTrim::new(TrimParams::DEFAULT).unwrap();
        assert_eq!(t.aim_m(0.7, 0.65, 0.53), 0.7);
    }

    #[test]
    fn a_systematic_miss_is_learned_and_taken_out() {
        let truth = [0.002, -0.05, 0.07, 0.02];
        let mut t = ApexTrim::new(TrimParams::DEFAULT).unwrap();
        let mut previous = 0.674;
        let mut misses = Vec::new();
        for (target, ground_plus_l0) in schedule(30) {
            let aimed = t.aim_m(target, previous, ground_plus_l0);
            let aim = Aim {
                aimed_m: aimed,
                previous_apex_m: previous,
                ground_plus_l0_m: ground_plus_l0,
            };
            let achieved = robot(&aim, truth);
            misses.push((achieved - target).abs());
            assert!(t.on_apex(&aim, achieved));
            previous = achieved;
        }
        // Untrimmed, this robot misses by over a centimetre; trimmed, the last ten hops land
        // within a twentieth of that (the prior's pull towards zero is what is left).
        assert!(misses[0] > 0.01, "first miss {}", misses[0]);
        let worst_late = misses[20..].iter().cloned().fold(0.0, f64::max);
        assert!(
            worst_late < 0.05 * misses[0],
            "late misses up to {worst_late}"
        );
        let th = t.theta();
        for (fit, true_value) in th.iter().zip(truth) {
            assert!(
                (fit - true_value).abs() < 0.01,
                "θ {th:?} against {truth:?}"
            );
        }
    }

    #[test]
    fn the_aim_is_the_fitted_models_inverse() {
        let mut t = ApexTrim::new(TrimParams::DEFAULT).unwrap();
        // With the speed change's term at its prior's spread (a centimetre's miss on a climb
        // from a 4 cm hold to 16 cm) the aim is still exact (Newton).
        let v = TrimParams::DEFAULT.prior_std[3];
        for (theta3, target, previous) in [(0.0, 0.70, 0.66), (v, 0.70, 0.58), (-v, 0.58, 0.70)] {
            t.theta = Vector4::new(0.003, 0.1, -0.05, theta3);
            let g = 0.54;
            let aim = Aim {
                aimed_m: t.aim_m(target, previous, g),
                previous_apex_m: previous,
                ground_plus_l0_m: g,
            };
            let landed = robot(&aim, t.theta());
            assert!(
                (landed - target).abs() < 1e-13,
                "θ3 {theta3}: aimed {} lands at {landed}, not {target}",
                aim.aimed_m
            );
        }
    }

    #[test]
    fn the_aim_stays_near_the_target() {
        let mut t = ApexTrim::new(TrimParams::DEFAULT).unwrap();
        t.theta = Vector4::new(0.2, 0.0, 0.0, 0.0);
        assert_eq!(
            t.aim_m(0.7, 0.7, 0.53),
            0.7 - TrimParams::DEFAULT.max_trim_m
        );
        assert!(t.aim_m(f64::NAN, 0.7, 0.53).is_nan());
    }

    #[test]
    fn wild_and_non_finite_misses_are_refused_and_counted() {
        let mut t = ApexTrim::new(TrimParams::DEFAULT).unwrap();
        let aim = Aim {
            aimed_m: 0.7,
            previous_apex_m: 0.68,
            ground_plus_l0_m: 0.534,
        };
        assert!(!t.on_apex(&aim, 0.2)); // a fall
        assert!(!t.on_apex(&aim, f64::NAN));
        let bad = Aim {
            previous_apex_m: f64::INFINITY,
            ..aim
        };
        assert!(!t.on_apex(&bad, 0.7));
        assert_eq!(t.counts(), (0, 3));
        assert_eq!(t.theta(), [0.0; 4]);
        assert!(t.on_apex(&aim, 0.701));
        assert_eq!(t.counts(), (1, 3));
    }

    #[test]
    fn an_outlier_after_a_steady_run_is_not_learned_from() {
        let mut t = ApexTrim::new(TrimParams::DEFAULT).unwrap();
        let mut previous = 0.674;
        let truth = [0.002, 0.0, 0.0, 0.0];
        for (target, g) in schedule(15) {
            let aim = Aim {
                aimed_m: t.aim_m(target, previous, g),
                previous_apex_m: previous,
                ground_plus_l0_m: g,
            };
            previous = robot(&aim, truth);
            assert!(t.on_apex(&aim, previous));
        }
        let before = t.theta();
        // A 4 cm overshoot out of nothing (the robot's doing, not the model's): refused, and
        // the fit is as it was.
        let aim = Aim {
            aimed_m: 0.65,
            previous_apex_m: previous,
            ground_plus_l0_m: 0.54,
        };
        assert!(!t.on_apex(&aim, 0.69));
        assert_eq!(t.theta(), before);
        assert_eq!(t.counts(), (15, 1));
        // Early on, with little learned, the same miss is within the fit's uncertainty... of
        // a robot that could miss that much, but not beyond the floor of 1 cm: a new trim
        // learns a 5 mm first miss.
        let mut fresh = ApexTrim::new(TrimParams::DEFAULT).unwrap();
        assert!(fresh.on_apex(&aim, 0.655));
    }

    #[test]
    fn the_first_hop_teaches_from_the_height_its_touchdown_fell_from() {
        // A body at 0.5 m falling at 1 m/s under 10 m/s² fell from 0.55 m.
        assert!((fallen_from_m(0.5, -1.0, 10.0) - 0.55).abs() < 1e-15);
        // Standing (a launch from rest), rising, or not a number: it fell from nowhere known.
        assert!(fallen_from_m(0.53, -0.01, 10.0).is_nan());
        assert!(fallen_from_m(0.53, 1.0, 10.0).is_nan());
        assert!(fallen_from_m(0.53, f64::NAN, 10.0).is_nan());
        let mut t = HopTrim::new(TrimParams::DEFAULT, 0.534).unwrap();
        // No apex seen: the first hop is aimed at its target, from where it fell...
        let fell = fallen_from_m(0.53, -1.26, 9.81);
        assert_eq!(t.aim_m(0, 0.674, 0.0, fell), 0.674);
        // ...and its apex, 6 mm high (a stiff spring's first hop), is learned from.
        t.on_apex(0, 0.680);
        assert_eq!(t.trim().counts(), (1, 0));
        let aimed = t.aim_m(1, 0.714, 0.0, f64::NAN);
        assert!(aimed < 0.714 - 0.002, "the second hop aimed at {aimed}");
        // Without the touchdown's height, as before: the first hop teaches nothing.
        let mut blind = HopTrim::new(TrimParams::DEFAULT, 0.534).unwrap();
        assert_eq!(blind.aim_m(0, 0.674, 0.0, f64::NAN), 0.674);
        blind.on_apex(0, 0.680);
        assert_eq!(blind.trim().counts(), (0, 0));
        assert_eq!(blind.aim_m(1, 0.714, 0.0, f64::NAN), 0.714);
    }

    #[test]
    fn each_miss_weighs_by_its_clearance_as_the_ae_does() {
        // A robot whose miss grows with the square of the clearance (7 % of it at 15 cm, 1.4 %
        // at 3 cm): no line fits it, so the weighing decides which hops are left to miss.
        let robot = |aim: &Aim| {
            let c = aim.aimed_m - aim.ground_plus_l0_m;
            aim.aimed_m + 0.07 * c * c / 0.15
        };
        let ae_pct = |p: TrimParams| {
            let mut t = ApexTrim::new(p).unwrap();
            let (g, mut previous, mut sum) = (0.534, 0.674, 0.0);
            for (i, (target, _)) in schedule(80).enumerate() {
                // Four hops of 15–21 cm between low holds of 3–4 cm, as the base schedule has.
                let target = if i % 5 == 4 {
                    g + 0.03 + (target - 0.6) / 18.0
                } else {
                    g + 0.15 + (target - 0.6) / 3.0
                };
                let aim = Aim {
                    aimed_m: t.aim_m(target, previous, g),
                    previous_apex_m: previous,
                    ground_plus_l0_m: g,
                };
                let achieved = robot(&aim);
                t.on_apex(&aim, achieved);
                if i >= 40 {
                    sum += 100.0 * ((achieved - target) / (target - g)).abs();
                }
                previous = achieved;
            }
            sum / 40.0
        };
        // The weighing alone: the three regressors and the memory it was chosen with (the
        // speed change, a root of the clearance, would fit much of this curve itself).
        let linear = TrimParams {
            forgetting: 0.95,
            ..without_speed_change()
        };
        let relative = ae_pct(linear);
        // A millimetre's scatter whatever the clearance (the trim before): the clearance
        // floor above every clearance of the run makes the scatter constant.
        let constant = ae_pct(TrimParams {
            miss_scatter_of_clearance: 0.001,
            min_clearance_m: 1.0,
            ..linear
        });
        // Measured: 0.482 % against 0.600 %.
        assert!(
            relative < 0.9 * constant,
            "AE {relative} % weighed by the clearance against {constant} % at a constant scatter"
        );
    }

    #[test]
    fn a_miss_in_the_speeds_is_taken_out() {
        // A robot losing apex with the speed change its stance is asked for (as the foot pad's
        // damping does): 2 cm per √m of √fall − √clearance, ±4 mm between a 3 cm hold and a
        // 20 cm hop. No line in the apex change and the clearance fits it.
        let truth = [0.0, 0.0, 0.0, 0.02];
        let late_worst_mm = |p: TrimParams| {
            let mut t = ApexTrim::new(p).unwrap();
            let (g, mut previous, mut worst) = (0.534, 0.674, 0.0_f64);
            for (i, (target, _)) in schedule(60).enumerate() {
                let target = if i % 3 == 2 { g + 0.03 } else { target };
                let aim = Aim {
                    aimed_m: t.aim_m(target, previous, g),
                    previous_apex_m: previous,
                    ground_plus_l0_m: g,
                };
                let achieved = robot(&aim, truth);
                t.on_apex(&aim, achieved);
                if i >= 40 {
                    worst = worst.max((achieved - target).abs() * 1e3);
                }
                previous = achieved;
            }
            worst
        };
        let with_speeds = late_worst_mm(TrimParams::DEFAULT);
        let without = late_worst_mm(without_speed_change());
        // Measured: 0.35 mm against 2.47 mm (what is left is the prior's pull on θ3, which the
        // short memory keeps at 15 % of the information a hop).
        assert!(
            with_speeds < 0.2 * without,
            "worst late miss {with_speeds} mm with the speed change, {without} mm without"
        );
    }

    #[test]
    fn slopes_are_bounded() {
        let p = TrimParams {
            prior_std: [1.0, 10.0, 10.0, 1.0],
            ..TrimParams::DEFAULT
        };
        let mut t = ApexTrim::new(p).unwrap();
        let mut previous = 0.6;
        for (target, g) in schedule(20) {
            let aim = Aim {
                aimed_m: target,
                previous_apex_m: previous,
                ground_plus_l0_m: g,
            };
            // A robot that lands at 40 % past its clearance: beyond what the trim may believe.
            let achieved = robot(&aim, [0.0, 0.0, 0.4, 0.0]).min(target + 0.049);
            t.on_apex(&aim, achieved);
            previous = achieved;
        }
        let th = t.theta();
        assert!(th[1].abs() <= 0.3 && th[2].abs() <= 0.3, "{th:?}");
    }

    #[test]
    fn bad_parameters_are_refused_by_name() {
        let cases = [
            (
                TrimParams {
                    forgetting: 0.0,
                    ..TrimParams::DEFAULT
                },
                "forgetting",
            ),
            (
                TrimParams {
                    prior_std: [0.001, -1.0, 0.02, 0.05],
                    ..TrimParams::DEFAULT
                },
                "prior_std[1]",
            ),
            (
                TrimParams {
                    max_slope: 0.7,
                    ..TrimParams::DEFAULT
                },
                "max_slope",
            ),
            (
                TrimParams {
                    max_trim_m: f64::NAN,
                    ..TrimParams::DEFAULT
                },
                "max_trim_m",
            ),
            (
                TrimParams {
                    min_clearance_m: 0.0,
                    ..TrimParams::DEFAULT
                },
                "min_clearance_m",
            ),
        ];
        for (p, name) in cases {
            assert_eq!(ApexTrim::new(p).unwrap_err().name, name);
        }
    }
}
