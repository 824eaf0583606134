//! The compliant ground contact (a realism profile's `[ground]`): a rubber foot on a floor, a Kelvin–Voigt spring and damper under the foot, which keeps its own mass m_f,
//! height and velocity in stance. Touchdown is no impact any more: the floor stops the foot.
//!
//! The normal force is N = max(0, kg·p + cg·ṗ), p the penetration below the floor's surface
//! (ṗ = −ẏ_f): it never pulls. The leg's friction modes act on the rod's rate relative to the
//! foot, L̇ = ẏ − ẏ_f. The rod's stop is still rigid: its arrival drags the foot along
//! (momentum conserved, ½μL̇² lost, μ = ms·mf/(ms+mf)), and the robot lifts off when the foot
//! leaves the floor with the rod on its stop (N reaches 0, or the rod reaches its stop with the
//! foot in the air). docs/realism.md "Ground" has the model; a rigid ground keeps the 1D field
//! of `dynamics` untouched, this field wraps it.
//!
//! [`Floor`] is the floor itself (force law, events, ledger), shared with the planar robot's
//! field on the floor (`planar_ground`); [`GroundField`] is the 1D robot on it.

use crate::dynamics::{DLA, DY, Field, Guard, LA, MAX_GUARDS, ModeField, N, Y, flows};
use crate::energy::EnergyAccount;
use crate::error::PlantError;
use crate::hybrid::{Fired, Hybrid, HybridField, Impacts};
use crate::modes::{CarriageFriction, LegMode, Mode, Phase};
use crate::plant::PlantState;
use control::ModelParams;

/// The floor's numbers at the end of a robot's state on the floor, as offsets after the
/// robot's own ones. In stance: the foot's height above the floor's rest surface (−p on the
/// floor) and its vertical velocity.
pub(crate) const FOOT_AT: usize = 0;
pub(crate) const DFOOT_AT: usize = 1;
/// While the foot is off the floor (in flight, or in the air in stance): how deep the floor's
/// surface still is, recovering from the last contact (its massless spring and damper).
const SURFACE_AT: usize = 2;
/// ∫ the floor's dissipation dt.
const E_FLOOR_AT: usize = 3;
/// How many numbers the floor adds to a robot's state.
pub(crate) const FLOOR_NUMBERS: usize = 4;

/// The 1D robot's state entries of the foot (its height above the floor's rest surface) and
/// its velocity, in stance.
pub(crate) const FOOT: usize = N + FOOT_AT;
pub(crate) const DFOOT: usize = N + DFOOT_AT;
pub(crate) const NG: usize = N + FLOOR_NUMBERS;

pub(crate) type GroundState = [f64; NG];

/// The internal step is cut so that ω·h stays at most this, ω = √(kg/mf) + cg/mf the foot's
/// fastest rate on the floor, so that RK4 resolves the foot on the floor as well as the
/// default step resolves the stance (robot.toml's floor needs no cut: ω·1e-4 s ≈ 0.06).
const MAX_FLOOR_RATE_STEP: f64 = 0.1;

/// A Kelvin–Voigt floor under the foot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroundContact {
    /// kg, > 0.
    pub stiffness_n_per_m: f64,
    /// cg, >= 0.
    pub damping_n_s_per_m: f64,
}

impl GroundContact {
    fn check(&self) -> Result<(), PlantError> {
        let (k, c) = (self.stiffness_n_per_m, self.damping_n_s_per_m);
        let bad = |name, value, rule| Err(PlantError::InvalidParam { name, value, rule });
        if !(k.is_finite() && k > 0.0) {
            return bad("ground.stiffness_n_per_m", k, "must be finite and > 0");
        }
        if !(c.is_finite() && c >= 0.0) {
            return bad("ground.damping_n_s_per_m", c, "must be finite and >= 0");
        }
        Ok(())
    }

    /// ṡ = −(kg/cg)·s: the surface at depth `s_m` recovering once the foot has left it. Without
    /// damping it is never left pressed (N = kg·p reaches 0 at p = 0), so s stays 0.
    fn recovery(&self, s_m: f64) -> f64 {
        if self.damping_n_s_per_m > 0.0 {
            -self.stiffness_n_per_m / self.damping_n_s_per_m * s_m
        } else {
            0.0
        }
    }
}

/// The compliant floor under the foot at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FloorState {
    /// The normal force on the foot, N = max(0, kg·p + cg·ṗ).
    pub normal_n: f64,
    /// How deep the floor is pressed: the foot's penetration p while the foot is on it, the
    /// surface's own depth while it recovers after the foot left it.
    pub compression_m: f64,
    pub foot_on_floor: bool,
}

/// The floor under either robot's foot: the contact law, whether the foot presses it, and the
/// bookkeeping of its spring and damper. Its methods read and write the floor's
/// [`FLOOR_NUMBERS`] entries at the end of the robot's state (`t`: that tail), so the 1D and
/// the planar robot's fields share one force law and one ledger.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Floor {
    pub contact: GroundContact,
    /// In stance: the foot presses the floor (otherwise it is in the air, the rod off its stop).
    pub on_floor: bool,
    /// L̇ just before the rod's last arrival at its stop (reported with the lift-off).
    pub rod_stop_dl_m_per_s: f64,
}

impl Floor {
    fn pressed(&self, phase: Phase) -> bool {
        phase == Phase::Stance && self.on_floor
    }

    /// The floor's spring and damper force on the foot, kg·p + cg·ṗ, unclipped (its sign
    /// change is the release guard); 0 while the foot is off the floor.
    pub fn raw_normal_n(&self, phase: Phase, t: &[f64]) -> f64 {
        if !self.pressed(phase) {
            return 0.0;
        }
        let c = &self.contact;
        -(c.stiffness_n_per_m * t[FOOT_AT] + c.damping_n_s_per_m * t[DFOOT_AT])
    }

    /// N = max(0, kg·p + cg·ṗ): the floor never pulls.
    pub fn normal_n(&self, phase: Phase, t: &[f64]) -> f64 {
        self.raw_normal_n(phase, t).max(0.0)
    }

    /// The floor's compression: the foot's penetration on it, the surface's own off it.
    fn compression_m(&self, phase: Phase, t: &[f64]) -> f64 {
        if self.pressed(phase) {
            -t[FOOT_AT]
        } else {
            t[SURFACE_AT]
        }
    }

    pub fn state(&self, phase: Phase, t: &[f64]) -> FloorState {
        FloorState {
            normal_n: self.normal_n(phase, t),
            compression_m: self.compression_m(phase, t),
            foot_on_floor: self.pressed(phase),
        }
    }

    /// The foot's height above the floor's rest surface and its velocity (0 in flight).
    pub fn foot(t: &[f64]) -> (f64, f64) {
        (t[FOOT_AT], t[DFOOT_AT])
    }

    /// The floor's own flows into `d` (the tail of ẋ), the foot's acceleration `ddfoot` given:
    /// in stance the foot moves; on the floor its dissipation, d/dt(½kg p²) + it = N·ṗ (the
    /// damper's cg·ṗ² while N > 0, and also exact where a step's end overshoots the release by
    /// the event tolerance, N clipped to 0); off it the surface recovering, ṡ = −(kg/cg)·s,
    /// dissipating cg·ṡ².
    pub fn flows(&self, phase: Phase, t: &[f64], ddfoot: f64, d: &mut [f64]) {
        if phase == Phase::Stance {
            d[FOOT_AT] = t[DFOOT_AT];
            d[DFOOT_AT] = ddfoot;
        }
        if self.pressed(phase) {
            let (pen, rate) = (-t[FOOT_AT], -t[DFOOT_AT]);
            let k = self.contact.stiffness_n_per_m;
            d[E_FLOOR_AT] = (self.normal_n(phase, t) - k * pen) * rate;
        } else {
            let ds = self.contact.recovery(t[SURFACE_AT]);
            d[SURFACE_AT] = ds;
            d[E_FLOOR_AT] = self.contact.damping_n_s_per_m * ds * ds;
        }
    }

    /// The touchdown guard's part: the surface may still be recovering from the last contact.
    pub fn surface_depth_m(t: &[f64]) -> f64 {
        t[SURFACE_AT]
    }

    /// The floor's guard in stance: the foot leaving it, or meeting it again.
    pub fn guard(&self) -> Guard {
        if self.on_floor {
            Guard::FloorRelease
        } else {
            Guard::FloorContact
        }
    }

    pub fn guard_value(&self, guard: Guard, phase: Phase, t: &[f64]) -> f64 {
        match guard {
            Guard::FloorRelease => -self.raw_normal_n(phase, t),
            // The foot deeper than the surface.
            _ => -t[FOOT_AT] - t[SURFACE_AT],
        }
    }

    /// Touchdown: the foot meets the surface at height `foot_m` (above the rest surface)
    /// moving at `dfoot_m_per_s`. −`foot_m` is the surface's depth at a located touchdown; on a
    /// step landed at once (at the foot's height) the step's surface is at rest and the old
    /// one's spring is lost, which the ledger books.
    pub fn land(&mut self, t: &mut [f64], foot_m: f64, dfoot_m_per_s: f64) {
        self.carry_spring(t, -foot_m);
        t[FOOT_AT] = foot_m;
        t[DFOOT_AT] = dfoot_m_per_s;
        t[SURFACE_AT] = 0.0;
        self.on_floor = true;
    }

    /// The foot in the air meets the surface where it is again (they coincide to the event
    /// tolerance; the spring's energy is carried over exactly).
    fn meet(&mut self, t: &mut [f64]) {
        self.carry_spring(t, -t[FOOT_AT]);
        self.on_floor = true;
    }

    /// The floor's spring passes from the surface's depth to the foot's penetration `pen_m`:
    /// what they differ by is booked with the floor, so the ledger closes.
    fn carry_spring(&self, t: &mut [f64], pen_m: f64) {
        let s = t[SURFACE_AT];
        t[E_FLOOR_AT] += 0.5 * self.contact.stiffness_n_per_m * (s * s - pen_m * pen_m);
    }

    /// The foot leaves the floor (a bounce, or the robot's lift-off): the surface is left
    /// where the foot left it.
    fn let_go(&mut self, t: &mut [f64]) {
        if self.on_floor {
            t[SURFACE_AT] = -t[FOOT_AT];
        }
        self.on_floor = false;
    }

    /// Into flight: the floor let go, the foot's height and velocity (returned) handed back to
    /// the robot's flight state.
    pub fn take_off(&mut self, t: &mut [f64]) -> (f64, f64) {
        self.let_go(t);
        let foot = Floor::foot(t);
        t[FOOT_AT] = 0.0;
        t[DFOOT_AT] = 0.0;
        foot
    }

    /// The floor's spring and ∫ dissipation in the ledger `e`.
    pub fn book(&self, phase: Phase, t: &[f64], e: &mut EnergyAccount) {
        let c = self.compression_m(phase, t);
        e.ground_spring_j = 0.5 * self.contact.stiffness_n_per_m * c * c;
        e.ground_damping_j = t[E_FLOOR_AT];
    }
}

/// A robot's field on the compliant floor: what the floor's events need of it beyond the
/// integrator's field.
pub(crate) trait FloorField<const NG: usize>: HybridField<NG> {
    fn floor(&self) -> &Floor;
    fn floor_mut(&mut self) -> &mut Floor;
    /// Into flight from stance with the rod on its stop (the floor let go).
    fn take_off(&mut self, x: &mut [f64; NG]) -> Fired;
    /// The foot pressing the floor grips it: what the rod's stop left of the foot's velocity
    /// along the floor is stopped; returns the energy that loses (the 1D foot has none).
    fn grip(&mut self, _x: &mut [f64; NG]) -> f64 {
        0.0
    }
}

/// The floor's numbers of a state.
pub(crate) fn tail<const NG: usize>(x: &[f64; NG]) -> &[f64] {
    &x[NG - FLOOR_NUMBERS..]
}

pub(crate) fn tail_mut<const NG: usize>(x: &mut [f64; NG]) -> &mut [f64] {
    &mut x[NG - FLOOR_NUMBERS..]
}

/// The rod reaches its stop on the floor: the robot's own map (the rod drags the foot along;
/// neither the floor nor the foot's grip takes an impulse, a friction impulse needing a normal
/// one), then on the floor the rod rests on its stop while the floor still pushes, the foot
/// gripping it again; in the air, or if the floor no longer pushes, the robot lifts off.
pub(crate) fn rod_stop_event<F: FloorField<NG>, const NG: usize>(
    field: &mut F,
    x: &mut [f64; NG],
    impacts: &mut Impacts,
) -> Fired {
    let (dl, loss_j) = field.liftoff_map(x);
    impacts.liftoff_j += loss_j;
    field.floor_mut().rod_stop_dl_m_per_s = dl;
    let phase = field.mode().phase;
    if field.floor().on_floor && field.floor().raw_normal_n(phase, tail(x)) > 0.0 {
        impacts.liftoff_j += field.grip(x);
        // The grip may push the rod back into the body.
        field.mode_mut().leg = match x[F::LEG_RATE] < 0.0 {
            true => LegMode::Compress,
            false => field.leg_at_stop(x),
        };
        Fired::Mode
    } else {
        field.take_off(x)
    }
}

/// The floor's guard fired: the foot meets it again, or leaves it (with the rod on its stop:
/// the lift-off; off it: a bounce of the foot, the leg's mode then free of the floor's force).
pub(crate) fn floor_event<F: FloorField<NG>, const NG: usize>(
    field: &mut F,
    guard: Guard,
    x: &mut [f64; NG],
) -> Fired {
    if guard == Guard::FloorContact {
        field.floor_mut().meet(tail_mut(x));
        return Fired::Mode;
    }
    if field.mode().leg == LegMode::AtStop {
        return field.take_off(x);
    }
    field.floor_mut().let_go(tail_mut(x));
    if field.mode().leg == LegMode::Stuck {
        field.mode_mut().leg = field.leg_at_rest(x);
    }
    Fired::Mode
}

/// The guards of a mode on the floor: the robot's own and, in stance, the floor's.
pub(crate) fn floor_guards(mode: &Mode, floor: &Floor) -> ([Guard; MAX_GUARDS], usize) {
    let (mut list, mut n) = crate::dynamics::mode_guards(mode);
    if mode.phase == Phase::Stance {
        list[n] = floor.guard();
        n += 1;
    }
    (list, n)
}

/// The methods a robot's field on the floor takes unchanged from its rigid field (`rigid`,
/// whose state is the head of the field's, `head(x)` in the calling module) and the floor
/// (`floor`): a trait's part of them, for a state `$state` (of `$nf` numbers, the robot's own
/// `$n` first, its carriage, carriage rate, leg coordinate and leg rate at the four indices
/// given). Written once for both robots.
macro_rules! on_floor_as_rigid {
    (ModeField, $state:ty, $n:expr, $nf:expr, [$la:expr, $dla:expr, $leg:expr, $dleg:expr]) => {
        const CARRIAGE: usize = $la;
        const CARRIAGE_RATE: usize = $dla;
        const LEG: usize = $leg;
        const LEG_RATE: usize = $dleg;

        /// The carriage in either phase and the flight are the rigid field's (the foot rides
        /// along in flight); the stance leg is this field's own (`stance_deriv`, which returns
        /// the foot's acceleration), the floor's flows the floor's.
        fn deriv(&self, x: &$state) -> $state {
            let mut d = [0.0; $nf];
            d[..$n].copy_from_slice(&self.rigid.deriv(&head(x)));
            let phase = self.rigid.mode.phase;
            let ddfoot = match phase {
                Phase::Flight => 0.0,
                Phase::Stance => self.stance_deriv(x, &mut d),
            };
            self.floor.flows(phase, tail(x), ddfoot, tail_mut(&mut d));
            d
        }

        fn model(&self) -> &ModelParams {
            self.rigid.model()
        }

        fn mode(&self) -> &Mode {
            &self.rigid.mode
        }

        fn friction(&self) -> Option<&CarriageFriction> {
            self.rigid.friction.as_ref()
        }

        /// In stance the leg coordinate holds ground + L (the foot's own height is the floor's).
        fn leg_length(&self, x: &$state) -> f64 {
            self.rigid.leg_length(&head(x))
        }

        fn carriage_force(&self, x: &$state) -> f64 {
            self.rigid.carriage_force(&head(x))
        }

        /// The foot reaches the floor's surface, which may still be recovering from the last
        /// contact.
        fn touchdown_value(&self, x: &$state) -> f64 {
            self.rigid.touchdown_value(&head(x)) - Floor::surface_depth_m(tail(x))
        }

        fn guards(&self) -> ([Guard; MAX_GUARDS], usize) {
            floor_guards(&self.rigid.mode, &self.floor)
        }

        fn floor_value(&self, guard: Guard, x: &$state) -> f64 {
            self.floor
                .guard_value(guard, self.rigid.mode.phase, tail(x))
        }
    };
    (HybridField, $state:ty) => {
        fn mode_mut(&mut self) -> &mut Mode {
            &mut self.rigid.mode
        }

        fn hold(&mut self, u_a: f64, tau_n_m: f64) {
            self.rigid.hold(u_a, tau_n_m);
        }

        fn rod_stop_map(&mut self, x: &mut $state, impacts: &mut Impacts) -> Option<Fired> {
            Some(rod_stop_event(self, x, impacts))
        }

        fn floor_map(&mut self, guard: Guard, x: &mut $state) -> Fired {
            floor_event(self, guard, x)
        }

        fn foot_height_m(&self, x: &$state) -> f64 {
            self.rigid.foot_height_m(&head(x))
        }

        fn foot_rate_m_per_s(&self, x: &$state) -> f64 {
            self.rigid.foot_rate_m_per_s(&head(x))
        }

        /// The hip rides on the foot: its height and vertical velocity by the foot's.
        fn state(&self, x: &$state, t_s: f64, step: usize) -> PlantState {
            let mut s = self.rigid.state(&head(x), t_s, step);
            let (foot, dfoot) = Floor::foot(tail(x));
            s.hip_y_m += foot;
            s.hip_dy_m_per_s += dfoot;
            s
        }
    };
    (FloorField) => {
        fn floor(&self) -> &Floor {
            &self.floor
        }

        fn floor_mut(&mut self) -> &mut Floor {
            &mut self.floor
        }
    };
}

pub(crate) use on_floor_as_rigid;

/// A robot's field `F` on a compliant floor: the robot's own field (the carriage, the flight,
/// the leg's modes) and the floor under its foot.
#[derive(Debug, Clone, Copy)]
pub(crate) struct OnFloor<F> {
    pub rigid: F,
    pub floor: Floor,
}

/// The 1D robot's field on a compliant floor.
pub(crate) type GroundField = OnFloor<Field>;

/// The entries of the robot's own state (the head of its state on the floor).
pub(crate) fn head<const N0: usize, const NF: usize>(x: &[f64; NF]) -> [f64; N0] {
    let mut h = [0.0; N0];
    h.copy_from_slice(&x[..N0]);
    h
}

impl GroundField {
    fn masses(&self) -> (f64, f64, f64) {
        let p = &self.rigid.p;
        (p.ms_kg, p.mf_kg, p.ms_kg + p.mf_kg)
    }

    fn normal_n(&self, x: &GroundState) -> f64 {
        self.floor.normal_n(self.rigid.mode.phase, tail(x))
    }

    pub fn floor_state(&self, x: &GroundState) -> FloorState {
        self.floor.state(self.rigid.mode.phase, tail(x))
    }

    /// The leg spring's force on the rod, k·(c + La + L0 − L).
    fn spring_n(&self, x: &GroundState) -> f64 {
        self.rigid.p.k_n_per_m * self.rigid.spring_compression_m(&head(x))
    }

    /// Stance: L̈ (with the leg's friction on L̇ when it slides) and ÿ_f.
    fn stance_deriv(&self, x: &GroundState, d: &mut GroundState) -> f64 {
        let p = &self.rigid.p;
        let (ms, mf, m) = self.masses();
        let n = self.normal_n(x);
        let f2_sign = self.rigid.mode.leg.sliding_sign();
        if f2_sign != 0.0 {
            // The leg's friction on the body, its reaction on the foot; its work on L̇ is the
            // rigid field's b2 and f2 flows.
            let friction = -p.b2_n_s_per_m * x[DY] - f2_sign * p.f2_n;
            let spring = self.spring_n(x);
            d[DY] = (spring - ms / m * n + friction) * m / (ms * mf);
            (n - spring - mf * p.g_m_per_s2 - friction) / mf
        } else {
            // The rod held (friction or its stop): body and foot move as one.
            n / m - p.g_m_per_s2
        }
    }
}

impl ModeField<NG> for GroundField {
    on_floor_as_rigid!(ModeField, GroundState, N, NG, [LA, DLA, Y, DY]);

    /// What drives L besides the leg's friction, scaled to a force on the body:
    /// μ·L̈ = k·s − (ms/(ms+mf))·N (gravity acts on both ends alike). On a rigid floor at rest
    /// N = (ms+mf)·g, which is the rigid field's k·s − ms·g.
    fn leg_force(&self, x: &GroundState) -> f64 {
        let (ms, _, m) = self.masses();
        self.spring_n(x) - ms / m * self.normal_n(x)
    }
}

impl FloorField<NG> for GroundField {
    on_floor_as_rigid!(FloorField);

    /// Into flight: the state's flight layout (hip height and velocity).
    fn take_off(&mut self, x: &mut GroundState) -> Fired {
        let (foot, dfoot) = self.floor.take_off(tail_mut(x));
        x[Y] += foot;
        x[DY] += dfoot;
        let mode = &mut self.rigid.mode;
        mode.phase = Phase::Flight;
        mode.apex_pending = true;
        Fired::Liftoff {
            dl_m_per_s: self.floor.rod_stop_dl_m_per_s,
        }
    }
}

impl HybridField<NG> for GroundField {
    on_floor_as_rigid!(HybridField, GroundState);

    /// The foot meets the floor with the body's velocity: no impact. The leg is at L0 with
    /// L̇ = 0; the floor's force then picks its mode.
    fn touchdown_map(&mut self, x: &mut GroundState) -> f64 {
        let p = &self.rigid.p;
        let ground = self.rigid.mode.ground_m;
        let foot = x[Y] - p.l0_m - ground;
        let dfoot = x[DY];
        self.floor.land(tail_mut(x), foot, dfoot);
        x[Y] = ground + p.l0_m;
        x[DY] = 0.0;
        0.0
    }

    /// The rod reaches its stop: body and foot take their common velocity (momentum
    /// conserved); returns L̇ before and the loss ½μL̇².
    fn liftoff_map(&self, x: &mut GroundState) -> (f64, f64) {
        let (ms, mf, m) = self.masses();
        let dl = x[DY];
        x[DFOOT] += ms / m * dl;
        x[DY] = 0.0;
        (dl, 0.5 * ms * mf / m * dl * dl)
    }

    fn energy(&self, x: &GroundState, impacts: &Impacts) -> EnergyAccount {
        let h = head(x);
        let mech = match self.rigid.mode.phase {
            Phase::Flight => {
                let foot = [x[Y] - self.rigid.p.l0_m, x[DY]];
                self.rigid.mechanical_j(&h, [x[Y], x[DY]], foot)
            }
            Phase::Stance => {
                let y_foot = self.rigid.mode.ground_m + x[FOOT];
                let hip = [x[Y] + x[FOOT], x[DY] + x[DFOOT]];
                self.rigid.mechanical_j(&h, hip, [y_foot, x[DFOOT]])
            }
        };
        let mut e = impacts.ledger(mech, flows(&h));
        self.floor.book(self.rigid.mode.phase, tail(x), &mut e);
        e
    }
}

/// The 1D robot's integrator on a compliant floor.
pub(crate) type HybridGround = Hybrid<GroundField, NG>;

/// The run `sim` from now on on the floor `contact` (in flight: the foot is not on a floor
/// yet), `wrap` giving the robot's field on it, its step cut to resolve the foot (of mass mf)
/// on the floor.
pub(crate) fn onto_floor<F, G, const N0: usize, const NF: usize>(
    sim: &Hybrid<F, N0>,
    contact: GroundContact,
    wrap: impl FnOnce(F, Floor) -> G,
) -> Result<Hybrid<G, NF>, PlantError>
where
    F: HybridField<N0>,
    G: HybridField<NF>,
{
    contact.check()?;
    if sim.field.mode().phase != Phase::Flight {
        let rule = "a compliant floor is laid before the first touchdown (the plant in flight)";
        return Err(PlantError::InvalidInput {
            name: "t_s",
            value: sim.t_s,
            rule,
        });
    }
    let mf = sim.field.model().mf_kg;
    let mut g = sim.remapped(|rigid, x| {
        let mut xg = [0.0; NF];
        xg[..N0].copy_from_slice(x);
        let floor = Floor {
            contact,
            on_floor: false,
            rod_stop_dl_m_per_s: 0.0,
        };
        (wrap(rigid, floor), xg)
    });
    let rate = (contact.stiffness_n_per_m / mf).sqrt() + contact.damping_n_s_per_m / mf;
    g.step_s = g.step_s.min(MAX_FLOOR_RATE_STEP / rate);
    Ok(g)
}
