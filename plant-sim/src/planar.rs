//! The planar (2D) robot of the paper's Section V, body locked: the hip (x, y), the leg angle θ,
//! the leg length L and the carriage La. Its smooth field (from `control::planar::dynamics`,
//! derived in docs/model-2d.md), its touchdown and lift-off maps and what it reports: the planar
//! extension of the 1D robot's field (`dynamics`), integrated by the same [`crate::Plant`], hybrid
//! integrator and event machinery. Laid out like the 1D field so that with θ ≡ 0 the arithmetic
//! is the 1D plant's (see `R` below; a test compares the two bit for bit).

use control::ModelParams;
use control::planar::PlanarParams;
use control::planar::dynamics::{
    FlightState, StanceState2d, carriage_force_n, flight_accel, flight_energy, liftoff,
    stance_accel, stance_energy, stance_hip, stance_leg_force_n, touchdown,
};

use crate::dynamics::ModeField;
use crate::energy::EnergyAccount;
use crate::hybrid::{Hybrid, HybridField, Impacts};
use crate::modes::{CarriageFriction, CarriageMode, LegMode, Mode, Phase};
use crate::plant::PlantState;

/// A stance leg inclined beyond this has fallen over: the plant refuses to go on.
pub const FALLEN_LEG_RAD: f64 = 1.2;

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

/// Flight: hip x. Stance: unused (the foot's x is in the field).
pub(crate) const X: usize = 0;
/// Flight: hip height y. Stance: R = y_g + L, the leg length offset by the ground height: the
/// 1D plant integrates the hip height, which is y_g + L at θ = 0, and integrating the same
/// number keeps the arithmetic of the two plants identical there.
pub(crate) const R: usize = 1;
pub(crate) const TH: usize = 2;
pub(crate) const LA: usize = 3;
pub(crate) const DX: usize = 4;
/// Flight: ẏ. Stance: L̇.
pub(crate) const DR: usize = 5;
pub(crate) const DTH: usize = 6;
pub(crate) const DLA: usize = 7;
/// ∫ γ u L̇a dt.
pub(crate) const W_ACT: usize = 8;
/// ∫ τ θ̇ dt: the leg-angle actuator's work.
pub(crate) const W_TAU: usize = 9;
pub(crate) const E_B1: usize = 10;
pub(crate) const E_F1: usize = 11;
pub(crate) const E_B2: usize = 12;
pub(crate) const E_F2: usize = 13;
pub(crate) const N: usize = 14;

pub(crate) type State = [f64; N];

/// One smooth mode of the planar robot with its constant inputs.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Field {
    pub p: PlanarParams,
    pub mode: Mode,
    /// Where the foot is pinned in stance.
    pub foot_x_m: f64,
    pub u_a: f64,
    pub tau_n_m: f64,
    /// The carriage's friction when it is not the model's Coulomb f1 (realism).
    pub friction: Option<CarriageFriction>,
}

impl Field {
    pub fn stance_state(&self, x: &State) -> StanceState2d {
        StanceState2d {
            la_m: x[LA],
            l_m: self.leg_length(x),
            theta_rad: x[TH],
            dla_m_per_s: x[DLA],
            dl_m_per_s: x[DR],
            dtheta_rad_per_s: x[DTH],
        }
    }

    pub fn flight_state(&self, x: &State) -> FlightState {
        FlightState {
            x_m: x[X],
            y_m: x[R],
            theta_rad: x[TH],
            la_m: x[LA],
            dx_m_per_s: x[DX],
            dy_m_per_s: x[DR],
            dtheta_rad_per_s: x[DTH],
            dla_m_per_s: x[DLA],
        }
    }

    fn carriage_sign(&self) -> f64 {
        match self.mode.carriage {
            CarriageMode::SlidePos => 1.0,
            CarriageMode::SlideNeg => -1.0,
            _ => 0.0,
        }
    }

    fn leg_sign(&self) -> f64 {
        match self.mode.leg {
            LegMode::Extend => 1.0,
            LegMode::Compress => -1.0,
            LegMode::Stuck | LegMode::AtStop => 0.0,
        }
    }

    /// The hip's position and velocity (x, y, ẋ, ẏ) and L, L̇ (L0 and 0 in flight).
    fn hip_and_leg(&self, x: &State) -> ([f64; 4], f64, f64) {
        match self.mode.phase {
            Phase::Flight => ([x[X], x[R], x[DX], x[DR]], self.p.model.l0_m, 0.0),
            Phase::Stance => {
                let s = self.stance_state(x);
                let (hx, _, dx, dy) = stance_hip(&s, self.foot_x_m, self.mode.ground_m);
                // y_g + L cos θ, written from R (= y_g + L) so that at θ = 0 it is R itself.
                let hy = x[R] + s.l_m * (s.theta_rad.cos() - 1.0);
                ([hx, hy, dx, dy], s.l_m, s.dl_m_per_s)
            }
        }
    }
}

impl ModeField<N> for Field {
    const CARRIAGE: usize = LA;
    const CARRIAGE_RATE: usize = DLA;
    const LEG: usize = R;
    const LEG_RATE: usize = DR;

    /// Held coordinates (a resting carriage, a stuck leg) have zero derivative.
    fn deriv(&self, x: &State) -> State {
        let m = &self.p.model;
        let mut d = [0.0; N];
        let f1_sign = self.carriage_sign();
        let f1 = self.sliding_friction_n(f1_sign, x[DLA]);
        let (ddla, ddth) = match self.mode.phase {
            Phase::Stance => {
                let f2c = self.leg_sign() * m.f2_n;
                let a = stance_accel(
                    &self.p,
                    &self.stance_state(x),
                    self.u_a,
                    self.tau_n_m,
                    f1_sign * f1,
                    f2c,
                );
                if self.leg_sign() != 0.0 {
                    let dl = x[DR];
                    d[R] = dl;
                    d[DR] = a.ddl_m_per_s2;
                    d[E_B2] = m.b2_n_s_per_m * dl * dl;
                    d[E_F2] = f2c * dl;
                }
                (a.ddla_m_per_s2, a.ddtheta_rad_per_s2)
            }
            Phase::Flight => {
                let f = self.flight_state(x);
                let a = flight_accel(&self.p, &f, self.u_a, self.tau_n_m, f1_sign * f1);
                d[X] = x[DX];
                d[DX] = a.ddx_m_per_s2;
                d[R] = x[DR];
                d[DR] = a.ddy_m_per_s2;
                (a.ddla_m_per_s2, a.ddtheta_rad_per_s2)
            }
        };
        if f1_sign != 0.0 {
            let dla = x[DLA];
            d[LA] = dla;
            d[DLA] = ddla;
            d[W_ACT] = m.gamma_n_per_a * self.u_a * dla;
            d[E_B1] = m.b1_n_s_per_m * dla * dla;
            d[E_F1] = f1_sign * f1 * dla;
        }
        d[TH] = x[DTH];
        d[DTH] = ddth;
        d[W_TAU] = self.tau_n_m * x[DTH];
        d
    }

    fn model(&self) -> &ModelParams {
        &self.p.model
    }

    fn mode(&self) -> &Mode {
        &self.mode
    }

    /// L: foot to hip in stance, L0 in flight.
    fn leg_length(&self, x: &State) -> f64 {
        match self.mode.phase {
            Phase::Stance => x[R] - self.mode.ground_m,
            Phase::Flight => self.p.model.l0_m,
        }
    }

    fn friction(&self) -> Option<&CarriageFriction> {
        self.friction.as_ref()
    }

    fn carriage_force(&self, x: &State) -> f64 {
        carriage_force_n(&self.p, x[LA], self.leg_length(x), self.u_a)
    }

    fn leg_force(&self, x: &State) -> f64 {
        stance_leg_force_n(&self.p, &self.stance_state(x))
    }

    /// The foot reaches the ground: y − L0 cos θ ≤ y_g.
    fn touchdown_value(&self, x: &State) -> f64 {
        self.mode.ground_m + self.p.model.l0_m * x[TH].cos() - x[R]
    }
}

impl HybridField<N> for Field {
    fn mode_mut(&mut self) -> &mut Mode {
        &mut self.mode
    }

    fn hold(&mut self, u_a: f64, tau_n_m: f64) {
        self.u_a = u_a;
        self.tau_n_m = tau_n_m;
    }

    /// The touchdown map of `control::planar::dynamics::touchdown`.
    fn touchdown_map(&mut self, x: &mut State) -> f64 {
        let p = self.p;
        let td = touchdown(&p, &self.flight_state(x));
        let th = x[TH];
        // R = y_g + L0 where the foot meets the ground (y − L0 cos θ = y_g), written from the
        // located y so that at θ = 0 it is the 1D plant's hip height.
        x[R] += p.model.l0_m * (1.0 - th.cos());
        x[DR] = td.stance.dl_m_per_s;
        x[DTH] = td.stance.dtheta_rad_per_s;
        x[X] = 0.0;
        x[DX] = 0.0;
        self.foot_x_m = td.foot_x_m;
        td.loss_j
    }

    /// The lift-off map of `control::planar::dynamics::liftoff`.
    fn liftoff_map(&self, x: &mut State) -> (f64, f64) {
        let s = self.stance_state(x);
        let lo = liftoff(&self.p, &s, self.foot_x_m, self.mode.ground_m);
        let f = lo.flight;
        // y = y_g + L cos θ, written from R so that at θ = 0 it is the 1D plant's hip height.
        x[R] += s.l_m * (s.theta_rad.cos() - 1.0);
        x[X] = f.x_m;
        x[DX] = f.dx_m_per_s;
        x[DR] = f.dy_m_per_s;
        x[DTH] = f.dtheta_rad_per_s;
        (s.dl_m_per_s, lo.loss_j)
    }

    fn foot_height_m(&self, x: &State) -> f64 {
        x[R] - self.p.model.l0_m * x[TH].cos()
    }

    /// ẏ + L0 sin θ · θ̇: the hip's fall and the leg's swing.
    fn foot_rate_m_per_s(&self, x: &State) -> f64 {
        x[DR] + self.p.model.l0_m * x[TH].sin() * x[DTH]
    }

    fn fallen(&self, x: &State) -> bool {
        x[TH].abs() > FALLEN_LEG_RAD
    }

    fn state(&self, x: &State, t_s: f64, step: usize) -> PlantState {
        let m = &self.mode;
        let ([hip_x_m, hip_y_m, hip_dx_m_per_s, hip_dy_m_per_s], l_m, dl_m_per_s) =
            self.hip_and_leg(x);
        PlantState {
            t_s,
            phase: m.phase,
            hip_x_m,
            hip_y_m,
            hip_dx_m_per_s,
            hip_dy_m_per_s,
            theta_rad: x[TH],
            dtheta_rad_per_s: x[DTH],
            la_m: x[LA],
            dla_m_per_s: x[DLA],
            l_m,
            dl_m_per_s,
            ground_m: m.ground_m,
            foot_x_m: self.foot_x_m,
            step,
            carriage: m.carriage,
            leg: (m.phase == Phase::Stance).then_some(m.leg),
        }
    }

    /// The 1D robot's ledger (its kinetic and potential terms include the leg's swing) and the
    /// leg-angle actuator's work.
    fn energy(&self, x: &State, impacts: &Impacts) -> EnergyAccount {
        let mech = match self.mode.phase {
            Phase::Flight => flight_energy(&self.p, &self.flight_state(x)),
            Phase::Stance => stance_energy(&self.p, &self.stance_state(x), self.mode.ground_m),
        };
        let flows = [x[W_ACT], x[W_TAU], x[E_B1], x[E_F1], x[E_B2], x[E_F2]];
        impacts.ledger([mech.kinetic_j, mech.potential_j, mech.spring_j], flows)
    }
}

/// The planar robot's integrator.
pub(crate) type Hybrid2d = Hybrid<Field, N>;

impl Hybrid2d {
    /// In flight at an apex: hip at (0, `start.apex_m`) moving forward at `start.dx_m_per_s`,
    /// leg at `start.theta_rad` at rest, carriage home, no input.
    pub fn at_apex(p: PlanarParams, start: PlanarStart, ground_m: f64, step_s: f64) -> Hybrid2d {
        let mut x = [0.0; N];
        x[R] = start.apex_m;
        x[DX] = start.dx_m_per_s;
        x[TH] = start.theta_rad;
        let field = Field {
            p,
            mode: Mode::flight(ground_m),
            foot_x_m: 0.0,
            u_a: 0.0,
            tau_n_m: 0.0,
            friction: None,
        };
        Hybrid::new(field, x, step_s)
    }
}
