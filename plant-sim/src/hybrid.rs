//! The hybrid integrator: RK4 inside one smooth mode, events located by bisection on
//! re-integration from the step start, then the jump map of the event and the next mode.
//!
//! Shared by the closed-loop `Plant`, `simulate_stance` and `hop`. Nothing here allocates.

use control::ModelParams;

use crate::dynamics::{
    DLA, DY, E_B1, E_B2, E_F1, E_F2, Field, Guard, LA, ModeField, N, State, W_ACT, Y,
};
use crate::energy::EnergyAccount;
pub(crate) use crate::integrator::reintegrate;
use crate::integrator::step_to_event;
use crate::modes::{CarriageMode, LegMode, Phase};

/// The default internal step: RK4 at 1e-4 s resolves the ≈ 20 rad/s stance dynamics to ≈ 1e-11
/// (the convergence test halves it).
pub const DEFAULT_STEP_S: f64 = 1e-4;

/// The flight rise below which the rod's arrival at its extension stop is a rest on the stop and
/// not a lift-off, in metres: 1 µm, i.e. a take-off speed after the momentum map below
/// √(2 g · 1 µm) ≈ 4.4 mm/s. Without a threshold a dying hop bounces forever with ever shorter
/// flights and stances (Zeno: the event times pile up at a finite time the integrator never
/// passes). 1 µm lies below anything the robot's encoders or a controller can act on, below
/// the 1e-6 m apex tolerance of the cross-checks, and three orders below the terrain's mm scale;
/// the normal hops of the cross-check grid lift off at ≥ 0.1 m/s and never meet it.
pub const ROD_STOP_REST_RISE_M: f64 = 1e-6;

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
    rod_stop_j: f64,
    instant_events: usize,
    /// A lift-off whose flight would rise less than this comes to rest on the rod stop instead
    /// (`ROD_STOP_REST_RISE_M` in the closed-loop plant; 0, never, in the one-stance maps
    /// `simulate_stance` and `hop`, which end at the rod's first arrival at its stop anyway and
    /// so stay the same map as the analytic solution).
    pub rest_rise_m: f64,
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
            rod_stop_j: 0.0,
            instant_events: 0,
            rest_rise_m: 0.0,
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
        let fired = step_to_event(
            &self.field,
            &mut self.x,
            &mut self.t_s,
            &mut self.instant_events,
            self.step_s,
            t_end_s,
        )
        .and_then(|guard| self.apply(guard));
        StepTaken {
            t0_s,
            x0,
            field0,
            fired,
        }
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
            Guard::Liftoff => return Some(self.reach_rod_stop()),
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

    /// The rod reaches its extension stop while the leg extends: a lift-off, or a rest on the
    /// stop when the flight would rise less than `rest_rise_m`.
    fn reach_rod_stop(&mut self) -> Fired {
        if self.too_slow_to_lift_off() {
            self.rest_on_rod_stop();
            Fired::Mode
        } else {
            self.lift_off()
        }
    }

    /// Whether the flight after this lift-off would rise less than `rest_rise_m`.
    fn too_slow_to_lift_off(&self) -> bool {
        let p = &self.field.p;
        let v_plus = p.ms_kg * self.x[DY] / (p.ms_kg + p.mf_kg);
        v_plus * v_plus < 2.0 * p.g_m_per_s2 * self.rest_rise_m
    }

    /// The rod reaches its stop too slowly to lift the foot: an inelastic contact, like the
    /// carriage's stops. The sprung mass stops dead at L = L0 (its kinetic energy is booked as
    /// lost) and the foot stays down; the stop then holds the leg while the net leg force pushes
    /// into it, since internal forces cannot lift the robot.
    fn rest_on_rod_stop(&mut self) {
        let p = self.field.p;
        let v = self.x[DY];
        self.rod_stop_j += 0.5 * p.ms_kg * v * v;
        self.x[DY] = 0.0;
        self.x[Y] = self.field.ground_m + p.l0_m;
        self.field.leg = self.field.leg_at_stop(&self.x);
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
            rod_stop_j: self.rod_stop_j,
            actuator_work_j: x[W_ACT],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const P: ModelParams = ModelParams::HOPPER_C;
    /// With La = 0.05 m the leg force at L = L0, k (c + La) − ms g = 86 N, pushes the leg onto its
    /// stop; the carriage (γu = 126 N against k (c + La) = 170 N) slides back towards
    /// La = γu/k − c = 0.032 m, where the leg force γu − ms g = 43 N still pushes into the stop.
    const U_A: f64 = 2.46;
    const LA_M: f64 = 0.05;

    /// In stance on ground 0, 1 nm below the rod stop, extending at `dl_m_per_s` (the 86 N leg
    /// force adds only 2 a·1 nm ≈ 2e-8 m²/s² to L̇² on the way).
    fn near_the_stop(dl_m_per_s: f64) -> Hybrid {
        let s = [LA_M, P.l0_m - 1e-9, 0.0, dl_m_per_s];
        let mut h = Hybrid::in_stance(P, s, U_A, DEFAULT_STEP_S);
        h.rest_rise_m = ROD_STOP_REST_RISE_M;
        h
    }

    /// Steps until the rod reaches its stop; returns L̇ just before and what fired.
    fn to_the_stop(h: &mut Hybrid) -> (f64, Option<Fired>) {
        for _ in 0..1000 {
            let taken = h.step_until(h.t_s + 1.0);
            if taken.fired.is_some()
                && (h.field.leg == LegMode::AtStop || h.field.phase == Phase::Flight)
            {
                return (taken.x0[DY], taken.fired);
            }
        }
        panic!("the rod never reached its stop");
    }

    /// The take-off speed that would rise exactly `ROD_STOP_REST_RISE_M`, before the momentum map.
    fn threshold_dl_m_per_s() -> f64 {
        let v_plus = (2.0 * P.g_m_per_s2 * ROD_STOP_REST_RISE_M).sqrt();
        v_plus * (P.ms_kg + P.mf_kg) / P.ms_kg
    }

    #[test]
    fn a_slow_arrival_rests_on_the_rod_stop_and_books_the_loss() {
        let v0 = 0.5 * threshold_dl_m_per_s();
        let mut h = near_the_stop(v0);
        let e0 = h.energy().total_j();
        let (v_before, fired) = to_the_stop(&mut h);
        assert_eq!(fired, Some(Fired::Mode));
        assert_eq!(
            (h.field.phase, h.field.leg),
            (Phase::Stance, LegMode::AtStop)
        );
        assert_eq!(h.x[DY], 0.0);
        assert!((h.leg().0 - P.l0_m).abs() < 1e-15);
        // The loss is the sprung mass's kinetic energy at the contact (≈ ½ ms v0², ≫ 1e-6 J
        // would be missing from the closure otherwise); the last nanometre changes v by < 1 %.
        let e = h.energy();
        let booked = e.rod_stop_j;
        assert!(booked > 10.0 * 1e-6, "booked {booked} J");
        assert!(
            (booked - 0.5 * P.ms_kg * v0 * v0).abs() < 0.02 * booked,
            "{booked}"
        );
        assert!(v_before > 0.0);
        assert!((e.total_j() - e0).abs() < 1e-9);
        assert_eq!(e.liftoff_j, 0.0);
    }

    #[test]
    fn a_faster_arrival_lifts_off() {
        let v0 = 2.0 * threshold_dl_m_per_s();
        let mut h = near_the_stop(v0);
        let (_, fired) = to_the_stop(&mut h);
        assert!(matches!(fired, Some(Fired::Liftoff { .. })), "{fired:?}");
        assert_eq!(h.field.phase, Phase::Flight);
        assert_eq!(h.energy().rod_stop_j, 0.0);
    }

    /// Without the rule (`rest_rise_m` = 0, the one-stance maps) even a crawl is a lift-off.
    #[test]
    fn the_one_stance_maps_keep_every_arrival_a_lift_off() {
        let mut h = near_the_stop(0.1 * threshold_dl_m_per_s());
        h.rest_rise_m = 0.0;
        let (_, fired) = to_the_stop(&mut h);
        assert!(matches!(fired, Some(Fired::Liftoff { .. })), "{fired:?}");
    }

    /// On the stop, once u = 0 lets the carriage slide home, the leg force k c − ms g < −f2
    /// compresses the leg: it leaves the stop and the foot stays down.
    #[test]
    fn the_leg_leaves_the_stop_when_the_net_force_compresses_it() {
        const { assert!(P.k_n_per_m * P.c_m - P.ms_kg * P.g_m_per_s2 < -P.f2_n) };
        let mut h = near_the_stop(0.5 * threshold_dl_m_per_s());
        to_the_stop(&mut h);
        let e0 = h.energy().total_j();
        h.set_current(0.0);
        let mut left = false;
        while h.t_s < 2.0 {
            h.step_until(2.0);
            left |= h.field.leg == LegMode::Compress;
            assert_eq!(h.field.phase, Phase::Stance);
        }
        assert!(left);
        assert!(h.leg().0 < P.l0_m);
        assert!((h.energy().total_j() - e0).abs() < 1e-9);
    }
}
