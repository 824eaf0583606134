//! The planar robot on the compliant floor (a realism profile's `[ground]`): the floor of
//! `ground` (the same Kelvin–Voigt force law, events and ledger as under the 1D robot) under
//! the planar robot's foot, which keeps its own height y_f and vertical velocity in stance.
//!
//! Tangentially the foot keeps the rigid model's rule (docs/model-2d.md §2: no slip, the
//! friction cone not checked) while it presses the floor: its horizontal position is held,
//! through its bounces on the pad too (assumed: a bounce lasts milliseconds and the foot stays
//! within millimetres of the pad). So touchdown is an impact in x only: the foot's grip stops
//! its horizontal velocity, the floor takes no impulse (it is compliant), and the rod slides
//! into the body. When the rod reaches its stop nothing outside takes an impulse (a friction
//! impulse needs a normal one, and the floor gives none): the foot takes m_s/M of the rod's
//! velocity along the leg, as the rigid lift-off map has it; if the floor then still pushes,
//! the foot grips it again. docs/realism.md "Ground" has the model.
//!
//! In stance the coordinates are (y_f, L, θ) and La, the foot at (x_f, y_f); the bodies'
//! kinetic energy is the pinned foot's plus ½·M·ẏ_f² + ẏ_f·(m_s·(L̇ cos θ − L θ̇ sin θ) −
//! m_l d_f θ̇ sin θ). Lagrange's equations in y_f give the foot's acceleration from the pinned
//! foot's L̈ and θ̈ (`control::planar::dynamics::stance_accel`), which then take the foot's
//! part: with θ ≡ 0 this is the 1D robot on the floor.

use control::ModelParams;
use control::planar::PlanarParams;
use control::planar::dynamics::{MechanicalEnergy, stance_leg_force_n};
use control::planar::dynamics::{StanceState2d, stance_energy, stance_hip};

use crate::dynamics::{Guard, MAX_GUARDS, ModeField};
use crate::energy::EnergyAccount;
use crate::ground::{
    DFOOT_AT, FLOOR_NUMBERS, Floor, FloorField, FloorState, OnFloor, floor_event, floor_guards,
    head, on_floor_as_rigid, rod_stop_event, tail, tail_mut,
};
use crate::hybrid::{Fired, Hybrid, HybridField, Impacts};
use crate::modes::{CarriageFriction, Mode, Phase};
use crate::planar::{DLA, DR, DTH, DX, Field, LA, N, R, X};

/// In stance on the floor `DX` holds the foot's horizontal velocity: 0 while it grips, the
/// rod stop's share for the instant before the grip takes it or the robot takes off.
const DFOOT_X: usize = DX;
use crate::plant::PlantState;

/// The planar robot's state on the floor: its own, then the floor's.
pub(crate) const NP: usize = N + FLOOR_NUMBERS;
const DFOOT: usize = N + DFOOT_AT;

pub(crate) type PlanarGroundState = [f64; NP];

/// The planar robot's field on a compliant floor (its own field holds the foot's x).
pub(crate) type PlanarGroundField = OnFloor<Field>;

/// How the foot's vertical motion couples to the leg at length L and angle θ, from the
/// stance's mass matrix in (y_f, L, θ): [[M, m_s c, −A s], [m_s c, m_s, 0], [−A s, 0, I3]].
struct Coupling {
    sin: f64,
    cos: f64,
    ms: f64,
    /// A = m_s·L + m_l·d_f: the bodies' first moment about the foot.
    a: f64,
    /// I3 = m_s·L² + I_f: their inertia about the foot.
    i3: f64,
    total: f64,
}

impl Coupling {
    fn at(p: &PlanarParams, l_m: f64, theta_rad: f64) -> Coupling {
        let ms = p.model.ms_kg;
        let (sin, cos) = theta_rad.sin_cos();
        Coupling {
            sin,
            cos,
            ms,
            a: ms * l_m + p.leg_mass_kg() * p.com_from_foot_m(),
            i3: ms * l_m * l_m + p.inertia_foot_kg_m2(),
            total: p.total_mass_kg(),
        }
    }

    /// The mass the foot moves vertically with while the rod slides (L free):
    /// M − m_s cos²θ − A² sin²θ / I3 (m_f at θ = 0).
    fn foot_mass_sliding(&self) -> f64 {
        self.foot_mass_held() - self.ms * self.cos * self.cos
    }

    /// And with the rod held (stuck, or on its stop): M − A² sin²θ / I3 (m_s + m_f at θ = 0).
    fn foot_mass_held(&self) -> f64 {
        self.total - self.a * self.a * self.sin * self.sin / self.i3
    }

    /// θ̈'s part from the foot's acceleration `ddfoot`: A sin θ / I3 · ÿ_f.
    fn theta_from_foot(&self, ddfoot: f64) -> f64 {
        self.a * self.sin / self.i3 * ddfoot
    }
}

impl PlanarGroundField {
    fn p(&self) -> &PlanarParams {
        &self.rigid.p
    }

    fn normal_n(&self, x: &PlanarGroundState) -> f64 {
        self.floor.normal_n(self.rigid.mode.phase, tail(x))
    }

    pub fn floor_state(&self, x: &PlanarGroundState) -> FloorState {
        self.floor.state(self.rigid.mode.phase, tail(x))
    }

    fn stance(&self, x: &PlanarGroundState) -> (StanceState2d, Coupling) {
        let s = self.rigid.stance_state(&head(x));
        let c = Coupling::at(self.p(), s.l_m, s.theta_rad);
        (s, c)
    }

    /// The y_f equation's generalised force besides the bodies' accelerations: the floor,
    /// gravity on all, and the velocity terms of the bodies turning and sliding about the foot.
    fn foot_force_n(&self, x: &PlanarGroundState, s: &StanceState2d, c: &Coupling) -> f64 {
        let (dl, w) = (s.dl_m_per_s, s.dtheta_rad_per_s);
        self.normal_n(x) - c.total * self.p().model.g_m_per_s2
            + 2.0 * c.ms * c.sin * dl * w
            + c.a * c.cos * w * w
    }

    /// ÿ_f with the rod held, the pinned foot's θ̈ being `ddth_pinned`.
    fn held_foot_accel(&self, x: &PlanarGroundState, ddth_pinned: f64) -> f64 {
        let (s, c) = self.stance(x);
        (self.foot_force_n(x, &s, &c) + c.a * c.sin * ddth_pinned) / c.foot_mass_held()
    }

    /// Stance: `d` holds the pinned foot's L̈ (while the rod slides) and θ̈; gives them the
    /// foot's part and returns ÿ_f.
    fn stance_deriv(&self, x: &PlanarGroundState, d: &mut PlanarGroundState) -> f64 {
        let (s, c) = self.stance(x);
        let (ddl, ddth) = (d[DR], d[DTH]);
        let ddfoot = if self.rigid.mode.leg.sliding_sign() != 0.0 {
            let q = self.foot_force_n(x, &s, &c) - c.ms * c.cos * ddl + c.a * c.sin * ddth;
            let ddfoot = q / c.foot_mass_sliding();
            d[DR] = ddl - c.cos * ddfoot;
            ddfoot
        } else {
            self.held_foot_accel(x, ddth)
        };
        d[DTH] = ddth + c.theta_from_foot(ddfoot);
        ddfoot
    }

    /// The bodies' energy in stance, the foot at y_f moving at ẏ_f.
    fn stance_mechanical(&self, x: &PlanarGroundState) -> MechanicalEnergy {
        let (s, c) = self.stance(x);
        let (foot, dfoot) = Floor::foot(tail(x));
        let p = self.p();
        let mut e = stance_energy(p, &s, self.rigid.mode.ground_m + foot);
        let w = s.dtheta_rad_per_s;
        let cross = c.ms * (s.dl_m_per_s * c.cos - s.l_m * w * c.sin)
            - p.leg_mass_kg() * p.com_from_foot_m() * w * c.sin;
        let dx = x[DFOOT_X];
        let cross_x = c.ms * c.sin * s.dl_m_per_s + c.a * c.cos * w;
        e.kinetic_j += 0.5 * c.total * (dfoot * dfoot + dx * dx) + dfoot * cross + dx * cross_x;
        e
    }

    /// The foot's grip stops its horizontal velocity: an impulse in x at the foot (the
    /// floor, compliant, takes none). From the mass matrix in (x_f, y_f, L, θ), whose x row is
    /// [M, 0, m_s sin θ, A cos θ]: the rod slides into the body, or, if the impulse would pull
    /// it off its stop, the stop holds it. Returns the kinetic energy lost.
    fn grip_foot(&self, x: &mut PlanarGroundState) -> f64 {
        let before_j = self.stance_mechanical(x).kinetic_j;
        let (_, c) = self.stance(x);
        let dvx = -x[DFOOT_X];
        let slide = c.ms - c.a * c.a / c.i3;
        let mut dvy = c.sin * c.cos * dvx * slide / c.foot_mass_sliding();
        let mut dl = -c.sin * dvx - c.cos * dvy;
        if x[DR] + dl > 0.0 {
            dvy = -c.a * c.a * c.sin * c.cos * dvx / c.i3 / c.foot_mass_held();
            dl = 0.0;
        }
        x[DFOOT_X] = 0.0;
        x[DFOOT] += dvy;
        x[DR] += dl;
        x[DTH] += (c.a * c.sin * dvy - c.a * c.cos * dvx) / c.i3;
        before_j - self.stance_mechanical(x).kinetic_j
    }
}

impl ModeField<NP> for PlanarGroundField {
    on_floor_as_rigid!(ModeField, PlanarGroundState, N, NP, [LA, DLA, R, DR]);

    /// What the leg's friction must hold with the rod held: the pinned foot's net radial force
    /// less m_s cos θ · ÿ_f (the body rides on the accelerating foot); on a floor at rest with
    /// θ = 0 the 1D floor's k·s − (m_s/(m_s+m_f))·N.
    fn leg_force(&self, x: &PlanarGroundState) -> f64 {
        let (s, c) = self.stance(x);
        let ddth = control::planar::dynamics::stance_theta_accel(self.p(), &s, self.rigid.tau_n_m);
        stance_leg_force_n(self.p(), &s) - c.ms * c.cos * self.held_foot_accel(x, ddth)
    }
}

impl FloorField<NP> for PlanarGroundField {
    on_floor_as_rigid!(FloorField);

    /// Into flight with the rod on its stop: the hip from the foot, L0 and θ (no impulse: the
    /// foot's grip lets go as the floor does).
    fn take_off(&mut self, x: &mut PlanarGroundState) -> Fired {
        let s = self.rigid.stance_state(&head(x));
        let (foot, dfoot) = self.floor.take_off(tail_mut(x));
        let ground = self.rigid.mode.ground_m + foot;
        let (hx, hy, dx, dy) = stance_hip(&s, self.rigid.foot_x_m, ground);
        x[X] = hx;
        x[R] = hy;
        x[DX] = dx + x[DFOOT_X];
        x[DR] = dy + dfoot;
        let mode = &mut self.rigid.mode;
        mode.phase = Phase::Flight;
        mode.apex_pending = true;
        Fired::Liftoff {
            dl_m_per_s: self.floor.rod_stop_dl_m_per_s,
        }
    }

    fn grip(&mut self, x: &mut PlanarGroundState) -> f64 {
        self.grip_foot(x)
    }
}

impl HybridField<NP> for PlanarGroundField {
    on_floor_as_rigid!(HybridField, PlanarGroundState);

    /// The foot meets the floor with the leg's velocity, then grips it (`grip_foot`).
    /// Returns the kinetic energy lost.
    fn touchdown_map(&mut self, x: &mut PlanarGroundState) -> f64 {
        let f = self.rigid.flight_state(&head(x));
        let l0 = self.p().model.l0_m;
        let (sin, cos) = f.theta_rad.sin_cos();
        let w = f.dtheta_rad_per_s;
        // The foot's velocity in flight: the hip's and the leg's turn about it.
        let (vx, vy) = (f.dx_m_per_s - l0 * cos * w, f.dy_m_per_s + l0 * sin * w);
        let ground = self.rigid.mode.ground_m;
        self.floor.land(tail_mut(x), f.y_m - l0 * cos - ground, vy);
        self.rigid.foot_x_m = f.x_m - l0 * sin;
        x[X] = 0.0;
        x[R] = ground + l0;
        x[DR] = 0.0;
        x[DFOOT_X] = vx;
        self.rigid.mode.phase = Phase::Stance;
        self.grip_foot(x)
    }

    /// The rod reaches its stop: an impulse along the rod and nothing outside (module doc),
    /// so the robot's momentum is kept and the foot takes m_s/M of L̇ along the leg (the 1D
    /// floor's ms/(ms+mf)); the leg's turn is unchanged. Returns L̇ before and the loss.
    fn liftoff_map(&self, x: &mut PlanarGroundState) -> (f64, f64) {
        let before_j = self.stance_mechanical(x).kinetic_j;
        let (s, c) = self.stance(x);
        let dl = s.dl_m_per_s;
        let share = c.ms / c.total * dl;
        x[DFOOT_X] += share * c.sin;
        x[DFOOT] += share * c.cos;
        x[DR] = 0.0;
        (dl, before_j - self.stance_mechanical(x).kinetic_j)
    }

    fn fallen(&self, x: &PlanarGroundState) -> bool {
        self.rigid.fallen(&head(x))
    }

    fn energy(&self, x: &PlanarGroundState, impacts: &Impacts) -> EnergyAccount {
        let mut e = self.rigid.energy(&head(x), impacts);
        let phase = self.rigid.mode.phase;
        if phase == Phase::Stance {
            let m = self.stance_mechanical(x);
            e.kinetic_j = m.kinetic_j;
            e.potential_j = m.potential_j;
        }
        self.floor.book(phase, tail(x), &mut e);
        e
    }
}

/// The planar robot's integrator on a compliant floor.
pub(crate) type HybridPlanarGround = Hybrid<PlanarGroundField, NP>;
