//! The equations of motion of docs/hopper-model.md §2 for one smooth mode of the 1D robot, its jump maps and
//! what it reports; the switching surfaces (guards) of a mode and the rules that pick the next
//! mode at a switch, which the planar robot shares ([`ModeField`]).
//!
//! Written from docs/hopper-model.md directly and independently of `control::stance` (which solves the same
//! model in closed form), so that each checks the other.

use control::ModelParams;

use crate::energy::EnergyAccount;
use crate::error::PlantError;
use crate::hybrid::{HybridField, Impacts};
use crate::modes::{CarriageFriction, CarriageMode, LegMode, Mode, Phase};
use crate::plant::PlantState;

/// Layout of the integrated state. The hip height is in the world frame in both phases; in stance
/// L = y − ground. The last five entries are the integrated energy flows of the bookkeeping.
pub(crate) const Y: usize = 0;
pub(crate) const DY: usize = 1;
pub(crate) const LA: usize = 2;
pub(crate) const DLA: usize = 3;
/// Actuator work ∫ γ u L̇a dt.
pub(crate) const W_ACT: usize = 4;
/// ∫ b1 L̇a² dt.
pub(crate) const E_B1: usize = 5;
/// ∫ f1 |L̇a| dt.
pub(crate) const E_F1: usize = 6;
/// ∫ b2 L̇² dt (stance).
pub(crate) const E_B2: usize = 7;
/// ∫ f2 |L̇| dt (stance).
pub(crate) const E_F2: usize = 8;
pub(crate) const N: usize = 9;

pub(crate) type State = [f64; N];

/// Checks that the parameters describe a physical hopper (the plant divides by the masses).
pub fn validate_params(p: &ModelParams) -> Result<(), PlantError> {
    // (name, value, whether 0 is allowed), the strictly positive ones first.
    let rules = [
        ("l0_m", p.l0_m, false),
        ("me_kg", p.me_kg, false),
        ("ms_kg", p.ms_kg, false),
        ("mf_kg", p.mf_kg, false),
        ("k_n_per_m", p.k_n_per_m, false),
        ("gamma_n_per_a", p.gamma_n_per_a, false),
        ("g_m_per_s2", p.g_m_per_s2, false),
        ("la_max_m", p.la_max_m, false),
        ("c_m", p.c_m, true),
        ("b1_n_s_per_m", p.b1_n_s_per_m, true),
        ("f1_n", p.f1_n, true),
        ("b2_n_s_per_m", p.b2_n_s_per_m, true),
        ("f2_n", p.f2_n, true),
    ];
    for (name, value, zero_ok) in rules {
        let ok = value.is_finite() && (value > 0.0 || (zero_ok && value == 0.0));
        if !ok {
            let rule = if zero_ok {
                "must be finite and >= 0"
            } else {
                "must be finite and > 0"
            };
            return Err(PlantError::InvalidParam { name, value, rule });
        }
    }
    Ok(())
}

/// One smooth mode of the 1D hybrid system with its constant input: everything the right-hand
/// side and the guards depend on.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Field {
    pub p: ModelParams,
    pub mode: Mode,
    pub u_a: f64,
    /// The carriage's friction when it is not the model's Coulomb f1 (realism).
    pub friction: Option<CarriageFriction>,
}

impl Field {
    /// L, L̇ (L0 and 0 in flight).
    pub fn leg_m(&self, x: &State) -> (f64, f64) {
        match self.mode.phase {
            Phase::Stance => (x[Y] - self.mode.ground_m, x[DY]),
            Phase::Flight => (self.p.l0_m, 0.0),
        }
    }

    /// Spring compression c + La + L0 − L.
    pub fn spring_compression_m(&self, x: &State) -> f64 {
        self.p.c_m + x[LA] + self.p.l0_m - self.leg_length(x)
    }
}

impl ModeField<N> for Field {
    const CARRIAGE: usize = LA;
    const CARRIAGE_RATE: usize = DLA;
    const LEG: usize = Y;
    const LEG_RATE: usize = DY;

    fn deriv(&self, x: &State) -> State {
        let p = &self.p;
        let mut d = [0.0; N];
        let dla = x[DLA];
        // Carriage: sliding modes feel kinetic friction against the motion; the rest modes hold
        // L̇a = 0 exactly (the mode itself is the stick constraint).
        let f1_sign = match self.mode.carriage {
            CarriageMode::SlidePos => 1.0,
            CarriageMode::SlideNeg => -1.0,
            _ => 0.0,
        };
        if f1_sign != 0.0 {
            let f1 = self.sliding_friction_n(f1_sign, dla);
            let force = self.carriage_force(x) - p.b1_n_s_per_m * dla - f1_sign * f1;
            d[LA] = dla;
            d[DLA] = force / p.me_kg;
            d[W_ACT] = p.gamma_n_per_a * self.u_a * dla;
            d[E_B1] = p.b1_n_s_per_m * dla * dla;
            d[E_F1] = f1_sign * f1 * dla;
        }
        let dy = x[DY];
        match self.mode.phase {
            Phase::Flight => {
                d[Y] = dy;
                d[DY] = -p.g_m_per_s2;
            }
            Phase::Stance => {
                let f2_sign = match self.mode.leg {
                    LegMode::Extend => 1.0,
                    LegMode::Compress => -1.0,
                    // Friction or the rod stop holds L̇ = 0.
                    LegMode::Stuck | LegMode::AtStop => 0.0,
                };
                if f2_sign != 0.0 {
                    let force = self.leg_force(x) - p.b2_n_s_per_m * dy - f2_sign * p.f2_n;
                    d[Y] = dy;
                    d[DY] = force / p.ms_kg;
                    d[E_B2] = p.b2_n_s_per_m * dy * dy;
                    d[E_F2] = f2_sign * p.f2_n * dy;
                }
            }
        }
        d
    }

    fn model(&self) -> &ModelParams {
        &self.p
    }

    fn mode(&self) -> &Mode {
        &self.mode
    }

    fn friction(&self) -> Option<&CarriageFriction> {
        self.friction.as_ref()
    }

    /// L: hip height above the ground under the foot in stance, L0 in flight.
    fn leg_length(&self, x: &State) -> f64 {
        match self.mode.phase {
            Phase::Stance => x[Y] - self.mode.ground_m,
            Phase::Flight => self.p.l0_m,
        }
    }

    /// Spring and actuator.
    fn carriage_force(&self, x: &State) -> f64 {
        -self.p.k_n_per_m * self.spring_compression_m(x) + self.p.gamma_n_per_a * self.u_a
    }

    /// Spring and gravity on the sprung mass.
    fn leg_force(&self, x: &State) -> f64 {
        self.p.k_n_per_m * self.spring_compression_m(x) - self.p.ms_kg * self.p.g_m_per_s2
    }

    fn touchdown_value(&self, x: &State) -> f64 {
        self.mode.ground_m + self.p.l0_m - x[Y]
    }
}

impl HybridField<N> for Field {
    fn mode_mut(&mut self) -> &mut Mode {
        &mut self.mode
    }

    fn hold(&mut self, u_a: f64, _tau_n_m: f64) {
        self.u_a = u_a;
    }

    /// The foot stops dead; the sprung mass keeps its velocity.
    fn touchdown_map(&mut self, x: &mut State) -> f64 {
        0.5 * self.p.mf_kg * x[DY] * x[DY]
    }

    /// Momentum is conserved: the hip keeps ms/(ms+mf) of L̇.
    fn liftoff_map(&self, x: &mut State) -> (f64, f64) {
        let p = &self.p;
        let v = x[DY];
        let m = p.ms_kg + p.mf_kg;
        let loss_j = 0.5 * p.ms_kg * p.mf_kg / m * v * v;
        x[DY] = p.ms_kg * v / m;
        (v, loss_j)
    }

    fn foot_height_m(&self, x: &State) -> f64 {
        x[Y] - self.p.l0_m
    }

    fn foot_rate_m_per_s(&self, x: &State) -> f64 {
        x[DY]
    }

    /// The 1D robot hops in place with its leg upright: x, ẋ, θ, θ̇ and the foot's x are 0.
    fn state(&self, x: &State, t_s: f64, step: usize) -> PlantState {
        let m = &self.mode;
        let (l_m, dl_m_per_s) = self.leg_m(x);
        PlantState {
            t_s,
            phase: m.phase,
            hip_x_m: 0.0,
            hip_y_m: x[Y],
            hip_dx_m_per_s: 0.0,
            hip_dy_m_per_s: x[DY],
            theta_rad: 0.0,
            dtheta_rad_per_s: 0.0,
            la_m: x[LA],
            dla_m_per_s: x[DLA],
            l_m,
            dl_m_per_s,
            ground_m: m.ground_m,
            foot_x_m: 0.0,
            step,
            carriage: m.carriage,
            leg: (m.phase == Phase::Stance).then_some(m.leg),
        }
    }

    fn energy(&self, x: &State, impacts: &Impacts) -> EnergyAccount {
        let foot = match self.mode.phase {
            Phase::Stance => [self.mode.ground_m, 0.0],
            Phase::Flight => [x[Y] - self.p.l0_m, x[DY]],
        };
        let mech = self.mechanical_j(x, [x[Y], x[DY]], foot);
        impacts.ledger(mech, flows(x))
    }
}

impl Field {
    /// [kinetic, potential, spring] energy with the hip and the foot at `hip`, `foot` (height
    /// and vertical velocity each) and the carriage and the spring of `x`.
    pub(crate) fn mechanical_j(&self, x: &State, hip: [f64; 2], foot: [f64; 2]) -> [f64; 3] {
        let p = &self.p;
        let ([y, dy], [y_foot, dy_foot]) = (hip, foot);
        let s = self.spring_compression_m(x);
        let kinetic_j =
            0.5 * (p.ms_kg * dy * dy + p.mf_kg * dy_foot * dy_foot + p.me_kg * x[DLA] * x[DLA]);
        let potential_j = p.g_m_per_s2 * (p.ms_kg * y + p.mf_kg * y_foot);
        let spring_j = 0.5 * p.k_n_per_m * s * s;
        [kinetic_j, potential_j, spring_j]
    }
}

/// The energy flows the 1D state integrates, in the order of [`Impacts::ledger`].
pub(crate) fn flows(x: &State) -> [f64; 6] {
    [x[W_ACT], 0.0, x[E_B1], x[E_F1], x[E_B2], x[E_F2]]
}

/// The mode rules the 1D and the planar plant share: their modes, guards and rest rules are
/// the same, only the state layout and the leg geometry differ. Each plant's field says what
/// those are; the rules are the default methods, written once.
pub(crate) trait ModeField<const N: usize> {
    /// Where the carriage La and its rate L̇a sit in the state.
    const CARRIAGE: usize;
    const CARRIAGE_RATE: usize;
    /// Where the leg coordinate (the hip height, or R = y_g + L in the planar stance) and its
    /// rate (L̇ in stance, the hip's vertical velocity in flight) sit in the state.
    const LEG: usize;
    const LEG_RATE: usize;

    /// ẋ in this mode.
    fn deriv(&self, x: &[f64; N]) -> [f64; N];
    fn model(&self) -> &ModelParams;
    fn mode(&self) -> &Mode;
    /// L: the leg length in stance, L0 in flight.
    fn leg_length(&self, x: &[f64; N]) -> f64;
    /// Net force on the carriage other than friction.
    fn carriage_force(&self, x: &[f64; N]) -> f64;
    /// The carriage's friction when it is not the model's Coulomb f1.
    fn friction(&self) -> Option<&CarriageFriction>;

    /// The carriage's friction magnitude sliding at `dla` in the direction `sign` (±1): the
    /// model's f1, or the realism profile's Stribeck curve.
    fn sliding_friction_n(&self, sign: f64, dla: f64) -> f64 {
        match self.friction() {
            None => self.model().f1_n,
            Some(f) => f.sliding_n(sign, dla),
        }
    }

    /// The force the resting carriage must beat to slide in the direction `sign` (±1).
    fn breakaway_n(&self, sign: f64) -> f64 {
        match self.friction() {
            None => self.model().f1_n,
            Some(f) => f.breakaway_n(sign),
        }
    }
    /// Net force along the leg in stance other than friction.
    fn leg_force(&self, x: &[f64; N]) -> f64;
    /// The touchdown guard: > 0 once the foot has reached the ground.
    fn touchdown_value(&self, x: &[f64; N]) -> f64;

    /// The guards active in this mode (at most two for the carriage and two for the leg/flight,
    /// and the compliant floor's one).
    fn guards(&self) -> ([Guard; MAX_GUARDS], usize) {
        mode_guards(self.mode())
    }

    /// The guard function: ≤ 0 while the mode holds, > 0 once its event has happened.
    fn guard_value(&self, guard: Guard, x: &[f64; N]) -> f64 {
        let p = self.model();
        let mode = self.mode();
        let (la, dla) = (x[Self::CARRIAGE], x[Self::CARRIAGE_RATE]);
        let dl = x[Self::LEG_RATE];
        match guard {
            Guard::CarriageVelocityZero => match mode.carriage {
                CarriageMode::SlideNeg => dla,
                _ => -dla,
            },
            Guard::CarriageHitsTravel => la - p.la_max_m,
            Guard::CarriageHitsHome => -la,
            Guard::CarriageBreaksPos => self.carriage_force(x) - self.breakaway_n(1.0),
            Guard::CarriageBreaksNeg => -(self.carriage_force(x) + self.breakaway_n(-1.0)),
            Guard::LegVelocityZero => match mode.leg {
                LegMode::Compress => dl,
                _ => -dl,
            },
            Guard::LegBreaksPos => self.leg_force(x) - p.f2_n,
            Guard::LegBreaksNeg => -(self.leg_force(x) + p.f2_n),
            Guard::Liftoff => self.leg_length(x) - p.l0_m,
            Guard::Touchdown => self.touchdown_value(x),
            Guard::Apex => -dl,
            Guard::FloorRelease | Guard::FloorContact => self.floor_value(guard, x),
        }
    }

    /// The compliant floor's guards (`ground::GroundField`); a rigid ground has none, so they
    /// never fire.
    fn floor_value(&self, _guard: Guard, _x: &[f64; N]) -> f64 {
        -1.0
    }

    /// The carriage mode at zero velocity: it slides if the net force beats static friction
    /// (unless a stop is in the way), otherwise it stays where it is.
    fn carriage_at_rest(&self, x: &[f64; N]) -> CarriageMode {
        let p = self.model();
        let la = x[Self::CARRIAGE];
        let at_home = la <= 0.0;
        let at_travel = la >= p.la_max_m;
        let force = self.carriage_force(x);
        if force > self.breakaway_n(1.0) && !at_travel {
            CarriageMode::SlidePos
        } else if force < -self.breakaway_n(-1.0) && !at_home {
            CarriageMode::SlideNeg
        } else if at_home {
            CarriageMode::Home
        } else if at_travel {
            CarriageMode::Travel
        } else {
            CarriageMode::Stuck
        }
    }

    /// The leg mode just after the rod came to rest on its extension stop (L = L0, L̇ = 0): the
    /// stop holds it unless the net force compresses the leg past static friction.
    fn leg_at_stop(&self, x: &[f64; N]) -> LegMode {
        if self.leg_force(x) < -self.model().f2_n {
            LegMode::Compress
        } else {
            LegMode::AtStop
        }
    }

    /// The leg mode at zero velocity in stance.
    fn leg_at_rest(&self, x: &[f64; N]) -> LegMode {
        let force = self.leg_force(x);
        let f2_n = self.model().f2_n;
        if force > f2_n {
            LegMode::Extend
        } else if force < -f2_n {
            LegMode::Compress
        } else {
            LegMode::Stuck
        }
    }
}

/// Room for the guards of one mode: two for the carriage, two for the leg or the flight, one for
/// the compliant floor.
pub(crate) const MAX_GUARDS: usize = 5;

/// The guards active in a mode (at most two for the carriage and two for the leg/flight); the
/// 1D and the planar plant share the modes and so this list.
pub(crate) fn mode_guards(mode: &Mode) -> ([Guard; MAX_GUARDS], usize) {
    let mut list = [Guard::Apex; MAX_GUARDS];
    let mut n = 0;
    let mut push = |g: Guard| {
        list[n] = g;
        n += 1;
    };
    match mode.carriage {
        CarriageMode::SlidePos => {
            push(Guard::CarriageVelocityZero);
            push(Guard::CarriageHitsTravel);
        }
        CarriageMode::SlideNeg => {
            push(Guard::CarriageVelocityZero);
            push(Guard::CarriageHitsHome);
        }
        CarriageMode::Stuck => {
            push(Guard::CarriageBreaksPos);
            push(Guard::CarriageBreaksNeg);
        }
        CarriageMode::Home => push(Guard::CarriageBreaksPos),
        CarriageMode::Travel => push(Guard::CarriageBreaksNeg),
    }
    match (mode.phase, mode.leg) {
        (Phase::Flight, _) if mode.apex_pending => push(Guard::Apex),
        (Phase::Flight, _) => push(Guard::Touchdown),
        (Phase::Stance, LegMode::Compress) => push(Guard::LegVelocityZero),
        (Phase::Stance, LegMode::Extend) => {
            push(Guard::LegVelocityZero);
            push(Guard::Liftoff);
        }
        (Phase::Stance, LegMode::Stuck) => {
            push(Guard::LegBreaksPos);
            push(Guard::LegBreaksNeg);
        }
        // The stop takes any extending force; only a compressing one beyond f2 frees the leg.
        (Phase::Stance, LegMode::AtStop) => push(Guard::LegBreaksNeg),
    }
    (list, n)
}

/// The switching surfaces of the hybrid system.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Guard {
    /// A sliding carriage comes to rest (L̇a reaches 0).
    CarriageVelocityZero,
    CarriageHitsTravel,
    CarriageHitsHome,
    /// A resting carriage breaks away: net force exceeds +f1, resp. −f1.
    CarriageBreaksPos,
    CarriageBreaksNeg,
    /// The leg velocity reaches 0 in stance.
    LegVelocityZero,
    LegBreaksPos,
    LegBreaksNeg,
    /// L returns to L0 while extending: the rod hits its stop (a lift-off, or a rest on the
    /// stop when too slow, see `hybrid::ROD_STOP_REST_RISE_M`).
    Liftoff,
    /// The foot reaches the ground.
    Touchdown,
    /// Top of flight: ẏ reaches 0.
    Apex,
    /// The compliant floor's normal force reaches 0: the foot leaves the floor.
    FloorRelease,
    /// The foot in the air in stance reaches the floor's surface again.
    FloorContact,
}
