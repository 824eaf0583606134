//! One smooth mode of the planar plant: the right-hand side (from `control::planar::dynamics`),
//! the switching surfaces and the rules for the next mode. Laid out like the 1D `dynamics` so that
//! with θ ≡ 0 the arithmetic is the 1D plant's (see `R` below).

use control::planar::PlanarParams;
use control::planar::dynamics::{
    FlightState, StanceState2d, carriage_force_n, flight_accel, stance_accel, stance_leg_force_n,
};

pub(crate) use crate::dynamics::Guard;
use crate::dynamics::ModeField;
use crate::modes::{CarriageMode, LegMode, Phase};
use control::ModelParams;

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

#[derive(Debug, Clone, Copy)]
pub(crate) struct Field {
    pub p: PlanarParams,
    pub phase: Phase,
    pub carriage: CarriageMode,
    pub leg: LegMode,
    pub ground_m: f64,
    /// Where the foot is pinned in stance.
    pub foot_x_m: f64,
    pub u_a: f64,
    pub tau_n_m: f64,
    pub apex_pending: bool,
}

impl Field {
    /// L: foot to hip in stance, L0 in flight.
    pub fn leg_length_m(&self, x: &State) -> f64 {
        match self.phase {
            Phase::Stance => x[R] - self.ground_m,
            Phase::Flight => self.p.model.l0_m,
        }
    }

    pub fn stance_state(&self, x: &State) -> StanceState2d {
        StanceState2d {
            la_m: x[LA],
            l_m: self.leg_length_m(x),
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

    pub fn carriage_force_n(&self, x: &State) -> f64 {
        carriage_force_n(&self.p, x[LA], self.leg_length_m(x), self.u_a)
    }

    pub fn leg_force_n(&self, x: &State) -> f64 {
        stance_leg_force_n(&self.p, &self.stance_state(x))
    }

    fn carriage_sign(&self) -> f64 {
        match self.carriage {
            CarriageMode::SlidePos => 1.0,
            CarriageMode::SlideNeg => -1.0,
            _ => 0.0,
        }
    }

    fn leg_sign(&self) -> f64 {
        match self.leg {
            LegMode::Extend => 1.0,
            LegMode::Compress => -1.0,
            LegMode::Stuck | LegMode::AtStop => 0.0,
        }
    }

    /// ẋ in this mode. Held coordinates (a resting carriage, a stuck leg) have zero derivative.
    pub fn deriv(&self, x: &State) -> State {
        let m = &self.p.model;
        let mut d = [0.0; N];
        let f1_sign = self.carriage_sign();
        let (ddla, ddth) = match self.phase {
            Phase::Stance => {
                let f2c = self.leg_sign() * m.f2_n;
                let a = stance_accel(
                    &self.p,
                    &self.stance_state(x),
                    self.u_a,
                    self.tau_n_m,
                    f1_sign * m.f1_n,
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
                let a = flight_accel(&self.p, &f, self.u_a, self.tau_n_m, f1_sign * m.f1_n);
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
            d[E_F1] = f1_sign * m.f1_n * dla;
        }
        d[TH] = x[DTH];
        d[DTH] = ddth;
        d[W_TAU] = self.tau_n_m * x[DTH];
        d
    }
}

impl ModeField<N> for Field {
    fn deriv(&self, x: &State) -> State {
        Field::deriv(self, x)
    }
    fn model(&self) -> &ModelParams {
        &self.p.model
    }
    fn modes(&self) -> (Phase, CarriageMode, LegMode, bool) {
        (self.phase, self.carriage, self.leg, self.apex_pending)
    }
    fn carriage_m(&self, x: &State) -> (f64, f64) {
        (x[LA], x[DLA])
    }
    fn leg_rate_m_per_s(&self, x: &State) -> f64 {
        x[DR]
    }
    fn leg_length(&self, x: &State) -> f64 {
        self.leg_length_m(x)
    }
    fn carriage_force(&self, x: &State) -> f64 {
        self.carriage_force_n(x)
    }
    fn leg_force(&self, x: &State) -> f64 {
        self.leg_force_n(x)
    }
    // The foot reaches the ground: y − L0 cos θ ≤ y_g.
    fn touchdown_value(&self, x: &State) -> f64 {
        self.ground_m + self.p.model.l0_m * x[TH].cos() - x[R]
    }
}
