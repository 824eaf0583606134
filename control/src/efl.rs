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

use crate::gains::{EflGains, GainError};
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

/// The EFL law (13)–(14): u = (v − ε)/β with v from the gains of (15).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Efl {
    model: SmoothedModel,
    gains: EflGains,
    jounce_ff: bool,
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
        })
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
