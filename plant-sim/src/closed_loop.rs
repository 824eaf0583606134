//! The in-process closed loop: the numeric plant at its own fine step, a [`Controller`] sampled
//! every control period with zero-order hold, and the apex metrics of MODEL.md §5.
//!
//! The controller only sees what a real one would: the measured state at each sample. A
//! touchdown (or lift-off) inside a period is acted on at the next sample, where the controller
//! plans from the state measured there. The controller's parameters are its own (inside the
//! [`Controller`]); the plant's are given separately.

use control::ModelParams;
use control::controller::{Controller, ControllerError, ControllerKind, CurrentCommand};
use control::ff::{FfPlan, Reach};
use control::stance::StanceState;
use thiserror::Error;

use crate::error::PlantError;
use crate::plant::{Plant, PlantEvent, PlantState};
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
    #[error("closed loop: plant: {0}")]
    Plant(#[from] PlantError),
    #[error("closed loop: hop {hop}: the controller could not plan: {source}")]
    Plan { hop: usize, source: ControllerError },
}

/// How the loop runs, apart from the two parameter sets.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopSettings {
    /// Controller sample period (zero-order hold), normally 1 ms.
    pub control_period_s: f64,
    /// World-frame hip height of the apex the run starts from.
    pub start_apex_m: f64,
    pub terrain: Terrain,
}

/// One hop: the stance on ground i and the apex after it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HopRecord {
    pub desired_apex_m: f64,
    pub achieved_apex_m: f64,
    /// h_des − (ground + L0): the normaliser of AE and SSE.
    pub clearance_m: f64,
    /// Ground under this hop's stance.
    pub ground_m: f64,
    pub u_ff_a: f64,
    /// The believed model's apex for the plan.
    pub predicted_apex_m: f64,
    pub reach: Reach,
    /// Commanded current over the stance samples.
    pub mean_current_a: f64,
    pub max_current_a: f64,
    /// Samples whose command was clamped to the limits.
    pub saturated_samples: usize,
    pub stance_samples: usize,
}

impl HopRecord {
    /// (h − h_des)/clearance.
    pub fn relative_error(&self) -> f64 {
        (self.achieved_apex_m - self.desired_apex_m) / self.clearance_m
    }
}

/// The hops of a run and its metrics.
#[derive(Debug, Clone, PartialEq)]
pub struct RunResult {
    pub kind: ControllerKind,
    pub hops: Vec<HopRecord>,
    /// Set if the hopper stopped hopping (no lift-off) at this hop: that hop and every later one
    /// are recorded with the hip at ground + L0 as the achieved apex and no current.
    pub stalled_at: Option<usize>,
}

impl RunResult {
    /// AE of MODEL.md §5: mean |h − h_des|/clearance, in percent.
    pub fn ae_pct(&self) -> f64 {
        if self.hops.is_empty() {
            return 0.0;
        }
        let sum: f64 = self.hops.iter().map(|h| h.relative_error().abs()).sum();
        100.0 * sum / self.hops.len() as f64
    }

    /// SSE of MODEL.md §5: Σ ((h − h_des)/clearance)².
    pub fn sse(&self) -> f64 {
        self.hops.iter().map(|h| h.relative_error().powi(2)).sum()
    }

    /// Mean of the per-hop mean stance currents.
    pub fn mean_current_a(&self) -> f64 {
        if self.hops.is_empty() {
            return 0.0;
        }
        self.hops.iter().map(|h| h.mean_current_a).sum::<f64>() / self.hops.len() as f64
    }

    pub fn max_current_a(&self) -> f64 {
        self.hops
            .iter()
            .map(|h| h.max_current_a)
            .fold(0.0, f64::max)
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

/// The apex-tracking run: the plant on `plant_params`, `controller` (with its believed
/// parameters) aiming at `schedule[i]` for the apex after stance i.
pub fn run_apex_schedule(
    plant_params: &ModelParams,
    controller: &Controller,
    schedule: &[f64],
    settings: &LoopSettings,
) -> Result<RunResult, ClosedLoopError> {
    run_apex_schedule_traced(plant_params, controller, schedule, settings, &mut |_| {})
}

/// [`run_apex_schedule`] that also hands every control sample to `trace`.
pub fn run_apex_schedule_traced(
    plant_params: &ModelParams,
    controller: &Controller,
    schedule: &[f64],
    settings: &LoopSettings,
    trace: &mut dyn FnMut(&Sample),
) -> Result<RunResult, ClosedLoopError> {
    validate(schedule, settings)?;
    let plant = Plant::new(*plant_params, settings.terrain, settings.start_apex_m)?;
    let mut run = Run {
        plant,
        controller,
        schedule,
        dt_s: settings.control_period_s,
        stage: Stage::Flight {
            touched_down: false,
        },
        plan: None,
        hops: Vec::with_capacity(schedule.len()),
        stance: StanceStats::default(),
        last_event_t_s: 0.0,
    };
    let stalled_at = run.run(trace)?;
    Ok(RunResult {
        kind: controller.kind(),
        hops: run.hops,
        stalled_at,
    })
}

fn validate(schedule: &[f64], s: &LoopSettings) -> Result<(), ClosedLoopError> {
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
    Ok(())
}

/// Where the controller thinks the hopper is.
enum Stage {
    /// In flight; `touched_down` once the plant reported a touchdown not yet acted on.
    Flight { touched_down: bool },
    /// In stance under the run's plan (made at `t_plan_s`); `lifted_off` once the plant reported it.
    Stance { t_plan_s: f64, lifted_off: bool },
    /// Lifted off, waiting for the apex that ends the hop.
    Rising,
}

/// Current statistics of the stance in progress and what the hop record needs from it.
#[derive(Debug, Clone, Copy, Default)]
struct StanceStats {
    ground_m: f64,
    u_ff_a: f64,
    predicted_apex_m: f64,
    reach: Option<Reach>,
    sum_a: f64,
    max_a: f64,
    samples: usize,
    saturated: usize,
}

struct Run<'a> {
    plant: Plant,
    controller: &'a Controller,
    schedule: &'a [f64],
    dt_s: f64,
    stage: Stage,
    /// The plan of the stance in progress (kept out of `Stage`: it is large).
    plan: Option<FfPlan>,
    hops: Vec<HopRecord>,
    stance: StanceStats,
    last_event_t_s: f64,
}

impl Run<'_> {
    /// Runs until every hop of the schedule is recorded; returns the hop it stalled at, if any.
    fn run(&mut self, trace: &mut dyn FnMut(&Sample)) -> Result<Option<usize>, ClosedLoopError> {
        while self.hops.len() < self.schedule.len() {
            let state = self.plant.state();
            if state.t_s - self.last_event_t_s > MAX_PHASE_TIME_S {
                let hop = self.hops.len();
                self.fill_stalled(state.ground_m);
                return Ok(Some(hop));
            }
            let (command, reference) = self.sample(&state)?;
            trace(&Sample {
                hop: self.hops.len(),
                state,
                reference,
                command,
            });
            let report = self.plant.advance(command.u_a, self.dt_s);
            if let Some(e) = report.rejected {
                return Err(e.into());
            }
            for event in report.events() {
                self.on_event(event);
            }
        }
        Ok(None)
    }

    /// The controller's work at one sample: act on a detected touchdown or lift-off, command.
    fn sample(
        &mut self,
        state: &PlantState,
    ) -> Result<(CurrentCommand, Option<SampleReference>), ClosedLoopError> {
        let hop = self.hops.len();
        if let Stage::Flight { touched_down: true } = self.stage {
            let x = stance_state(state);
            let plan = self
                .controller
                .on_touchdown(&x, state.ground_m, self.schedule[hop])
                .map_err(|source| ClosedLoopError::Plan { hop, source })?;
            self.stance = StanceStats {
                ground_m: state.ground_m,
                u_ff_a: plan.u_ff_a,
                predicted_apex_m: plan.predicted_apex_m,
                reach: Some(plan.reach),
                ..StanceStats::default()
            };
            self.plan = Some(plan);
            self.stage = Stage::Stance {
                t_plan_s: state.t_s,
                lifted_off: false,
            };
        }
        if let Stage::Stance {
            lifted_off: true, ..
        } = self.stage
        {
            self.stage = Stage::Rising;
        }
        match (&self.stage, &self.plan) {
            (Stage::Stance { t_plan_s, .. }, Some(plan)) => {
                let t_s = state.t_s - t_plan_s;
                let c = self.controller.command(plan, t_s, &stance_state(state));
                let reference = SampleReference {
                    derivatives: plan.reference_at(t_s).derivatives,
                    t_since_plan_s: t_s,
                    state: plan.reference_state_at(t_s),
                };
                self.count(&c);
                Ok((c, Some(reference)))
            }
            _ => Ok((self.controller.flight_command(), None)),
        }
    }

    fn count(&mut self, c: &CurrentCommand) {
        let s = &mut self.stance;
        s.sum_a += c.u_a;
        s.max_a = s.max_a.max(c.u_a);
        s.samples += 1;
        s.saturated += usize::from(c.saturated);
    }

    fn on_event(&mut self, event: PlantEvent) {
        match event {
            PlantEvent::Touchdown { t_s, .. } => {
                self.last_event_t_s = t_s;
                if let Stage::Flight { touched_down } = &mut self.stage {
                    *touched_down = true;
                }
            }
            PlantEvent::Liftoff { t_s, .. } => {
                self.last_event_t_s = t_s;
                if let Stage::Stance { lifted_off, .. } = &mut self.stage {
                    *lifted_off = true;
                }
            }
            PlantEvent::Apex { t_s, height_m } => {
                self.last_event_t_s = t_s;
                // A lift-off and its apex inside one period leave the stage at Stance.
                if matches!(self.stage, Stage::Rising | Stage::Stance { .. }) {
                    self.record(height_m);
                    self.stage = Stage::Flight {
                        touched_down: false,
                    };
                }
            }
        }
    }

    fn record(&mut self, achieved_apex_m: f64) {
        let s = self.stance;
        let desired_apex_m = self.schedule[self.hops.len()];
        let l0_m = self.plant.params().l0_m;
        self.hops.push(HopRecord {
            desired_apex_m,
            achieved_apex_m,
            clearance_m: desired_apex_m - (s.ground_m + l0_m),
            ground_m: s.ground_m,
            u_ff_a: s.u_ff_a,
            predicted_apex_m: s.predicted_apex_m,
            reach: s.reach.unwrap_or(Reach::Reached),
            mean_current_a: if s.samples > 0 {
                s.sum_a / s.samples as f64
            } else {
                0.0
            },
            max_current_a: s.max_a,
            saturated_samples: s.saturated,
            stance_samples: s.samples,
        });
    }

    /// The hopper no longer hops: this and every later hop "reach" ground + L0.
    fn fill_stalled(&mut self, ground_m: f64) {
        let l0_m = self.plant.params().l0_m;
        while self.hops.len() < self.schedule.len() {
            self.stance.ground_m = ground_m;
            self.record(ground_m + l0_m);
            if let Some(h) = self.hops.last_mut() {
                h.mean_current_a = 0.0;
                h.max_current_a = 0.0;
            }
        }
    }
}

fn stance_state(s: &PlantState) -> StanceState {
    StanceState {
        la_m: s.la_m,
        l_m: s.l_m,
        dla_m_per_s: s.dla_m_per_s,
        dl_m_per_s: s.dl_m_per_s,
    }
}
