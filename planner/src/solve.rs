//! The plan of one stance: the FF solve (control::controller::Controller::on_touchdown, the same
//! call the in-process closed loop makes) from the touchdown state sample, written as the table
//! hopper/plan carries (control::plan_table::fill_plan).
//!
//! The planar robot (a planar model config): `PlanarController::on_touchdown` from the touchdown
//! sample's 2D state (θ, θ̇ too), which plans the 1D stance to the corrected target (eqs. 18–21,
//! `hopper study 2d --corrected`); the plan's `h_des_m` is the stance's desired apex, not that
//! target, so the hop records compare the achieved apex with what was asked.

use crate::config::PlannerConfig;
use control::controller::Controller;
use control::controller::ControllerError;
use control::controller::controller_with_loop_for;
use control::ff::FfPlan;
use control::plan_table::{StanceTooLong, fill_plan};
use control::planar::StanceState2d;
use control::planar::controller::PlanarController;
use control::planar::controller::planar_controller_for;
use control::stance::StanceState;
use ipc_types::{PayloadError, Phase, Plan, PlanValidity, StateSample};

/// Why a stance could not be planned (the planner then publishes an `Invalid` plan, so that
/// hopperd falls back at once instead of at its deadline).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    #[error("stance {stance_id}: the sample of cycle {cycle} is not in stance")]
    NotStance { stance_id: u64, cycle: u64 },
    #[error("stance {stance_id}: apex target {apex_m} m is not above ground + L0 = {floor_m} m")]
    TargetTooLow {
        stance_id: u64,
        apex_m: f64,
        floor_m: f64,
    },
    #[error("stance {stance_id}: {source}")]
    Solve {
        stance_id: u64,
        source: control::controller::ControllerError,
    },
    #[error("stance {stance_id}: {source}")]
    TooLong {
        stance_id: u64,
        source: StanceTooLong,
    },
    #[error("stance {stance_id}: the plan made is not valid: {source}")]
    Unusable {
        stance_id: u64,
        source: PayloadError,
    },
}

/// Plans stances on the believed model.
pub struct StancePlanner {
    controller: Controller,
    /// The planar robot's controller (plans with the corrected target).
    planar: Option<PlanarController>,
    period_s: f64,
    l0_m: f64,
}

impl StancePlanner {
    /// The controller is built as hopperd builds its own, so the plan's u_FF lies within the
    /// limits hopperd checks it against. Only its FF planner is used (hopperd applies its law).
    pub fn new(cfg: &PlannerConfig) -> Result<Self, ControllerError> {
        let controller = controller_with_loop_for(
            cfg.daemon.controller.kind,
            &cfg.model,
            cfg.daemon.current_limits(),
            &cfg.daemon.current_loop(),
        )?;
        let planar = planar_controller_for(&cfg.model, cfg.daemon.current_limits())?;
        Ok(Self {
            controller,
            planar,
            period_s: cfg.period_s,
            l0_m: cfg.model.model.l0_m,
        })
    }

    /// The current range the plans keep to.
    pub fn limits(&self) -> control::CurrentLimits {
        self.controller.limits()
    }

    /// The parameters the plans are solved with (and carry).
    pub fn believed(&self) -> &control::ModelParams {
        self.controller.planner().params()
    }

    /// The same planner solving on `believed` (the online estimate): the 1D controller is
    /// rebuilt on it; the planar one, which is never identified, is kept.
    pub fn with_params(&self, believed: &control::ModelParams) -> Result<Self, ControllerError> {
        if believed == self.believed() {
            return Ok(Self {
                controller: self.controller.clone(),
                planar: self.planar.clone(),
                ..*self
            });
        }
        Ok(Self {
            controller: self.controller.with_params(believed)?,
            planar: self.planar.clone(),
            ..*self
        })
    }

    /// The ground under the foot at touchdown: the hip height less the leg's vertical extent
    /// L·cos θ (θ = 0 on the 1D robot: y − L exactly).
    pub fn ground_m(td: &StateSample) -> f64 {
        td.y_m - td.l_m * td.theta_rad.cos()
    }

    /// Plans the stance that `td` (its touchdown sample) begins towards `td.apex_target_m` and
    /// writes the plan into `out`. On an error `out` holds an `Invalid` plan for that stance.
    pub fn plan(&self, td: &StateSample, out: &mut Plan) -> Result<PlanValidity, PlanError> {
        self.plan_on(td, Self::ground_m(td), td.apex_target_m, out)
    }

    /// [`StancePlanner::plan`] on the ground `ground_m` (world frame) instead of the one `td`
    /// reads (hopper-planner raises it by the learned foot sink: crate::footing), its FF aimed
    /// at `aim_m` (hopper-planner's apex trim: crate::trim) while the plan's `h_des_m` stays
    /// the sample's target.
    pub fn plan_on(
        &self,
        td: &StateSample,
        ground_m: f64,
        aim_m: f64,
        out: &mut Plan,
    ) -> Result<PlanValidity, PlanError> {
        let r = self.try_plan(td, ground_m, aim_m, out);
        if r.is_err() {
            *out = invalid_plan(td.stance_id);
            out.from_cycle = td.cycle;
        }
        r
    }

    fn try_plan(
        &self,
        td: &StateSample,
        ground_m: f64,
        aim_m: f64,
        out: &mut Plan,
    ) -> Result<PlanValidity, PlanError> {
        let stance_id = td.stance_id;
        if td.phase != Phase::Stance.code() {
            return Err(PlanError::NotStance {
                stance_id,
                cycle: td.cycle,
            });
        }
        let floor_m = ground_m + self.l0_m;
        // NaN targets fail this too.
        if aim_m.is_nan() || aim_m <= floor_m {
            return Err(PlanError::TargetTooLow {
                stance_id,
                apex_m: aim_m,
                floor_m,
            });
        }
        let ff = self
            .solve(td, ground_m, aim_m)
            .map_err(|source| PlanError::Solve { stance_id, source })?;
        fill_plan(&ff, self.believed(), stance_id, self.period_s, out)
            .map_err(|source| PlanError::TooLong { stance_id, source })?;
        out.from_cycle = td.cycle;
        // The planar plan aimed the 1D stance at the corrected target, the trim aims it off the
        // target; the stance's own target is the desired apex (the hop's metric is against it).
        out.h_des_m = td.apex_target_m;
        out.validate()
            .map_err(|source| PlanError::Unusable { stance_id, source })
    }
}

impl StancePlanner {
    /// The FF plan of the stance: the 1D solve, or the planar controller's corrected one.
    fn solve(
        &self,
        td: &StateSample,
        ground_m: f64,
        aim_m: f64,
    ) -> Result<FfPlan, control::controller::ControllerError> {
        let Some(planar) = &self.planar else {
            let x = StanceState::from(td);
            return self.controller.on_touchdown(&x, ground_m, aim_m);
        };
        let x = StanceState2d::from(td);
        Ok(planar.on_touchdown(&x, ground_m, aim_m)?.plan)
    }
}

/// The plan that says "no plan for this stance": hopperd falls back for it.
pub fn invalid_plan(stance_id: u64) -> Plan {
    Plan {
        stance_id,
        validity: PlanValidity::Invalid.code(),
        ..Plan::zeroed()
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use control::HopperConfig;
    use control::stance::StanceModel;

    fn planner() -> StancePlanner {
        StancePlanner::new(&PlannerConfig::load(None).unwrap()).unwrap()
    }

    /// The touchdown sample after falling from `apex_m` onto ground `ground_m`.
    fn touchdown(apex_m: f64, ground_m: f64, target_m: f64) -> StateSample {
        let m = HopperConfig::HOPPER_C.model;
        StateSample {
            cycle: 500,
            phase: Phase::Stance.code(),
            stance_id: 3,
            la_m: 0.0,
            l_m: m.l0_m,
            y_m: ground_m + m.l0_m,
            dl_m_per_s: -(2.0 * m.g_m_per_s2 * (apex_m - ground_m - m.l0_m)).sqrt(),
            dy_m_per_s: -(2.0 * m.g_m_per_s2 * (apex_m - ground_m - m.l0_m)).sqrt(),
            apex_target_m: target_m,
            ..StateSample::zeroed()
        }
    }

    #[test]
    fn a_reachable_target_is_planned_for_its_stance_and_the_model_reaches_it() {
        let p = planner();
        let mut out = Box::new(Plan::zeroed());
        let td = touchdown(0.634, 0.004, 0.674);
        assert_eq!(p.plan(&td, &mut out), Ok(PlanValidity::Reached));
        assert_eq!(out.stance_id, 3);
        assert_eq!(out.h_des_m, 0.674);
        assert!((out.ground_m - 0.004).abs() < 1e-12);
        assert!(
            (out.predicted_apex_m - 0.674).abs() < 1e-5,
            "{}",
            out.predicted_apex_m
        );
        // Independent check: the stance model at the plan's current from the same state, with
        // the drive's current loop the planner believes (hopperd.toml's), from its touchdown
        // current.
        let ff = p.controller.planner();
        let model =
            StanceModel::with_current_loop(&HopperConfig::HOPPER_C.model, ff.omega_c_rad_per_s())
                .unwrap();
        let x = StanceState {
            la_m: td.la_m,
            l_m: td.l_m,
            dla_m_per_s: 0.0,
            dl_m_per_s: td.dl_m_per_s,
        };
        let apex = model
            .solve_from_current(&x, ff.touchdown_current_a(), out.u_ff_a)
            .unwrap()
            .next_apex_m(0.004);
        assert!((apex - 0.674).abs() < 1e-5, "{apex}");
        assert_eq!(out.dt_s, 0.001);
        assert!((out.samples[0].l_m - td.l_m).abs() < 1e-12);
    }

    #[test]
    fn unreachable_targets_give_the_nearest_plan_with_its_code() {
        let p = planner();
        let mut out = Box::new(Plan::zeroed());
        let high = p.plan(&touchdown(0.60, 0.0, 1.5), &mut out);
        assert_eq!(high, Ok(PlanValidity::TooHigh));
        assert!(out.predicted_apex_m < 1.0, "{}", out.predicted_apex_m);
        let l = p.controller.limits();
        assert!((l.u_min_a..=l.u_max_a).contains(&out.u_ff_a));
        let low = p.plan(&touchdown(0.78, 0.0, 0.545), &mut out);
        assert_eq!(low, Ok(PlanValidity::TooLow));
        assert!(out.predicted_apex_m > 0.545, "{}", out.predicted_apex_m);
        assert!((l.u_min_a..=l.u_max_a).contains(&out.u_ff_a));
    }

    #[test]
    fn bad_samples_give_an_invalid_plan_for_that_stance() {
        let p = planner();
        let mut out = Box::new(Plan::zeroed());
        let mut td = touchdown(0.634, 0.0, 0.53);
        let e = p.plan(&td, &mut out).unwrap_err();
        assert!(matches!(e, PlanError::TargetTooLow { .. }), "{e}");
        assert_eq!(out.validity, PlanValidity::Invalid.code());
        assert_eq!(out.stance_id, 3);
        assert_eq!(out.validate(), Ok(PlanValidity::Invalid));
        td.apex_target_m = 0.7;
        td.phase = Phase::Flight.code();
        let e = p.plan(&td, &mut out).unwrap_err();
        assert!(matches!(e, PlanError::NotStance { .. }), "{e}");
        td.phase = Phase::Stance.code();
        td.apex_target_m = f64::NAN;
        assert!(p.plan(&td, &mut out).is_err());
        assert_eq!(out.validity, PlanValidity::Invalid.code());
    }

    #[test]
    fn a_planar_config_plans_with_the_corrected_target_from_the_2d_touchdown_state() {
        let mut cfg = PlannerConfig::load(None).unwrap();
        cfg.model = HopperConfig::HOPPER_2D;
        let p = StancePlanner::new(&cfg).unwrap();
        let theta = -0.07;
        let mut td = touchdown(0.634, 0.004, 0.674);
        td.theta_rad = theta;
        td.dtheta_rad_per_s = 1.1;
        td.y_m = 0.004 + td.l_m * theta.cos();
        td.x_m = 2.0;
        td.dx_m_per_s = 0.6;
        let mut out = Box::new(Plan::zeroed());
        assert_eq!(p.plan(&td, &mut out), Ok(PlanValidity::Reached));
        assert!((out.ground_m - 0.004).abs() < 1e-12, "{}", out.ground_m);
        assert_eq!(
            out.h_des_m, 0.674,
            "the stance's target, not the corrected one"
        );
        // The same plan as the in-process planar controller's from the same state.
        let pc = planar_controller_for(&HopperConfig::HOPPER_2D, cfg.daemon.current_limits())
            .unwrap()
            .unwrap();
        let x = StanceState2d {
            la_m: td.la_m,
            l_m: td.l_m,
            theta_rad: theta,
            dla_m_per_s: td.dla_m_per_s,
            dl_m_per_s: td.dl_m_per_s,
            dtheta_rad_per_s: 1.1,
        };
        let want = pc.on_touchdown(&x, 0.004, 0.674).unwrap();
        assert_eq!(out.u_ff_a, want.plan.u_ff_a);
        assert!(
            want.planned_target_m > 0.674,
            "the correction raises the target"
        );
        // And it differs from the 1D plan of the same leg state (which ignores θ).
        let mut one_d = Box::new(Plan::zeroed());
        let mut td1 = td;
        td1.theta_rad = 0.0;
        td1.dtheta_rad_per_s = 0.0;
        td1.y_m = 0.004 + td.l_m;
        planner().plan(&td1, &mut one_d).unwrap();
        assert!(
            out.u_ff_a > one_d.u_ff_a,
            "{} vs {}",
            out.u_ff_a,
            one_d.u_ff_a
        );
    }
}
