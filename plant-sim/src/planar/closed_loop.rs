//! The in-process planar closed loop: the planar plant at its own fine step, the
//! [`PlanarController`] sampled every control period (zero-order hold on the current and the hip
//! torque), over an apex schedule on seeded terrain; the apex metrics as in 1D
//! ([`crate::closed_loop`], MODEL.md §5), plus the touchdown and take-off angles and the speed.

use control::controller::CurrentCommand;
use control::planar::controller::{PlanarController, PlanarPlan};
use control::planar::{FlightState, PlanarParams, StanceState2d};

use super::plant::{PlanarPlant, PlanarStart, PlanarState};
use crate::closed_loop::{ClosedLoopError, MAX_PHASE_TIME_S};
use crate::modes::Phase;
use crate::plant::PlantEvent;
use crate::terrain::Terrain;

/// How the loop runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarLoopSettings {
    pub control_period_s: f64,
    pub start: PlanarStart,
    pub terrain: Terrain,
}

/// One hop: the stance on ground i and the apex after it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarHop {
    pub desired_apex_m: f64,
    pub achieved_apex_m: f64,
    /// h_des − (ground + L0), as in 1D.
    pub clearance_m: f64,
    pub ground_m: f64,
    /// The apex the 1D planner aimed at (h_des, or the corrected target).
    pub planned_target_m: f64,
    pub u_ff_a: f64,
    pub mean_current_a: f64,
    pub max_current_a: f64,
    /// Leg angle and its rate at the first stance sample (what the controller planned from).
    pub touchdown_theta_rad: f64,
    pub touchdown_dtheta_rad_per_s: f64,
    /// Leg angle and rate at lift-off (the last stance sample).
    pub takeoff_theta_rad: f64,
    pub takeoff_dtheta_rad_per_s: f64,
    /// Mean forward hip speed over the hop (from the previous apex to this one).
    pub mean_forward_speed_m_per_s: f64,
    /// L̇ just before lift-off: planned (the 1D plan) and in the plant.
    pub planned_liftoff_dl_m_per_s: f64,
    pub liftoff_dl_m_per_s: f64,
}

impl PlanarHop {
    pub fn relative_error(&self) -> f64 {
        (self.achieved_apex_m - self.desired_apex_m) / self.clearance_m
    }
}

/// The hops of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanarRun {
    pub hops: Vec<PlanarHop>,
    /// Set if the run ended early at this hop (stopped hopping or fell); later hops are missing.
    pub stopped_at: Option<usize>,
}

impl PlanarRun {
    /// AE of MODEL.md §5 in percent.
    pub fn ae_pct(&self) -> f64 {
        ae_pct(self.hops.iter().map(PlanarHop::relative_error))
    }

    /// Mean of the signed relative errors, in percent: the steady offset of Fig. 13.
    pub fn mean_error_pct(&self) -> f64 {
        let n = self.hops.len().max(1) as f64;
        100.0 * self.hops.iter().map(PlanarHop::relative_error).sum::<f64>() / n
    }

    /// Mean of the per-hop mean stance currents.
    pub fn mean_current_a(&self) -> f64 {
        let n = self.hops.len().max(1) as f64;
        self.hops.iter().map(|h| h.mean_current_a).sum::<f64>() / n
    }

    /// Mean forward hip speed over the run.
    pub fn mean_forward_speed_m_per_s(&self) -> f64 {
        let n = self.hops.len().max(1) as f64;
        self.hops
            .iter()
            .map(|h| h.mean_forward_speed_m_per_s)
            .sum::<f64>()
            / n
    }
}

/// AE in percent of relative errors.
pub fn ae_pct(errors: impl Iterator<Item = f64>) -> f64 {
    let (sum, n) = errors.fold((0.0, 0usize), |(s, n), e| (s + e.abs(), n + 1));
    if n == 0 { 0.0 } else { 100.0 * sum / n as f64 }
}

/// One control sample, for traces.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarSample {
    pub hop: usize,
    pub state: PlanarState,
    pub command: CurrentCommand,
    pub tau_n_m: f64,
}

/// The run over `schedule` (desired apex of each hop, world frame).
pub fn run_planar_schedule(
    plant_params: &PlanarParams,
    controller: &PlanarController,
    schedule: &[f64],
    settings: &PlanarLoopSettings,
    trace: &mut dyn FnMut(&PlanarSample),
) -> Result<PlanarRun, ClosedLoopError> {
    let dt = settings.control_period_s;
    if !(dt.is_finite() && dt > 0.0) {
        return Err(ClosedLoopError::Input {
            what: "control_period_s",
            value: dt,
            rule: "finite and > 0",
        });
    }
    if schedule.is_empty() {
        return Err(ClosedLoopError::EmptySchedule);
    }
    let plant = PlanarPlant::new(*plant_params, settings.terrain, settings.start)?;
    let mut run = Run {
        plant,
        controller,
        schedule,
        dt_s: dt,
        stage: Stage::Flight,
        touched_down: false,
        lifted_off: false,
        plan: None,
        hops: Vec::with_capacity(schedule.len()),
        hop: HopStats::default(),
        last_event_t_s: 0.0,
    };
    let stopped_at = run.run(trace)?;
    Ok(PlanarRun {
        hops: run.hops,
        stopped_at,
    })
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Stage {
    Flight,
    Stance { t_plan_s: f64 },
    Rising,
}

#[derive(Debug, Clone, Copy, Default)]
struct HopStats {
    ground_m: f64,
    planned_target_m: f64,
    u_ff_a: f64,
    sum_a: f64,
    max_a: f64,
    samples: usize,
    td_theta: f64,
    td_dtheta: f64,
    to_theta: f64,
    to_dtheta: f64,
    sum_dx: f64,
    dx_samples: usize,
    planned_dl: f64,
    liftoff_dl: f64,
}

struct Run<'a> {
    plant: PlanarPlant,
    controller: &'a PlanarController,
    schedule: &'a [f64],
    dt_s: f64,
    stage: Stage,
    touched_down: bool,
    lifted_off: bool,
    plan: Option<PlanarPlan>,
    hops: Vec<PlanarHop>,
    hop: HopStats,
    last_event_t_s: f64,
}

impl Run<'_> {
    fn run(
        &mut self,
        trace: &mut dyn FnMut(&PlanarSample),
    ) -> Result<Option<usize>, ClosedLoopError> {
        while self.hops.len() < self.schedule.len() {
            let state = self.plant.state();
            if state.t_s - self.last_event_t_s > MAX_PHASE_TIME_S {
                return Ok(Some(self.hops.len()));
            }
            let (command, tau) = self.sample(&state)?;
            trace(&PlanarSample {
                hop: self.hops.len(),
                state,
                command,
                tau_n_m: tau,
            });
            let t_before = state.t_s;
            let report = self.plant.advance(command.u_a, tau, self.dt_s);
            if let Some(e) = report.rejected {
                return Err(e.into());
            }
            for event in report.events() {
                self.on_event(event);
            }
            // A fallen leg, or a plant that no longer advances (a Zeno cascade cut by the
            // work budget every period), ends the run.
            if report.fallen || self.plant.state().t_s <= t_before {
                return Ok(Some(self.hops.len()));
            }
        }
        Ok(None)
    }

    fn sample(&mut self, s: &PlanarState) -> Result<(CurrentCommand, f64), ClosedLoopError> {
        let hop = self.hops.len();
        if self.stage == Stage::Flight && self.touched_down && s.phase == Phase::Stance {
            self.touched_down = false;
            let x = stance_state(s);
            let plan = self
                .controller
                .on_touchdown(&x, s.ground_m, self.schedule[hop])
                .map_err(|source| ClosedLoopError::Plan { hop, source })?;
            self.hop.ground_m = s.ground_m;
            self.hop.planned_target_m = plan.planned_target_m;
            self.hop.u_ff_a = plan.plan.u_ff_a;
            self.hop.td_theta = s.theta_rad;
            self.hop.td_dtheta = s.dtheta_rad_per_s;
            self.hop.planned_dl = plan.plan.solution().liftoff_velocity_m_s();
            self.plan = Some(plan);
            self.stage = Stage::Stance { t_plan_s: s.t_s };
        }
        if matches!(self.stage, Stage::Stance { .. }) && self.lifted_off {
            self.stage = Stage::Rising;
        }
        self.hop.sum_dx += s.hip_dx_m_per_s;
        self.hop.dx_samples += 1;
        match (self.stage, &self.plan) {
            (Stage::Stance { t_plan_s }, Some(plan)) if s.phase == Phase::Stance => {
                let (c, tau) =
                    self.controller
                        .stance_command(plan, s.t_s - t_plan_s, &stance_state(s));
                self.hop.sum_a += c.u_a;
                self.hop.max_a = self.hop.max_a.max(c.u_a);
                self.hop.samples += 1;
                self.hop.to_theta = s.theta_rad;
                self.hop.to_dtheta = s.dtheta_rad_per_s;
                Ok((c, tau))
            }
            _ => Ok(self.controller.flight_command(&flight_state(s))),
        }
    }

    fn on_event(&mut self, event: PlantEvent) {
        match event {
            PlantEvent::Touchdown { t_s, .. } => {
                self.last_event_t_s = t_s;
                self.touched_down = true;
                self.lifted_off = false;
            }
            PlantEvent::Liftoff { t_s, dl_m_per_s } => {
                self.last_event_t_s = t_s;
                self.hop.liftoff_dl = dl_m_per_s;
                self.lifted_off = true;
            }
            PlantEvent::Apex { t_s, height_m } => {
                self.last_event_t_s = t_s;
                if matches!(self.stage, Stage::Rising | Stage::Stance { .. }) {
                    self.record(height_m);
                    self.stage = Stage::Flight;
                    self.lifted_off = false;
                }
            }
        }
    }

    fn record(&mut self, achieved_apex_m: f64) {
        let h = self.hop;
        let desired_apex_m = self.schedule[self.hops.len()];
        let l0_m = self.plant.params().model.l0_m;
        let mean = |sum: f64, n: usize| if n > 0 { sum / n as f64 } else { 0.0 };
        self.hops.push(PlanarHop {
            desired_apex_m,
            achieved_apex_m,
            clearance_m: desired_apex_m - (h.ground_m + l0_m),
            ground_m: h.ground_m,
            planned_target_m: h.planned_target_m,
            u_ff_a: h.u_ff_a,
            mean_current_a: mean(h.sum_a, h.samples),
            max_current_a: h.max_a,
            touchdown_theta_rad: h.td_theta,
            touchdown_dtheta_rad_per_s: h.td_dtheta,
            takeoff_theta_rad: h.to_theta,
            takeoff_dtheta_rad_per_s: h.to_dtheta,
            mean_forward_speed_m_per_s: mean(h.sum_dx, h.dx_samples),
            planned_liftoff_dl_m_per_s: h.planned_dl,
            liftoff_dl_m_per_s: h.liftoff_dl,
        });
        self.hop = HopStats::default();
    }
}

fn stance_state(s: &PlanarState) -> StanceState2d {
    StanceState2d {
        la_m: s.la_m,
        l_m: s.l_m,
        theta_rad: s.theta_rad,
        dla_m_per_s: s.dla_m_per_s,
        dl_m_per_s: s.dl_m_per_s,
        dtheta_rad_per_s: s.dtheta_rad_per_s,
    }
}

fn flight_state(s: &PlanarState) -> FlightState {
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
