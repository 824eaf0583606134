//! The feed-forward planner (eqs. 9–11, docs/hopper-model.md §4): the constant stance current whose model
//! next apex equals the desired apex, and the stance reference that current produces.
//!
//! # Equivalence with the energy cost (11)
//!
//! The paper picks u_FF to make the analytic energy delta match `m_s·g·h_des − E_td − E_dist`. The
//! model's next apex is a strictly increasing function of that stance energy, so matching the
//! energy is the same as solving `apex(u) = h_des`, which is what is solved here, on the closed-form
//! stance solution of the parameters the controller *believes*.
//!
//! # Which root
//!
//! apex(u) is not monotone: below the breakaway current the carriage does not leave its home stop
//! (apex flat), just above it the carriage leaves and comes back and friction wins (the apex dips
//! below the u = 0 apex), then the apex rises with u until the travel stop flattens it again. A
//! target below the u = 0 apex can therefore be met by two currents. The planner takes **the
//! smallest current at which the apex crosses h_des upwards** (apex rising with u):
//!
//! * on that branch more current means a higher apex, so a feedback correction around the plan
//!   (FF+EFL) and a model error both act in the intuitive direction, and the root moves
//!   continuously with h_des through the u = 0 apex (the falling-branch root jumps there);
//! * the falling branch sits right at the carriage's breakaway, where the apex depends most on the
//!   Coulomb friction the controller is least sure of;
//! * among rising crossings the smallest current costs the least energy and keeps the carriage
//!   farthest from its travel stop.
//!
//! Only if no rising crossing exists is a falling one taken; if no crossing exists the target is
//! unreachable and the plan holds the current of the nearest reachable apex, flagged by [`Reach`].
//!
//! # Search
//!
//! Both methods start with the same coarse scan over [u_min, u_max] (low to high, stopping at the
//! first rising crossing), so both find the same root:
//! * [`SearchMethod::Bisection`], the paper's method, halves the bracket to [`CURRENT_TOL_A`];
//! * [`SearchMethod::Illinois`], regula falsi with the Illinois modification, superlinear, to the
//!   same tolerance. This is the fast default.
//!
//! The paper bisects [0, 20] A directly; that is only right while the apex rises monotonically,
//! which it does not (see above), hence the scan in front of both.
//!
//! # The drive's current loop
//!
//! The paper's FF assumes the constant current is there from touchdown on. A drive's current
//! loop delivers it as a first-order lag, i(t) = u + (i0 − u)·e^{−ω_c t}: up to 1/ω_c of the
//! stance's push is missing, and the model's apex for a given u is too high.
//! [`FfPlanner::with_current_loop`] plans on the stance solution with that lag
//! ([`StanceModel::with_current_loop`]), from the current the drive carries at the planning
//! instant: the flight command's (0 A clamped to the limits), which a flight of hundreds of
//! milliseconds has settled at ([`FfPlanner::touchdown_current_a`]).

use crate::efl::LegReference;
use crate::params::{CurrentLimits, ModelParams};
use crate::stance::{StanceError, StanceModel, StanceSolution, StanceState};
use thiserror::Error;

/// Both refinements stop once the bracket is this narrow (or the apex error is below [`APEX_TOL_M`]).
pub const CURRENT_TOL_A: f64 = 1e-7;
/// An apex this close to the target counts as met.
pub const APEX_TOL_M: f64 = 1e-10;
/// Points of the coarse scan, u_min and u_max included.
pub const SCAN_POINTS: usize = 41;
/// Golden-section iterations that locate the nearest reachable apex of an unreachable target.
const GOLDEN_ITERATIONS: usize = 40;

/// How the bracket found by the scan is refined.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SearchMethod {
    /// Scan, then the paper's binary search.
    Bisection,
    /// Scan, then regula falsi with the Illinois modification.
    Illinois,
    /// Guess from the planner's apex table, then secant steps on the exact model; falls back to
    /// [`SearchMethod::Illinois`] when the guess does not converge on the rising branch.
    #[default]
    Table,
}

/// Whether the target apex is reachable with a current in [u_min, u_max].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Reach {
    /// The plan's model apex equals h_des (to [`APEX_TOL_M`] or [`CURRENT_TOL_A`]).
    Reached,
    /// h_des is above every reachable apex; the plan gives the highest one.
    TooHigh { nearest_apex_m: f64 },
    /// h_des is below every reachable apex; the plan gives the lowest one.
    TooLow { nearest_apex_m: f64 },
}

/// Why no plan could be made.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
pub enum FfError {
    #[error("FF planner input {what} must be finite, got {value}")]
    NotFinite { what: &'static str, value: f64 },
    #[error("FF current limits must satisfy u_min <= u_max (finite), got [{u_min_a}, {u_max_a}] A")]
    Limits { u_min_a: f64, u_max_a: f64 },
    #[error("FF planner: the believed model cannot be solved at u = {u_a} A: {source}")]
    Stance { u_a: f64, source: StanceError },
    #[error("FF planner: invalid believed parameters: {0}")]
    Params(StanceError),
}

/// A stance plan: the feed-forward current and the model trajectory it produces.
#[derive(Debug, Clone)]
pub struct FfPlan {
    pub u_ff_a: f64,
    pub h_des_m: f64,
    pub ground_m: f64,
    /// The believed model's next apex at u_ff_a.
    pub predicted_apex_m: f64,
    pub reach: Reach,
    /// Stance solves spent on this plan (scan + refinement + the final one).
    pub solves: u32,
    solution: StanceSolution,
}

impl FfPlan {
    /// The model stance at u_ff_a from the planning state.
    pub fn solution(&self) -> &StanceSolution {
        &self.solution
    }

    /// L_ref … L''''_ref at `t_s` after the planning instant (clamped to the planned stance).
    pub fn reference_at(&self, t_s: f64) -> LegReference {
        LegReference {
            derivatives: self.solution.leg_derivatives_at(t_s),
        }
    }

    /// The full reference state [La, L, La', L'] at `t_s` (clamped to the planned stance).
    pub fn reference_state_at(&self, t_s: f64) -> StanceState {
        self.solution.state_at(t_s)
    }

    pub fn stance_time_s(&self) -> f64 {
        self.solution.stance_time_s()
    }
}

/// Plans FF currents on the stance model of the believed parameters (decomposed once).
#[derive(Debug, Clone)]
pub struct FfPlanner {
    model: StanceModel,
    limits: CurrentLimits,
    method: SearchMethod,
    /// Built only for [`SearchMethod::Table`].
    table: Option<ApexTable>,
}

/// The current a drive carries after a flight at the flight command: 0 A within the limits
/// (what [`crate::controller::Controller::flight_command`] sends).
pub fn flight_current_a(limits: CurrentLimits) -> f64 {
    0.0f64.clamp(limits.u_min_a, limits.u_max_a)
}

impl FfPlanner {
    pub fn new(
        believed: &ModelParams,
        limits: CurrentLimits,
        method: SearchMethod,
    ) -> Result<Self, FfError> {
        let ok = limits.u_min_a.is_finite()
            && limits.u_max_a.is_finite()
            && limits.u_min_a <= limits.u_max_a;
        if !ok {
            return Err(FfError::Limits {
                u_min_a: limits.u_min_a,
                u_max_a: limits.u_max_a,
            });
        }
        let model = StanceModel::new(believed).map_err(FfError::Params)?;
        Ok(Self {
            model,
            limits,
            method: SearchMethod::Illinois,
            table: None,
        }
        .with_method(method))
    }

    pub fn params(&self) -> &ModelParams {
        self.model.params()
    }

    pub fn limits(&self) -> CurrentLimits {
        self.limits
    }

    pub fn method(&self) -> SearchMethod {
        self.method
    }

    /// The same planner on the stance model with the drive's current loop of bandwidth
    /// `omega_c_rad_per_s` (infinite: none, today's planner); the apex table is rebuilt on it.
    pub fn with_current_loop(self, omega_c_rad_per_s: f64) -> Result<Self, FfError> {
        let model = StanceModel::with_current_loop(self.model.params(), omega_c_rad_per_s)
            .map_err(FfError::Params)?;
        Ok(Self {
            model,
            table: None,
            ..self
        }
        .with_method(self.method))
    }

    /// The current loop's bandwidth the planner models, rad/s (infinite: none).
    pub fn omega_c_rad_per_s(&self) -> f64 {
        self.model.omega_c_rad_per_s()
    }

    /// The current every plan starts from: [`flight_current_a`] (with a current loop; without
    /// one the command acts at once and this is not used).
    pub fn touchdown_current_a(&self) -> f64 {
        flight_current_a(self.limits)
    }

    /// The same planner with another search method (building the apex table if it needs it).
    pub fn with_method(mut self, method: SearchMethod) -> Self {
        if method == SearchMethod::Table && self.table.is_none() {
            let i0_a = self.touchdown_current_a();
            self.table = Some(ApexTable::build(&self.model, self.limits, i0_a));
        }
        self.method = method;
        self
    }

    /// The model's next apex (world frame) for a constant current `u_a` from `start`.
    pub fn apex_for(&self, start: &StanceState, ground_m: f64, u_a: f64) -> Result<f64, FfError> {
        let mut sol = StanceSolution::empty(self.model.params(), start, u_a);
        self.solve_into(start, u_a, &mut sol)?;
        Ok(sol.next_apex_m(ground_m))
    }

    /// One candidate's stance into `out`: a search fills one solution over and over rather than
    /// moving a fresh 9 KB value out of every solve (≈ 2 copies each, 5 % of a plan's time).
    fn solve_into(
        &self,
        start: &StanceState,
        u_a: f64,
        out: &mut StanceSolution,
    ) -> Result<(), FfError> {
        self.model
            .solve_into_from_current(start, self.touchdown_current_a(), u_a, out)
            .map_err(|source| FfError::Stance { u_a, source })
    }

    /// The plan from the stance state `start` (normally the touchdown state) on ground `ground_m`
    /// towards the next apex `h_des_m` (both world frame).
    pub fn plan(
        &self,
        start: &StanceState,
        ground_m: f64,
        h_des_m: f64,
    ) -> Result<FfPlan, FfError> {
        // One result value filled in place (as `StanceModel::solve_from_current` does).
        let mut out = Ok(FfPlan {
            u_ff_a: f64::NAN,
            h_des_m,
            ground_m,
            predicted_apex_m: f64::NAN,
            reach: Reach::Reached,
            solves: 0,
            solution: StanceSolution::empty(self.model.params(), start, 0.0),
        });
        if let Ok(plan) = &mut out
            && let Err(e) = self.plan_into(start, ground_m, h_des_m, plan)
        {
            out = Err(e);
        }
        out
    }

    /// [`FfPlanner::plan`] into `plan` (its `h_des_m` and `ground_m` already set).
    fn plan_into(
        &self,
        start: &StanceState,
        ground_m: f64,
        h_des_m: f64,
        plan: &mut FfPlan,
    ) -> Result<(), FfError> {
        for (what, value) in [("ground_m", ground_m), ("h_des_m", h_des_m)] {
            if !value.is_finite() {
                return Err(FfError::NotFinite { what, value });
            }
        }
        let sol = &mut plan.solution;
        let (u_ff_a, reach, solves) =
            if let Some((u_a, solves)) = self.plan_from_table(start, ground_m, h_des_m, sol)? {
                (u_a, RootReach::Reached, solves)
            } else {
                let mut solves = 0u32;
                let mut residual = |u_a: f64| {
                    solves += 1;
                    self.solve_into(start, u_a, sol)
                        .map(|()| sol.next_apex_m(ground_m) - h_des_m)
                };
                let found = find_current(
                    &mut residual,
                    self.limits.u_min_a,
                    self.limits.u_max_a,
                    self.method,
                )?;
                self.solve_into(start, found.u_a, sol)?;
                (found.u_a, found.reach, solves + 1)
            };
        let predicted_apex_m = sol.next_apex_m(ground_m);
        plan.u_ff_a = u_ff_a;
        plan.predicted_apex_m = predicted_apex_m;
        plan.solves = solves;
        plan.reach = match reach {
            RootReach::Reached => Reach::Reached,
            RootReach::TooHigh => Reach::TooHigh {
                nearest_apex_m: predicted_apex_m,
            },
            RootReach::TooLow => Reach::TooLow {
                nearest_apex_m: predicted_apex_m,
            },
        };
        Ok(())
    }

    /// The table-guided search: a guess on the rising branch from the apex table, then secant
    /// steps on the exact model, kept inside the table's bracket. On success `sol` holds the
    /// stance at the current found, returned with the solves spent. `None` when there is no
    /// table, the state is outside it, the table sees no rising crossing (unreachable or a dip
    /// target), or the steps leave the bracket: the caller then scans.
    fn plan_from_table(
        &self,
        start: &StanceState,
        ground_m: f64,
        h_des_m: f64,
        sol: &mut StanceSolution,
    ) -> Result<Option<(f64, u32)>, FfError> {
        let Some(table) = self
            .table
            .as_ref()
            .filter(|_| self.method == SearchMethod::Table)
        else {
            return Ok(None);
        };
        let fall_m = equivalent_fall_m(self.model.params(), start);
        let Some((u0, slope, c)) = table.guess(fall_m, h_des_m - ground_m) else {
            return Ok(None);
        };
        let lo_a = table.u_at(c.saturating_sub(2)).max(self.limits.u_min_a);
        let hi_a = table.u_at(c + 1).min(self.limits.u_max_a);
        let inside = |u: f64| u >= lo_a && u <= hi_a;
        let mut a = (u0.clamp(lo_a, hi_a), 0.0);
        self.solve_into(start, a.0, sol)?;
        a.1 = sol.next_apex_m(ground_m) - h_des_m;
        let mut next = a.0 - a.1 / slope;
        let mut solves = 1u32;
        for _ in 0..MAX_SECANT_STEPS {
            if a.1.abs() <= APEX_TOL_M {
                return Ok(Some((a.0, solves)));
            }
            if !inside(next) {
                return Ok(None);
            }
            self.solve_into(start, next, sol)?;
            solves += 1;
            let b = (next, sol.next_apex_m(ground_m) - h_des_m);
            let rise = (b.1 - a.1) / (b.0 - a.0);
            if rise.is_nan() || rise <= 0.0 {
                return Ok(None);
            }
            let step = -b.1 / rise;
            if step.abs() <= SECANT_TOL_A || b.1.abs() <= APEX_TOL_M {
                return Ok(Some((b.0, solves)));
            }
            next = b.0 + step;
            a = b;
        }
        Ok(None)
    }
}

/// The outcome of [`find_current`] on f(u) = apex(u) − h_des.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Root {
    pub u_a: f64,
    pub reach: RootReach,
}

/// [`Reach`] without the apex (the search only sees residuals).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RootReach {
    Reached,
    /// f < 0 everywhere: the target is above reach, u maximises f.
    TooHigh,
    /// f > 0 everywhere: the target is below reach, u minimises f.
    TooLow,
}

/// A sign change of f between two scan points.
#[derive(Debug, Clone, Copy)]
struct Bracket {
    lo: (f64, f64),
    hi: (f64, f64),
}

/// The search on any residual f(u) (apex(u) − h_des for the planner): the smallest rising
/// crossing of zero in [u_min, u_max], else the smallest falling one, else the extremum of f
/// nearest zero. Public so it can be checked on functions with known roots.
pub fn find_current<E>(
    f: &mut impl FnMut(f64) -> Result<f64, E>,
    u_min_a: f64,
    u_max_a: f64,
    method: SearchMethod,
) -> Result<Root, E> {
    let reached = |u_a| Root {
        u_a,
        reach: RootReach::Reached,
    };
    if u_max_a <= u_min_a {
        return Ok(reached(u_min_a));
    }
    let step = (u_max_a - u_min_a) / (SCAN_POINTS - 1) as f64;
    let scan_u = |i: usize| {
        if i + 1 == SCAN_POINTS {
            u_max_a
        } else {
            u_min_a + step * i as f64
        }
    };
    let mut scan = [(0.0, 0.0); SCAN_POINTS];
    scan[0] = (u_min_a, f(u_min_a)?);
    let mut falling: Option<Bracket> = None;
    for i in 1..SCAN_POINTS {
        let prev = scan[i - 1];
        if prev.1 == 0.0 {
            return Ok(reached(prev.0));
        }
        let u = scan_u(i);
        let cur = (u, f(u)?);
        scan[i] = cur;
        if prev.1 < 0.0 && cur.1 >= 0.0 {
            return refine(f, Bracket { lo: prev, hi: cur }, method).map(reached);
        }
        if prev.1 > 0.0 && cur.1 <= 0.0 && falling.is_none() {
            falling = Some(Bracket { lo: prev, hi: cur });
        }
    }
    if let Some(b) = falling {
        return refine(f, b, method).map(reached);
    }
    nearest_or_hidden_root(f, &scan, method)
}

/// No sign change on the scan: f keeps one sign at every scan point. The extremum nearest zero
/// is refined by golden section between its neighbours; if it crosses zero after all (a narrow
/// dip between scan points), the rising crossing next to it is refined, else the target is
/// unreachable and the extremum is the answer.
fn nearest_or_hidden_root<E>(
    f: &mut impl FnMut(f64) -> Result<f64, E>,
    scan: &[(f64, f64); SCAN_POINTS],
    method: SearchMethod,
) -> Result<Root, E> {
    let too_low = scan[0].1 > 0.0;
    let sign = if too_low { 1.0 } else { -1.0 };
    let i = (0..SCAN_POINTS)
        .min_by(|&a, &b| (sign * scan[a].1).total_cmp(&(sign * scan[b].1)))
        .unwrap_or(0);
    let left = scan[i.saturating_sub(1)];
    let right = scan[(i + 1).min(SCAN_POINTS - 1)];
    let mut best = golden_minimum(f, left.0, right.0, sign)?;
    if sign * scan[i].1 < sign * best.1 {
        best = scan[i];
    }
    if sign * best.1 <= 0.0 {
        let bracket = if too_low {
            Bracket {
                lo: best,
                hi: right,
            }
        } else {
            Bracket { lo: left, hi: best }
        };
        let u_a = refine(f, bracket, method)?;
        return Ok(Root {
            u_a,
            reach: RootReach::Reached,
        });
    }
    let reach = if too_low {
        RootReach::TooLow
    } else {
        RootReach::TooHigh
    };
    Ok(Root { u_a: best.0, reach })
}

fn refine<E>(
    f: &mut impl FnMut(f64) -> Result<f64, E>,
    b: Bracket,
    method: SearchMethod,
) -> Result<f64, E> {
    match method {
        SearchMethod::Bisection => bisection(f, b),
        SearchMethod::Illinois | SearchMethod::Table => illinois(f, b),
    }
}

fn bisection<E>(f: &mut impl FnMut(f64) -> Result<f64, E>, b: Bracket) -> Result<f64, E> {
    let (mut lo, mut hi) = (b.lo, b.hi);
    if lo.1 == 0.0 {
        return Ok(lo.0);
    }
    while hi.0 - lo.0 > CURRENT_TOL_A {
        let mid = 0.5 * (lo.0 + hi.0);
        let fm = f(mid)?;
        if fm.abs() <= APEX_TOL_M {
            return Ok(mid);
        }
        if (fm < 0.0) == (lo.1 < 0.0) {
            lo = (mid, fm);
        } else {
            hi = (mid, fm);
        }
    }
    Ok(closer(lo, hi))
}

fn illinois<E>(f: &mut impl FnMut(f64) -> Result<f64, E>, b: Bracket) -> Result<f64, E> {
    let (mut lo, mut hi) = (b.lo, b.hi);
    if lo.1 == 0.0 {
        return Ok(lo.0);
    }
    // Which end was kept on the previous step: -1 lo, +1 hi, 0 none.
    let mut kept = 0i8;
    for _ in 0..100 {
        if hi.0 - lo.0 <= CURRENT_TOL_A {
            break;
        }
        let secant = hi.0 - hi.1 * (hi.0 - lo.0) / (hi.1 - lo.1);
        // Guard against rounding pushing the secant point onto an end.
        let u = if secant > lo.0 && secant < hi.0 {
            secant
        } else {
            0.5 * (lo.0 + hi.0)
        };
        let fu = f(u)?;
        if fu.abs() <= APEX_TOL_M {
            return Ok(u);
        }
        if (fu < 0.0) == (lo.1 < 0.0) {
            lo = (u, fu);
            if kept == 1 {
                hi.1 *= 0.5;
            }
            kept = 1;
        } else {
            hi = (u, fu);
            if kept == -1 {
                lo.1 *= 0.5;
            }
            kept = -1;
        }
    }
    Ok(closer(lo, hi))
}

fn closer(a: (f64, f64), b: (f64, f64)) -> f64 {
    if a.1.abs() <= b.1.abs() { a.0 } else { b.0 }
}

/// Golden-section search for the minimum of sign·f on [a, b]; returns (u, f(u)).
fn golden_minimum<E>(
    f: &mut impl FnMut(f64) -> Result<f64, E>,
    mut a: f64,
    mut b: f64,
    sign: f64,
) -> Result<(f64, f64), E> {
    let r = 0.5 * (5f64.sqrt() - 1.0);
    let mut c = b - r * (b - a);
    let mut d = a + r * (b - a);
    let (mut fc, mut fd) = (f(c)?, f(d)?);
    for _ in 0..GOLDEN_ITERATIONS {
        if fc * sign <= 0.0 {
            return Ok((c, fc));
        }
        if fd * sign <= 0.0 {
            return Ok((d, fd));
        }
        if fc * sign < fd * sign {
            b = d;
            d = c;
            fd = fc;
            c = b - r * (b - a);
            fc = f(c)?;
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + r * (b - a);
            fd = f(d)?;
        }
    }
    Ok(if fc * sign < fd * sign {
        (c, fc)
    } else {
        (d, fd)
    })
}

/// Fall heights (equivalent, m) of the first and last row of the apex table.
const TABLE_FALL_MIN_M: f64 = 0.01;
const TABLE_FALL_STEP_M: f64 = 0.02;
const TABLE_ROWS: usize = 21;
/// Current columns of the apex table, u_min and u_max included.
const TABLE_COLS: usize = 41;
/// Secant steps the table-guided search may take before it falls back to scan + Illinois.
const MAX_SECANT_STEPS: usize = 8;
/// The table-guided search stops once its next secant step is this small: the apex is then
/// within ≈ 0.1 m/A × 1e-6 A = 1e-7 m of the target, far below what the plant resolves, and one
/// exact solve cheaper than going on to [`CURRENT_TOL_A`].
pub const SECANT_TOL_A: f64 = 1e-6;

/// The believed model's next apex (above the ground) for touchdowns at rest-home carriage from a
/// grid of fall heights, at a grid of currents: computed once per planner, it tells the
/// table-guided search where the rising crossing is, so that only a few exact solves are needed.
#[derive(Debug, Clone)]
struct ApexTable {
    u_min_a: f64,
    du_a: f64,
    /// Row-major [row][col]; NaN where the model does not lift off.
    apex_rel_m: Box<[f64]>,
}

impl ApexTable {
    fn build(model: &StanceModel, limits: CurrentLimits, i0_a: f64) -> Self {
        let p = model.params();
        let du_a = (limits.u_max_a - limits.u_min_a) / (TABLE_COLS - 1) as f64;
        let mut apex_rel_m = vec![f64::NAN; TABLE_ROWS * TABLE_COLS].into_boxed_slice();
        for r in 0..TABLE_ROWS {
            let fall_m = TABLE_FALL_MIN_M + TABLE_FALL_STEP_M * r as f64;
            let td = StanceState {
                la_m: 0.0,
                l_m: p.l0_m,
                dla_m_per_s: 0.0,
                dl_m_per_s: -(2.0 * p.g_m_per_s2 * fall_m).sqrt(),
            };
            for c in 0..TABLE_COLS {
                let u_a = limits.u_min_a + du_a * c as f64;
                if let Ok(s) = model.solve_from_current(&td, i0_a, u_a) {
                    apex_rel_m[r * TABLE_COLS + c] = s.next_apex_m(0.0);
                }
            }
        }
        Self {
            u_min_a: limits.u_min_a,
            du_a,
            apex_rel_m,
        }
    }

    /// The u grid value of column `c`.
    fn u_at(&self, c: usize) -> f64 {
        self.u_min_a + self.du_a * c as f64
    }

    /// From the interpolated row at `fall_m`: the first column pair that crosses `target_rel_m`
    /// rising, as (guess u, slope dapex/du, the pair's columns). None outside the table.
    fn guess(&self, fall_m: f64, target_rel_m: f64) -> Option<(f64, f64, usize)> {
        let x = (fall_m - TABLE_FALL_MIN_M) / TABLE_FALL_STEP_M;
        if !(0.0..=(TABLE_ROWS - 1) as f64).contains(&x) {
            return None;
        }
        let r = (x.floor() as usize).min(TABLE_ROWS - 2);
        let w = x - r as f64;
        let row = |c: usize| {
            let a = self.apex_rel_m[r * TABLE_COLS + c];
            let b = self.apex_rel_m[(r + 1) * TABLE_COLS + c];
            a + w * (b - a) - target_rel_m
        };
        let mut prev = row(0);
        for c in 1..TABLE_COLS {
            let cur = row(c);
            if prev < 0.0 && cur >= 0.0 {
                let slope = (cur - prev) / self.du_a;
                return Some((self.u_at(c - 1) - prev / slope, slope, c));
            }
            prev = cur;
        }
        None
    }
}

/// The stance energy of `x` as a touchdown fall height: the height a resting-carriage touchdown
/// would have fallen from to carry the same kinetic + spring + gravity energy.
fn equivalent_fall_m(p: &ModelParams, x: &StanceState) -> f64 {
    let compression = p.c_m + x.la_m + p.l0_m - x.l_m;
    let kinetic = 0.5 * p.ms_kg * x.dl_m_per_s.powi(2) + 0.5 * p.me_kg * x.dla_m_per_s.powi(2);
    let spring = 0.5 * p.k_n_per_m * (compression * compression - p.c_m * p.c_m);
    (kinetic + spring) / (p.ms_kg * p.g_m_per_s2) - (p.l0_m - x.l_m)
}
