//! The 2D controller of Section V: in flight the leg-angle law (eq. 17, PFL) and zero current; in
//! stance the 1D FF+EFL of `crate::controller` on the leg (L, La), the leg angle passive.
//!
//! *Naive* plans the 1D stance to h_des as in 1D (the paper's Fig. 13); *corrected* plans it to
//! the target raised by the energy offset Ẽ_θ of eqs. (18)–(21) (Fig. 14). Nothing else differs.

use super::correction::corrected_target_m;
use super::dynamics::{FlightState, StanceState2d};
use super::leg_angle::LegAngleLaw;
use super::params::{FlightGains, PlanarParams};
use crate::controller::{Controller, ControllerError, ControllerKind, CurrentCommand};
use crate::ff::FfPlan;
use crate::params::{CurrentLimits, EflParams};
use crate::stance::StanceState;

/// Whether the FF target carries the energy offset of eq. (21).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EnergyTarget {
    /// The 1D target h_des (Fig. 13).
    Naive,
    /// h_des raised by −Ẽ_θ/(m_s g) (eqs. 18–21, Fig. 14).
    Corrected,
}

impl EnergyTarget {
    pub fn name(self) -> &'static str {
        match self {
            EnergyTarget::Naive => "naive",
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

    /// The apex the 1D planner aims at for a stance that began in state `td`.
    pub fn planned_target_m(&self, td: &StanceState2d, ground_m: f64, h_des_m: f64) -> f64 {
        match self.target {
            EnergyTarget::Naive => h_des_m,
            EnergyTarget::Corrected => corrected_target_m(
                &self.believed,
                h_des_m,
                ground_m,
                td.theta_rad,
                td.dtheta_rad_per_s,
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
        let planned_target_m = self.planned_target_m(td, ground_m, h_des_m);
        let plan = self
            .stance
            .on_touchdown(&leg_state(td), ground_m, planned_target_m)?;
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
            .command(&plan.plan, t_since_plan_s, &leg_state(x));
        (c, 0.0)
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
