//! The hybrid integrator: RK4 inside one smooth mode, events located by bisection on
//! re-integration from the step start, then the jump map of the event and the next mode.
//!
//! One integrator for both robots, generic over the robot's field ([`HybridField`]): the 1D
//! field of `dynamics` and the planar field of `planar`. Shared by the closed-loop `Plant`,
//! `simulate_stance` and `hop`. Nothing here allocates.

use control::ModelParams;

use crate::dynamics::{DLA, DY, Field, Guard, LA, ModeField, N, State, Y};
use crate::energy::EnergyAccount;
pub(crate) use crate::integrator::reintegrate;
use crate::integrator::step_to_event;
use crate::modes::{CarriageMode, LegMode, Mode, Phase};
use crate::plant::PlantState;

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
pub(crate) struct StepTaken<F, const N: usize> {
    pub t0_s: f64,
    pub x0: [f64; N],
    pub field0: F,
    pub fired: Option<Fired>,
}

/// Impulsive losses booked at events (the continuous ones are integrated in the state).
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Impacts {
    pub stop_impacts_j: f64,
    pub touchdown_j: f64,
    pub liftoff_j: f64,
    pub rod_stop_j: f64,
}

impl Impacts {
    /// The energy account from the mechanical energy [kinetic, potential, spring], the flows a
    /// field integrates in its state [∫ γ u L̇a, ∫ τ θ̇, ∫ b1 L̇a², ∫ f1 |L̇a|, ∫ b2 L̇², ∫ f2 |L̇|]
    /// and these impacts.
    pub fn ledger(&self, mech: [f64; 3], flows: [f64; 6]) -> EnergyAccount {
        let [kinetic_j, potential_j, spring_j] = mech;
        let [actuator_work_j, leg_actuator_work_j, b1_j, f1_j, b2_j, f2_j] = flows;
        EnergyAccount {
            kinetic_j,
            potential_j,
            spring_j,
            ground_spring_j: 0.0,
            b1_j,
            f1_j,
            b2_j,
            f2_j,
            ground_damping_j: 0.0,
            stop_impacts_j: self.stop_impacts_j,
            touchdown_j: self.touchdown_j,
            liftoff_j: self.liftoff_j,
            rod_stop_j: self.rod_stop_j,
            actuator_work_j,
            leg_actuator_work_j,
        }
    }
}

/// A robot's field as the hybrid integrator sees it: the mode rules of [`ModeField`] plus the
/// robot's inputs, its touchdown and lift-off maps, and what it reports. The 1D field
/// (`dynamics::Field`) and the planar one (`planar::Field`) implement it; everything else about
/// an event (the stops, stick–slip, the rest on the rod stop) is [`Hybrid`]'s, written once.
pub(crate) trait HybridField<const N: usize>: ModeField<N> + Copy {
    fn mode_mut(&mut self) -> &mut Mode;
    /// Holds the actuator current and the hip torque (the 1D robot has no hip actuator).
    fn hold(&mut self, u_a: f64, tau_n_m: f64);
    /// The touchdown map on the state (the foot stops dead); returns the energy it loses.
    fn touchdown_map(&mut self, x: &mut [f64; N]) -> f64;
    /// The lift-off map on the state (the rod drags the foot along); returns L̇ just before it
    /// and the energy it loses.
    fn liftoff_map(&self, x: &mut [f64; N]) -> (f64, f64);
    /// The foot's height in flight (where a step too high for the hop lands it).
    fn foot_height_m(&self, x: &[f64; N]) -> f64;
    /// The foot's vertical velocity in flight (upwards positive).
    fn foot_rate_m_per_s(&self, x: &[f64; N]) -> f64;
    /// The stance leg has fallen over (never, for the 1D robot).
    fn fallen(&self, _x: &[f64; N]) -> bool {
        false
    }
    /// What the plant reports, at time `t_s` on terrain step `step`.
    fn state(&self, x: &[f64; N], t_s: f64, step: usize) -> PlantState;
    fn energy(&self, x: &[f64; N], impacts: &Impacts) -> EnergyAccount;
    /// The rod reaches its extension stop on a compliant floor (`ground::GroundField`): its own
    /// map, the event it makes. `None` (a rigid ground): [`Hybrid`]'s lift-off or rest on the
    /// stop.
    fn rod_stop_map(&mut self, _x: &mut [f64; N], _impacts: &mut Impacts) -> Option<Fired> {
        None
    }
    /// The jump map of a compliant floor's guard (the foot leaving or meeting the floor); a
    /// rigid ground has no such guard.
    fn floor_map(&mut self, _guard: Guard, _x: &mut [f64; N]) -> Fired {
        Fired::Mode
    }
}

/// The hybrid integrator on one robot's field `F` with its state of `N` numbers.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Hybrid<F, const N: usize> {
    pub field: F,
    pub t_s: f64,
    pub x: [f64; N],
    pub step_s: f64,
    pub impacts: Impacts,
    instant_events: usize,
    /// A lift-off whose flight would rise less than this comes to rest on the rod stop instead
    /// (`ROD_STOP_REST_RISE_M` in the closed-loop plant; 0, never, in the one-stance maps
    /// `simulate_stance` and `hop`, which end at the rod's first arrival at its stop anyway and
    /// so stay the same map as the analytic solution).
    pub rest_rise_m: f64,
}

impl<F: HybridField<N>, const N: usize> Hybrid<F, N> {
    /// At time 0 in `field`'s mode at `x`; a carriage at rest takes the mode its net force gives.
    pub fn new(field: F, x: [f64; N], step_s: f64) -> Self {
        let mut h = Hybrid {
            field,
            t_s: 0.0,
            x,
            step_s,
            impacts: Impacts::default(),
            instant_events: 0,
            rest_rise_m: 0.0,
        };
        if h.field.mode().carriage.at_rest() {
            h.field.mode_mut().carriage = h.field.carriage_at_rest(&h.x);
        }
        h
    }

    /// Holds new inputs from now on. A resting carriage may break away under them.
    pub fn hold(&mut self, u_a: f64, tau_n_m: f64) {
        self.field.hold(u_a, tau_n_m);
        if self.field.mode().carriage.at_rest() {
            self.field.mode_mut().carriage = self.field.carriage_at_rest(&self.x);
        }
    }

    /// Lands now on ground `ground_m` (used when a hop cannot clear the next step).
    pub fn touch_down_now(&mut self, ground_m: f64) {
        self.field.mode_mut().ground_m = ground_m;
        self.apply(Guard::Touchdown);
    }

    /// One step of at most `step_s`, ending at `t_end_s` at the latest, cut short at the first
    /// event (whose jump map is then applied).
    pub fn step_until(&mut self, t_end_s: f64) -> StepTaken<F, N> {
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
        let p = *self.field.model();
        let x = &mut self.x;
        match guard {
            Guard::CarriageVelocityZero => {
                x[F::CARRIAGE_RATE] = 0.0;
                self.field.mode_mut().carriage = self.field.carriage_at_rest(x);
            }
            Guard::CarriageHitsTravel | Guard::CarriageHitsHome => {
                // Inelastic contact: the carriage's kinetic energy is lost.
                let v = x[F::CARRIAGE_RATE];
                self.impacts.stop_impacts_j += 0.5 * p.me_kg * v * v;
                x[F::CARRIAGE_RATE] = 0.0;
                x[F::CARRIAGE] = if guard == Guard::CarriageHitsHome {
                    0.0
                } else {
                    p.la_max_m
                };
                self.field.mode_mut().carriage = self.field.carriage_at_rest(x);
            }
            Guard::CarriageBreaksPos => self.field.mode_mut().carriage = CarriageMode::SlidePos,
            Guard::CarriageBreaksNeg => self.field.mode_mut().carriage = CarriageMode::SlideNeg,
            Guard::LegVelocityZero => {
                x[F::LEG_RATE] = 0.0;
                self.field.mode_mut().leg = self.field.leg_at_rest(x);
            }
            Guard::LegBreaksPos => self.field.mode_mut().leg = LegMode::Extend,
            Guard::LegBreaksNeg => self.field.mode_mut().leg = LegMode::Compress,
            Guard::Liftoff => return Some(self.reach_rod_stop()),
            Guard::Touchdown => {
                self.impacts.touchdown_j += self.field.touchdown_map(x);
                self.field.mode_mut().phase = Phase::Stance;
                self.field.mode_mut().leg = if x[F::LEG_RATE] < 0.0 {
                    LegMode::Compress
                } else {
                    self.field.leg_at_rest(x)
                };
                return Some(Fired::Touchdown);
            }
            Guard::Apex => {
                self.field.mode_mut().apex_pending = false;
                return Some(Fired::Apex {
                    height_m: x[F::LEG],
                });
            }
            Guard::FloorRelease | Guard::FloorContact => {
                return Some(self.field.floor_map(guard, x));
            }
        }
        Some(Fired::Mode)
    }

    /// The rod reaches its extension stop while the leg extends: a lift-off, or a rest on the
    /// stop when the flight would rise less than `rest_rise_m`.
    fn reach_rod_stop(&mut self) -> Fired {
        if let Some(fired) = self.field.rod_stop_map(&mut self.x, &mut self.impacts) {
            return fired;
        }
        if self.too_slow_to_lift_off() {
            self.rest_on_rod_stop();
            Fired::Mode
        } else {
            let (dl_m_per_s, loss_j) = self.field.liftoff_map(&mut self.x);
            self.impacts.liftoff_j += loss_j;
            let mode = self.field.mode_mut();
            mode.phase = Phase::Flight;
            mode.apex_pending = true;
            Fired::Liftoff { dl_m_per_s }
        }
    }

    /// Whether the flight after this lift-off would rise less than `rest_rise_m`.
    fn too_slow_to_lift_off(&self) -> bool {
        let p = self.field.model();
        let v_plus = p.ms_kg * self.x[F::LEG_RATE] / (p.ms_kg + p.mf_kg);
        v_plus * v_plus < 2.0 * p.g_m_per_s2 * self.rest_rise_m
    }

    /// The rod reaches its stop too slowly to lift the foot: an inelastic contact, like the
    /// carriage's stops. The sprung mass stops dead at L = L0 (its kinetic energy is booked as
    /// lost) and the foot stays down; the stop then holds the leg while the net leg force pushes
    /// into it, since internal forces cannot lift the robot.
    fn rest_on_rod_stop(&mut self) {
        let p = *self.field.model();
        let v = self.x[F::LEG_RATE];
        self.impacts.rod_stop_j += 0.5 * p.ms_kg * v * v;
        self.x[F::LEG_RATE] = 0.0;
        self.x[F::LEG] = self.field.mode().ground_m + p.l0_m;
        self.field.mode_mut().leg = self.field.leg_at_stop(&self.x);
    }

    pub fn energy(&self) -> EnergyAccount {
        self.field.energy(&self.x, &self.impacts)
    }

    /// The same run on another field and state layout (`map` gives the new field and state
    /// from the old ones), at the same time, with the same booked impacts and rules.
    pub fn remapped<G: HybridField<M>, const M: usize>(
        &self,
        map: impl FnOnce(F, &[f64; N]) -> (G, [f64; M]),
    ) -> Hybrid<G, M> {
        let (field, x) = map(self.field, &self.x);
        Hybrid {
            field,
            t_s: self.t_s,
            x,
            step_s: self.step_s,
            impacts: self.impacts,
            instant_events: self.instant_events,
            rest_rise_m: self.rest_rise_m,
        }
    }
}

/// The 1D robot's integrator.
pub(crate) type Hybrid1d = Hybrid<Field, N>;

impl Hybrid1d {
    /// In flight at rest at height `y_m` (an apex), carriage at its home stop, current zero.
    pub fn at_apex(p: ModelParams, y_m: f64, ground_m: f64, step_s: f64) -> Hybrid1d {
        let mut x = [0.0; N];
        x[Y] = y_m;
        let field = Field {
            p,
            mode: Mode::flight(ground_m),
            u_a: 0.0,
            friction: None,
        };
        Hybrid::new(field, x, step_s)
    }

    /// In stance on ground 0 from [La, L, L̇a, L̇]; the caller has checked the state is inside the
    /// stops and does not move into one.
    pub fn in_stance(p: ModelParams, s: [f64; 4], u_a: f64, step_s: f64) -> Hybrid1d {
        let mut x = [0.0; N];
        x[LA] = s[0];
        x[Y] = s[1];
        x[DLA] = s[2];
        x[DY] = s[3];
        let mode = Mode {
            phase: Phase::Stance,
            leg: LegMode::Stuck,
            carriage: match s[2] {
                v if v > 0.0 => CarriageMode::SlidePos,
                v if v < 0.0 => CarriageMode::SlideNeg,
                _ => CarriageMode::Stuck,
            },
            ..Mode::flight(0.0)
        };
        let field = Field {
            p,
            mode,
            u_a,
            friction: None,
        };
        let mut h = Hybrid::new(field, x, step_s);
        h.field.mode.leg = match s[3] {
            v if v > 0.0 => LegMode::Extend,
            v if v < 0.0 => LegMode::Compress,
            _ => h.field.leg_at_rest(&h.x),
        };
        h
    }

    /// At rest on its foot on `ground_m`: carriage on its home stop, the leg compressed by the
    /// body's weight beyond the pre-load (`static_compression_m` of control::launch), nothing
    /// moving, current zero. Without a current the state stays as it is.
    pub fn at_rest(p: ModelParams, ground_m: f64, step_s: f64) -> Hybrid1d {
        let compression_m = control::launch::static_compression_m(&p);
        let mut x = [0.0; N];
        x[Y] = ground_m + p.l0_m - compression_m;
        let mode = Mode {
            phase: Phase::Stance,
            carriage: CarriageMode::Home,
            leg: LegMode::Stuck,
            ..Mode::flight(ground_m)
        };
        let field = Field {
            p,
            mode,
            u_a: 0.0,
            friction: None,
        };
        let mut h = Hybrid::new(field, x, step_s);
        h.field.mode.leg = h.field.leg_at_rest(&h.x);
        h
    }

    /// Holds a new current from now on.
    pub fn set_current(&mut self, u_a: f64) {
        self.hold(u_a, 0.0);
    }

    /// L, L̇ (L0 and 0 in flight).
    pub fn leg(&self) -> (f64, f64) {
        self.field.leg_m(&self.x)
    }

    /// [La, L, L̇a, L̇] of a state in a mode.
    pub fn stance_vector(field: &Field, x: &State) -> [f64; 4] {
        [x[LA], field.leg_length(x), x[DLA], x[DY]]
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
    fn near_the_stop(dl_m_per_s: f64) -> Hybrid1d {
        let s = [LA_M, P.l0_m - 1e-9, 0.0, dl_m_per_s];
        let mut h = Hybrid1d::in_stance(P, s, U_A, DEFAULT_STEP_S);
        h.rest_rise_m = ROD_STOP_REST_RISE_M;
        h
    }

    /// Steps until the rod reaches its stop; returns L̇ just before and what fired.
    fn to_the_stop(h: &mut Hybrid1d) -> (f64, Option<Fired>) {
        for _ in 0..1000 {
            let taken = h.step_until(h.t_s + 1.0);
            if taken.fired.is_some()
                && (h.field.mode.leg == LegMode::AtStop || h.field.mode.phase == Phase::Flight)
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
            (h.field.mode.phase, h.field.mode.leg),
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
        assert_eq!(h.field.mode.phase, Phase::Flight);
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
            left |= h.field.mode.leg == LegMode::Compress;
            assert_eq!(h.field.mode.phase, Phase::Stance);
        }
        assert!(left);
        assert!(h.leg().0 < P.l0_m);
        assert!((h.energy().total_j() - e0).abs() < 1e-9);
    }
}
