//! The hybrid plant for closed-loop use: the controller holds its inputs for one control period,
//! the plant integrates them with its internal fine step and reports the events of the period.
//!
//! One plant for both robots: the 1D hopper ([`Plant::new`]) or the planar one
//! ([`Plant::planar`]: the 1D robot plus the leg angle θ and the forward travel x, see
//! `crate::planar`). Both step through the one loop below, generic over the robot's field, so the
//! 1D robot keeps its own small state and its fast path.

use control::planar::PlanarParams;
use control::{HopperConfig, ModelParams};

use crate::dynamics::validate_params;
use crate::energy::EnergyAccount;
use crate::error::{PlantError, check_input};
use crate::ground::{FloorState, GroundContact, HybridGround, OnFloor, onto_floor};
use crate::hybrid::{DEFAULT_STEP_S, Fired, Hybrid, Hybrid1d, HybridField, ROD_STOP_REST_RISE_M};
use crate::modes::{CarriageFriction, CarriageMode, LegMode, Phase};
use crate::planar::{FALLEN_LEG_RAD, Hybrid2d, PlanarStart};
use crate::planar_ground::HybridPlanarGround;
use crate::terrain::Terrain;

/// What the plant reports about its state (all SI, world frame where not said otherwise). The
/// planar robot's horizontal and angular part (x, ẋ, θ, θ̇, the foot's x) is 0 for the 1D robot,
/// which hops in place with its leg upright.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantState {
    pub t_s: f64,
    pub phase: Phase,
    /// Forward hip travel (planar robot).
    pub hip_x_m: f64,
    pub hip_y_m: f64,
    pub hip_dx_m_per_s: f64,
    pub hip_dy_m_per_s: f64,
    /// Leg angle from the vertical (planar robot).
    pub theta_rad: f64,
    pub dtheta_rad_per_s: f64,
    pub la_m: f64,
    pub dla_m_per_s: f64,
    /// Foot to hip in stance (the hip height above the ground under the foot for the 1D
    /// robot); L0 in flight.
    pub l_m: f64,
    /// L̇ in stance; 0 in flight.
    pub dl_m_per_s: f64,
    /// Ground of the current step (see `step`).
    pub ground_m: f64,
    /// Where the foot is pinned (stance) or was last pinned (planar robot).
    pub foot_x_m: f64,
    /// Step `i` is the descent onto ground i, stance i and the rise to the following apex; the
    /// step index advances at each apex after a stance.
    pub step: usize,
    pub carriage: CarriageMode,
    /// `None` in flight (the rod rests on its extension stop).
    pub leg: Option<LegMode>,
}

impl PlantState {
    /// The foot's height as the hip and the leg place it, y − L cos θ: the ground under the foot
    /// in stance (hopper-planner's `ground_m` from the same readings).
    pub fn foot_y_m(&self) -> f64 {
        self.hip_y_m - self.l_m * self.theta_rad.cos()
    }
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
    /// already the next step's ground, so the apex clearance (docs/hopper-model.md §2.9) must use the ground of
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
    /// The planar robot's stance leg fell over (|θ| > [`FALLEN_LEG_RAD`]): the plant stopped
    /// and refuses to go on. Never set for the 1D robot.
    pub fallen: bool,
}

impl StepReport {
    pub(crate) fn empty() -> StepReport {
        StepReport {
            events: [None; MAX_EVENTS_PER_STEP],
            len: 0,
            dropped: 0,
            rejected: None,
            located_events: 0,
            work_limit_hit: false,
            fallen: false,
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

    /// Adds the report of a later `advance` of the same period (the realism layer steps the
    /// plant several times a period).
    pub(crate) fn merge(&mut self, later: &StepReport) {
        for e in later.events() {
            self.push(e);
        }
        self.dropped += later.dropped;
        self.rejected = self.rejected.or(later.rejected);
        self.located_events += later.located_events;
        self.work_limit_hit |= later.work_limit_hit;
        self.fallen |= later.fallen;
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

/// The robot the plant integrates.
#[derive(Debug, Clone)]
enum Robot {
    OneD(Hybrid1d),
    Planar(Hybrid2d),
    /// The 1D robot on a compliant floor (`ground`).
    OnFloor(HybridGround),
    /// The planar robot on a compliant floor (`planar_ground`).
    PlanarOnFloor(HybridPlanarGround),
}

/// `$body` on the robot's integrator `$sim`, whichever robot it is (the two integrators are of
/// different types; the code on them is the same).
macro_rules! on_either {
    ($robot:expr, $sim:ident => $body:expr) => {
        match $robot {
            Robot::OneD($sim) => $body,
            Robot::Planar($sim) => $body,
            Robot::OnFloor($sim) => $body,
            Robot::PlanarOnFloor($sim) => $body,
        }
    };
}

/// The hopper plant on terrain, started at an apex in flight with the carriage home.
#[derive(Debug, Clone)]
pub struct Plant {
    robot: Robot,
    terrain: Terrain,
    step: usize,
}

impl Plant {
    /// The 1D robot. `start_apex_m` is the world-frame hip height of the starting apex; it must
    /// lie above the first step's ground + L0.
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
        let rule = "must be above ground(0) + l0_m";
        let clears = start_apex_m > ground + params.l0_m;
        check_input("start_apex_m", start_apex_m, clears, rule)?;
        let sim = Hybrid1d::at_apex(params, start_apex_m, ground, step_s);
        Ok(Plant::on(Robot::OneD(sim), terrain))
    }

    /// The 1D robot at rest on its foot on the first step's ground (carriage home, the spring
    /// compressed by the body's weight), for a start from standstill; the first apex it reports
    /// is after its first lift-off.
    pub fn at_rest(params: ModelParams, terrain: Terrain) -> Result<Plant, PlantError> {
        validate_params(&params)?;
        let sim = Hybrid1d::at_rest(params, terrain.ground_m(0), DEFAULT_STEP_S);
        Ok(Plant::on(Robot::OneD(sim), terrain))
    }

    /// The planar robot, started at the apex `start` (the foot above the first step's ground,
    /// the leg inside ±[`FALLEN_LEG_RAD`]).
    pub fn planar(
        params: PlanarParams,
        terrain: Terrain,
        start: PlanarStart,
    ) -> Result<Plant, PlantError> {
        validate_params(&params.model)?;
        params.check().map_err(|rule| PlantError::InvalidParam {
            name: "leg",
            value: params.leg.inertia_hip_kg_m2,
            rule,
        })?;
        let ground = terrain.ground_m(0);
        let th = start.theta_rad;
        check_input(
            "theta_rad",
            th,
            th.abs() < FALLEN_LEG_RAD,
            "must be finite and inside ±FALLEN_LEG_RAD",
        )?;
        check_input("dx_m_per_s", start.dx_m_per_s, true, "must be finite")?;
        let rule = "must put the foot above ground(0)";
        let clears = start.apex_m > ground + params.model.l0_m * th.cos();
        check_input("apex_m", start.apex_m, clears, rule)?;
        let sim = Hybrid2d::at_apex(params, start, ground, DEFAULT_STEP_S);
        Ok(Plant::on(Robot::Planar(sim), terrain))
    }

    /// The robot `cfg` describes (its true parameters), started at the apex `start_apex_m`: the
    /// planar robot when `cfg.planar` is set, its leg at the flight law's θ0 and moving at its
    /// forward speed reference.
    pub fn from_config(
        cfg: &HopperConfig,
        terrain: Terrain,
        start_apex_m: f64,
    ) -> Result<Plant, PlantError> {
        match (cfg.planar, cfg.planar_params()) {
            (Some(parts), Some(params)) => {
                let start = PlanarStart {
                    apex_m: start_apex_m,
                    dx_m_per_s: parts.flight.xdot_ref_m_per_s,
                    theta_rad: parts.flight.theta0_rad,
                };
                Plant::planar(params, terrain, start)
            }
            _ => Plant::new(cfg.model, terrain, start_apex_m),
        }
    }

    fn on(mut robot: Robot, terrain: Terrain) -> Plant {
        // The plant runs on past each lift-off, so a dying hop must be able to come to rest.
        on_either!(&mut robot, sim => sim.rest_rise_m = ROD_STOP_REST_RISE_M);
        Plant {
            robot,
            terrain,
            step: 0,
        }
    }

    /// Holds `u_a` for `dt_s` (zero-order hold) and integrates. Non-finite `u_a` or a `dt_s` that
    /// is not finite and > 0 is rejected (`StepReport::rejected`) and the plant does not move.
    /// The work of a call is bounded (`StepReport::work_limit_hit`): it always returns promptly.
    /// The planar robot's hip torque is 0.
    pub fn advance(&mut self, u_a: f64, dt_s: f64) -> StepReport {
        self.advance_with_hip_torque(u_a, 0.0, dt_s)
    }

    /// `advance` holding the hip torque `tau_n_m` too (it must be finite). The 1D robot has no
    /// hip actuator: it ignores the torque.
    pub fn advance_with_hip_torque(&mut self, u_a: f64, tau_n_m: f64, dt_s: f64) -> StepReport {
        let mut report = StepReport::empty();
        let checked = check_input("u_a", u_a, true, "must be finite")
            .and_then(|()| check_input("tau_n_m", tau_n_m, true, "must be finite"))
            .and_then(|()| check_input("dt_s", dt_s, dt_s > 0.0, "must be finite and > 0"));
        if let Err(e) = checked {
            report.rejected = Some(e);
            return report;
        }
        let mut period = Period {
            terrain: &self.terrain,
            step: &mut self.step,
            report: &mut report,
        };
        on_either!(&mut self.robot, sim => period.run(sim, u_a, tau_n_m, dt_s));
        report
    }

    /// The carriage's friction from now on: `Some` replaces the model's Coulomb f1 (a realism
    /// profile's static, kinetic and Stribeck friction), `None` restores it.
    pub fn set_carriage_friction(&mut self, friction: Option<CarriageFriction>) {
        match &mut self.robot {
            Robot::OneD(sim) => sim.field.friction = friction,
            Robot::Planar(sim) => sim.field.friction = friction,
            Robot::OnFloor(sim) => sim.field.rigid.friction = friction,
            Robot::PlanarOnFloor(sim) => sim.field.rigid.friction = friction,
        }
    }

    /// Puts the robot on a compliant floor (a realism profile's `[ground]`): the foot keeps
    /// its own height and velocity in stance on a Kelvin–Voigt floor (docs/realism.md); the
    /// planar robot's foot keeps its grip horizontally (`planar_ground`). Only before the
    /// first touchdown.
    pub fn set_ground_contact(&mut self, contact: GroundContact) -> Result<(), PlantError> {
        self.robot = match &self.robot {
            Robot::OneD(sim) => Robot::OnFloor(onto_floor(sim, contact, |rigid, floor| OnFloor {
                rigid,
                floor,
            })?),
            Robot::Planar(sim) => {
                Robot::PlanarOnFloor(onto_floor(sim, contact, |rigid, floor| OnFloor {
                    rigid,
                    floor,
                })?)
            }
            Robot::OnFloor(_) | Robot::PlanarOnFloor(_) => {
                return Err(PlantError::InvalidParam {
                    name: "ground",
                    value: contact.stiffness_n_per_m,
                    rule: "the plant is on a compliant floor already",
                });
            }
        };
        Ok(())
    }

    /// The compliant floor now; `None` on a rigid ground.
    pub fn floor(&self) -> Option<FloorState> {
        match &self.robot {
            Robot::OnFloor(sim) => Some(sim.field.floor_state(&sim.x)),
            Robot::PlanarOnFloor(sim) => Some(sim.field.floor_state(&sim.x)),
            Robot::OneD(_) | Robot::Planar(_) => None,
        }
    }

    pub fn state(&self) -> PlantState {
        on_either!(&self.robot, sim => sim.field.state(&sim.x, sim.t_s, self.step))
    }

    pub fn energy(&self) -> EnergyAccount {
        on_either!(&self.robot, sim => sim.energy())
    }

    /// The 1D model (of the planar robot: its leg and carriage).
    pub fn params(&self) -> &ModelParams {
        match &self.robot {
            Robot::OneD(sim) => &sim.field.p,
            Robot::Planar(sim) => &sim.field.p.model,
            Robot::OnFloor(sim) => &sim.field.rigid.p,
            Robot::PlanarOnFloor(sim) => &sim.field.rigid.p.model,
        }
    }

    /// The planar robot's parameters; `None` for the 1D robot.
    pub fn planar_params(&self) -> Option<&PlanarParams> {
        match &self.robot {
            Robot::OneD(_) | Robot::OnFloor(_) => None,
            Robot::Planar(sim) => Some(&sim.field.p),
            Robot::PlanarOnFloor(sim) => Some(&sim.field.rigid.p),
        }
    }

    pub fn is_planar(&self) -> bool {
        matches!(self.robot, Robot::Planar(_) | Robot::PlanarOnFloor(_))
    }

    pub fn terrain(&self) -> &Terrain {
        &self.terrain
    }
}

/// One `advance`: the stepping loop, the same for both robots.
struct Period<'a> {
    terrain: &'a Terrain,
    step: &'a mut usize,
    report: &'a mut StepReport,
}

impl Period<'_> {
    fn run<F: HybridField<N>, const N: usize>(
        &mut self,
        sim: &mut Hybrid<F, N>,
        u_a: f64,
        tau_n_m: f64,
        dt_s: f64,
    ) {
        if sim.field.fallen(&sim.x) {
            self.report.fallen = true;
            return;
        }
        sim.hold(u_a, tau_n_m);
        let t_end = sim.t_s + dt_s;
        let max_events = event_budget(dt_s);
        // A period needs its own ceil(dt/h) RK4 steps plus, per event, the event's step and at
        // most one extra partial step after it; this bound only ends a loop whose steps no longer
        // move t in floating point (t ≫ 1e12 s), the event budget binds first otherwise.
        let max_steps = ((dt_s / sim.step_s).ceil() as usize)
            .saturating_add(max_events.saturating_mul(2))
            .saturating_add(1);
        let mut steps = 0usize;
        while sim.t_s < t_end {
            if self.report.located_events >= max_events || steps >= max_steps {
                self.report.work_limit_hit = true;
                break;
            }
            steps += 1;
            let taken = sim.step_until(t_end);
            self.report.located_events += usize::from(taken.fired.is_some());
            let t_s = sim.t_s;
            match taken.fired {
                Some(Fired::Touchdown) => self.report.push(PlantEvent::Touchdown {
                    t_s,
                    ground_m: sim.field.mode().ground_m,
                }),
                Some(Fired::Liftoff { dl_m_per_s }) => {
                    self.report.push(PlantEvent::Liftoff { t_s, dl_m_per_s })
                }
                Some(Fired::Apex { height_m }) => {
                    self.report.push(PlantEvent::Apex { t_s, height_m });
                    self.next_step(sim);
                }
                Some(Fired::Mode) | None => {}
            }
            if sim.field.fallen(&sim.x) {
                self.report.fallen = true;
                break;
            }
        }
    }

    /// At an apex the foot moves over the next step. A hop too low to clear it lands on it at
    /// once, the step's top taken at the foot's height (reported in the touchdown event) — unless
    /// the foot is rising there (the planar leg swinging up faster than the hip falls): then the
    /// top is taken at the foot's height and the foot lands when it comes back down onto it. A
    /// landing of a rising foot would leave a compliant floor at once, and the apex that follows
    /// at once (the hip is falling) would land it again: a cascade with no time passing.
    fn next_step<F: HybridField<N>, const N: usize>(&mut self, sim: &mut Hybrid<F, N>) {
        *self.step += 1;
        let ground = self.terrain.ground_m(*self.step);
        let foot_m = sim.field.foot_height_m(&sim.x);
        if ground < foot_m {
            sim.field.mode_mut().ground_m = ground;
        } else if sim.field.foot_rate_m_per_s(&sim.x) > 0.0 {
            sim.field.mode_mut().ground_m = foot_m;
        } else {
            sim.touch_down_now(foot_m);
            self.report.push(PlantEvent::Touchdown {
                t_s: sim.t_s,
                ground_m: foot_m,
            });
        }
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
        let Robot::OneD(sim) = &mut plant.robot else {
            unreachable!("a 1D plant")
        };
        sim.rest_rise_m = 0.0;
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
