//! Extended Feedback Linearization (eqs. 12–14), derived here for the smoothed stance model.
//!
//! The model the EFL believes is docs/hopper-model.md §2 with sgn(v) replaced by s(v) = (2/π)·atan(v/μ) in
//! both friction terms (and without stops):
//!
//! ```text
//! m_e·La'' = k(L − La − L0 − c) − b1·La' + γu − f1·s(La')          (G1)
//! m_s·L''  = k(La − L + L0 + c) − b2·L'  − m_s·g − f2·s(L')          (G2)
//! ```
//!
//! With D(v) = b2 + f2·s'(v), the derivatives of L along that ODE are (derived, not the printed (12),
//! whose s' has a misplaced √μ and which calls the fourth derivative L'''):
//!
//! ```text
//! L''   = G2
//! L'''  = J  = [k(La' − L') − D(L')·G2] / m_s
//! L'''' = [k(G1 − G2) − f2·s''(L')·G2² − D(L')·J] / m_s  = β·u + ε(X)
//! β     = kγ / (m_s·m_e)
//! ```
//!
//! s'(v) = (2/π)·μ/(μ² + v²) and s''(v) = −(2/π)·2μv/(μ² + v²)².
//!
//! # The fifth-order form (docs/model.md §5)
//!
//! With the drive's current loop di/dt = ω_c(u − i) the actuator's current i is a state and the
//! command u enters one derivative higher. Along (G1), (G2) with i in G1 (s'''(v) =
//! (2/π)·2μ(3v² − μ²)/(μ² + v²)³, D_a(v) = b1 + f1·s'(v)):
//!
//! ```text
//! L''''  = β·i + ε(X)
//! G1'    = [k(L' − La') − D_a(La')·G1 + γ·ω_c(u − i)] / m_e
//! L⁽⁵⁾   = [k(G1' − J) − f2·s'''(L')·G2³ − 3·f2·s''(L')·G2·J − D(L')·L''''] / m_s
//!        = β₅·u + ε₅(X, i),   β₅ = β·ω_c
//! ```
//!
//! and the law u = (v₅ − ε₅)/β₅ with v₅ = Σ_{i=0}^{4} k_i (L_ref⁽ⁱ⁾ − L⁽ⁱ⁾) places the error's poles
//! at eq. (15)'s four and p5 = ω_c ([`crate::gains::EflGains5`]): the error's fourth-order part
//! behaves as the paper's loop would with a current that follows at the drive's own rate, so
//! the law does not ask the drive to be faster than it is. As ω_c → ∞ it tends to the
//! fourth-order law with the jounce feed-forward; without a finite ω_c it is that fourth-order law.

use crate::gains::{EflGains, EflGains5, GainError};
use crate::params::{EflParams, ModelParams};
use crate::stance_state::StanceState;
use std::f64::consts::FRAC_2_PI;
use thiserror::Error;

/// Why an EFL cannot be built from the given parameters.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum EflError {
    #[error("EFL model parameter {name} must be finite and > 0, got {value}")]
    NotPositive { name: &'static str, value: f64 },
    #[error("EFL model parameter {name} must be finite and >= 0, got {value}")]
    Negative { name: &'static str, value: f64 },
    #[error(transparent)]
    Gains(#[from] GainError),
    #[error(
        "the fifth-order EFL has no jounce feed-forward (it would need L⁽⁵⁾_ref; its error on L'''' \
         already carries L''''_ref): use the fourth order for jounce_ff"
    )]
    JounceFifthOrder,
}

/// How many derivatives of L the EFL linearises: the paper's four (the current acts at once)
/// or five (the drive's first-order current loop in the model). Its names are `4` and `5` on
/// the command line and in the config files.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum EflOrder {
    /// L to its 4th derivative (eqs. 12–15, the paper's).
    #[default]
    #[cfg_attr(feature = "clap", value(name = "4"))]
    Four,
    /// L to its 5th derivative, with the actual current as a state (docs/model.md §5).
    #[cfg_attr(feature = "clap", value(name = "5"))]
    Five,
}

impl EflOrder {
    /// 4 or 5.
    pub fn number(self) -> u8 {
        match self {
            EflOrder::Four => 4,
            EflOrder::Five => 5,
        }
    }

    /// The inverse of [`EflOrder::number`].
    pub fn from_number(n: i64) -> Option<Self> {
        match n {
            4 => Some(EflOrder::Four),
            5 => Some(EflOrder::Five),
            _ => None,
        }
    }
}

impl std::fmt::Display for EflOrder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.number())
    }
}

/// Stance state X = [La, L, La', L'] as the EFL sees it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EflState {
    pub la_m: f64,
    pub l_m: f64,
    pub dla_m_per_s: f64,
    pub dl_m_per_s: f64,
}

/// The stance solution's state is the EFL's X.
impl From<&StanceState> for EflState {
    fn from(x: &StanceState) -> Self {
        EflState {
            la_m: x.la_m,
            l_m: x.l_m,
            dla_m_per_s: x.dla_m_per_s,
            dl_m_per_s: x.dl_m_per_s,
        }
    }
}

/// L and its first three derivatives from the state, and the affine jounce L'''' = β·u + ε.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegDerivatives {
    pub l_m: f64,
    pub dl_m_per_s: f64,
    pub ddl_m_per_s2: f64,
    pub dddl_m_per_s3: f64,
    /// ∂L''''/∂u, in m/s⁴ per ampere.
    pub beta_m_per_s4_per_a: f64,
    /// L'''' at u = 0, in m/s⁴.
    pub epsilon_m_per_s4: f64,
}

impl LegDerivatives {
    /// L'''' for the current u under the smoothed model.
    pub fn jounce_m_per_s4(&self, u_a: f64) -> f64 {
        self.beta_m_per_s4_per_a * u_a + self.epsilon_m_per_s4
    }
}

/// L … L'''' with the actual current and the affine L⁽⁵⁾ = β₅·u + ε₅ of the fifth-order form.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegDerivatives5 {
    /// L … L''' and the split of L'''' (β, ε).
    pub leg: LegDerivatives,
    /// L'''' at the actual current, in m/s⁴.
    pub ddddl_m_per_s4: f64,
    /// ∂L⁽⁵⁾/∂u, in m/s⁵ per ampere.
    pub beta_m_per_s5_per_a: f64,
    /// L⁽⁵⁾ at u = 0, in m/s⁵.
    pub epsilon_m_per_s5: f64,
}

impl LegDerivatives5 {
    /// [L, L', L'', L''', L''''].
    pub fn values(&self) -> [f64; 5] {
        let d = &self.leg;
        [
            d.l_m,
            d.dl_m_per_s,
            d.ddl_m_per_s2,
            d.dddl_m_per_s3,
            self.ddddl_m_per_s4,
        ]
    }
}

/// The stance reference L_ref … L''''_ref at one instant (index i is the i-th derivative).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LegReference {
    pub derivatives: [f64; 5],
}

/// The smoothed stance model, with its constants folded once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SmoothedModel {
    p: ModelParams,
    mu_m_per_s: f64,
    beta: f64,
}

fn check_positive(name: &'static str, value: f64) -> Result<(), EflError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(EflError::NotPositive { name, value })
    }
}

fn check_non_negative(name: &'static str, value: f64) -> Result<(), EflError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(EflError::Negative { name, value })
    }
}

impl SmoothedModel {
    /// The model the EFL believes: `params` with Coulomb friction smoothed over `mu_m_per_s`.
    pub fn new(params: &ModelParams, mu_m_per_s: f64) -> Result<Self, EflError> {
        check_positive("me_kg", params.me_kg)?;
        check_positive("ms_kg", params.ms_kg)?;
        check_positive("k_n_per_m", params.k_n_per_m)?;
        check_positive("gamma_n_per_a", params.gamma_n_per_a)?;
        check_positive("mu_m_per_s", mu_m_per_s)?;
        for (name, value) in [
            ("l0_m", params.l0_m),
            ("c_m", params.c_m),
            ("b1_n_s_per_m", params.b1_n_s_per_m),
            ("f1_n", params.f1_n),
            ("b2_n_s_per_m", params.b2_n_s_per_m),
            ("f2_n", params.f2_n),
            ("g_m_per_s2", params.g_m_per_s2),
        ] {
            check_non_negative(name, value)?;
        }
        let beta = params.k_n_per_m * params.gamma_n_per_a / (params.ms_kg * params.me_kg);
        Ok(Self {
            p: *params,
            mu_m_per_s,
            beta,
        })
    }

    pub fn params(&self) -> &ModelParams {
        &self.p
    }

    /// s(v) = (2/π)·atan(v/μ), the smoothed sgn.
    pub fn smooth_sign(&self, v: f64) -> f64 {
        FRAC_2_PI * (v / self.mu_m_per_s).atan()
    }

    /// s'(v).
    fn smooth_sign_d1(&self, v: f64) -> f64 {
        let mu = self.mu_m_per_s;
        FRAC_2_PI * mu / (mu * mu + v * v)
    }

    /// s''(v).
    fn smooth_sign_d2(&self, v: f64) -> f64 {
        let mu = self.mu_m_per_s;
        let q = mu * mu + v * v;
        -FRAC_2_PI * 2.0 * mu * v / (q * q)
    }

    /// s'''(v).
    fn smooth_sign_d3(&self, v: f64) -> f64 {
        let mu = self.mu_m_per_s;
        let q = mu * mu + v * v;
        FRAC_2_PI * 2.0 * mu * (3.0 * v * v - mu * mu) / (q * q * q)
    }

    /// La'' of the smoothed model (G1) for current `u_a`.
    pub fn carriage_accel(&self, x: &EflState, u_a: f64) -> f64 {
        let p = &self.p;
        (p.k_n_per_m * (x.l_m - x.la_m - p.l0_m - p.c_m) - p.b1_n_s_per_m * x.dla_m_per_s
            + p.gamma_n_per_a * u_a
            - p.f1_n * self.smooth_sign(x.dla_m_per_s))
            / p.me_kg
    }

    /// L'' of the smoothed model (G̃2).
    pub fn leg_accel(&self, x: &EflState) -> f64 {
        let p = &self.p;
        (p.k_n_per_m * (x.la_m - x.l_m + p.l0_m + p.c_m)
            - p.b2_n_s_per_m * x.dl_m_per_s
            - p.ms_kg * p.g_m_per_s2
            - p.f2_n * self.smooth_sign(x.dl_m_per_s))
            / p.ms_kg
    }

    /// dX/dt of the smoothed model, ordered like X = [La, L, La', L'].
    pub fn state_derivative(&self, x: &EflState, u_a: f64) -> EflState {
        EflState {
            la_m: x.dla_m_per_s,
            l_m: x.dl_m_per_s,
            dla_m_per_s: self.carriage_accel(x, u_a),
            dl_m_per_s: self.leg_accel(x),
        }
    }

    /// L, L', L'', L''' and the split L'''' = β·u + ε at state `x`.
    pub fn derivatives(&self, x: &EflState) -> LegDerivatives {
        let p = &self.p;
        let v = x.dl_m_per_s;
        let g2 = self.leg_accel(x);
        let damping = p.b2_n_s_per_m + p.f2_n * self.smooth_sign_d1(v);
        let jerk = (p.k_n_per_m * (x.dla_m_per_s - v) - damping * g2) / p.ms_kg;
        let g1_free = self.carriage_accel(x, 0.0);
        let epsilon = (p.k_n_per_m * (g1_free - g2)
            - p.f2_n * self.smooth_sign_d2(v) * g2 * g2
            - damping * jerk)
            / p.ms_kg;
        LegDerivatives {
            l_m: x.l_m,
            dl_m_per_s: v,
            ddl_m_per_s2: g2,
            dddl_m_per_s3: jerk,
            beta_m_per_s4_per_a: self.beta,
            epsilon_m_per_s4: epsilon,
        }
    }
}

impl SmoothedModel {
    /// The fifth-order form at state `x` with the actuator's current `i_a` and a current loop of
    /// bandwidth `omega_c_rad_per_s` (finite): L … L'''' and L⁽⁵⁾ = β₅·u + ε₅ (module docs).
    pub fn derivatives_with_current(
        &self,
        x: &EflState,
        i_a: f64,
        omega_c_rad_per_s: f64,
    ) -> LegDerivatives5 {
        let p = &self.p;
        let (k, w) = (p.k_n_per_m, omega_c_rad_per_s);
        let leg = self.derivatives(x);
        let (v, g2, jerk) = (x.dl_m_per_s, leg.ddl_m_per_s2, leg.dddl_m_per_s3);
        let jounce = leg.jounce_m_per_s4(i_a);
        let g1 = self.carriage_accel(x, i_a);
        let carriage_damping = p.b1_n_s_per_m + p.f1_n * self.smooth_sign_d1(x.dla_m_per_s);
        // G1' with u = 0: the current decays at the loop's rate.
        let dg1_free =
            (k * (v - x.dla_m_per_s) - carriage_damping * g1 - p.gamma_n_per_a * w * i_a) / p.me_kg;
        let leg_damping = p.b2_n_s_per_m + p.f2_n * self.smooth_sign_d1(v);
        let epsilon5 = (k * (dg1_free - jerk)
            - p.f2_n * self.smooth_sign_d3(v) * g2 * g2 * g2
            - 3.0 * p.f2_n * self.smooth_sign_d2(v) * g2 * jerk
            - leg_damping * jounce)
            / p.ms_kg;
        LegDerivatives5 {
            leg,
            ddddl_m_per_s4: jounce,
            beta_m_per_s5_per_a: self.beta * w,
            epsilon_m_per_s5: epsilon5,
        }
    }
}

/// The fifth-order law's constants: the drive's bandwidth and the gains with p5 = ω_c.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fifth {
    pub omega_c_rad_per_s: f64,
    pub gains: EflGains5,
}

/// The EFL law (13)–(14): u = (v − ε)/β with v from the gains of (15); or, with a current loop
/// and [`EflOrder::Five`], the fifth-order law (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Efl {
    model: SmoothedModel,
    gains: EflGains,
    jounce_ff: bool,
    /// The fifth-order law, when it is selected and the current loop's bandwidth is finite.
    fifth: Option<Fifth>,
}

impl Efl {
    /// `jounce_ff` adds L''''_ref to v, which the paper's (14) leaves out: with it the error
    /// dynamics are exactly the chosen fourth-order polynomial, without it the reference's own
    /// jounce acts as a disturbance.
    pub fn new(believed: &ModelParams, efl: &EflParams, jounce_ff: bool) -> Result<Self, EflError> {
        Ok(Self {
            model: SmoothedModel::new(believed, efl.mu_m_per_s)?,
            gains: EflGains::from_poles(efl)?,
            jounce_ff,
            fifth: None,
        })
    }

    /// The same EFL of order `order` for a drive current loop of bandwidth `omega_c_rad_per_s`
    /// (> 0). [`EflOrder::Five`] with an infinite bandwidth is the fourth-order law: without a
    /// loop the command is the current and enters L'''' (module docs).
    pub fn with_order(
        self,
        efl: &EflParams,
        order: EflOrder,
        omega_c_rad_per_s: f64,
    ) -> Result<Self, EflError> {
        if !crate::current_loop::is_bandwidth(omega_c_rad_per_s) {
            return Err(EflError::NotPositive {
                name: "omega_c_rad_per_s",
                value: omega_c_rad_per_s,
            });
        }
        let fifth = match order {
            EflOrder::Five if omega_c_rad_per_s.is_finite() => {
                if self.jounce_ff {
                    return Err(EflError::JounceFifthOrder);
                }
                Some(Fifth {
                    omega_c_rad_per_s,
                    gains: EflGains5::from_poles(efl, omega_c_rad_per_s)?,
                })
            }
            EflOrder::Four | EflOrder::Five => None,
        };
        Ok(Self { fifth, ..self })
    }

    /// The fifth-order law's constants, if it is the one in use.
    pub fn fifth(&self) -> Option<&Fifth> {
        self.fifth.as_ref()
    }

    /// L … L'''' and the split of L⁽⁵⁾ with the actual current `i_a`, if the fifth-order law is
    /// in use.
    pub fn derivatives5(&self, x: &EflState, i_a: f64) -> Option<LegDerivatives5> {
        self.fifth.map(|f| {
            self.model
                .derivatives_with_current(x, i_a, f.omega_c_rad_per_s)
        })
    }

    /// Σ k_i·(L_ref⁽ⁱ⁾ − L⁽ⁱ⁾), i = 0…4, of the fifth-order law (0 without it).
    pub fn feedback5(&self, d: &LegDerivatives5, r: &LegReference) -> f64 {
        let Some(f) = &self.fifth else { return 0.0 };
        let l = d.values();
        (0..5)
            .map(|i| f.gains.k[i] * (r.derivatives[i] - l[i]))
            .sum()
    }

    /// The EFL's command with the actuator's current `i_a`: the fifth-order law when it is in
    /// use and `i_a` is finite, else the fourth-order [`Efl::command`]. Not saturated.
    pub fn command_with_current(&self, x: &EflState, i_a: f64, r: &LegReference) -> f64 {
        match self.derivatives5(x, i_a).filter(|_| i_a.is_finite()) {
            Some(d) => (self.feedback5(&d, r) - d.epsilon_m_per_s5) / d.beta_m_per_s5_per_a,
            None => self.command(x, r),
        }
    }

    pub fn model(&self) -> &SmoothedModel {
        &self.model
    }

    /// The same law (gains, smoothing, jounce option) on other believed parameters: what an
    /// identified model changes.
    pub fn with_params(&self, believed: &ModelParams) -> Result<Self, EflError> {
        Ok(Self {
            model: SmoothedModel::new(believed, self.model.mu_m_per_s)?,
            ..*self
        })
    }

    pub fn gains(&self) -> &EflGains {
        &self.gains
    }

    pub fn jounce_ff(&self) -> bool {
        self.jounce_ff
    }

    /// The pure feedback part of v: Σ K_i·(L_ref^(i) − L^(i)), i = 0…3.
    pub fn feedback(&self, d: &LegDerivatives, r: &LegReference) -> f64 {
        let g = &self.gains;
        let e = &r.derivatives;
        g.kp * (e[0] - d.l_m)
            + g.kd * (e[1] - d.dl_m_per_s)
            + g.kdd * (e[2] - d.ddl_m_per_s2)
            + g.kddd * (e[3] - d.dddl_m_per_s3)
    }

    /// v of (14), plus L''''_ref when the jounce feed-forward is on.
    pub fn virtual_input(&self, d: &LegDerivatives, r: &LegReference) -> f64 {
        let ff = if self.jounce_ff {
            r.derivatives[4]
        } else {
            0.0
        };
        ff + self.feedback(d, r)
    }

    /// u_EFL of (13), not saturated.
    pub fn command(&self, x: &EflState, r: &LegReference) -> f64 {
        let d = self.model.derivatives(x);
        (self.virtual_input(&d, r) - d.epsilon_m_per_s4) / d.beta_m_per_s4_per_a
    }
}
