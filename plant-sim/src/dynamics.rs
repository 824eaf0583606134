//! The equations of motion of MODEL.md §2 for one smooth mode, the switching surfaces (guards)
//! of that mode, and the rules that pick the next mode at a switch.
//!
//! Written from MODEL.md directly and independently of `control::stance` (which solves the same
//! model in closed form), so that each checks the other.

use control::ModelParams;

use crate::error::PlantError;
use crate::modes::{CarriageMode, LegMode, Phase};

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
    let positive = [
        ("l0_m", p.l0_m),
        ("me_kg", p.me_kg),
        ("ms_kg", p.ms_kg),
        ("mf_kg", p.mf_kg),
        ("k_n_per_m", p.k_n_per_m),
        ("gamma_n_per_a", p.gamma_n_per_a),
        ("g_m_per_s2", p.g_m_per_s2),
        ("la_max_m", p.la_max_m),
    ];
    for (name, value) in positive {
        if !(value.is_finite() && value > 0.0) {
            let rule = "must be finite and > 0";
            return Err(PlantError::InvalidParam { name, value, rule });
        }
    }
    let non_negative = [
        ("c_m", p.c_m),
        ("b1_n_s_per_m", p.b1_n_s_per_m),
        ("f1_n", p.f1_n),
        ("b2_n_s_per_m", p.b2_n_s_per_m),
        ("f2_n", p.f2_n),
    ];
    for (name, value) in non_negative {
        if !(value.is_finite() && value >= 0.0) {
            let rule = "must be finite and >= 0";
            return Err(PlantError::InvalidParam { name, value, rule });
        }
    }
    Ok(())
}

/// One smooth mode of the hybrid system with its constant input: everything the right-hand side
/// and the guards depend on.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Field {
    pub p: ModelParams,
    pub phase: Phase,
    pub carriage: CarriageMode,
    /// Meaningful in stance only (in flight the rod is at its extension stop).
    pub leg: LegMode,
    pub ground_m: f64,
    pub u_a: f64,
    /// In flight: the apex is still ahead (guards the apex event, and keeps the touchdown guard off
    /// while the hopper rises).
    pub apex_pending: bool,
}

impl Field {
    /// L: hip height above the ground under the foot in stance, L0 in flight.
    pub fn leg_length_m(&self, x: &State) -> f64 {
        match self.phase {
            Phase::Stance => x[Y] - self.ground_m,
            Phase::Flight => self.p.l0_m,
        }
    }

    /// Spring compression c + La + L0 − L.
    pub fn spring_compression_m(&self, x: &State) -> f64 {
        self.p.c_m + x[LA] + self.p.l0_m - self.leg_length_m(x)
    }

    /// Net force on the carriage other than friction: spring and actuator.
    pub fn carriage_force_n(&self, x: &State) -> f64 {
        -self.p.k_n_per_m * self.spring_compression_m(x) + self.p.gamma_n_per_a * self.u_a
    }

    /// Net force on the sprung mass in stance other than friction: spring and gravity.
    pub fn leg_force_n(&self, x: &State) -> f64 {
        self.p.k_n_per_m * self.spring_compression_m(x) - self.p.ms_kg * self.p.g_m_per_s2
    }

    /// ẋ in this mode.
    pub fn deriv(&self, x: &State) -> State {
        let p = &self.p;
        let mut d = [0.0; N];
        let dla = x[DLA];
        // Carriage: sliding modes feel kinetic friction against the motion; the rest modes hold
        // L̇a = 0 exactly (the mode itself is the stick constraint).
        let f1_sign = match self.carriage {
            CarriageMode::SlidePos => 1.0,
            CarriageMode::SlideNeg => -1.0,
            _ => 0.0,
        };
        if f1_sign != 0.0 {
            let force = self.carriage_force_n(x) - p.b1_n_s_per_m * dla - f1_sign * p.f1_n;
            d[LA] = dla;
            d[DLA] = force / p.me_kg;
            d[W_ACT] = p.gamma_n_per_a * self.u_a * dla;
            d[E_B1] = p.b1_n_s_per_m * dla * dla;
            d[E_F1] = f1_sign * p.f1_n * dla;
        }
        let dy = x[DY];
        match self.phase {
            Phase::Flight => {
                d[Y] = dy;
                d[DY] = -p.g_m_per_s2;
            }
            Phase::Stance => {
                let f2_sign = match self.leg {
                    LegMode::Extend => 1.0,
                    LegMode::Compress => -1.0,
                    // Friction or the rod stop holds L̇ = 0.
                    LegMode::Stuck | LegMode::AtStop => 0.0,
                };
                if f2_sign != 0.0 {
                    let force = self.leg_force_n(x) - p.b2_n_s_per_m * dy - f2_sign * p.f2_n;
                    d[Y] = dy;
                    d[DY] = force / p.ms_kg;
                    d[E_B2] = p.b2_n_s_per_m * dy * dy;
                    d[E_F2] = f2_sign * p.f2_n * dy;
                }
            }
        }
        d
    }
}

/// The mode rules the 1D and the planar plant share: their modes, guards and rest rules are
/// the same, only the state layout and the leg geometry differ. Each plant's `Field` says what
/// those are; the rules are the default methods, written once.
pub(crate) trait ModeField<const N: usize> {
    /// ẋ in this mode.
    fn deriv(&self, x: &[f64; N]) -> [f64; N];
    fn model(&self) -> &ModelParams;
    /// Phase, carriage mode, leg mode and the apex-pending flag of this mode.
    fn modes(&self) -> (Phase, CarriageMode, LegMode, bool);
    /// Carriage position La and velocity L̇a.
    fn carriage_m(&self, x: &[f64; N]) -> (f64, f64);
    /// L̇ in stance, the hip's vertical velocity in flight.
    fn leg_rate_m_per_s(&self, x: &[f64; N]) -> f64;
    /// L: the leg length in stance, L0 in flight.
    fn leg_length(&self, x: &[f64; N]) -> f64;
    /// Net force on the carriage other than friction.
    fn carriage_force(&self, x: &[f64; N]) -> f64;
    /// Net force along the leg in stance other than friction.
    fn leg_force(&self, x: &[f64; N]) -> f64;
    /// The touchdown guard: > 0 once the foot has reached the ground.
    fn touchdown_value(&self, x: &[f64; N]) -> f64;

    /// The guards active in this mode (at most two for the carriage and two for the leg/flight).
    fn guards(&self) -> ([Guard; 4], usize) {
        let (phase, carriage, leg, apex_pending) = self.modes();
        mode_guards(phase, carriage, leg, apex_pending)
    }

    /// The guard function: ≤ 0 while the mode holds, > 0 once its event has happened.
    fn guard_value(&self, guard: Guard, x: &[f64; N]) -> f64 {
        let p = self.model();
        let (_, carriage, leg, _) = self.modes();
        let (la, dla) = self.carriage_m(x);
        let dl = self.leg_rate_m_per_s(x);
        match guard {
            Guard::CarriageVelocityZero => match carriage {
                CarriageMode::SlideNeg => dla,
                _ => -dla,
            },
            Guard::CarriageHitsTravel => la - p.la_max_m,
            Guard::CarriageHitsHome => -la,
            Guard::CarriageBreaksPos => self.carriage_force(x) - p.f1_n,
            Guard::CarriageBreaksNeg => -(self.carriage_force(x) + p.f1_n),
            Guard::LegVelocityZero => match leg {
                LegMode::Compress => dl,
                _ => -dl,
            },
            Guard::LegBreaksPos => self.leg_force(x) - p.f2_n,
            Guard::LegBreaksNeg => -(self.leg_force(x) + p.f2_n),
            Guard::Liftoff => self.leg_length(x) - p.l0_m,
            Guard::Touchdown => self.touchdown_value(x),
            Guard::Apex => -dl,
        }
    }

    /// The carriage mode at zero velocity: it slides if the net force beats static friction
    /// (unless a stop is in the way), otherwise it stays where it is.
    fn carriage_at_rest(&self, x: &[f64; N]) -> CarriageMode {
        let p = self.model();
        let (la, _) = self.carriage_m(x);
        let at_home = la <= 0.0;
        let at_travel = la >= p.la_max_m;
        let force = self.carriage_force(x);
        if force > p.f1_n && !at_travel {
            CarriageMode::SlidePos
        } else if force < -p.f1_n && !at_home {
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

impl ModeField<N> for Field {
    fn deriv(&self, x: &State) -> State {
        Field::deriv(self, x)
    }
    fn model(&self) -> &ModelParams {
        &self.p
    }
    fn modes(&self) -> (Phase, CarriageMode, LegMode, bool) {
        (self.phase, self.carriage, self.leg, self.apex_pending)
    }
    fn carriage_m(&self, x: &State) -> (f64, f64) {
        (x[LA], x[DLA])
    }
    fn leg_rate_m_per_s(&self, x: &State) -> f64 {
        x[DY]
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
    fn touchdown_value(&self, x: &State) -> f64 {
        self.ground_m + self.p.l0_m - x[Y]
    }
}

/// The guards active in a mode (at most two for the carriage and two for the leg/flight); the
/// 1D and the planar plant share the modes and so this list.
pub(crate) fn mode_guards(
    phase: Phase,
    carriage: CarriageMode,
    leg: LegMode,
    apex_pending: bool,
) -> ([Guard; 4], usize) {
    let mut list = [Guard::Apex; 4];
    let mut n = 0;
    let mut push = |g: Guard| {
        list[n] = g;
        n += 1;
    };
    match carriage {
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
    match (phase, leg) {
        (Phase::Flight, _) if apex_pending => push(Guard::Apex),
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
}
