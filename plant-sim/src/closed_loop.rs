//! The in-process closed loop: the numeric plant at its own fine step, a controller sampled
//! every control period with zero-order hold, and the apex metrics of docs/hopper-model.md §5.
//!
//! One loop for both robots. The robot is the config's ([`HopperConfig::planar`] picks the
//! planar one, started at its flight law's θ0 and forward speed reference); its controller is
//! a [`Controller`] (FF, EFL or FF+EFL) for the 1D robot and a [`PlanarController`] (the
//! leg-angle law in flight, the 1D FF+EFL on the leg in stance, the hip torque held with the
//! current) for the planar one. A planar hop records its angles and forward speed too.
//!
//! The controller only sees what a real one would: the measured state at each sample. A
//! touchdown (or lift-off) inside a period is acted on at the next sample, where the controller
//! plans from the state measured there. The controller's parameters are its own (inside the
//! controller); the plant's are the config's.

use control::HopperConfig;
use control::apex_trim::{HopTrim, TrimParams, fallen_from_m};
use control::controller::{Controller, ControllerError, ControllerKind, CurrentCommand};
use control::current_loop::CommandLag;
use control::ff::Reach;
use control::footing::PadSink;
use control::identify::{DriveTiming, Estimate, Estimator, IdentError, IdentSample, MeanCurrent};
use control::observer::{Observer, ObserverParams, Reading};
use control::plan_table::samples_for;
use control::planar::controller::{PlanarController, PlanarPlan};
use control::planar::{FlightState, StanceState2d};
use control::stance::StanceState;
use thiserror::Error;

use crate::error::PlantError;
use crate::plant::{PlantEvent, PlantState};
use crate::realism::{RealRobot, Realism};
pub use crate::run_result::{HopRecord, PlanarHop, RunResult};
use crate::terrain::Terrain;

/// A run gives up on a hop that has shown no touchdown, lift-off or apex for this long.
pub const MAX_PHASE_TIME_S: f64 = 10.0;

/// Why a closed-loop run could not be made.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ClosedLoopError {
    #[error("closed loop: {what} must be {rule}, got {value}")]
    Input {
        what: &'static str,
        value: f64,
        rule: &'static str,
    },
    #[error("closed loop: the apex schedule is empty")]
    EmptySchedule,
    #[error("closed loop: the {robot} robot needs the {controller} controller")]
    Robot {
        robot: &'static str,
        controller: &'static str,
    },
    #[error("closed loop: plant: {0}")]
    Plant(#[from] PlantError),
    #[error("closed loop: {0}")]
    Observer(String),
    /// The identifying run's model of the current could not be made from its drive timing.
    #[error("closed loop: {0}")]
    Estimator(#[from] IdentError),
    #[error("closed loop: hop {hop}: the controller could not plan: {source}")]
    Plan { hop: usize, source: ControllerError },
}

/// How the loop runs, apart from the robot and the controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopSettings {
    /// Controller sample period (zero-order hold), normally 1 ms.
    pub control_period_s: f64,
    /// World-frame hip height of the apex the run starts from.
    pub start_apex_m: f64,
    pub terrain: Terrain,
    /// The robot's effects beyond the controller's model ([`Realism::IDEAL`]: none).
    pub realism: Realism,
    /// How the controller knows touchdown and lift-off.
    pub detection: Detection,
    /// A state observer between the readings and the 1D controller (`None`: the controller
    /// reads the drives' estimates as they come).
    pub observer: Option<ObserverParams>,
    /// Whether the 1D controller re-solves its FF during the stance.
    pub replan: Replan,
    /// Learn the foot's sink into a compliant floor and plan on the ground raised by it
    /// ([`PadSink`], the weight of each stance's measurement); `None`: plan on the ground as read
    /// at touchdown.
    pub sink_weight: Option<f64>,
    /// Learn what the apexes miss by and aim each stance so that it lands on its target
    /// ([`ApexTrim`]); `None`: every stance aimed at its target.
    pub apex_trim: Option<TrimParams>,
}

/// The receding-horizon FF (docs/realism.md): during a stance the 1D controller re-solves its
/// FF from the state it observes, so that an error at touchdown (the foot's impact on a
/// compliant floor, a late detection) is corrected within the stance rather than at the next
/// hop. Each new plan starts at the sample it was solved from; the EFL then tracks it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Replan {
    /// The paper's one-shot FF: one plan, at touchdown.
    Off,
    /// A new plan every `every_s` from `after_s` after touchdown on, while the current plan
    /// leaves more than `until_remaining_s` of stance (in whole control cycles, as hopperd
    /// schedules the re-solves: [`control::receding::RecedingCycles`]).
    Receding(control::receding::Receding),
}

/// How the loop's controller knows that the foot is on the ground.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Detection {
    /// The plant's own touchdown and lift-off events, acted on at the next sample: the paper's
    /// full knowledge of the state.
    PlantEvents,
    /// As hopperd does (config/hopperd.toml's `[phase]`): the measured rod compression L0 − L
    /// above `touchdown_m` in flight is touchdown, below `liftoff_m` in stance is lift-off.
    Compression { touchdown_m: f64, liftoff_m: f64 },
}

/// The controller a loop samples: the 1D robot's or the planar robot's.
#[derive(Debug, Clone, Copy)]
pub enum LoopController<'a> {
    OneD(&'a Controller),
    Planar(&'a PlanarController),
}

impl<'a> From<&'a Controller> for LoopController<'a> {
    fn from(c: &'a Controller) -> Self {
        LoopController::OneD(c)
    }
}

impl<'a> From<&'a PlanarController> for LoopController<'a> {
    fn from(c: &'a PlanarController) -> Self {
        LoopController::Planar(c)
    }
}

/// One control sample, for traces (tracking plots).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Index of the hop the sample belongs to (the stance it is in or the flight before it).
    pub hop: usize,
    pub state: PlantState,
    /// The plan's reference, in stance.
    pub reference: Option<SampleReference>,
    pub command: CurrentCommand,
    /// The hip torque held with the current (0 for the 1D robot).
    pub tau_n_m: f64,
}

/// The reference a stance sample was commanded against.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampleReference {
    /// L_ref, L'_ref, L''_ref, L'''_ref, L''''_ref.
    pub derivatives: [f64; 5],
    pub t_since_plan_s: f64,
    /// The planned state [La, L, La', L'] at that time.
    pub state: StanceState,
}

/// The apex-tracking run: the robot of `cfg` (its true parameters), `controller` (with its
/// believed parameters) aiming at `schedule[i]` for the apex after stance i.
///
/// A stance the controller cannot plan (its FF finds no current for the state it measured) ends
/// the idealised run with [`ClosedLoopError::Plan`], as in the paper's study. With a realism
/// profile the loop does what hopperd does instead: the stance runs on the fallback, the u_FF of
/// the last plan (0 A before any), and the hop is marked ([`HopRecord::fallback`]).
pub fn run_apex_schedule<'a>(
    cfg: &HopperConfig,
    controller: impl Into<LoopController<'a>>,
    schedule: &[f64],
    settings: &LoopSettings,
) -> Result<RunResult, ClosedLoopError> {
    run_apex_schedule_traced(cfg, controller, schedule, settings, &mut |_| {})
}

/// [`run_apex_schedule`] that also hands every control sample to `trace`.
pub fn run_apex_schedule_traced<'a>(
    cfg: &HopperConfig,
    controller: impl Into<LoopController<'a>>,
    schedule: &[f64],
    settings: &LoopSettings,
    trace: &mut dyn FnMut(&Sample),
) -> Result<RunResult, ClosedLoopError> {
    run_loop(cfg, controller.into(), None, schedule, settings, trace).map(|(r, _)| r)
}

/// A run whose controller learns its actuator: the estimate after each hop (the belief the
/// next hop's plan is made on) beside the hops.
#[derive(Debug, Clone)]
pub struct IdentifiedRun {
    pub result: RunResult,
    /// `estimates[i]`: the estimate at the apex that ended hop i.
    pub estimates: Vec<Estimate>,
    /// Hops after which the controller could not be built on the estimate (it kept the last).
    pub rebuild_failures: usize,
}

/// What the estimator of an identifying run reads.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum IdentInputs {
    /// The carriage and leg as the drives measure them and the drive's actual current (what
    /// its Iq reports): the most the robot can know. Each period's mean current
    /// (control::identify::MeanCurrent) starts from the current measured at the period's start
    /// and follows the commands by the profile's drive timing ([`Realism::drive_timing`]).
    Drive,
    /// What hopper-planner reads on hopper/state: the positions as the drives measure them
    /// (`la_read_m`, `l_read_m`: before the observer, whose state is predicted ahead on the
    /// belief), the drive's measured current (`iq_a`, from its Get_Iq: the actual current,
    /// as the emulated drive reports it) and each period's mean current modelled from the
    /// commands, by a first-order loop of this bandwidth that each command reaches
    /// `current_lead_s` into the positions' period (control::identify::MeanCurrent, its
    /// arrival placed by the measured current; `DriveTiming::published`), through an encoder
    /// PLL of `pll_bandwidth_rad_per_s` at ODrive's rate (infinite: none), as
    /// hopper-planner's `--pll-bandwidth-rad-per-s`.
    Published {
        current_bandwidth_rad_per_s: f64,
        current_lead_s: f64,
        pll_bandwidth_rad_per_s: f64,
    },
}

/// [`run_apex_schedule`] with online identification (the 1D robot): `estimator` reads every
/// sample (the measured carriage and leg, the drive's actual current: what the drive's Iq
/// reports), and at each apex the controller is rebuilt believing its estimate of γ, b1 and f1,
/// so that the next stance is planned and tracked on it. `controller` is the starting belief.
pub fn run_apex_schedule_identifying(
    cfg: &HopperConfig,
    controller: &Controller,
    estimator: Estimator,
    schedule: &[f64],
    settings: &LoopSettings,
) -> Result<IdentifiedRun, ClosedLoopError> {
    run_apex_schedule_identifying_on(
        cfg,
        controller,
        estimator,
        IdentInputs::Drive,
        schedule,
        settings,
    )
}

/// [`run_apex_schedule_identifying`] with the estimator reading `inputs`.
pub fn run_apex_schedule_identifying_on(
    cfg: &HopperConfig,
    controller: &Controller,
    estimator: Estimator,
    inputs: IdentInputs,
    schedule: &[f64],
    settings: &LoopSettings,
) -> Result<IdentifiedRun, ClosedLoopError> {
    // Either way the drive's actual current is read (hopper/state carries its Get_Iq).
    let timing = match inputs {
        IdentInputs::Drive => settings.realism.drive_timing(),
        IdentInputs::Published {
            current_bandwidth_rad_per_s,
            current_lead_s,
            pll_bandwidth_rad_per_s,
        } => DriveTiming::published(
            current_bandwidth_rad_per_s,
            current_lead_s,
            pll_bandwidth_rad_per_s,
        ),
    };
    // The estimator's own errors name what is wrong (a drive-timing parameter, the lead against
    // the period).
    let mean_current = MeanCurrent::new(timing, settings.control_period_s)?;
    let ident = Ident {
        estimator,
        mean_current,
        current: None,
        estimates: Vec::with_capacity(schedule.len()),
        seen: (0, 0),
        rebuild_failures: 0,
    };
    let (result, ident) = run_loop(
        cfg,
        controller.into(),
        Some(ident),
        schedule,
        settings,
        &mut |_| {},
    )?;
    let (estimates, rebuild_failures) =
        ident.map_or((Vec::new(), 0), |i| (i.estimates, i.rebuild_failures));
    Ok(IdentifiedRun {
        result,
        estimates,
        rebuild_failures,
    })
}

/// The identification a run carries: the estimator and the controller built on its estimate.
struct Ident {
    estimator: Estimator,
    /// Each period's mean current, for the estimator.
    mean_current: MeanCurrent,
    /// The controller believing the latest estimate (`None`: the run's own, until the first).
    current: Option<Controller>,
    estimates: Vec<Estimate>,
    /// The estimate's (folds, resets) the controller in charge was built on.
    seen: (u64, u64),
    rebuild_failures: usize,
}

fn run_loop<'a>(
    cfg: &HopperConfig,
    controller: LoopController<'a>,
    ident: Option<Ident>,
    schedule: &[f64],
    settings: &LoopSettings,
    trace: &mut dyn FnMut(&Sample),
) -> Result<(RunResult, Option<Ident>), ClosedLoopError> {
    if ident.is_some() && matches!(controller, LoopController::Planar(_)) {
        return Err(ClosedLoopError::Robot {
            robot: "planar",
            controller: "non-identifying",
        });
    }
    validate(cfg, controller, schedule, settings)?;
    let robot = RealRobot::new(
        cfg,
        &settings.realism,
        settings.terrain,
        settings.start_apex_m,
    )?;
    let observer = observer_for(controller, settings, &robot)?;
    let mut run = Run {
        robot,
        controller,
        schedule,
        dt_s: settings.control_period_s,
        stage: Stage::Flight {
            touched_down: false,
        },
        plan: None,
        hops: Vec::with_capacity(schedule.len()),
        stance: StanceStats::default(),
        since_apex: SinceApex::default(),
        last_event_t_s: 0.0,
        last_u_ff_a: 0.0,
        detection: settings.detection,
        observer,
        last_u_a: 0.0,
        command_lag: CommandLag::new(controller.omega_c_rad_per_s()),
        ident,
        replan: settings.replan,
        footing: settings
            .sink_weight
            .map(PadSink::new)
            .transpose()
            .map_err(|e| ClosedLoopError::Input {
                what: "sink_weight",
                value: e.0,
                rule: "in (0, 1]",
            })?,
        trim: settings
            .apex_trim
            .map(|p| HopTrim::new(p, cfg.model.l0_m))
            .transpose()
            .map_err(|e| ClosedLoopError::Input {
                what: e.name,
                value: e.value,
                rule: e.rule,
            })?,
        apex_pending: false,
    };
    let stalled_at = run.run(trace)?;
    Ok((
        RunResult {
            kind: controller.kind(),
            hops: run.hops,
            stalled_at,
        },
        run.ident,
    ))
}

/// The observer `settings` ask for, started at the robot's first reading (the 1D robot only:
/// the planar one has none yet).
fn observer_for(
    controller: LoopController,
    settings: &LoopSettings,
    robot: &RealRobot,
) -> Result<Option<Observer>, ClosedLoopError> {
    let Some(params) = settings.observer else {
        return Ok(None);
    };
    let LoopController::OneD(c) = controller else {
        return Err(ClosedLoopError::Robot {
            robot: "planar",
            controller: "observer-less",
        });
    };
    let m = robot.measured();
    let model = *c.efl().model();
    Observer::new(
        model,
        params,
        settings.control_period_s,
        &reading(&m),
        false,
    )
    .map(Some)
    .map_err(|e| ClosedLoopError::Observer(e.to_string()))
}

fn validate(
    cfg: &HopperConfig,
    controller: LoopController,
    schedule: &[f64],
    s: &LoopSettings,
) -> Result<(), ClosedLoopError> {
    let period_ok = s.control_period_s.is_finite() && s.control_period_s > 0.0;
    if !period_ok {
        return Err(ClosedLoopError::Input {
            what: "control_period_s",
            value: s.control_period_s,
            rule: "finite and > 0",
        });
    }
    if schedule.is_empty() {
        return Err(ClosedLoopError::EmptySchedule);
    }
    if let Some(&bad) = schedule.iter().find(|h| !h.is_finite()) {
        return Err(ClosedLoopError::Input {
            what: "apex schedule entry",
            value: bad,
            rule: "finite",
        });
    }
    match (cfg.planar.is_some(), controller) {
        (false, LoopController::Planar(_)) => Err(ClosedLoopError::Robot {
            robot: "1D",
            controller: "1D",
        }),
        (true, LoopController::OneD(_)) => Err(ClosedLoopError::Robot {
            robot: "planar",
            controller: "planar",
        }),
        _ => Ok(()),
    }
}

impl LoopController<'_> {
    fn kind(self) -> ControllerKind {
        match self {
            LoopController::OneD(c) => c.kind(),
            LoopController::Planar(c) => c.stance_controller().kind(),
        }
    }

    /// The plan for the stance that has just begun in `s`, aiming at `h_des_m`.
    fn plan(self, s: &PlantState, h_des_m: f64) -> Result<PlanarPlan, ControllerError> {
        match self {
            LoopController::OneD(c) => Ok(PlanarPlan {
                plan: c.on_touchdown(&leg_state(s), s.ground_m, h_des_m)?,
                planned_target_m: h_des_m,
            }),
            LoopController::Planar(c) => c.on_touchdown(&stance_state_2d(s), s.ground_m, h_des_m),
        }
    }

    /// The drive's current-loop bandwidth the controller models (infinite: none).
    fn omega_c_rad_per_s(self) -> f64 {
        match self {
            LoopController::OneD(c) => c.current_loop().omega_c_rad_per_s,
            LoopController::Planar(_) => f64::INFINITY,
        }
    }

    /// The stance command and hip torque `t_s` after the plan was made, with the actuator's
    /// current `i_a` as the controller knows it (for the fifth-order EFL).
    fn stance_command(
        self,
        plan: &PlanarPlan,
        t_s: f64,
        s: &PlantState,
        i_a: f64,
    ) -> (CurrentCommand, f64) {
        match self {
            LoopController::OneD(c) => (
                c.command_with_current(&plan.plan, t_s, &leg_state(s), i_a),
                0.0,
            ),
            LoopController::Planar(c) => c.stance_command(plan, t_s, &stance_state_2d(s)),
        }
    }

    /// The fallback's command, hopperd's: FF only at `u_ff_a`, clamped to the limits.
    fn fallback_command(self, u_ff_a: f64) -> CurrentCommand {
        match self {
            LoopController::OneD(c) => c.fallback_command(u_ff_a),
            LoopController::Planar(c) => c.stance_controller().fallback_command(u_ff_a),
        }
    }

    fn flight_command(self, s: &PlantState) -> (CurrentCommand, f64) {
        match self {
            LoopController::OneD(c) => (c.flight_command(), 0.0),
            LoopController::Planar(c) => c.flight_command(&flight_state(s)),
        }
    }
}

/// Where the controller thinks the hopper is.
enum Stage {
    /// In flight; `touched_down` once the plant reported a touchdown not yet acted on.
    Flight { touched_down: bool },
    /// In stance under the run's plan (made at `t_plan_s`); `lifted_off` once the plant reported it.
    Stance {
        t_plan_s: f64,
        /// When the stance began (its first plan): the receding FF's clock.
        t_touchdown_s: f64,
        lifted_off: bool,
    },
    /// Lifted off, waiting for the apex that ends the hop.
    Rising,
}

/// What the hop record needs from the stance in progress (from its plan on).
#[derive(Debug, Clone, Copy, Default)]
struct StanceStats {
    ground_m: f64,
    /// hip − L read at the touchdown detection (before the learned sink).
    detected_ground_m: f64,
    /// hip − L read at the stance's last sample so far: the foot's height as it lifts off.
    last_foot_m: f64,
    planned_target_m: f64,
    u_ff_a: f64,
    predicted_apex_m: f64,
    reach: Option<Reach>,
    planned_liftoff_dl_m_per_s: f64,
    sum_a: f64,
    max_a: f64,
    samples: usize,
    saturated: usize,
    fallback: bool,
    /// θ, θ̇ at the plan and at the last stance sample.
    touchdown_theta: [f64; 2],
    takeoff_theta: [f64; 2],
}

/// What the hop record needs from the whole hop (from the previous apex on).
#[derive(Debug, Clone, Copy, Default)]
struct SinceApex {
    sum_dx_m_per_s: f64,
    samples: usize,
    liftoff_dl_m_per_s: f64,
}

struct Run<'a> {
    /// The plant with the profile's effects around it: commanded through them, read through
    /// them by the controller; the metrics read the true state.
    robot: RealRobot,
    controller: LoopController<'a>,
    schedule: &'a [f64],
    dt_s: f64,
    stage: Stage,
    /// The plan of the stance in progress (kept out of `Stage`: it is large).
    plan: Option<PlanarPlan>,
    hops: Vec<HopRecord>,
    stance: StanceStats,
    since_apex: SinceApex,
    last_event_t_s: f64,
    /// The u_FF of the last stance planned: the fallback's current.
    last_u_ff_a: f64,
    detection: Detection,
    observer: Option<Observer>,
    /// The current commanded at the last sample (what the observer's prediction drives with).
    last_u_a: f64,
    /// The lag model of the commands sent: the actuator's current when there is no observer.
    command_lag: CommandLag,
    ident: Option<Ident>,
    replan: Replan,
    footing: Option<PadSink>,
    /// The apex trim, as hopper-planner runs it (none before the first apex: hopperd reports no
    /// apex for the start).
    trim: Option<HopTrim>,
    /// The plant passed an apex since the last sample: the next sample's height is the
    /// controller's apex (hopperd reports the first flight sample whose dy ≤ 0).
    apex_pending: bool,
}

impl Run<'_> {
    /// The controller in charge: the one believing the latest estimate, if any.
    fn ctl(&self) -> LoopController<'_> {
        match self.ident.as_ref().and_then(|i| i.current.as_ref()) {
            Some(c) => LoopController::OneD(c),
            None => self.controller,
        }
    }

    /// The estimator reads the sample once its command `u_a` is known: the 1D robot's carriage
    /// and leg as `measured` and the drive's actual current now (hopper/state's Iq, for
    /// [`IdentInputs::Published`]); the current regressed is the period's mean, from the
    /// commands, its arrival placed by that current, on each input's drive timing.
    fn identify(&mut self, measured: &PlantState, u_a: f64) {
        let actual_a = self.robot.actual_current_a();
        let Some(i) = self.ident.as_mut() else {
            return;
        };
        let mean_a = i.mean_current.next(u_a, Some(actual_a));
        i.estimator.update(&IdentSample {
            la_m: measured.la_m,
            l_m: measured.l_m,
            current_a: actual_a,
            mean_current_a: Some(mean_a),
        });
    }

    /// At an apex: the estimate recorded, and the controller rebuilt on it when it changed.
    fn adopt_estimate(&mut self) {
        let LoopController::OneD(start) = self.controller else {
            return;
        };
        let Some(i) = self.ident.as_mut() else {
            return;
        };
        let est = *i.estimator.estimate();
        i.estimates.push(est);
        if (est.windows, est.resets) == i.seen {
            return;
        }
        i.seen = (est.windows, est.resets);
        match start.with_params(&est.apply_to(start.planner().params())) {
            Ok(c) => i.current = Some(c),
            Err(_) => i.rebuild_failures += 1,
        }
    }

    /// Runs until every hop of the schedule is recorded; returns the hop it stalled at, if any.
    fn run(&mut self, trace: &mut dyn FnMut(&Sample)) -> Result<Option<usize>, ClosedLoopError> {
        while self.hops.len() < self.schedule.len() {
            let state = self.robot.state();
            if state.t_s - self.last_event_t_s > MAX_PHASE_TIME_S {
                return Ok(Some(self.stall(state.ground_m)));
            }
            let measured = self.robot.measured();
            let (command, tau_n_m, reference) = self.sample(&state, measured)?;
            self.identify(&measured, command.u_a);
            self.last_u_a = command.u_a;
            trace(&Sample {
                hop: self.hops.len(),
                state,
                reference,
                command,
                tau_n_m,
            });
            let report = self.robot.advance(command.u_a, tau_n_m, self.dt_s);
            self.command_lag.hold(command.u_a, self.dt_s);
            if let Some(e) = report.rejected {
                return Err(e.into());
            }
            for event in report.events() {
                self.on_event(event);
            }
            // A fallen leg, or a plant that no longer advances (a Zeno cascade cut by the
            // work budget every period), ends the run too.
            let after = self.robot.state();
            if report.fallen || after.t_s <= state.t_s {
                return Ok(Some(self.stall(after.ground_m)));
            }
        }
        Ok(None)
    }

    /// The controller's work at one sample: act on a detected touchdown or lift-off, command
    /// from the `measured` state. Returns the current command, the hip torque and the stance
    /// reference.
    fn sample(
        &mut self,
        state: &PlantState,
        measured: PlantState,
    ) -> Result<(CurrentCommand, f64, Option<SampleReference>), ClosedLoopError> {
        self.detect();
        let measured = &self.observe(measured);
        if std::mem::take(&mut self.apex_pending) {
            self.learn_apex(measured.hip_y_m);
        }
        if let Stage::Flight { touched_down: true } = self.stage {
            self.plan_stance(measured)?;
        }
        if let Stage::Stance {
            lifted_off: true, ..
        } = self.stage
        {
            if let Some(f) = self.footing.as_mut() {
                // The foot's height at the stance's last sample: on the floor still, and on a
                // pad nearly unloaded (the sample after lift-off has the foot in the air).
                f.on_liftoff(self.stance.detected_ground_m, self.stance.last_foot_m);
            }
            self.stage = Stage::Rising;
        }
        self.since_apex.sum_dx_m_per_s += state.hip_dx_m_per_s;
        self.since_apex.samples += 1;
        self.replan(state.t_s, measured);
        if let Stage::Stance { .. } = self.stage {
            self.stance.last_foot_m = measured.foot_y_m();
        }
        match (&self.stage, &self.plan) {
            (Stage::Stance { t_plan_s, .. }, Some(plan)) => {
                let t_s = state.t_s - t_plan_s;
                let i_a = self.actuator_current_a();
                let (c, tau_n_m) = self.ctl().stance_command(plan, t_s, measured, i_a);
                let reference = SampleReference {
                    derivatives: plan.plan.reference_at(t_s).derivatives,
                    t_since_plan_s: t_s,
                    state: plan.plan.reference_state_at(t_s),
                };
                self.count(&c, state);
                Ok((c, tau_n_m, Some(reference)))
            }
            (Stage::Stance { .. }, None) => {
                let c = self.ctl().fallback_command(self.last_u_ff_a);
                self.count(&c, state);
                Ok((c, 0.0, None))
            }
            _ => {
                let (c, tau_n_m) = self.ctl().flight_command(measured);
                Ok((c, tau_n_m, None))
            }
        }
    }

    /// Plans the stance the plant reported a touchdown for, from the state measured now (on a
    /// realistic robot its ground is the planner's estimate from the readings, see
    /// [`RealRobot::measured`]). With a realism profile a stance that cannot be planned runs on
    /// the fallback: hopperd's, the last plan's u_FF held.
    fn plan_stance(&mut self, state: &PlantState) -> Result<(), ClosedLoopError> {
        let hop = self.hops.len();
        // The ground under the foot: as read, raised by the pad's sink learned so far.
        let detected_ground_m = state.ground_m;
        let state = &PlantState {
            ground_m: self
                .footing
                .map_or(state.ground_m, |f| f.ground_m(state.ground_m)),
            ..*state
        };
        let at_touchdown = StanceStats {
            ground_m: state.ground_m,
            detected_ground_m,
            touchdown_theta: [state.theta_rad, state.dtheta_rad_per_s],
            ..StanceStats::default()
        };
        let g_m_per_s2 = self.robot.plant().params().g_m_per_s2;
        let fallen_from_m = fallen_from_m(state.hip_y_m, state.hip_dy_m_per_s, g_m_per_s2);
        let target_m = self.aimed_target_m(self.schedule[hop], state.ground_m, fallen_from_m);
        let plan = match self.ctl().plan(state, target_m) {
            Ok(plan) => plan,
            Err(_) if self.robot.is_realistic() => {
                let stats = StanceStats {
                    planned_target_m: self.schedule[hop],
                    u_ff_a: self.last_u_ff_a,
                    predicted_apex_m: f64::NAN,
                    fallback: true,
                    ..at_touchdown
                };
                self.begin_stance(state, stats, None);
                return Ok(());
            }
            Err(source) => return Err(ClosedLoopError::Plan { hop, source }),
        };
        self.observer_takes_the_plans_model();
        let p = &plan.plan;
        self.last_u_ff_a = p.u_ff_a;
        let stats = StanceStats {
            planned_target_m: plan.planned_target_m,
            u_ff_a: p.u_ff_a,
            predicted_apex_m: p.predicted_apex_m,
            reach: Some(p.reach),
            planned_liftoff_dl_m_per_s: p.solution().liftoff_velocity_m_s(),
            ..at_touchdown
        };
        self.begin_stance(state, stats, Some(plan));
        Ok(())
    }

    /// When identifying, the observer predicts on the belief a stance is planned on from the
    /// sample after it on, as hopperd's takes the parameters the plan carries; not from the
    /// apex the estimate is adopted at: with the look-ahead the observer's flight prediction
    /// depends on the carriage's friction, and the stack's FF+EFL then missed by 0.9 pp more.
    fn observer_takes_the_plans_model(&mut self) {
        let (Some(i), Some(o)) = (self.ident.as_ref(), self.observer.as_mut()) else {
            return;
        };
        if let Some(c) = i.current.as_ref() {
            o.set_model(*c.efl().model());
        }
    }

    /// The receding FF's re-solve, when one is due at `t_s`: from the `measured` state, on the
    /// ground and towards the target of the stance's first plan. A re-solve that fails keeps
    /// the plan in force (hopperd keeps the last valid plan too).
    fn replan(&mut self, t_s: f64, measured: &PlantState) {
        let Some((ground_m, target_m)) = self.replan_due(t_s) else {
            return;
        };
        let LoopController::OneD(c) = self.ctl() else {
            return;
        };
        let Ok(p) = c.on_touchdown(&leg_state(measured), ground_m, target_m) else {
            return;
        };
        if let (Stage::Stance { t_plan_s, .. }, Some(plan)) = (&mut self.stage, &mut self.plan) {
            *t_plan_s = t_s;
            self.last_u_ff_a = p.u_ff_a;
            self.stance.u_ff_a = p.u_ff_a;
            plan.plan = p;
        }
    }

    /// The ground and target of the plan in force when a receding re-solve is due at `t_s`.
    fn replan_due(&self, t_s: f64) -> Option<(f64, f64)> {
        let Replan::Receding(schedule) = self.replan else {
            return None;
        };
        let (
            Stage::Stance {
                t_plan_s,
                t_touchdown_s,
                lifted_off: false,
            },
            Some(plan),
        ) = (&self.stage, &self.plan)
        else {
            return None;
        };
        let cycles = |d_s: f64| (d_s / self.dt_s).round().max(0.0) as u64;
        // The plan's span as hopper/plan's table has it (its last sample).
        let plan_cycles = samples_for(plan.plan.stance_time_s(), self.dt_s) as u64 - 1;
        let due = schedule.in_cycles(self.dt_s).due(
            cycles(t_s - t_touchdown_s),
            cycles(t_s - t_plan_s),
            plan_cycles,
        );
        due.then_some((plan.plan.ground_m, plan.planned_target_m))
    }

    /// Into stance at `state` under `plan` (`None`: the fallback), the stance's record begun.
    fn begin_stance(&mut self, state: &PlantState, stats: StanceStats, plan: Option<PlanarPlan>) {
        self.stance = stats;
        self.plan = plan;
        self.stage = Stage::Stance {
            t_plan_s: state.t_s,
            t_touchdown_s: state.t_s,
            lifted_off: false,
        };
    }

    fn count(&mut self, c: &CurrentCommand, state: &PlantState) {
        let s = &mut self.stance;
        s.sum_a += c.u_a;
        s.max_a = s.max_a.max(c.u_a);
        s.samples += 1;
        s.saturated += usize::from(c.saturated);
        s.takeoff_theta = [state.theta_rad, state.dtheta_rad_per_s];
    }

    /// The actuator's current as the controller knows it: the observer's estimate when there is
    /// one, else the lag model of the commands sent (hopperd's cycle does the same).
    fn actuator_current_a(&self) -> f64 {
        match &self.observer {
            Some(o) => o.current_a(),
            None => self.command_lag.current_a(),
        }
    }

    /// The measured state with La, L, their rates and the hip's from the observer, if there is
    /// one, in the phase the controller has just decided on.
    fn observe(&mut self, measured: PlantState) -> PlantState {
        let Some(o) = self.observer.as_mut() else {
            return measured;
        };
        let stance = match self.stage {
            Stage::Flight { touched_down } => touched_down,
            Stage::Stance { lifted_off, .. } => !lifted_off,
            Stage::Rising => false,
        };
        // Corrected only with the estimates that are new, as hopperd's observer is: a lost
        // frame repeats the last position, and correcting with it pulls the estimate back
        // (1.8 mm at touchdown speed, 0.7 m/s on the rate with the swept gains).
        let fresh = self.robot.fresh_estimates();
        let seen = o.update_after(&reading(&measured), fresh, 1, self.last_u_a, stance);
        PlantState {
            la_m: seen.leg.la_m,
            dla_m_per_s: seen.leg.dla_m_per_s,
            l_m: seen.leg.l_m,
            dl_m_per_s: seen.leg.dl_m_per_s,
            hip_y_m: seen.hip_y_m,
            hip_dy_m_per_s: seen.hip_dy_m_per_s,
            ..measured
        }
    }

    /// With [`Detection::Compression`]: touchdown and lift-off from the compression measured at
    /// this sample, as hopperd's phase machine decides them.
    fn detect(&mut self) {
        let Detection::Compression {
            touchdown_m,
            liftoff_m,
        } = self.detection
        else {
            return;
        };
        let c = self.robot.measured_compression_m();
        match &mut self.stage {
            Stage::Flight { touched_down } => *touched_down = c > touchdown_m,
            Stage::Stance { lifted_off, .. } => *lifted_off |= c < liftoff_m,
            Stage::Rising => {}
        }
    }

    fn on_event(&mut self, event: PlantEvent) {
        let by_events = self.detection == Detection::PlantEvents;
        match event {
            PlantEvent::Touchdown { t_s, .. } => {
                self.last_event_t_s = t_s;
                if let (Stage::Flight { touched_down }, true) = (&mut self.stage, by_events) {
                    *touched_down = true;
                }
            }
            PlantEvent::Liftoff { t_s, dl_m_per_s } => {
                self.last_event_t_s = t_s;
                self.since_apex.liftoff_dl_m_per_s = dl_m_per_s;
                if let (Stage::Stance { lifted_off, .. }, true) = (&mut self.stage, by_events) {
                    *lifted_off = true;
                }
            }
            PlantEvent::Apex { t_s, height_m } => {
                self.last_event_t_s = t_s;
                // A lift-off and its apex inside one period leave the stage at Stance.
                if matches!(self.stage, Stage::Rising | Stage::Stance { .. }) {
                    self.record(height_m);
                    // The controller's apex is the next sample's height, as hopperd's apex
                    // event (which hopper-planner learns from) has the first sample past it.
                    self.apex_pending = true;
                    self.adopt_estimate();
                    self.stage = Stage::Flight {
                        touched_down: false,
                    };
                }
            }
        }
    }

    /// The apex to plan a stance to, on `ground_m`, for the schedule's `target_m`: the target
    /// itself, or with the apex trim where the learned miss model lands it on the target.
    /// The hop's touchdown state fell from `fallen_from_m` (where the first hop started).
    fn aimed_target_m(&mut self, target_m: f64, ground_m: f64, fallen_from_m: f64) -> f64 {
        let hop = self.hops.len() as u64;
        self.trim.as_mut().map_or(target_m, |t| {
            t.aim_m(hop, target_m, ground_m, fallen_from_m)
        })
    }

    /// The hop ends at an apex the controller measures as `measured_apex_m`: the trim learns
    /// from the stance's aim, and the next hop starts from there.
    fn learn_apex(&mut self, measured_apex_m: f64) {
        // The hop just recorded is the one whose stance was aimed.
        let hop = self.hops.len().saturating_sub(1) as u64;
        if let Some(t) = self.trim.as_mut() {
            t.on_apex(hop, measured_apex_m);
        }
    }

    fn record(&mut self, achieved_apex_m: f64) {
        let (s, h) = (self.stance, self.since_apex);
        let desired_apex_m = self.schedule[self.hops.len()];
        let l0_m = self.robot.plant().params().l0_m;
        let mean = |sum: f64, n: usize| if n > 0 { sum / n as f64 } else { 0.0 };
        let planar = self.robot.plant().is_planar().then_some(PlanarHop {
            planned_target_m: s.planned_target_m,
            touchdown_theta_rad: s.touchdown_theta[0],
            touchdown_dtheta_rad_per_s: s.touchdown_theta[1],
            takeoff_theta_rad: s.takeoff_theta[0],
            takeoff_dtheta_rad_per_s: s.takeoff_theta[1],
            mean_forward_speed_m_per_s: mean(h.sum_dx_m_per_s, h.samples),
            planned_liftoff_dl_m_per_s: s.planned_liftoff_dl_m_per_s,
            liftoff_dl_m_per_s: h.liftoff_dl_m_per_s,
        });
        self.hops.push(HopRecord {
            desired_apex_m,
            achieved_apex_m,
            clearance_m: desired_apex_m - (s.ground_m + l0_m),
            ground_m: s.ground_m,
            u_ff_a: s.u_ff_a,
            predicted_apex_m: s.predicted_apex_m,
            reach: s.reach.unwrap_or(Reach::Reached),
            mean_current_a: mean(s.sum_a, s.samples),
            max_current_a: s.max_a,
            saturated_samples: s.saturated,
            stance_samples: s.samples,
            fallback: s.fallback,
            planar,
        });
        self.since_apex = SinceApex::default();
    }

    /// The hopper no longer hops: this and every later hop "reach" ground + L0. Returns the hop
    /// it stalled at.
    fn stall(&mut self, ground_m: f64) -> usize {
        let stalled_at = self.hops.len();
        let l0_m = self.robot.plant().params().l0_m;
        while self.hops.len() < self.schedule.len() {
            self.stance.ground_m = ground_m;
            self.record(ground_m + l0_m);
            if let Some(h) = self.hops.last_mut() {
                h.mean_current_a = 0.0;
                h.max_current_a = 0.0;
            }
        }
        stalled_at
    }
}

/// The encoders' positions in a measured state (L = L0 in flight).
fn reading(s: &PlantState) -> Reading {
    Reading {
        la_m: s.la_m,
        l_m: s.l_m,
        hip_y_m: s.hip_y_m,
    }
}

/// [La, L, L̇a, L̇]: what the 1D controller measures.
fn leg_state(s: &PlantState) -> StanceState {
    StanceState {
        la_m: s.la_m,
        l_m: s.l_m,
        dla_m_per_s: s.dla_m_per_s,
        dl_m_per_s: s.dl_m_per_s,
    }
}

fn stance_state_2d(s: &PlantState) -> StanceState2d {
    StanceState2d::from_leg(&leg_state(s), s.theta_rad, s.dtheta_rad_per_s)
}

fn flight_state(s: &PlantState) -> FlightState {
    FlightState {
        x_m: s.hip_x_m,
        y_m: s.hip_y_m,
        theta_rad: s.theta_rad,
        la_m: s.la_m,
        dx_m_per_s: s.hip_dx_m_per_s,
        dy_m_per_s: s.hip_dy_m_per_s,
        dtheta_rad_per_s: s.dtheta_rad_per_s,
        dla_m_per_s: s.dla_m_per_s,
    }
}
