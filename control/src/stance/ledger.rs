//! The energy ledger of a solved stance, integrated in closed form over its pieces (the
//! definitions are [`crate::energy`]'s). It lives here, not in `energy`, because it reads the
//! pieces' private signals: `energy` then needs only the state types of `crate::stance_state`.

use super::StanceSolution;
use super::signal::{NB, Signal};
use crate::energy::{EnergyLedger, kinetic, spring};
use crate::stance_state::{CarriageMode, LegMode};

/// The ledger of `sol` from touchdown to `t_s` (already clamped to the stance).
pub(crate) fn ledger_until(sol: &StanceSolution, t_s: f64) -> EnergyLedger {
    let p = sol.params_ref();
    let td = sol.touchdown();
    let end = sol.state_at(t_s);
    let mut e = EnergyLedger {
        kinetic_td_j: kinetic(p, &td),
        potential_td_j: p.ms_kg * p.g_m_per_s2 * td.l_m,
        spring_td_j: spring(p, &td),
        kinetic_j: kinetic(p, &end),
        potential_j: p.ms_kg * p.g_m_per_s2 * end.l_m,
        spring_j: spring(p, &end),
        actuator_work_j: p.gamma_n_per_a * sol.current_a() * (end.la_m - td.la_m),
        ..EnergyLedger::default()
    };
    for piece in sol.pieces() {
        if piece.t_start_s > t_s {
            break;
        }
        e.loss_stop_impact_j += piece.impact_loss_j();
        let tau = t_s.min(piece.t_end_s) - piece.t_start_s;
        let b = &piece.basis;
        let (dla, dl) = (b.derivative(&piece.la), b.derivative(&piece.l));
        let s0 = piece.state_at(piece.t_start_s);
        let s1 = piece.state_at(piece.t_start_s + tau);
        let carriage_dir = match piece.mode.carriage {
            CarriageMode::SlidingPositive => 1.0,
            CarriageMode::SlidingNegative => -1.0,
            _ => 0.0,
        };
        let leg_dir = match piece.mode.leg {
            LegMode::Extending => 1.0,
            LegMode::Compressing => -1.0,
            LegMode::Stuck => 0.0,
        };
        e.loss_b1_j += p.b1_n_s_per_m * b.integral_of_product(&dla, &dla, tau);
        e.loss_b2_j += p.b2_n_s_per_m * b.integral_of_product(&dl, &dl, tau);
        // Within a piece the velocity keeps its sign, so ∫|v| is the signed displacement.
        e.loss_f1_j += p.f1_n * carriage_dir * (s1.la_m - s0.la_m);
        e.loss_f2_j += p.f2_n * leg_dir * (s1.l_m - s0.l_m);
        e.carriage_on_leg_work_j += p.k_n_per_m * b.integral_of_product(&piece.la, &dl, tau);
        // The current's part beyond u: γ∫(i − u)·dLa, i − u = lag·e^{μτ} over the piece.
        if piece.current_lag_a != 0.0 {
            let mut lag = Signal::default();
            lag.0[NB - 1] = piece.current_lag_a;
            e.actuator_work_j += p.gamma_n_per_a * b.integral_of_product(&lag, &dla, tau);
        }
    }
    e.aed_j = e.carriage_on_leg_work_j - e.loss_b2_j - e.loss_f2_j;
    e
}
