//! The 2D controller of Section V: in flight the leg-angle law (eq. 17, PFL) and zero current; in
//! stance the 1D FF+EFL of `crate::controller` on the leg (L, La), the leg angle passive.
//!
//! *Naive* plans the 1D stance to h_des as in 1D (the paper's Fig. 13); *corrected* plans it to
//! the target raised by the energy offset Ẽ_θ of eqs. (18)–(21) (Fig. 14). Nothing else differs.

use super::correction::{Aim, corrected_target_m, predicted_apex_m};
use super::dynamics::{FlightState, StanceState2d};
use super::leg_angle::LegAngleLaw;
use super::params::{FlightGains, PlanarParams};
use crate::HopperConfig;
use crate::controller::{
    Controller, ControllerError, ControllerKind, CurrentCommand, believed_limits,
};
use crate::ff::FfPlan;
use crate::params::{CurrentLimits, EflParams};
use crate::stance::StanceState;

/// Whether the FF target carries the energy offset of eq. (21).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EnergyTarget {
    /// The 1D target h_des (Fig. 13).
    Naive,
    /// h_des raised by −Ẽ_θ/(m_s g), Ẽ_θ from the paper's estimates (19)–(20) (eq. 21).
    Paper,
    /// Eq. (21) with E_θ evaluated on the plan: the take-off angle and rate predicted along the
    /// planned leg trajectory, the 2D lift-off map, the target refined until the predicted 2D
    /// apex is h_des (Fig. 14; docs/model-2d.md §7).
    Corrected,
}

/// The planar controller hopperd, the planner and replay run for a model with planar parts (None
/// for the 1D robot): the corrected FF+EFL in stance and the flight leg-angle law, on the believed
/// planar model, within `limits` narrowed to the model's (as [`crate::controller::controller_for`]).
pub fn planar_controller_for(
    model: &HopperConfig,
    limits: CurrentLimits,
) -> Result<Option<PlanarController>, ControllerError> {
    let (Some(parts), Some(params)) = (model.planar, model.planar_params()) else {
        return Ok(None);
    };
    let limits = believed_limits(model, limits);
    let pc = PlanarController::new(
        &params,
        limits,
        &model.efl,
        parts.flight,
        EnergyTarget::Corrected,
    )?;
    Ok(Some(pc))
}

/// Refinements of the corrected target (each one FF plan); the 2nd changes it by < 1e-5 m.
pub const CORRECTION_ITERATIONS: usize = 3;

impl EnergyTarget {
    pub fn name(self) -> &'static str {
        match self {
            EnergyTarget::Naive => "naive",
            EnergyTarget::Paper => "paper",
            EnergyTarget::Corrected => "corrected",
        }
    }
}

/// The stance plan and the apex it was made for.
#[derive(Debug, Clone)]
pub struct PlanarPlan {
    pub plan: FfPlan,
    /// The apex the 1D planner aimed at (h_des, or the corrected target).
    pub planned_target_m: f64,
}

/// FF+EFL in stance, the leg-angle law in flight.
#[derive(Debug, Clone)]
pub struct PlanarController {
    stance: Controller,
    leg: LegAngleLaw,
    believed: PlanarParams,
    target: EnergyTarget,
}

impl PlanarController {
    pub fn new(
        believed: &PlanarParams,
        limits: CurrentLimits,
        efl: &EflParams,
        flight: FlightGains,
        target: EnergyTarget,
    ) -> Result<Self, ControllerError> {
        Ok(PlanarController {
            stance: Controller::new(ControllerKind::FfEfl, &believed.model, limits, efl, false)?,
            leg: LegAngleLaw::new(believed, flight),
            believed: *believed,
            target,
        })
    }

    pub fn target(&self) -> EnergyTarget {
        self.target
    }

    pub fn leg_law(&self) -> &LegAngleLaw {
        &self.leg
    }

    pub fn stance_controller(&self) -> &Controller {
        &self.stance
    }

    /// The apex the 1D planner aims at first, for a stance that began in state `td`.
    pub fn planned_target_m(&self, td: &StanceState2d, ground_m: f64, h_des_m: f64) -> f64 {
        match self.target {
            EnergyTarget::Naive => h_des_m,
            EnergyTarget::Paper | EnergyTarget::Corrected => corrected_target_m(
                &self.believed,
                &Aim {
                    h_des_m,
                    ground_m,
                    theta_td_rad: td.theta_rad,
                    dtheta_td_rad_per_s: td.dtheta_rad_per_s,
                },
            ),
        }
    }

    /// The plan for the stance that has just begun (measured state `td`, ground under the foot).
    pub fn on_touchdown(
        &self,
        td: &StanceState2d,
        ground_m: f64,
        h_des_m: f64,
    ) -> Result<PlanarPlan, ControllerError> {
        let mut planned_target_m = self.planned_target_m(td, ground_m, h_des_m);
        let x = leg_state(td);
        let mut plan = self.stance.on_touchdown(&x, ground_m, planned_target_m)?;
        if self.target == EnergyTarget::Corrected {
            for _ in 0..CORRECTION_ITERATIONS {
                let apex = predicted_apex_m(&self.believed, plan.solution(), td, ground_m);
                planned_target_m += h_des_m - apex;
                plan = self.stance.on_touchdown(&x, ground_m, planned_target_m)?;
            }
        }
        Ok(PlanarPlan {
            plan,
            planned_target_m,
        })
    }

    /// The stance command: FF+EFL on the leg; the hip torque is 0 (passive leg angle).
    pub fn stance_command(
        &self,
        plan: &PlanarPlan,
        t_since_plan_s: f64,
        x: &StanceState2d,
    ) -> (CurrentCommand, f64) {
        let c = self
            .stance
            .command(&plan.plan, t_since_plan_s, &self.leg_state_seen(x));
        (c, 0.0)
    }

    /// The 1D state the stance law is given: the carriage shifted by m_s·a_θ/k, where
    /// a_θ = L θ̇² + g (1 − cos θ) is the radial acceleration the inclined, turning leg adds to
    /// the 1D leg equation (docs/model-2d.md §6). The 1D model then computes the true L̈ from it,
    /// and the EFL's feedback on L̈ and L⃛ acts on the real leg acceleration instead of lagging
    /// behind an unmodelled one.
    pub fn leg_state_seen(&self, x: &StanceState2d) -> StanceState {
        if self.target != EnergyTarget::Corrected {
            return leg_state(x);
        }
        let m = &self.believed.model;
        let a = x.l_m * x.dtheta_rad_per_s * x.dtheta_rad_per_s
            + m.g_m_per_s2 * (1.0 - x.theta_rad.cos());
        // ȧ_θ, with θ̈ of the passive stance: the shift's rate goes into L̇a so that L⃛ is right too.
        let w = x.dtheta_rad_per_s;
        let ddtheta = super::dynamics::stance_theta_accel(&self.believed, x, 0.0);
        let da =
            x.dl_m_per_s * w * w + 2.0 * x.l_m * w * ddtheta + m.g_m_per_s2 * x.theta_rad.sin() * w;
        let mut s = leg_state(x);
        s.la_m += m.ms_kg * a / m.k_n_per_m;
        s.dla_m_per_s += m.ms_kg * da / m.k_n_per_m;
        s
    }

    /// The flight command: zero current, the leg-angle torque.
    pub fn flight_command(&self, f: &FlightState) -> (CurrentCommand, f64) {
        let tau = self
            .leg
            .torque_n_m(f.theta_rad, f.dtheta_rad_per_s, f.dx_m_per_s);
        (self.stance.flight_command(), tau)
    }
}

/// The 1D stance state [La, L, L̇a, L̇] of a 2D stance state: what the 1D FF+EFL controls.
pub fn leg_state(x: &StanceState2d) -> StanceState {
    StanceState {
        la_m: x.la_m,
        l_m: x.l_m,
        dla_m_per_s: x.dla_m_per_s,
        dl_m_per_s: x.dl_m_per_s,
    }
}
