//! The planar hybrid integrator: the 1D plant's scheme (RK4 inside one smooth mode with the
//! shared `integrator::rk4_step`, events bisected on re-integration from the step start to
//! 1e-14 s, then the jump map) on the planar field. The event search is the 1D plant's
//! (`integrator::locate_event`), so that with θ ≡ 0 both plants take the same steps.

use control::planar::PlanarParams;
use control::planar::dynamics::{liftoff, touchdown};

use super::field::{
    DLA, DR, DTH, DX, E_B1, E_B2, E_F1, E_F2, Field, Guard, LA, N, R, State, TH, W_ACT, W_TAU, X,
};
use crate::dynamics::ModeField;
use crate::integrator::step_to_event;
use crate::modes::{CarriageMode, LegMode, Phase};

/// What happened at the end of a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Fired {
    Mode,
    Liftoff { dl_m_per_s: f64 },
    Touchdown,
    Apex { height_m: f64 },
}

/// Impulsive losses booked at events (the continuous ones are integrated in the state).
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Impacts {
    pub stop_impacts_j: f64,
    pub touchdown_j: f64,
    pub liftoff_j: f64,
    pub rod_stop_j: f64,
}

#[derive(Debug, Clone, Copy)]
pub(crate) struct Hybrid {
    pub field: Field,
    pub t_s: f64,
    pub x: State,
    pub step_s: f64,
    pub impacts: Impacts,
    instant_events: usize,
    /// As in the 1D plant (`ROD_STOP_REST_RISE_M`): a lift-off slower than this rise rests on the
    /// rod stop instead.
    pub rest_rise_m: f64,
}

impl Hybrid {
    /// In flight at an apex: hip at (0, `y_m`) moving forward at `dx_m_per_s`, leg at
    /// `theta_rad` at rest, carriage home, no input.
    pub fn at_apex(
        p: PlanarParams,
        y_m: f64,
        dx_m_per_s: f64,
        theta_rad: f64,
        ground_m: f64,
        step_s: f64,
    ) -> Hybrid {
        let mut x = [0.0; N];
        x[R] = y_m;
        x[DX] = dx_m_per_s;
        x[TH] = theta_rad;
        let field = Field {
            p,
            phase: Phase::Flight,
            carriage: CarriageMode::Home,
            leg: LegMode::Extend,
            ground_m,
            foot_x_m: 0.0,
            u_a: 0.0,
            tau_n_m: 0.0,
            apex_pending: false,
        };
        let mut h = Hybrid {
            field,
            t_s: 0.0,
            x,
            step_s,
            impacts: Impacts::default(),
            instant_events: 0,
            rest_rise_m: 0.0,
        };
        h.field.carriage = h.field.carriage_at_rest(&h.x);
        h
    }

    /// Holds a new current and hip torque from now on.
    pub fn set_inputs(&mut self, u_a: f64, tau_n_m: f64) {
        self.field.u_a = u_a;
        self.field.tau_n_m = tau_n_m;
        if self.field.carriage.at_rest() {
            self.field.carriage = self.field.carriage_at_rest(&self.x);
        }
    }

    /// Lands now on ground `ground_m`.
    pub fn touch_down_now(&mut self, ground_m: f64) {
        self.field.ground_m = ground_m;
        self.apply(Guard::Touchdown);
    }

    /// One step of at most `step_s`, ending at `t_end_s` at the latest, cut at the first event.
    pub fn step_until(&mut self, t_end_s: f64) -> Option<Fired> {
        step_to_event(
            &self.field,
            &mut self.x,
            &mut self.t_s,
            &mut self.instant_events,
            self.step_s,
            t_end_s,
        )
        .and_then(|guard| self.apply(guard))
    }

    fn apply(&mut self, guard: Guard) -> Option<Fired> {
        let p = self.field.p;
        match guard {
            Guard::CarriageVelocityZero => {
                self.x[DLA] = 0.0;
                self.field.carriage = self.field.carriage_at_rest(&self.x);
            }
            Guard::CarriageHitsTravel | Guard::CarriageHitsHome => {
                let v = self.x[DLA];
                self.impacts.stop_impacts_j += 0.5 * p.model.me_kg * v * v;
                self.x[DLA] = 0.0;
                self.x[LA] = if guard == Guard::CarriageHitsHome {
                    0.0
                } else {
                    p.model.la_max_m
                };
                self.field.carriage = self.field.carriage_at_rest(&self.x);
            }
            Guard::CarriageBreaksPos => self.field.carriage = CarriageMode::SlidePos,
            Guard::CarriageBreaksNeg => self.field.carriage = CarriageMode::SlideNeg,
            Guard::LegVelocityZero => {
                self.x[DR] = 0.0;
                self.field.leg = self.field.leg_at_rest(&self.x);
            }
            Guard::LegBreaksPos => self.field.leg = LegMode::Extend,
            Guard::LegBreaksNeg => self.field.leg = LegMode::Compress,
            Guard::Liftoff => return Some(self.reach_rod_stop()),
            Guard::Touchdown => {
                self.land();
                return Some(Fired::Touchdown);
            }
            Guard::Apex => {
                self.field.apex_pending = false;
                return Some(Fired::Apex {
                    height_m: self.x[R],
                });
            }
        }
        Some(Fired::Mode)
    }

    /// The touchdown map of `control::planar::dynamics::touchdown`.
    fn land(&mut self) {
        let p = self.field.p;
        let f = self.field.flight_state(&self.x);
        let td = touchdown(&p, &f);
        self.impacts.touchdown_j += td.loss_j;
        let th = self.x[TH];
        // R = y_g + L0 where the foot meets the ground (y − L0 cos θ = y_g), written from the
        // located y so that at θ = 0 it is the 1D plant's hip height.
        self.x[R] += p.model.l0_m * (1.0 - th.cos());
        self.x[DR] = td.stance.dl_m_per_s;
        self.x[DTH] = td.stance.dtheta_rad_per_s;
        self.x[X] = 0.0;
        self.x[DX] = 0.0;
        self.field.foot_x_m = td.foot_x_m;
        self.field.phase = Phase::Stance;
        self.field.leg = if self.x[DR] < 0.0 {
            LegMode::Compress
        } else {
            self.field.leg_at_rest(&self.x)
        };
    }

    fn reach_rod_stop(&mut self) -> Fired {
        let m = &self.field.p.model;
        let v_plus = m.ms_kg * self.x[DR] / (m.ms_kg + m.mf_kg);
        if v_plus * v_plus < 2.0 * m.g_m_per_s2 * self.rest_rise_m {
            let v = self.x[DR];
            self.impacts.rod_stop_j += 0.5 * m.ms_kg * v * v;
            self.x[DR] = 0.0;
            self.x[R] = self.field.ground_m + m.l0_m;
            self.field.leg = self.field.leg_at_stop(&self.x);
            Fired::Mode
        } else {
            self.lift_off()
        }
    }

    /// The lift-off map of `control::planar::dynamics::liftoff`.
    fn lift_off(&mut self) -> Fired {
        let p = self.field.p;
        let s = self.field.stance_state(&self.x);
        let v = s.dl_m_per_s;
        let lo = liftoff(&p, &s, self.field.foot_x_m, self.field.ground_m);
        self.impacts.liftoff_j += lo.loss_j;
        let f = lo.flight;
        // y = y_g + L cos θ, written from R so that at θ = 0 it is the 1D plant's hip height.
        self.x[R] += s.l_m * (s.theta_rad.cos() - 1.0);
        self.x[X] = f.x_m;
        self.x[DX] = f.dx_m_per_s;
        self.x[DR] = f.dy_m_per_s;
        self.x[DTH] = f.dtheta_rad_per_s;
        self.field.phase = Phase::Flight;
        self.field.apex_pending = true;
        Fired::Liftoff { dl_m_per_s: v }
    }

    /// The continuous energy flows integrated in the state.
    pub fn flows(&self) -> [f64; 6] {
        let x = &self.x;
        [x[W_ACT], x[W_TAU], x[E_B1], x[E_F1], x[E_B2], x[E_F2]]
    }
}
