//! The hybrid integrator: RK4 inside one smooth mode, events located by bisection on
//! re-integration from the step start, then the jump map of the event and the next mode.
//!
//! Shared by the closed-loop `Plant`, `simulate_stance` and `hop`. Nothing here allocates.

use control::ModelParams;

use crate::dynamics::{DLA, DY, E_B1, E_B2, E_F1, E_F2, Field, Guard, LA, N, State, W_ACT, Y};
use crate::energy::EnergyAccount;
use crate::integrator::rk4_step;
use crate::modes::{CarriageMode, LegMode, Phase};

/// The default internal step: RK4 at 1e-4 s resolves the ≈ 20 rad/s stance dynamics to ≈ 1e-11
/// (the convergence test halves it).
pub const DEFAULT_STEP_S: f64 = 1e-4;

/// Event times are bisected down to this bracket width.
const EVENT_TIME_TOL_S: f64 = 1e-14;
/// Bisection from a 1e-4 s step to 1e-14 s takes ≈ 33 halvings; the cap only guards odd steps.
const MAX_BISECTIONS: usize = 80;
/// After this many events in a row at zero elapsed time, one step is taken without the
/// immediate-event check, so that a degenerate state can never hang the simulation.
const MAX_INSTANT_EVENTS: usize = 16;

/// What happened at the end of a step, if anything.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Fired {
    /// The carriage or the leg changed mode (in either phase).
    Mode,
    /// The rod hit its stop; `dl_m_per_s` is L̇ just before, the hip keeps ms/(ms+mf) of it.
    Liftoff {
        dl_m_per_s: f64,
    },
    Touchdown,
    Apex {
        height_m: f64,
    },
}

/// One step taken: where it started (for dense output by re-integration) and its event.
#[derive(Debug, Clone, Copy)]
pub(crate) struct StepTaken {
    pub t0_s: f64,
    pub x0: State,
    pub field0: Field,
    pub fired: Option<Fired>,
}

#[derive(Debug, Clone, Copy)]
pub(crate) struct Hybrid {
    pub field: Field,
    pub t_s: f64,
    pub x: State,
    pub step_s: f64,
    stop_impacts_j: f64,
    touchdown_j: f64,
    liftoff_j: f64,
    instant_events: usize,
}

/// The state after re-integrating one step of length `h` from `x0` in `field`.
pub(crate) fn reintegrate(field: &Field, x0: &State, h: f64) -> State {
    if h == 0.0 {
        return *x0;
    }
    rk4_step(|x| field.deriv(x), x0, h)
}

impl Hybrid {
    /// In flight at rest at height `y_m` (an apex), carriage at its home stop, current zero.
    pub fn at_apex(p: ModelParams, y_m: f64, ground_m: f64, step_s: f64) -> Hybrid {
        let mut x = [0.0; N];
        x[Y] = y_m;
        let field = Field {
            p,
            phase: Phase::Flight,
            carriage: CarriageMode::Home,
            leg: LegMode::Extend,
            ground_m,
            u_a: 0.0,
            apex_pending: false,
        };
        let mut h = Hybrid::new(field, x, step_s);
        h.field.carriage = h.field.carriage_at_rest(&h.x);
        h
    }

    /// In stance on ground 0 from [La, L, L̇a, L̇]; the caller has checked the state is inside the
    /// stops and does not move into one.
    pub fn in_stance(p: ModelParams, s: [f64; 4], u_a: f64, step_s: f64) -> Hybrid {
        let mut x = [0.0; N];
        x[LA] = s[0];
        x[Y] = s[1];
        x[DLA] = s[2];
        x[DY] = s[3];
        let field = Field {
            p,
            phase: Phase::Stance,
            carriage: CarriageMode::Stuck,
            leg: LegMode::Stuck,
            ground_m: 0.0,
            u_a,
            apex_pending: false,
        };
        let mut h = Hybrid::new(field, x, step_s);
        h.field.carriage = if s[2] > 0.0 {
            CarriageMode::SlidePos
        } else if s[2] < 0.0 {
            CarriageMode::SlideNeg
        } else {
            h.field.carriage_at_rest(&h.x)
        };
        h.field.leg = if s[3] > 0.0 {
            LegMode::Extend
        } else if s[3] < 0.0 {
            LegMode::Compress
        } else {
            h.field.leg_at_rest(&h.x)
        };
        h
    }

    fn new(field: Field, x: State, step_s: f64) -> Hybrid {
        Hybrid {
            field,
            t_s: 0.0,
            x,
            step_s,
            stop_impacts_j: 0.0,
            touchdown_j: 0.0,
            liftoff_j: 0.0,
            instant_events: 0,
        }
    }

    /// Holds a new current from now on. A resting carriage may break away under it.
    pub fn set_current(&mut self, u_a: f64) {
        self.field.u_a = u_a;
        if self.field.carriage.at_rest() {
            self.field.carriage = self.field.carriage_at_rest(&self.x);
        }
    }

    /// Lands now on ground `ground_m` (used when a hop cannot clear the next step).
    pub fn touch_down_now(&mut self, ground_m: f64) {
        self.field.ground_m = ground_m;
        self.apply(Guard::Touchdown);
    }

    /// One step of at most `step_s`, ending at `t_end_s` at the latest, cut short at the first
    /// event (whose jump map is then applied).
    pub fn step_until(&mut self, t_end_s: f64) -> StepTaken {
        let t0_s = self.t_s;
        let x0 = self.x;
        let field0 = self.field;
        let remaining = t_end_s - t0_s;
        let h = remaining.min(self.step_s);
        let fired = match self.locate(&x0, h) {
            Some((guard, tau, x)) => {
                self.instant_events = if tau == 0.0 {
                    self.instant_events + 1
                } else {
                    0
                };
                self.x = x;
                self.t_s = t0_s + tau;
                self.apply(guard)
            }
            None => {
                self.instant_events = 0;
                self.x = reintegrate(&field0, &x0, h);
                self.t_s = if h == remaining { t_end_s } else { t0_s + h };
                None
            }
        };
        StepTaken {
            t0_s,
            x0,
            field0,
            fired,
        }
    }

    /// The first guard to fire within the step of length `h` from `x0`, its time from the step
    /// start and the state there (just past the switching surface).
    fn locate(&self, x0: &State, h: f64) -> Option<(Guard, f64, State)> {
        let (guards, n) = self.field.guards();
        let guards = &guards[..n];
        let fires = |g: &Guard, x: &State| self.field.guard_value(*g, x) > 0.0;
        if self.instant_events < MAX_INSTANT_EVENTS
            && let Some(g) = guards.iter().find(|g| fires(g, x0))
        {
            return Some((*g, 0.0, *x0));
        }
        let x1 = reintegrate(&self.field, x0, h);
        if !guards.iter().any(|g| fires(g, &x1)) {
            return None;
        }
        // Bisect for the earliest time at which any guard has fired.
        let (mut lo, mut hi, mut x_hi) = (0.0, h, x1);
        for _ in 0..MAX_BISECTIONS {
            if hi - lo <= EVENT_TIME_TOL_S {
                break;
            }
            let mid = 0.5 * (lo + hi);
            let x_mid = reintegrate(&self.field, x0, mid);
            if guards.iter().any(|g| fires(g, &x_mid)) {
                (hi, x_hi) = (mid, x_mid);
            } else {
                lo = mid;
            }
        }
        let guard = guards.iter().find(|g| fires(g, &x_hi))?;
        Some((*guard, hi, x_hi))
    }

    /// The jump map and the next mode of a fired guard.
    fn apply(&mut self, guard: Guard) -> Option<Fired> {
        let p = self.field.p;
        let x = &mut self.x;
        match guard {
            Guard::CarriageVelocityZero => {
                x[DLA] = 0.0;
                self.field.carriage = self.field.carriage_at_rest(x);
            }
            Guard::CarriageHitsTravel | Guard::CarriageHitsHome => {
                // Inelastic contact: the carriage's kinetic energy is lost.
                self.stop_impacts_j += 0.5 * p.me_kg * x[DLA] * x[DLA];
                x[DLA] = 0.0;
                x[LA] = if guard == Guard::CarriageHitsHome {
                    0.0
                } else {
                    p.la_max_m
                };
                self.field.carriage = self.field.carriage_at_rest(x);
            }
            Guard::CarriageBreaksPos => self.field.carriage = CarriageMode::SlidePos,
            Guard::CarriageBreaksNeg => self.field.carriage = CarriageMode::SlideNeg,
            Guard::LegVelocityZero => {
                x[DY] = 0.0;
                self.field.leg = self.field.leg_at_rest(x);
            }
            Guard::LegBreaksPos => self.field.leg = LegMode::Extend,
            Guard::LegBreaksNeg => self.field.leg = LegMode::Compress,
            Guard::Liftoff => return Some(self.lift_off()),
            Guard::Touchdown => {
                // The foot stops dead; the sprung mass keeps its velocity.
                self.touchdown_j += 0.5 * p.mf_kg * x[DY] * x[DY];
                self.field.phase = Phase::Stance;
                self.field.leg = if x[DY] < 0.0 {
                    LegMode::Compress
                } else {
                    self.field.leg_at_rest(x)
                };
                return Some(Fired::Touchdown);
            }
            Guard::Apex => {
                self.field.apex_pending = false;
                return Some(Fired::Apex { height_m: x[Y] });
            }
        }
        Some(Fired::Mode)
    }

    /// The rod hits its stop and drags the foot along: momentum is conserved.
    fn lift_off(&mut self) -> Fired {
        let p = self.field.p;
        let v = self.x[DY];
        let m = p.ms_kg + p.mf_kg;
        self.liftoff_j += 0.5 * p.ms_kg * p.mf_kg / m * v * v;
        self.x[DY] = p.ms_kg * v / m;
        self.field.phase = Phase::Flight;
        self.field.apex_pending = true;
        Fired::Liftoff { dl_m_per_s: v }
    }

    /// L, L̇ (L0 and 0 in flight).
    pub fn leg(&self) -> (f64, f64) {
        match self.field.phase {
            Phase::Stance => (self.x[Y] - self.field.ground_m, self.x[DY]),
            Phase::Flight => (self.field.p.l0_m, 0.0),
        }
    }

    /// [La, L, L̇a, L̇] of a state in a mode.
    pub fn stance_vector(field: &Field, x: &State) -> [f64; 4] {
        [x[LA], field.leg_length_m(x), x[DLA], x[DY]]
    }

    pub fn energy(&self) -> EnergyAccount {
        let p = &self.field.p;
        let x = &self.x;
        let (y_foot, dy_foot) = match self.field.phase {
            Phase::Stance => (self.field.ground_m, 0.0),
            Phase::Flight => (x[Y] - p.l0_m, x[DY]),
        };
        let s = self.field.spring_compression_m(x);
        EnergyAccount {
            kinetic_j: 0.5
                * (p.ms_kg * x[DY] * x[DY]
                    + p.mf_kg * dy_foot * dy_foot
                    + p.me_kg * x[DLA] * x[DLA]),
            potential_j: p.g_m_per_s2 * (p.ms_kg * x[Y] + p.mf_kg * y_foot),
            spring_j: 0.5 * p.k_n_per_m * s * s,
            b1_j: x[E_B1],
            f1_j: x[E_F1],
            b2_j: x[E_B2],
            f2_j: x[E_F2],
            stop_impacts_j: self.stop_impacts_j,
            touchdown_j: self.touchdown_j,
            liftoff_j: self.liftoff_j,
            actuator_work_j: x[W_ACT],
        }
    }
}
