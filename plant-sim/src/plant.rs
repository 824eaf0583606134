//! The hybrid plant for closed-loop use: the controller holds a current for one control period,
//! the plant integrates it with its internal fine step and reports the events of the period.

use control::ModelParams;

use crate::dynamics::{DLA, DY, LA, Y, validate_params};
use crate::energy::EnergyAccount;
use crate::error::{PlantError, check_input};
use crate::hybrid::{DEFAULT_STEP_S, Fired, Hybrid};
use crate::modes::{CarriageMode, LegMode, Phase};
use crate::terrain::Terrain;

/// What the plant reports about its state (all SI, world frame where not said otherwise).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantState {
    pub t_s: f64,
    pub phase: Phase,
    pub hip_y_m: f64,
    pub hip_dy_m_per_s: f64,
    pub la_m: f64,
    pub dla_m_per_s: f64,
    /// Hip height above the ground under the foot in stance; L0 in flight.
    pub l_m: f64,
    /// L̇ in stance; 0 in flight.
    pub dl_m_per_s: f64,
    /// Ground of the current step (see `step`).
    pub ground_m: f64,
    /// Step `i` is the descent onto ground i, stance i and the rise to the following apex; the
    /// step index advances at each apex after a stance.
    pub step: usize,
    pub carriage: CarriageMode,
    /// `None` in flight (the rod rests on its extension stop).
    pub leg: Option<LegMode>,
}

/// An event of the hybrid plant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PlantEvent {
    /// The foot reached the ground `ground_m`.
    Touchdown { t_s: f64, ground_m: f64 },
    /// The rod hit its stop; `dl_m_per_s` is L̇ just before (the hip keeps ms/(ms+mf) of it).
    Liftoff { t_s: f64, dl_m_per_s: f64 },
    /// Top of flight, hip height in the world frame. Reported after a stance only (not for the
    /// starting apex). At this event the foot moves over the next step: `state().ground_m` is
    /// already the next step's ground, so the apex clearance (MODEL.md §2.9) must use the ground of
    /// the preceding `Touchdown`.
    Apex { t_s: f64, height_m: f64 },
}

/// Capacity of the event list of one `advance` (a control period holds at most a few events).
pub const MAX_EVENTS_PER_STEP: usize = 8;

/// The events of one `advance`, in time order, in a fixed-capacity list (no allocation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepReport {
    events: [Option<PlantEvent>; MAX_EVENTS_PER_STEP],
    len: usize,
    /// Events that did not fit (only with very long `dt_s`); they happened but are not listed.
    pub dropped: usize,
    /// Set when the inputs of `advance` were rejected; the plant did not move.
    pub rejected: Option<PlantError>,
}

impl StepReport {
    fn empty() -> StepReport {
        StepReport {
            events: [None; MAX_EVENTS_PER_STEP],
            len: 0,
            dropped: 0,
            rejected: None,
        }
    }

    fn push(&mut self, e: PlantEvent) {
        if self.len < MAX_EVENTS_PER_STEP {
            self.events[self.len] = Some(e);
            self.len += 1;
        } else {
            self.dropped += 1;
        }
    }

    pub fn events(&self) -> impl Iterator<Item = PlantEvent> + '_ {
        self.events[..self.len].iter().flatten().copied()
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

/// The 1D hopper plant on terrain, started at an apex in flight with the carriage home.
#[derive(Debug, Clone)]
pub struct Plant {
    sim: Hybrid,
    terrain: Terrain,
    step: usize,
}

impl Plant {
    /// `start_apex_m` is the world-frame hip height of the starting apex; it must lie above the
    /// first step's ground + L0.
    pub fn new(
        params: ModelParams,
        terrain: Terrain,
        start_apex_m: f64,
    ) -> Result<Plant, PlantError> {
        Plant::with_step(params, terrain, start_apex_m, DEFAULT_STEP_S)
    }

    /// `new` with an explicit internal RK4 step.
    pub fn with_step(
        params: ModelParams,
        terrain: Terrain,
        start_apex_m: f64,
        step_s: f64,
    ) -> Result<Plant, PlantError> {
        validate_params(&params)?;
        check_input("step_s", step_s, step_s > 0.0, "must be finite and > 0")?;
        let ground = terrain.ground_m(0);
        let clears = start_apex_m > ground + params.l0_m;
        check_input(
            "start_apex_m",
            start_apex_m,
            clears,
            "must be above ground(0) + l0_m",
        )?;
        let sim = Hybrid::at_apex(params, start_apex_m, ground, step_s);
        Ok(Plant {
            sim,
            terrain,
            step: 0,
        })
    }

    /// Holds `u_a` for `dt_s` (zero-order hold) and integrates. Non-finite `u_a` or a `dt_s` that
    /// is not finite and > 0 is rejected (`StepReport::rejected`) and the plant does not move.
    pub fn advance(&mut self, u_a: f64, dt_s: f64) -> StepReport {
        let mut report = StepReport::empty();
        let checked = check_input("u_a", u_a, true, "must be finite")
            .and_then(|()| check_input("dt_s", dt_s, dt_s > 0.0, "must be finite and > 0"));
        if let Err(e) = checked {
            report.rejected = Some(e);
            return report;
        }
        self.sim.set_current(u_a);
        let t_end = self.sim.t_s + dt_s;
        while self.sim.t_s < t_end {
            let taken = self.sim.step_until(t_end);
            let t_s = self.sim.t_s;
            match taken.fired {
                Some(Fired::Touchdown) => report.push(PlantEvent::Touchdown {
                    t_s,
                    ground_m: self.sim.field.ground_m,
                }),
                Some(Fired::Liftoff { dl_m_per_s }) => {
                    report.push(PlantEvent::Liftoff { t_s, dl_m_per_s })
                }
                Some(Fired::Apex { height_m }) => {
                    report.push(PlantEvent::Apex { t_s, height_m });
                    self.next_step(&mut report);
                }
                Some(Fired::Mode) | None => {}
            }
        }
        report
    }

    /// At an apex the foot moves over the next step. A hop too low to clear it lands on it at
    /// once, the step's top taken at the foot's height (reported in the touchdown event).
    fn next_step(&mut self, report: &mut StepReport) {
        self.step += 1;
        let ground = self.terrain.ground_m(self.step);
        let foot_m = self.sim.x[Y] - self.sim.field.p.l0_m;
        if ground < foot_m {
            self.sim.field.ground_m = ground;
        } else {
            self.sim.touch_down_now(foot_m);
            report.push(PlantEvent::Touchdown {
                t_s: self.sim.t_s,
                ground_m: foot_m,
            });
        }
    }

    pub fn state(&self) -> PlantState {
        let x = &self.sim.x;
        let (l_m, dl_m_per_s) = self.sim.leg();
        let f = &self.sim.field;
        PlantState {
            t_s: self.sim.t_s,
            phase: f.phase,
            hip_y_m: x[Y],
            hip_dy_m_per_s: x[DY],
            la_m: x[LA],
            dla_m_per_s: x[DLA],
            l_m,
            dl_m_per_s,
            ground_m: f.ground_m,
            step: self.step,
            carriage: f.carriage,
            leg: (f.phase == Phase::Stance).then_some(f.leg),
        }
    }

    pub fn energy(&self) -> EnergyAccount {
        self.sim.energy()
    }

    pub fn params(&self) -> &ModelParams {
        &self.sim.field.p
    }

    pub fn terrain(&self) -> &Terrain {
        &self.terrain
    }
}
