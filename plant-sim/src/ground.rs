//! The compliant ground contact of the 1D robot (a realism profile's `[ground]`): a rubber foot
//! on a floor, a Kelvin–Voigt spring and damper under the foot, which keeps its own mass m_f,
//! height and velocity in stance. Touchdown is no impact any more: the floor stops the foot.
//!
//! The normal force is N = max(0, kg·p + cg·ṗ), p the penetration below the floor's surface
//! (ṗ = −ẏ_f): it never pulls. The leg's friction modes act on the rod's rate relative to the
//! foot, L̇ = ẏ − ẏ_f. The rod's stop is still rigid: its arrival drags the foot along
//! (momentum conserved, ½μL̇² lost, μ = ms·mf/(ms+mf)), and the robot lifts off when the foot
//! leaves the floor with the rod on its stop (N reaches 0, or the rod reaches its stop with the
//! foot in the air). docs/realism.md "Ground" has the model; a rigid ground keeps the 1D field
//! of `dynamics` untouched, this field wraps it.

use crate::dynamics::{DLA, DY, Field, Guard, LA, MAX_GUARDS, ModeField, N, State, Y, flows};
use crate::energy::EnergyAccount;
use crate::error::PlantError;
use crate::hybrid::{Fired, Hybrid, HybridField, Impacts};
use crate::modes::{CarriageFriction, LegMode, Mode, Phase};
use crate::plant::PlantState;
use control::ModelParams;

/// In stance: the foot's height above the floor's rest surface, y_f − ground (−p on the floor).
pub(crate) const FOOT: usize = N;
/// In stance: ẏ_f.
pub(crate) const DFOOT: usize = N + 1;
/// While the foot is off the floor (in flight, or in the air in stance): how deep the floor's
/// surface still is, recovering from the last contact (its massless spring and damper).
pub(crate) const SURFACE: usize = N + 2;
/// ∫ the floor's dissipation dt.
pub(crate) const E_FLOOR: usize = N + 3;
pub(crate) const NG: usize = N + 4;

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

/// The 1D robot's field on a compliant floor.
#[derive(Debug, Clone, Copy)]
pub(crate) struct GroundField {
    /// The robot's own field: the carriage, the flight, the leg's modes.
    pub rigid: Field,
    pub floor: GroundContact,
    /// In stance: the foot presses the floor (otherwise it is in the air, the rod off its stop).
    pub on_floor: bool,
    /// L̇ just before the rod's last arrival at its stop (reported with the lift-off).
    pub rod_stop_dl_m_per_s: f64,
}

/// The entries of the 1D robot's own state.
fn head(x: &GroundState) -> State {
    let mut h = [0.0; N];
    h.copy_from_slice(&x[..N]);
    h
}

impl GroundField {
    fn masses(&self) -> (f64, f64, f64) {
        let p = &self.rigid.p;
        (p.ms_kg, p.mf_kg, p.ms_kg + p.mf_kg)
    }

    /// The floor's spring and damper force on the foot, kg·p + cg·ṗ, unclipped (its sign
    /// change is the release guard); 0 while the foot is off the floor.
    fn raw_normal_n(&self, x: &GroundState) -> f64 {
        if self.rigid.mode.phase == Phase::Flight || !self.on_floor {
            return 0.0;
        }
        let f = &self.floor;
        -(f.stiffness_n_per_m * x[FOOT] + f.damping_n_s_per_m * x[DFOOT])
    }

    /// N = max(0, kg·p + cg·ṗ): the floor never pulls.
    fn normal_n(&self, x: &GroundState) -> f64 {
        self.raw_normal_n(x).max(0.0)
    }

    pub fn floor_state(&self, x: &GroundState) -> FloorState {
        FloorState {
            normal_n: self.normal_n(x),
            compression_m: self.compression_m(x),
            foot_on_floor: self.rigid.mode.phase == Phase::Stance && self.on_floor,
        }
    }

    /// The floor's compression: the foot's penetration on it, the surface's own off it.
    fn compression_m(&self, x: &GroundState) -> f64 {
        if self.rigid.mode.phase == Phase::Stance && self.on_floor {
            -x[FOOT]
        } else {
            x[SURFACE]
        }
    }

    /// The leg spring's force on the rod, k·(c + La + L0 − L).
    fn spring_n(&self, x: &GroundState) -> f64 {
        self.rigid.p.k_n_per_m * self.rigid.spring_compression_m(&head(x))
    }

    /// Stance: L̈ and ÿ_f (with the leg's friction on L̇ when it slides) and the floor's flows.
    fn stance_deriv(&self, x: &GroundState, d: &mut GroundState) {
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
            d[DFOOT] = (n - spring - mf * p.g_m_per_s2 - friction) / mf;
        } else {
            // The rod held (friction or its stop): body and foot move as one.
            d[DFOOT] = n / m - p.g_m_per_s2;
        }
        d[FOOT] = x[DFOOT];
        if self.on_floor {
            // d/dt(½kg p²) + this = N·ṗ: the damper's cg·ṗ² while N > 0, and also exact where
            // a step's end overshoots the release by the event tolerance (N clipped to 0).
            let (pen, rate) = (-x[FOOT], -x[DFOOT]);
            d[E_FLOOR] = (n - self.floor.stiffness_n_per_m * pen) * rate;
        } else {
            self.surface_deriv(x, d);
        }
    }

    /// The floor's surface recovering on its own (foot off it): ṡ = −(kg/cg)·s, dissipating
    /// cg·ṡ².
    fn surface_deriv(&self, x: &GroundState, d: &mut GroundState) {
        let ds = self.floor.recovery(x[SURFACE]);
        d[SURFACE] = ds;
        d[E_FLOOR] = self.floor.damping_n_s_per_m * ds * ds;
    }

    /// Into flight from stance with the rod on its stop: the state's flight layout (hip height
    /// and velocity), the floor's surface left where the foot left it.
    fn take_off(&mut self, x: &mut GroundState) -> Fired {
        if self.on_floor {
            x[SURFACE] = -x[FOOT];
        }
        x[Y] += x[FOOT];
        x[DY] += x[DFOOT];
        x[FOOT] = 0.0;
        x[DFOOT] = 0.0;
        self.on_floor = false;
        let mode = &mut self.rigid.mode;
        mode.phase = Phase::Flight;
        mode.apex_pending = true;
        Fired::Liftoff {
            dl_m_per_s: self.rod_stop_dl_m_per_s,
        }
    }
}

impl ModeField<NG> for GroundField {
    const CARRIAGE: usize = LA;
    const CARRIAGE_RATE: usize = DLA;
    const LEG: usize = Y;
    const LEG_RATE: usize = DY;

    fn deriv(&self, x: &GroundState) -> GroundState {
        let mut d = [0.0; NG];
        // The carriage in either phase and the flight are the rigid field's (the foot rides
        // along in flight); the stance leg is this field's own.
        d[..N].copy_from_slice(&self.rigid.deriv(&head(x)));
        match self.rigid.mode.phase {
            Phase::Flight => self.surface_deriv(x, &mut d),
            Phase::Stance => self.stance_deriv(x, &mut d),
        }
        d
    }

    fn model(&self) -> &ModelParams {
        &self.rigid.p
    }

    fn mode(&self) -> &Mode {
        &self.rigid.mode
    }

    fn friction(&self) -> Option<&CarriageFriction> {
        self.rigid.friction.as_ref()
    }

    /// L = y − y_f: in stance `Y` holds ground + L (the foot's own height is `FOOT`).
    fn leg_length(&self, x: &GroundState) -> f64 {
        self.rigid.leg_length(&head(x))
    }

    fn carriage_force(&self, x: &GroundState) -> f64 {
        self.rigid.carriage_force(&head(x))
    }

    /// What drives L besides the leg's friction, scaled to a force on the body:
    /// μ·L̈ = k·s − (ms/(ms+mf))·N (gravity acts on both ends alike). On a rigid floor at rest
    /// N = (ms+mf)·g, which is the rigid field's k·s − ms·g.
    fn leg_force(&self, x: &GroundState) -> f64 {
        let (ms, _, m) = self.masses();
        self.spring_n(x) - ms / m * self.normal_n(x)
    }

    /// The foot reaches the floor's surface, which may still be recovering from the last contact.
    fn touchdown_value(&self, x: &GroundState) -> f64 {
        self.rigid.touchdown_value(&head(x)) - x[SURFACE]
    }

    fn guards(&self) -> ([Guard; MAX_GUARDS], usize) {
        let (mut list, mut n) = crate::dynamics::mode_guards(&self.rigid.mode);
        if self.rigid.mode.phase == Phase::Stance {
            list[n] = if self.on_floor {
                Guard::FloorRelease
            } else {
                Guard::FloorContact
            };
            n += 1;
        }
        (list, n)
    }

    fn floor_value(&self, guard: Guard, x: &GroundState) -> f64 {
        match guard {
            Guard::FloorRelease => -self.raw_normal_n(x),
            // The foot deeper than the surface.
            _ => -x[FOOT] - x[SURFACE],
        }
    }
}

impl HybridField<NG> for GroundField {
    fn mode_mut(&mut self) -> &mut Mode {
        &mut self.rigid.mode
    }

    fn hold(&mut self, u_a: f64, tau_n_m: f64) {
        self.rigid.hold(u_a, tau_n_m);
    }

    /// The foot meets the floor with the body's velocity: no impact. The leg is at L0 with
    /// L̇ = 0; the floor's force then picks its mode.
    fn touchdown_map(&mut self, x: &mut GroundState) -> f64 {
        let p = &self.rigid.p;
        let ground = self.rigid.mode.ground_m;
        let foot = x[Y] - p.l0_m - ground;
        // −foot is the surface's depth at a located touchdown; on a step landed at once (at the
        // foot's height) the step's surface is at rest and the old one's spring is lost.
        let (s, pen) = (x[SURFACE], -foot);
        let kg = self.floor.stiffness_n_per_m;
        x[E_FLOOR] += 0.5 * kg * (s * s - pen * pen);
        x[FOOT] = foot;
        x[DFOOT] = x[DY];
        x[Y] = ground + p.l0_m;
        x[DY] = 0.0;
        x[SURFACE] = 0.0;
        self.on_floor = true;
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

    /// On the floor the rod then rests on its stop (the floor still pushes); in the air, or if
    /// the floor no longer pushes, the robot lifts off.
    fn rod_stop_map(&mut self, x: &mut GroundState, impacts: &mut Impacts) -> Option<Fired> {
        let (dl, loss_j) = self.liftoff_map(x);
        impacts.liftoff_j += loss_j;
        self.rod_stop_dl_m_per_s = dl;
        if self.on_floor && self.raw_normal_n(x) > 0.0 {
            self.rigid.mode.leg = self.leg_at_stop(x);
            Some(Fired::Mode)
        } else {
            Some(self.take_off(x))
        }
    }

    fn floor_map(&mut self, guard: Guard, x: &mut GroundState) -> Fired {
        let kg = self.floor.stiffness_n_per_m;
        if guard == Guard::FloorContact {
            // The foot meets the surface where it is (they coincide to the event tolerance;
            // the spring's energy is carried over exactly).
            let (s, pen) = (x[SURFACE], -x[FOOT]);
            x[E_FLOOR] += 0.5 * kg * (s * s - pen * pen);
            self.on_floor = true;
            return Fired::Mode;
        }
        if self.rigid.mode.leg == LegMode::AtStop {
            return self.take_off(x);
        }
        // The foot jumps off the floor with the rod off its stop (a bounce of the foot).
        x[SURFACE] = -x[FOOT];
        self.on_floor = false;
        self.rigid.mode.leg = match self.rigid.mode.leg {
            LegMode::Stuck => self.leg_at_rest(x),
            leg => leg,
        };
        Fired::Mode
    }

    fn foot_height_m(&self, x: &GroundState) -> f64 {
        self.rigid.foot_height_m(&head(x))
    }

    fn state(&self, x: &GroundState, t_s: f64, step: usize) -> PlantState {
        let mut s = self.rigid.state(&head(x), t_s, step);
        if self.rigid.mode.phase == Phase::Stance {
            s.hip_y_m = x[Y] + x[FOOT];
            s.hip_dy_m_per_s = x[DY] + x[DFOOT];
        }
        s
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
        let c = self.compression_m(x);
        e.ground_spring_j = 0.5 * self.floor.stiffness_n_per_m * c * c;
        e.ground_damping_j = x[E_FLOOR];
        e
    }
}

/// The 1D robot's integrator on a compliant floor.
pub(crate) type HybridGround = Hybrid<GroundField, NG>;

/// The 1D run `sim` from now on on the floor `floor` (in flight: the foot is not on a floor
/// yet), its step cut to resolve the foot on the floor.
pub(crate) fn onto_floor(
    sim: &Hybrid<Field, N>,
    floor: GroundContact,
) -> Result<HybridGround, PlantError> {
    floor.check()?;
    if sim.field.mode.phase != Phase::Flight {
        let rule = "a compliant floor is laid before the first touchdown (the plant in flight)";
        return Err(PlantError::InvalidInput {
            name: "t_s",
            value: sim.t_s,
            rule,
        });
    }
    let mut g = sim.remapped(|rigid, x| {
        let mut xg = [0.0; NG];
        xg[..N].copy_from_slice(x);
        let field = GroundField {
            rigid,
            floor,
            on_floor: false,
            rod_stop_dl_m_per_s: 0.0,
        };
        (field, xg)
    });
    let mf = sim.field.p.mf_kg;
    let rate = (floor.stiffness_n_per_m / mf).sqrt() + floor.damping_n_s_per_m / mf;
    g.step_s = g.step_s.min(MAX_FLOOR_RATE_STEP / rate);
    Ok(g)
}
