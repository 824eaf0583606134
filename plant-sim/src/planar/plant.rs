//! The planar plant for closed-loop use: the controller holds a current and a hip torque for one
//! control period; the plant integrates them and reports the period's events. The same contract
//! as the 1D [`crate::Plant`] (event budget, step index advancing at each apex, terrain per step).

use control::planar::PlanarParams;
use control::planar::dynamics::{flight_energy, stance_energy, stance_hip};

use super::field::{DLA, DR, DTH, DX, LA, R, TH, X};
use super::hybrid::{Fired, Hybrid};
use crate::dynamics::validate_params;
use crate::energy::EnergyAccount;
use crate::error::{PlantError, check_input};
use crate::hybrid::{DEFAULT_STEP_S, ROD_STOP_REST_RISE_M};
use crate::modes::{CarriageMode, LegMode, Phase};
use crate::plant::{PlantEvent, event_budget};
use crate::terrain::Terrain;

/// A stance leg inclined beyond this has fallen over: the plant refuses to go on.
pub const FALLEN_LEG_RAD: f64 = 1.2;

/// What the planar plant reports about its state (SI, world frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarState {
    pub t_s: f64,
    pub phase: Phase,
    pub hip_x_m: f64,
    pub hip_y_m: f64,
    pub hip_dx_m_per_s: f64,
    pub hip_dy_m_per_s: f64,
    pub theta_rad: f64,
    pub dtheta_rad_per_s: f64,
    pub la_m: f64,
    pub dla_m_per_s: f64,
    /// Foot to hip in stance; L0 in flight.
    pub l_m: f64,
    /// L̇ in stance; 0 in flight.
    pub dl_m_per_s: f64,
    pub ground_m: f64,
    /// Where the foot is pinned (stance) or was last pinned.
    pub foot_x_m: f64,
    pub step: usize,
    pub carriage: CarriageMode,
    pub leg: Option<LegMode>,
}

/// The energy account of the planar plant, in joules: the 1D plant's ledger (its actuator work
/// is the series-elastic actuator's; its kinetic and potential terms include the leg's swing)
/// and the leg-angle actuator's work. `total_j()` is a constant of the motion.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlanarEnergy {
    pub account: EnergyAccount,
    /// ∫ τ θ̇ dt, the leg-angle actuator.
    pub leg_actuator_work_j: f64,
}

impl PlanarEnergy {
    /// Mechanical energy + losses − work of both actuators.
    pub fn total_j(&self) -> f64 {
        self.account.total_j() - self.leg_actuator_work_j
    }
}

/// The events of one `advance` (at most a few), with the work-budget flag of the 1D plant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarReport {
    events: [Option<PlantEvent>; 8],
    len: usize,
    pub dropped: usize,
    pub rejected: Option<PlantError>,
    pub work_limit_hit: bool,
    /// The stance leg fell over (|θ| > [`FALLEN_LEG_RAD`]); the plant stopped.
    pub fallen: bool,
}

impl PlanarReport {
    fn empty() -> Self {
        PlanarReport {
            events: [None; 8],
            len: 0,
            dropped: 0,
            rejected: None,
            work_limit_hit: false,
            fallen: false,
        }
    }

    fn push(&mut self, e: PlantEvent) {
        if self.len < self.events.len() {
            self.events[self.len] = Some(e);
            self.len += 1;
        } else {
            self.dropped += 1;
        }
    }

    pub fn events(&self) -> impl Iterator<Item = PlantEvent> + '_ {
        self.events[..self.len].iter().flatten().copied()
    }
}

/// Where a planar run starts: an apex in flight.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarStart {
    /// World-frame hip height.
    pub apex_m: f64,
    /// Forward hip speed.
    pub dx_m_per_s: f64,
    /// Leg angle (at rest relative to the body).
    pub theta_rad: f64,
}

/// The planar hopper on terrain.
#[derive(Debug, Clone)]
pub struct PlanarPlant {
    sim: Hybrid,
    terrain: Terrain,
    step: usize,
}

impl PlanarPlant {
    pub fn new(
        params: PlanarParams,
        terrain: Terrain,
        start: PlanarStart,
    ) -> Result<PlanarPlant, PlantError> {
        PlanarPlant::with_step(params, terrain, start, DEFAULT_STEP_S)
    }

    pub fn with_step(
        params: PlanarParams,
        terrain: Terrain,
        start: PlanarStart,
        step_s: f64,
    ) -> Result<PlanarPlant, PlantError> {
        validate_params(&params.model)?;
        params.check().map_err(|rule| PlantError::InvalidParam {
            name: "leg",
            value: params.leg.inertia_hip_kg_m2,
            rule,
        })?;
        check_input("step_s", step_s, step_s > 0.0, "must be finite and > 0")?;
        let ground = terrain.ground_m(0);
        let th = start.theta_rad;
        check_input(
            "theta_rad",
            th,
            th.abs() < FALLEN_LEG_RAD,
            "must be finite and inside ±FALLEN_LEG_RAD",
        )?;
        check_input("dx_m_per_s", start.dx_m_per_s, true, "must be finite")?;
        let clears = start.apex_m > ground + params.model.l0_m * th.cos();
        check_input(
            "apex_m",
            start.apex_m,
            clears,
            "must put the foot above ground(0)",
        )?;
        let mut sim = Hybrid::at_apex(params, start.apex_m, start.dx_m_per_s, th, ground, step_s);
        sim.rest_rise_m = ROD_STOP_REST_RISE_M;
        Ok(PlanarPlant {
            sim,
            terrain,
            step: 0,
        })
    }

    /// Holds `u_a` and `tau_n_m` for `dt_s` and integrates (bounded work, as the 1D plant).
    pub fn advance(&mut self, u_a: f64, tau_n_m: f64, dt_s: f64) -> PlanarReport {
        let mut report = PlanarReport::empty();
        let checked = check_input("u_a", u_a, true, "must be finite")
            .and_then(|()| check_input("tau_n_m", tau_n_m, true, "must be finite"))
            .and_then(|()| check_input("dt_s", dt_s, dt_s > 0.0, "must be finite and > 0"));
        if let Err(e) = checked {
            report.rejected = Some(e);
            return report;
        }
        if self.sim.x[TH].abs() > FALLEN_LEG_RAD {
            report.fallen = true;
            return report;
        }
        self.sim.set_inputs(u_a, tau_n_m);
        let t_end = self.sim.t_s + dt_s;
        let max_events = event_budget(dt_s);
        let max_steps = ((dt_s / self.sim.step_s).ceil() as usize)
            .saturating_add(max_events.saturating_mul(2))
            .saturating_add(1);
        let (mut events, mut steps) = (0usize, 0usize);
        while self.sim.t_s < t_end {
            if events >= max_events || steps >= max_steps {
                report.work_limit_hit = true;
                break;
            }
            steps += 1;
            let fired = self.sim.step_until(t_end);
            events += usize::from(fired.is_some());
            let t_s = self.sim.t_s;
            match fired {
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
            if self.sim.x[TH].abs() > FALLEN_LEG_RAD {
                report.fallen = true;
                break;
            }
        }
        report
    }

    fn next_step(&mut self, report: &mut PlanarReport) {
        self.step += 1;
        let ground = self.terrain.ground_m(self.step);
        let foot_m = self.sim.x[R] - self.sim.field.p.model.l0_m * self.sim.x[TH].cos();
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

    pub fn state(&self) -> PlanarState {
        let x = &self.sim.x;
        let f = &self.sim.field;
        let (hip_x_m, hip_y_m, hip_dx, hip_dy, l_m, dl) = match f.phase {
            Phase::Flight => (x[X], x[R], x[DX], x[DR], f.p.model.l0_m, 0.0),
            Phase::Stance => {
                let s = f.stance_state(x);
                let (hx, _, dx, dy) = stance_hip(&s, f.foot_x_m, f.ground_m);
                // y_g + L cos θ, written from R (= y_g + L) so that at θ = 0 it is R itself.
                let hy = x[R] + s.l_m * (s.theta_rad.cos() - 1.0);
                (hx, hy, dx, dy, s.l_m, s.dl_m_per_s)
            }
        };
        PlanarState {
            t_s: self.sim.t_s,
            phase: f.phase,
            hip_x_m,
            hip_y_m,
            hip_dx_m_per_s: hip_dx,
            hip_dy_m_per_s: hip_dy,
            theta_rad: x[TH],
            dtheta_rad_per_s: x[DTH],
            la_m: x[LA],
            dla_m_per_s: x[DLA],
            l_m,
            dl_m_per_s: dl,
            ground_m: f.ground_m,
            foot_x_m: f.foot_x_m,
            step: self.step,
            carriage: f.carriage,
            leg: (f.phase == Phase::Stance).then_some(f.leg),
        }
    }

    pub fn energy(&self) -> PlanarEnergy {
        let f = &self.sim.field;
        let x = &self.sim.x;
        let mech = match f.phase {
            Phase::Flight => flight_energy(&f.p, &f.flight_state(x)),
            Phase::Stance => stance_energy(&f.p, &f.stance_state(x), f.ground_m),
        };
        let [w_act, w_tau, b1, f1, b2, f2] = self.sim.flows();
        let i = &self.sim.impacts;
        PlanarEnergy {
            account: EnergyAccount {
                kinetic_j: mech.kinetic_j,
                potential_j: mech.potential_j,
                spring_j: mech.spring_j,
                b1_j: b1,
                f1_j: f1,
                b2_j: b2,
                f2_j: f2,
                stop_impacts_j: i.stop_impacts_j,
                touchdown_j: i.touchdown_j,
                liftoff_j: i.liftoff_j,
                rod_stop_j: i.rod_stop_j,
                actuator_work_j: w_act,
            },
            leg_actuator_work_j: w_tau,
        }
    }

    pub fn params(&self) -> &PlanarParams {
        &self.sim.field.p
    }

    pub fn terrain(&self) -> &Terrain {
        &self.terrain
    }
}
