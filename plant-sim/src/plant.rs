//! The hybrid plant for closed-loop use: the controller holds a current for one control period,
//! the plant integrates it with its internal fine step and reports the events of the period.

use control::ModelParams;

use crate::dynamics::{DLA, DY, LA, Y, validate_params};
use crate::energy::EnergyAccount;
use crate::error::{PlantError, check_input};
use crate::hybrid::{DEFAULT_STEP_S, Fired, Hybrid, ROD_STOP_REST_RISE_M};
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

/// Events (listed or not: mode changes count too) that one `advance` may locate per millisecond of
/// its `dt_s`, and at least this many per call. A real 1 ms period holds at most about five
/// (touchdown, a few stick/slip switches, lift-off) and a whole hop about a dozen, so this is far
/// above any physical sequence, while it bounds the work of a call to about 64 × 80 RK4
/// re-integrations (well under a millisecond) even if some state set off a cascade of events.
pub const EVENT_BUDGET_PER_MS: usize = 64;

/// The number of events one `advance` of `dt_s` may locate before it stops early.
pub fn event_budget(dt_s: f64) -> usize {
    // `as` saturates, so an absurd dt_s gives a large but finite budget.
    let periods_ms = (dt_s / 1e-3).ceil().max(1.0) as usize;
    EVENT_BUDGET_PER_MS.saturating_mul(periods_ms)
}

/// The events of one `advance`, in time order, in a fixed-capacity list (no allocation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepReport {
    events: [Option<PlantEvent>; MAX_EVENTS_PER_STEP],
    len: usize,
    /// Events that did not fit (only with very long `dt_s`); they happened but are not listed.
    pub dropped: usize,
    /// Set when the inputs of `advance` were rejected; the plant did not move.
    pub rejected: Option<PlantError>,
    /// Events located in this call: the listed ones and every change of the carriage's or the
    /// leg's mode. At most `event_budget(dt_s)`.
    pub located_events: usize,
    /// The call ran out of its work budget (`event_budget(dt_s)` events, or the RK4 steps the
    /// period needs plus two per budgeted event): the plant stopped early, at `state().t_s` before the end of
    /// the period, in a valid state, and the next call goes on from there. Never set along a
    /// physical run; it guards against a state that would otherwise keep `advance` busy forever.
    pub work_limit_hit: bool,
}

impl StepReport {
    fn empty() -> StepReport {
        StepReport {
            events: [None; MAX_EVENTS_PER_STEP],
            len: 0,
            dropped: 0,
            rejected: None,
            located_events: 0,
            work_limit_hit: false,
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
        let mut sim = Hybrid::at_apex(params, start_apex_m, ground, step_s);
        // The plant runs on past each lift-off, so a dying hop must be able to come to rest.
        sim.rest_rise_m = ROD_STOP_REST_RISE_M;
        Ok(Plant {
            sim,
            terrain,
            step: 0,
        })
    }

    /// Holds `u_a` for `dt_s` (zero-order hold) and integrates. Non-finite `u_a` or a `dt_s` that
    /// is not finite and > 0 is rejected (`StepReport::rejected`) and the plant does not move.
    /// The work of a call is bounded (`StepReport::work_limit_hit`): it always returns promptly.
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
        let max_events = event_budget(dt_s);
        // A period needs its own ceil(dt/h) RK4 steps plus, per event, the event's step and at
        // most one extra partial step after it; this bound only ends a loop whose steps no longer
        // move t in floating point (t ≫ 1e12 s), the event budget binds first otherwise.
        let max_steps = ((dt_s / self.sim.step_s).ceil() as usize)
            .saturating_add(max_events.saturating_mul(2))
            .saturating_add(1);
        let mut steps = 0usize;
        while self.sim.t_s < t_end {
            if report.located_events >= max_events || steps >= max_steps {
                report.work_limit_hit = true;
                break;
            }
            steps += 1;
            let taken = self.sim.step_until(t_end);
            report.located_events += usize::from(taken.fired.is_some());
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

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report
mod tests {
    use super::*;

    #[test]
    fn the_event_budget_scales_with_the_period_and_stays_finite() {
        assert_eq!(event_budget(1e-3), EVENT_BUDGET_PER_MS);
        assert_eq!(event_budget(1e-6), EVENT_BUDGET_PER_MS);
        assert_eq!(event_budget(2.5e-3), 3 * EVENT_BUDGET_PER_MS);
        assert_eq!(event_budget(1e300), usize::MAX);
    }

    /// The belt-and-braces bound on its own: with the rod-stop rest switched off, the repro of the
    /// Zeno cascade (u = 2.46 A held, hops dying out) makes a call hit its budget; every call
    /// still returns within it and the plant stays valid (time never passes the period's end,
    /// state finite, energy closed).
    #[test]
    fn a_zeno_cascade_is_cut_off_by_the_work_budget() {
        let terrain = Terrain::new(1, 0.01).unwrap();
        let mut plant = Plant::new(ModelParams::HOPPER_C, terrain, 0.6).unwrap();
        plant.sim.rest_rise_m = 0.0;
        let e0 = plant.energy().total_j();
        let mut hits = 0;
        for _ in 0..6000 {
            let t0 = plant.state().t_s;
            let report = plant.advance(2.46, 1e-3);
            assert!(report.located_events <= event_budget(1e-3));
            let s = plant.state();
            assert!(s.t_s >= t0 && s.t_s <= t0 + 1e-3);
            assert!(
                [s.hip_y_m, s.hip_dy_m_per_s, s.la_m, s.dla_m_per_s]
                    .iter()
                    .all(|v| v.is_finite())
            );
            assert!((plant.energy().total_j() - e0).abs() < 1e-6);
            if report.work_limit_hit {
                hits += 1;
                assert_eq!(report.located_events, event_budget(1e-3));
                if hits == 20 {
                    return;
                }
            }
        }
        panic!("the cascade never hit the budget ({hits} hits)");
    }
}
