//! The stance controllers of the paper: FF (eq. 11), EFL (eqs. 13–14) and FF+EFL (eq. 16),
//! saturated to [u_min, u_max], u = 0 in flight.
//!
//! A 1 kHz loop calls [`Controller::on_touchdown`] once per stance (it plans; no heap) and
//! [`Controller::command`] every cycle (a few dozen flops, no heap).
//!
//! # The reading of eq. (16)
//!
//! u_EFL of (13) already inverts the whole (smoothed) model: along the planned trajectory it
//! commands by itself about the current that produces it. Adding u_FF on top of that, literally,
//! would count the nominal current twice. Here eq. (16) is read as *feed-forward plus the EFL's
//! correction relative to the plan*:
//!
//! ```text
//! u = u_FF + [v_fb − (ε(X) − ε(X_ref))] / β
//!   = u_FF + u_EFL(X) − u_EFL(X_ref)      (u_EFL with the L''''_ref term, evaluated at X and X_ref)
//! ```
//!
//! with v_fb = Σ K_i·(L_ref^(i) − L^(i)), X_ref the planned state and every derivative (of X and of
//! X_ref) from the same smoothed model. On the plan (X = X_ref) it is
//! exactly u_FF, the current the exact, unsmoothed model says produces the reference, so FF+EFL
//! is as accurate as FF when the model is right; off the plan the EFL linearises and corrects the
//! error dynamics, as in EFL alone. (The smoothed friction's error near L' = 0 and the stops the
//! EFL model does not know cancel in ε(X) − ε(X_ref) instead of entering u.) The jounce
//! feed-forward option does not change FF+EFL: L''''_ref cancels in the difference.
//!
//! # The drive's current loop ([`Controller::with_current_loop`], docs/model.md §5)
//!
//! Two measures, each switched on alone: the FF plans on the stance solution with the lagged
//! current, and the EFL linearises to L⁽⁵⁾ with the actuator's current i as a state. The
//! fifth-order law needs i ([`Controller::command_with_current`]: the observer's estimate, or the
//! lag of the commands sent); FF+EFL then reads the plan's current at that instant beside its
//! state, so that on the plan the command is still exactly u_FF.

use crate::current_loop::CurrentLoopUse;
use crate::efl::{Efl, EflError, EflState, LegReference};
use crate::ff::{FfError, FfPlan, FfPlanner, SearchMethod};
use crate::params::{CurrentLimits, EflParams, HopperConfig, ModelParams};
use crate::stance::{StanceError, StanceState};
use thiserror::Error;

/// Which stance control law: the one type for the command line (`--controller`, through the
/// `clap` feature), the config files (`controller.kind`, through serde) and the code. Its names
/// are `ff`, `efl` and `ffefl` everywhere. (The variants' doc lines are the CLI's help text.)
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum ControllerKind {
    /// Feed-forward constant current (eqs. 9–11).
    Ff,
    /// Extended Feedback Linearization (eqs. 12–15).
    Efl,
    /// FF + EFL (eq. 16).
    #[cfg_attr(feature = "clap", value(name = "ffefl"))]
    FfEfl,
}

impl ControllerKind {
    pub const ALL: [ControllerKind; 3] = [Self::Ff, Self::Efl, Self::FfEfl];

    /// The name used on the command line and in files: `ff`, `efl`, `ffefl`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Ff => "ff",
            Self::Efl => "efl",
            Self::FfEfl => "ffefl",
        }
    }

    /// The inverse of [`ControllerKind::name`].
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }
}

/// A name that is none of `ff`, `efl`, `ffefl`.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[error("{0:?} is not a controller: one of ff, efl, ffefl")]
pub struct UnknownController(pub String);

impl std::str::FromStr for ControllerKind {
    type Err = UnknownController;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::from_name(s).ok_or_else(|| UnknownController(s.to_string()))
    }
}

impl std::fmt::Display for ControllerKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Why a controller could not be built or could not plan.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ControllerError {
    #[error(transparent)]
    Efl(#[from] EflError),
    #[error(transparent)]
    Ff(#[from] FfError),
}

/// One cycle's current and its parts.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CurrentCommand {
    /// The saturated current to send.
    pub u_a: f64,
    /// The feed-forward part (0 for EFL and in flight).
    pub u_ff_a: f64,
    /// The feedback part before saturation (0 for FF and in flight).
    pub u_efl_a: f64,
    /// u_ff_a + u_efl_a was outside [u_min, u_max] and was clamped.
    pub saturated: bool,
    /// The measured state was not finite: the command is u_min.
    pub invalid_state: bool,
}

/// The controller a process runs on the believed robot `model`: law `kind` on its parameters and
/// EFL gains, within the narrower of the model's current limits and the process's own `limits`
/// (hopperd's `[safety]`). hopperd's cycle, the planner and `hopper replay` each build theirs
/// with it, so a plan's u_FF lies within the limits hopperd checks it against.
pub fn controller_for(
    kind: ControllerKind,
    model: &HopperConfig,
    limits: CurrentLimits,
) -> Result<Controller, ControllerError> {
    Controller::new(
        kind,
        &model.model,
        believed_limits(model, limits),
        &model.efl,
        false,
    )
}

/// `limits` (the daemon's) narrowed to the model's own current limits: what a controller may
/// command.
pub fn believed_limits(model: &HopperConfig, limits: CurrentLimits) -> CurrentLimits {
    CurrentLimits {
        u_min_a: limits.u_min_a.max(model.limits.u_min_a),
        u_max_a: limits.u_max_a.min(model.limits.u_max_a),
    }
}

/// How far outside the stance model's domain (the carriage between its stops, the leg no longer
/// than L0) a measured touchdown state may lie and still be planned from, moved onto its edge: a
/// few encoder counts, or a PLL's settling at the home stop. A state farther out is refused.
pub const MEASUREMENT_SLACK_M: f64 = 1e-4;

/// `x` with La and L moved onto the edge of the stance domain where they are outside it by at
/// most [`MEASUREMENT_SLACK_M`] (a state inside is returned unchanged, bit for bit).
pub fn onto_stance_domain(x: &StanceState, p: &ModelParams) -> StanceState {
    let near = |v: f64, edge: f64| (v - edge).abs() <= MEASUREMENT_SLACK_M;
    let mut y = *x;
    if y.la_m < 0.0 && near(y.la_m, 0.0) {
        y.la_m = 0.0;
    } else if y.la_m > p.la_max_m && near(y.la_m, p.la_max_m) {
        y.la_m = p.la_max_m;
    }
    if y.l_m > p.l0_m && near(y.l_m, p.l0_m) {
        y.l_m = p.l0_m;
    }
    y
}

/// [`controller_for`] with the current-loop measures of `current_loop`.
pub fn controller_with_loop_for(
    kind: ControllerKind,
    model: &HopperConfig,
    limits: CurrentLimits,
    current_loop: &CurrentLoopUse,
) -> Result<Controller, ControllerError> {
    controller_for(kind, model, limits)?.with_current_loop(&model.efl, current_loop)
}

/// FF, EFL or FF+EFL on the parameters the controller believes.
#[derive(Debug, Clone)]
pub struct Controller {
    kind: ControllerKind,
    planner: FfPlanner,
    efl: Efl,
    limits: CurrentLimits,
    current_loop: CurrentLoopUse,
}

impl Controller {
    /// `jounce_ff` adds L''''_ref to the EFL's v (the paper leaves it out); it only matters for
    /// [`ControllerKind::Efl`].
    pub fn new(
        kind: ControllerKind,
        believed: &ModelParams,
        limits: CurrentLimits,
        efl: &EflParams,
        jounce_ff: bool,
    ) -> Result<Self, ControllerError> {
        Ok(Self {
            kind,
            planner: FfPlanner::new(believed, limits, SearchMethod::default())?,
            efl: Efl::new(believed, efl, jounce_ff)?,
            limits,
            current_loop: CurrentLoopUse::NONE,
        })
    }

    /// The same controller with the current-loop measures of `current_loop` (`efl`: the EFL's
    /// pole parameters, for the fifth-order gains).
    pub fn with_current_loop(
        self,
        efl: &EflParams,
        current_loop: &CurrentLoopUse,
    ) -> Result<Self, ControllerError> {
        let w = current_loop.omega_c_rad_per_s;
        Ok(Self {
            planner: self
                .planner
                .with_current_loop(current_loop.ff_omega_c_rad_per_s())?,
            efl: self.efl.with_order(efl, current_loop.efl_order, w)?,
            current_loop: *current_loop,
            ..self
        })
    }

    /// The current-loop measures in use.
    pub fn current_loop(&self) -> &CurrentLoopUse {
        &self.current_loop
    }

    /// The current the plan of `u_ff_a` assumes `t_since_plan_s` after it was made: the lagged
    /// current when the FF models the loop, else u_FF itself.
    pub fn planned_current_a(&self, u_ff_a: f64, t_since_plan_s: f64) -> f64 {
        let w = self.planner.omega_c_rad_per_s();
        if w.is_infinite() {
            return u_ff_a;
        }
        let i0_a = self.planner.touchdown_current_a();
        u_ff_a + (i0_a - u_ff_a) * (-w * t_since_plan_s.max(0.0)).exp()
    }

    pub fn kind(&self) -> ControllerKind {
        self.kind
    }

    /// The same controller (law, limits, gains, search) believing `believed` instead: what the
    /// loop builds when the identified parameters change between hops.
    pub fn with_params(&self, believed: &ModelParams) -> Result<Self, ControllerError> {
        let planner = FfPlanner::new(believed, self.limits, self.planner.method())?
            .with_current_loop(self.planner.omega_c_rad_per_s())?;
        Ok(Self {
            kind: self.kind,
            planner,
            efl: self.efl.with_params(believed)?,
            limits: self.limits,
            current_loop: self.current_loop,
        })
    }

    pub fn planner(&self) -> &FfPlanner {
        &self.planner
    }

    pub fn efl(&self) -> &Efl {
        &self.efl
    }

    pub fn limits(&self) -> CurrentLimits {
        self.limits
    }

    /// The plan for the stance that has just begun: from the measured state at detection, the
    /// ground under the foot and the desired next apex (world frame).
    pub fn on_touchdown(
        &self,
        td: &StanceState,
        ground_m: f64,
        h_des_m: f64,
    ) -> Result<FfPlan, ControllerError> {
        let x = onto_stance_domain(td, self.planner.params());
        match self.planner.plan(&x, ground_m, h_des_m) {
            // A stance that begins at rest (a launch from standstill) does not lift off at the
            // lower current limit: planned from the lowest current that does (control::launch).
            Err(FfError::Stance {
                u_a,
                source: StanceError::NoLiftoff { .. } | StanceError::TooManyPieces { .. },
                // By scan and Illinois: a table would be built for each launch (tens of ms).
            }) if u_a == self.planner.limits().u_min_a => Ok(crate::launch::plan_launch(
                self.planner.params(),
                self.planner.limits(),
                SearchMethod::Illinois,
                &x,
                ground_m,
                h_des_m,
            )?),
            r => Ok(r?),
        }
    }

    /// The command in flight: zero current (1D hopper, docs/hopper-model.md §4).
    pub fn flight_command(&self) -> CurrentCommand {
        let u_a = 0.0f64.clamp(self.limits.u_min_a, self.limits.u_max_a);
        CurrentCommand {
            u_a,
            ..CurrentCommand::default()
        }
    }

    /// The stance command `t_since_plan_s` after the plan was made, from the measured state
    /// (without the actuator's current: the fifth-order EFL falls back to the fourth order).
    pub fn command(&self, plan: &FfPlan, t_since_plan_s: f64, x: &StanceState) -> CurrentCommand {
        self.command_with_current(plan, t_since_plan_s, x, f64::NAN)
    }

    /// [`Controller::command`] with the actuator's current `i_a` (the observer's estimate or the
    /// lag of the commands sent), which the fifth-order EFL reads.
    pub fn command_with_current(
        &self,
        plan: &FfPlan,
        t_since_plan_s: f64,
        x: &StanceState,
        i_a: f64,
    ) -> CurrentCommand {
        if !t_since_plan_s.is_finite() {
            return self.invalid_state_command();
        }
        // Evaluate only what this controller's law reads: the closed form is not free at 1 kHz.
        let t = t_since_plan_s;
        let reference = PlanReference {
            u_ff_a: plan.u_ff_a,
            state: match self.kind {
                ControllerKind::FfEfl => plan.reference_state_at(t),
                ControllerKind::Ff | ControllerKind::Efl => *x,
            },
            leg: match self.kind {
                ControllerKind::Efl => plan.reference_at(t),
                ControllerKind::Ff | ControllerKind::FfEfl => LegReference::default(),
            },
            current_a: plan.solution().current_at(t),
        };
        self.command_on_with(&self.efl, &reference, x, i_a)
    }

    /// The stance command on a reference taken from anywhere (the plan's closed form, or the
    /// sampled table the daemon receives): the one place the laws FF, EFL and FF+EFL and the
    /// saturation are written.
    pub fn command_on(&self, reference: &PlanReference, x: &StanceState) -> CurrentCommand {
        self.command_on_with(&self.efl, reference, x, f64::NAN)
    }

    /// [`Controller::command_on`] with the EFL `efl` (the same law on other believed
    /// parameters: those a plan was solved with) in place of the controller's own, and the
    /// actuator's current `i_a` for the fifth-order EFL (not finite: the fourth-order law).
    pub fn command_on_with(
        &self,
        efl: &Efl,
        reference: &PlanReference,
        x: &StanceState,
        i_a: f64,
    ) -> CurrentCommand {
        let finite = [x.la_m, x.l_m, x.dla_m_per_s, x.dl_m_per_s]
            .iter()
            .all(|v| v.is_finite());
        if !finite {
            return self.invalid_state_command();
        }
        let (u_ff_a, u_efl_a) = match self.kind {
            ControllerKind::Ff => (reference.u_ff_a, 0.0),
            ControllerKind::Efl => (
                0.0,
                efl.command_with_current(&EflState::from(x), i_a, &reference.leg),
            ),
            ControllerKind::FfEfl => (
                reference.u_ff_a,
                efl_correction5(efl, reference, x, i_a)
                    .unwrap_or_else(|| efl_correction(efl, &reference.state, x)),
            ),
        };
        self.saturate(u_ff_a, u_efl_a)
    }

    /// The current of a stance without a valid plan in time: FF only at `u_ff_a` (hopperd takes
    /// the last applied plan's), clamped to the limits.
    pub fn fallback_command(&self, u_ff_a: f64) -> CurrentCommand {
        let clamped = u_ff_a.clamp(self.limits.u_min_a, self.limits.u_max_a);
        CurrentCommand {
            u_a: clamped,
            u_ff_a,
            saturated: clamped != u_ff_a,
            ..CurrentCommand::default()
        }
    }

    /// The command for a state or time that is not finite: u_min, flagged.
    pub fn invalid_state_command(&self) -> CurrentCommand {
        CurrentCommand {
            u_a: self.limits.u_min_a,
            invalid_state: true,
            ..CurrentCommand::default()
        }
    }

    fn saturate(&self, u_ff_a: f64, u_efl_a: f64) -> CurrentCommand {
        let raw = u_ff_a + u_efl_a;
        let u_a = raw.clamp(self.limits.u_min_a, self.limits.u_max_a);
        CurrentCommand {
            u_a,
            u_ff_a,
            u_efl_a,
            saturated: u_a != raw,
            invalid_state: false,
        }
    }
}

/// [v_fb − (ε(X) − ε(X_ref))]/β of `efl`: the EFL's correction relative to the plan. The errors
/// of L'' and L''' are taken against the smoothed model at X_ref (not the exact closed form), so
/// that the correction is exactly 0 on the plan also where the smoothing differs from sgn.
fn efl_correction(efl: &Efl, x_ref: &StanceState, x: &StanceState) -> f64 {
    let model = efl.model();
    let d = model.derivatives(&EflState::from(x));
    let d_ref = model.derivatives(&EflState::from(x_ref));
    let reference = LegReference {
        derivatives: [
            d_ref.l_m,
            d_ref.dl_m_per_s,
            d_ref.ddl_m_per_s2,
            d_ref.dddl_m_per_s3,
            0.0,
        ],
    };
    let v_fb = efl.feedback(&d, &reference);
    (v_fb - (d.epsilon_m_per_s4 - d_ref.epsilon_m_per_s4)) / d.beta_m_per_s4_per_a
}

/// The fifth-order [`efl_correction`]: against the smoothed model at X_ref with the plan's
/// current, [v₅ − (ε₅(X, i) − ε₅(X_ref, i_ref))]/β₅. None without the fifth-order law or a
/// finite current.
fn efl_correction5(efl: &Efl, r: &PlanReference, x: &StanceState, i_a: f64) -> Option<f64> {
    if !i_a.is_finite() {
        return None;
    }
    let d = efl.derivatives5(&EflState::from(x), i_a)?;
    let d_ref = efl.derivatives5(&EflState::from(&r.state), r.current_a)?;
    let reference = LegReference {
        derivatives: d_ref.values(),
    };
    let v_fb = efl.feedback5(&d, &reference);
    Some((v_fb - (d.epsilon_m_per_s5 - d_ref.epsilon_m_per_s5)) / d.beta_m_per_s5_per_a)
}

/// What a stance command needs of the plan at one instant: its constant current, the reference
/// state X_ref (for FF+EFL's correction), L_ref … L''''_ref (for the EFL alone) and the current
/// the plan assumes then ([`Controller::planned_current_a`], for the fifth-order FF+EFL).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanReference {
    pub u_ff_a: f64,
    pub state: StanceState,
    pub leg: LegReference,
    pub current_a: f64,
}
