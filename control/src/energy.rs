//! Energy bookkeeping of a stance: the ledger, the AED of eqs. (7)–(8) and the E_delta of eq. (11).
//!
//! Everything is computed from the closed form of the stance pieces, integrals in closed form
//! (products of exponentials integrate exactly), not as differences of energies, so that the closure
//! `E(touchdown) + actuator work − losses − E(end) = 0` is a real check of the solution (that
//! integration over the pieces is `stance::ledger`, which reads their closed forms).
//!
//! Definitions (state x = [La, L, dLa, dL]):
//! * kinetic `½·ms·dL² + ½·me·dLa²`, potential `ms·g·L`, spring `½·k·(c + La + L0 − L)²`;
//! * losses `∫b1·dLa²`, `∫b2·dL²`, `f1·∫|dLa|`, `f2·∫|dL|` and the stop impacts `Σ ½·me·dLa²`;
//! * actuator work `γ·u·(La(end) − La(touchdown))` (u is constant over a stance).
//!
//! The AED (eq. 8, read with consistent signs) is the energy the leg subsystem gains beyond its
//! conservative spring–gravity part: `AED = ∫k·La·dL dt − ∫b2·dL² dt − f2·∫|dL| dt`, because
//! `ms·L''·dL = [k(L0 + c − L) − ms·g]·dL + k·La·dL − b2·dL² − f2·|dL|`. Hence
//! `Δ(½ms·dL²) + Δ(½k(L0 + c − L)²) + ms·g·ΔL = AED`, and over a whole stance (L = L0 at both ends)
//! `½·ms·dL_lo² = E_td + AED` with `E_td = ½·ms·dL_td²` of eq. (9). That is the `E_delta(u)` of the FF
//! cost (11): the FF picks u so that `E_td + E_delta(u)` is the lift-off energy that reaches the desired
//! apex, `½·ms·v_lo²` with `v_lo = sqrt(2g(h_des − ground − L0)) / (1 − ρ)` (see [`required_e_delta_j`]).

use crate::params::ModelParams;
use crate::stance_state::StanceState;

/// The energy ledger of a stance from touchdown to some time t. All values in joules.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EnergyLedger {
    /// `½·ms·dL² + ½·me·dLa²` at touchdown.
    pub kinetic_td_j: f64,
    /// `ms·g·L` at touchdown.
    pub potential_td_j: f64,
    /// `½·k·(c + La + L0 − L)²` at touchdown.
    pub spring_td_j: f64,
    /// Kinetic energy at t.
    pub kinetic_j: f64,
    /// Potential energy at t.
    pub potential_j: f64,
    /// Spring energy at t.
    pub spring_j: f64,
    /// `∫ b1·dLa² dt`.
    pub loss_b1_j: f64,
    /// `∫ b2·dL² dt`.
    pub loss_b2_j: f64,
    /// `f1·∫ |dLa| dt`.
    pub loss_f1_j: f64,
    /// `f2·∫ |dL| dt`.
    pub loss_f2_j: f64,
    /// `Σ ½·me·dLa²` of the inelastic stop impacts.
    pub loss_stop_impact_j: f64,
    /// `γ·u·(La(t) − La(0))`.
    pub actuator_work_j: f64,
    /// `∫ k·La·dL dt`: the work the carriage does on the leg through the spring.
    pub carriage_on_leg_work_j: f64,
    /// The AED: `carriage_on_leg_work − loss_b2 − loss_f2` (see the module docs).
    pub aed_j: f64,
}

impl EnergyLedger {
    /// Kinetic + potential + spring at touchdown.
    pub fn mechanical_td_j(&self) -> f64 {
        self.kinetic_td_j + self.potential_td_j + self.spring_td_j
    }

    /// Kinetic + potential + spring at t.
    pub fn mechanical_j(&self) -> f64 {
        self.kinetic_j + self.potential_j + self.spring_j
    }

    /// All dissipated energy.
    pub fn losses_j(&self) -> f64 {
        self.loss_b1_j + self.loss_b2_j + self.loss_f1_j + self.loss_f2_j + self.loss_stop_impact_j
    }

    /// `E(touchdown) + actuator work − losses − E(t)`: zero up to rounding for an exact solution.
    pub fn closure_error_j(&self) -> f64 {
        self.mechanical_td_j() + self.actuator_work_j - self.losses_j() - self.mechanical_j()
    }

    /// The `E_delta(u)` of eq. (11): the AED. Over a whole stance `E_td + E_delta = ½·ms·dL_lo²`.
    pub fn e_delta_j(&self) -> f64 {
        self.aed_j
    }
}

/// `E_td = ½·ms·dL²` of eq. (9) for a touchdown state.
pub fn touchdown_energy_j(p: &ModelParams, touchdown: &StanceState) -> f64 {
    0.5 * p.ms_kg * touchdown.dl_m_per_s * touchdown.dl_m_per_s
}

/// The `E_delta` a stance must produce so that the next apex is `apex_des_m` above a ground at
/// `ground_m` (exact counterpart of the bracket in eq. (11), with the lift-off loss ρ of docs/hopper-model.md §2.7):
/// `½·ms·v_lo² − E_td` with `v_lo = sqrt(2g·(apex_des − ground − L0)) / (1 − ρ)`. A target below
/// `ground + L0` is treated as `ground + L0` (zero lift-off velocity).
pub fn required_e_delta_j(p: &ModelParams, e_td_j: f64, apex_des_m: f64, ground_m: f64) -> f64 {
    let clearance = (apex_des_m - ground_m - p.l0_m).max(0.0);
    let v_lo = (2.0 * p.g_m_per_s2 * clearance).sqrt() / (1.0 - p.rho());
    0.5 * p.ms_kg * v_lo * v_lo - e_td_j
}

pub(crate) fn kinetic(p: &ModelParams, x: &StanceState) -> f64 {
    0.5 * p.ms_kg * x.dl_m_per_s * x.dl_m_per_s + 0.5 * p.me_kg * x.dla_m_per_s * x.dla_m_per_s
}

pub(crate) fn spring(p: &ModelParams, x: &StanceState) -> f64 {
    let d = p.c_m + x.la_m + p.l0_m - x.l_m;
    0.5 * p.k_n_per_m * d * d
}
