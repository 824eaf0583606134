//! The analytic, piecewise-exponential stance solution (docs/hopper-model.md §2–§3).
//!
//! # Method
//!
//! In stance, with x = [La, L, dLa, dL] and a constant current u,
//!
//! ```text
//! me·La'' = k(L − La − L0 − c) − b1·dLa + γu − f1·sgn(dLa)
//! ms·L''  = k(La − L + L0 + c) − b2·dL  − ms·g − f2·sgn(dL)
//! ```
//!
//! Between events the signs of the velocities are fixed (or a coordinate is held by a stop or by
//! static friction), so each *mode* is linear time-invariant, x' = A x + b. The matrix A depends only
//! on the parameters and the *kind* of mode, never on u or on the state:
//!
//! * carriage sliding and leg moving: 4-D. A·[1, 1, 0, 0]ᵀ = 0 (a translation of both masses does not
//!   load the spring), so λ = 0 is an eigenvalue and the constant forcing produces the `A + B t` terms
//!   of the paper's eqs. (3)–(6). The other three eigenvalues are the roots of
//!   `me·ms·λ³ + (me·b2 + ms·b1)·λ² + (k(me + ms) + b1·b2)·λ + k(b1 + b2) = 0`, with eigenvectors
//!   `[φ, λφ]`, `φ = (k, me·λ² + b1·λ + k)` in (La, L);
//! * carriage held (stuck, at the home stop, at the travel stop): a 2-D oscillator in (L, dL);
//! * leg held by static friction, carriage sliding: a 2-D oscillator in (La, dLa);
//! * both held: static.
//!
//! [`StanceModel::new`] computes the eigen-decomposition A = V Λ V⁻¹ of each kind once (nalgebra:
//! the cubic's companion matrix, roots polished by Newton, complex V⁻¹) and tabulates the real linear
//! map from (start state, forcing) to the coefficients of La(t) and L(t) in real form
//! `A + B t + Σ C_j e^{λ_j t} + e^{σt}(P cos ωt + Q sin ωt)`, so a piece costs at most 14×6
//! multiply-adds to set up and an evaluation one exp per real eigenvalue and one exp + sin/cos per
//! complex pair; derivatives of any order are exact coefficient maps. In the 4-D kind the slowest
//! real mode sits next to the zero eigenvalue and, in plain exponentials, their terms are large and
//! cancel; that mode is carried as ψ(t) = (e^{λt} − 1 − λt)/λ² instead (same function space,
//! coefficients of physical size), see `signal`.
//!
//! # Events
//!
//! A piece ends at the first of its events: the carriage velocity reaches 0 (it then sticks if the
//! net spring + actuator force is within ±f1, else slides back), the carriage reaches a stop
//! (inelastic: dLa → 0, the lost ½·me·dLa² is booked in the [`EnergyLedger`]), a held carriage's net
//! force leaves [−f1, f1] away from its stop, the leg velocity reaches 0 (it reverses, or sticks if the
//! net leg force is within ±f2), a stuck leg's net force leaves [−f2, f2], and lift-off (L back to L0
//! with dL > 0). Each event function is a linear combination of the same basis. It is stepped with a
//! step of 1 rad of the kind's fastest eigenvalue (the basis values advance by multiplication); a
//! step holding a local minimum is cleared by the cubic Hermite interpolant minus its rigorous
//! error bound, or else its minimum is located, so a pair of close crossings is not missed; a
//! crossing is refined from the root of the quintic Hermite interpolant by Halley steps kept inside
//! a bracket, until the bracket is at most [`EVENT_TOLERANCE_S`] wide (see [`Piece::end_bracket_s`]).
//! The event time is the Newton estimate at the smallest |g| seen, so the quantity snapped at the
//! event (a velocity set to 0, a position set to a stop) moves by rounding only.
//!
//! # The current loop
//!
//! [`StanceModel::with_current_loop`] models the drive's current as a first-order lag of the
//! command, di/dt = ω_c(u − i): over a stance at constant command u from a touchdown current i0,
//! i(t) = u + (i0 − u)·e^{−ω_c t}. That forcing is one more exponential, so every piece gains a
//! basis term e^{−ω_c τ} (its coefficient the current's distance from u at the piece's start) and
//! the solution stays piecewise closed form; a stick/slip decision at an event sees the current
//! of that instant (docs/model.md §5). Without the loop (or ω_c infinite) the current is u at
//! once and every number is today's, bit for bit.
//!
//! [`StanceModel::solve`] and [`StanceModel::solve_into`] allocate nothing: the solution has a fixed
//! capacity of [`MAX_PIECES`] (the grid 0.55–0.80 m × 0–20 A needs at most 6).

mod events;
mod kinds;
mod ledger;
mod signal;
mod solve;

use std::mem::MaybeUninit;

use crate::energy::EnergyLedger;
use crate::flight;
use crate::params::ModelParams;
pub use crate::stance_state::{CarriageMode, LegMode, Mode, StanceState};

use kinds::Kinds;
use signal::{Basis, Signal};

/// Most pieces a stance may have before [`StanceError::TooManyPieces`].
pub const MAX_PIECES: usize = 32;
/// A stance that has not lifted off after this long gives [`StanceError::NoLiftoff`].
pub const MAX_STANCE_TIME_S: f64 = 5.0;
/// Width of the bracket every event time is refined to.
pub const EVENT_TOLERANCE_S: f64 = 1e-12;

/// Why a stance could not be solved. No variant allocates, so `solve` stays allocation-free.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum StanceError {
    /// A model parameter is out of its valid range.
    #[error("invalid model parameter {what} = {value}: {rule}")]
    InvalidParams {
        what: &'static str,
        value: f64,
        rule: &'static str,
    },
    /// The touchdown state or the current is out of range.
    #[error("invalid stance input {what} = {value}: {rule}")]
    InvalidInput {
        what: &'static str,
        value: f64,
        rule: &'static str,
    },
    /// The parameters make a mode's state matrix defective (repeated eigenvalues) or ill-conditioned,
    /// so the modal closed form does not exist.
    #[error("degenerate dynamics: {what}")]
    Degenerate { what: &'static str },
    /// The leg did not return to L0 with dL > 0 within the time limit (or came to rest for good).
    #[error("no lift-off: the stance has not ended by t = {t_s} s")]
    NoLiftoff { t_s: f64 },
    /// The stance needs more than [`MAX_PIECES`] pieces.
    #[error("the stance needs more than {max} pieces")]
    TooManyPieces { max: usize },
}

/// What ended a piece.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PieceEnd {
    /// dLa reached 0.
    CarriageReversal,
    /// The carriage reached its home stop (La = 0) moving negative.
    HomeStop,
    /// The carriage reached its travel stop (La = la_max) moving positive.
    TravelStop,
    /// A held carriage's net force exceeded +f1 (it starts sliding positive).
    CarriageBreakawayPositive,
    /// A held carriage's net force fell below −f1 (it starts sliding negative).
    CarriageBreakawayNegative,
    /// dL reached 0.
    LegReversal,
    /// A stuck leg's net force exceeded +f2.
    LegBreakawayPositive,
    /// A stuck leg's net force fell below −f2.
    LegBreakawayNegative,
    /// L returned to L0 with dL > 0: the stance is over.
    Liftoff,
}

/// One LTI piece of a stance, t in [t_start_s, t_end_s] (from touchdown).
#[derive(Debug, Clone, Copy)]
pub struct Piece {
    pub t_start_s: f64,
    pub t_end_s: f64,
    pub mode: Mode,
    /// The state at the start of the piece (after any stop impact or snap of the event quantity).
    pub start: StanceState,
    pub(crate) basis: Basis,
    /// La(τ) and L(τ), τ = t − t_start_s.
    pub(crate) la: Signal,
    pub(crate) l: Signal,
    pub(crate) end: PieceEnd,
    pub(crate) bracket_s: (f64, f64),
    /// ½·me·dLa² lost in a stop impact just before this piece starts (0 if none).
    pub(crate) impact_loss_j: f64,
    /// The actuator's current minus its command at the piece's start (0 without a current loop):
    /// the coefficient of the piece's e^{μτ} in the current.
    pub(crate) current_lag_a: f64,
}

impl Piece {
    /// What ended this piece.
    pub fn end(&self) -> PieceEnd {
        self.end
    }

    /// The bracket [lo, hi] (times from touchdown) the end event was located in: the event function
    /// has not crossed at lo and has at hi; the piece ends at `t_end_s` inside it.
    pub fn end_bracket_s(&self) -> (f64, f64) {
        self.bracket_s
    }

    /// This piece's closed form evaluated at `t_s` (from touchdown), also outside its interval
    /// (the extrapolation is the LTI solution of the piece's mode, useful to check events).
    pub fn state_at(&self, t_s: f64) -> StanceState {
        self.state_from_values(&self.basis.values(t_s - self.t_start_s))
    }

    /// The state from the basis values at some local time.
    pub(crate) fn state_from_values(&self, v: &[f64; signal::NB]) -> StanceState {
        StanceState {
            la_m: self.la.at(v),
            l_m: self.l.at(v),
            dla_m_per_s: self.basis.derivative(&self.la).at(v),
            dl_m_per_s: self.basis.derivative(&self.l).at(v),
        }
    }

    /// ½·me·dLa² lost in the stop impact just before this piece started (0 if there was none).
    pub fn impact_loss_j(&self) -> f64 {
        self.impact_loss_j
    }
}

/// The decomposed stance dynamics of one parameter set.
#[derive(Debug, Clone)]
pub struct StanceModel {
    params: ModelParams,
    kinds: Kinds,
    /// μ = −ω_c of the current loop; 0 without one.
    lag: f64,
}

/// A whole stance, touchdown to lift-off, as closed-form pieces. Fixed capacity, no heap.
#[derive(Clone)]
pub struct StanceSolution {
    params: ModelParams,
    u_a: f64,
    /// The actuator's current at touchdown (u_a without a current loop) and μ = −ω_c (0: none).
    i0_a: f64,
    lag: f64,
    touchdown: StanceState,
    /// The first `n_pieces` slots are initialised. Left uninitialised beyond so that a solve does
    /// not pay for writing the whole capacity (8 KB) every time.
    pieces: [MaybeUninit<Piece>; MAX_PIECES],
    n_pieces: usize,
    liftoff: StanceState,
    la_max_m: f64,
}

impl std::fmt::Debug for StanceSolution {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("StanceSolution")
            .field("u_a", &self.u_a)
            .field("touchdown", &self.touchdown)
            .field("liftoff", &self.liftoff)
            .field("la_max_m", &self.la_max_m)
            .field("pieces", &self.pieces())
            .finish()
    }
}

impl StanceModel {
    /// Validates the parameters and decomposes the state matrix of every kind of mode once.
    pub fn new(params: &ModelParams) -> Result<StanceModel, StanceError> {
        validate_params(params)?;
        let kinds = Kinds::new(params, 0.0)?;
        Ok(StanceModel {
            params: *params,
            kinds,
            lag: 0.0,
        })
    }

    /// [`StanceModel::new`] with the drive's first-order current loop of bandwidth
    /// `omega_c_rad_per_s` (> 0; infinite: the current is the command at once, as `new`).
    pub fn with_current_loop(
        params: &ModelParams,
        omega_c_rad_per_s: f64,
    ) -> Result<StanceModel, StanceError> {
        if !crate::current_loop::is_bandwidth(omega_c_rad_per_s) {
            return Err(StanceError::InvalidParams {
                what: "omega_c_rad_per_s",
                value: omega_c_rad_per_s,
                rule: "must be > 0 (infinite: no current loop)",
            });
        }
        if omega_c_rad_per_s.is_infinite() {
            return StanceModel::new(params);
        }
        validate_params(params)?;
        let lag = -omega_c_rad_per_s;
        Ok(StanceModel {
            params: *params,
            kinds: Kinds::new(params, lag)?,
            lag,
        })
    }

    /// The current loop's bandwidth, rad/s (infinite without one).
    pub fn omega_c_rad_per_s(&self) -> f64 {
        if self.lag == 0.0 {
            f64::INFINITY
        } else {
            -self.lag
        }
    }

    /// The parameters this model was built for.
    pub fn params(&self) -> &ModelParams {
        &self.params
    }

    /// The whole stance from a touchdown state and a constant current `u_a` to lift-off.
    /// Allocates nothing.
    pub fn solve(&self, touchdown: &StanceState, u_a: f64) -> Result<StanceSolution, StanceError> {
        self.solve_from_current(touchdown, u_a, u_a)
    }

    /// [`StanceModel::solve`] with the actuator's current `i0_a` at touchdown, which the current
    /// loop carries towards the command `u_a` (ignored without a current loop). Allocates nothing.
    pub fn solve_from_current(
        &self,
        touchdown: &StanceState,
        i0_a: f64,
        u_a: f64,
    ) -> Result<StanceSolution, StanceError> {
        // One result value built in place (no 8 KB move on return).
        let mut out = Ok(StanceSolution::empty(&self.params, touchdown, u_a));
        if let Ok(sol) = &mut out
            && let Err(e) = self.solve_into_from_current(touchdown, i0_a, u_a, sol)
        {
            out = Err(e);
        }
        out
    }

    /// [`StanceModel::solve`] into an existing solution (reused storage, e.g. in a search over u).
    /// On error `out` holds no pieces. Allocates nothing.
    pub fn solve_into(
        &self,
        touchdown: &StanceState,
        u_a: f64,
        out: &mut StanceSolution,
    ) -> Result<(), StanceError> {
        self.solve_into_from_current(touchdown, u_a, u_a, out)
    }

    /// [`StanceModel::solve_from_current`] into an existing solution. Allocates nothing.
    pub fn solve_into_from_current(
        &self,
        touchdown: &StanceState,
        i0_a: f64,
        u_a: f64,
        out: &mut StanceSolution,
    ) -> Result<(), StanceError> {
        // Without a loop the current is the command from the first instant.
        let i0_a = if self.lag == 0.0 { u_a } else { i0_a };
        out.reset(&self.params, touchdown, u_a);
        out.i0_a = i0_a;
        out.lag = self.lag;
        validate_input(&self.params, touchdown, u_a)?;
        if !i0_a.is_finite() {
            return Err(StanceError::InvalidInput {
                what: "i0_a",
                value: i0_a,
                rule: "must be finite",
            });
        }
        let result = self.fill(touchdown, i0_a, u_a, out);
        if result.is_err() {
            out.n_pieces = 0;
        }
        result
    }
}

impl StanceSolution {
    /// A solution holding no pieces yet: the storage a `solve_into` fills.
    pub(crate) fn empty(params: &ModelParams, touchdown: &StanceState, u_a: f64) -> StanceSolution {
        StanceSolution {
            params: *params,
            u_a,
            i0_a: u_a,
            lag: 0.0,
            touchdown: *touchdown,
            pieces: [const { MaybeUninit::uninit() }; MAX_PIECES],
            n_pieces: 0,
            liftoff: *touchdown,
            la_max_m: touchdown.la_m,
        }
    }

    fn reset(&mut self, params: &ModelParams, touchdown: &StanceState, u_a: f64) {
        self.params = *params;
        self.u_a = u_a;
        self.i0_a = u_a;
        self.lag = 0.0;
        self.touchdown = *touchdown;
        self.n_pieces = 0;
        self.liftoff = *touchdown;
        self.la_max_m = touchdown.la_m;
    }

    /// Appends a piece; the caller checks the capacity first.
    fn push(&mut self, piece: Piece) -> &Piece {
        let slot = self.pieces[self.n_pieces].write(piece);
        self.n_pieces += 1;
        slot
    }

    /// The pieces, in time order; the last one ends at lift-off.
    pub fn pieces(&self) -> &[Piece] {
        let n = self.n_pieces.min(MAX_PIECES);
        // SAFETY: `push` is the only writer and initialises slot `n_pieces` before incrementing it,
        // so the first `n_pieces` slots are initialised; MaybeUninit<Piece> has Piece's layout.
        unsafe { std::slice::from_raw_parts(self.pieces.as_ptr().cast::<Piece>(), n) }
    }

    /// The current the stance was solved for.
    pub fn current_a(&self) -> f64 {
        self.u_a
    }

    /// The actuator's current at touchdown (the command without a current loop).
    pub fn touchdown_current_a(&self) -> f64 {
        self.i0_a
    }

    /// The actuator's current at `t_s` from touchdown: u + (i0 − u)·e^{−ω_c t} (t clamped to the
    /// stance).
    pub fn current_at(&self, t_s: f64) -> f64 {
        self.u_a + self.current_lag_at(self.clamp_time(t_s))
    }

    /// i(t) − u at `t_s` (not clamped): exactly 0 without a current loop.
    pub(crate) fn current_lag_at(&self, t_s: f64) -> f64 {
        let lag_a = self.i0_a - self.u_a;
        if lag_a == 0.0 {
            0.0
        } else {
            lag_a * (self.lag * t_s).exp()
        }
    }

    /// The touchdown state the stance started from (before any initial stop impact).
    pub fn touchdown(&self) -> StanceState {
        self.touchdown
    }

    /// The state at lift-off (L = L0, dL > 0), before the rod drags the foot along.
    pub fn liftoff(&self) -> StanceState {
        self.liftoff
    }

    /// dL at lift-off.
    pub fn liftoff_velocity_m_s(&self) -> f64 {
        self.liftoff.dl_m_per_s
    }

    /// Time from touchdown to lift-off.
    pub fn stance_time_s(&self) -> f64 {
        self.pieces().last().map_or(0.0, |p| p.t_end_s)
    }

    /// The apex after this stance (world frame), via [`flight::apex_after_liftoff`].
    pub fn next_apex_m(&self, ground_m: f64) -> f64 {
        flight::apex_after_liftoff(&self.params, ground_m, self.liftoff_velocity_m_s())
    }

    /// The largest La over the stance.
    pub fn la_max_m(&self) -> f64 {
        self.la_max_m
    }

    fn piece_at(&self, t_s: f64) -> Option<&Piece> {
        let pieces = self.pieces();
        let i = pieces.partition_point(|p| p.t_end_s < t_s);
        pieces.get(i.min(pieces.len().saturating_sub(1)))
    }

    fn clamp_time(&self, t_s: f64) -> f64 {
        if t_s.is_nan() {
            0.0
        } else {
            t_s.clamp(0.0, self.stance_time_s())
        }
    }

    /// The state at `t_s` from touchdown, in closed form; t is clamped to [0, stance_time].
    pub fn state_at(&self, t_s: f64) -> StanceState {
        let t = self.clamp_time(t_s);
        self.piece_at(t).map_or(self.touchdown, |p| p.state_at(t))
    }

    /// The mode at `t_s` from touchdown (clamped to [0, stance_time]).
    pub fn mode_at(&self, t_s: f64) -> Mode {
        self.piece_at(self.clamp_time(t_s)).map_or(
            Mode {
                carriage: CarriageMode::AtHomeStop,
                leg: LegMode::Compressing,
            },
            |p| p.mode,
        )
    }

    /// [L, L', L'', L''', L''''] at `t_s` from the closed form of the piece holding t (clamped): the
    /// reference the EFL tracks.
    pub fn leg_derivatives_at(&self, t_s: f64) -> [f64; 5] {
        let t = self.clamp_time(t_s);
        let Some(piece) = self.piece_at(t) else {
            return [self.touchdown.l_m, self.touchdown.dl_m_per_s, 0.0, 0.0, 0.0];
        };
        let v = piece.basis.values(t - piece.t_start_s);
        let mut s = piece.l;
        let mut out = [0.0; 5];
        for d in out.iter_mut() {
            *d = s.at(&v);
            s = piece.basis.derivative(&s);
        }
        out
    }

    /// The energy ledger of the whole stance, computed exactly from the closed form.
    pub fn energy(&self) -> EnergyLedger {
        ledger::ledger_until(self, self.stance_time_s())
    }

    /// The energy ledger from touchdown to `t_s` (clamped to [0, stance_time]).
    pub fn energy_until(&self, t_s: f64) -> EnergyLedger {
        ledger::ledger_until(self, self.clamp_time(t_s))
    }

    pub(crate) fn params_ref(&self) -> &ModelParams {
        &self.params
    }
}

fn validate_params(p: &ModelParams) -> Result<(), StanceError> {
    let positive = [
        ("l0_m", p.l0_m),
        ("me_kg", p.me_kg),
        ("ms_kg", p.ms_kg),
        ("k_n_per_m", p.k_n_per_m),
        ("gamma_n_per_a", p.gamma_n_per_a),
        ("g_m_per_s2", p.g_m_per_s2),
        ("la_max_m", p.la_max_m),
    ];
    require(&positive, |v| v > 0.0, "must be finite and > 0")?;
    // A massless foot (m_f = 0) is a valid idealisation: no lift-off loss.
    let non_negative = [
        ("mf_kg", p.mf_kg),
        ("c_m", p.c_m),
        ("b1_n_s_per_m", p.b1_n_s_per_m),
        ("f1_n", p.f1_n),
        ("b2_n_s_per_m", p.b2_n_s_per_m),
        ("f2_n", p.f2_n),
    ];
    require(&non_negative, |v| v >= 0.0, "must be finite and >= 0")
}

/// The first parameter that is not finite or breaks `ok`, as [`StanceError::InvalidParams`].
fn require(
    params: &[(&'static str, f64)],
    ok: impl Fn(f64) -> bool,
    rule: &'static str,
) -> Result<(), StanceError> {
    match params.iter().find(|(_, v)| !(v.is_finite() && ok(*v))) {
        Some(&(what, value)) => Err(StanceError::InvalidParams { what, value, rule }),
        None => Ok(()),
    }
}

fn validate_input(p: &ModelParams, x: &StanceState, u_a: f64) -> Result<(), StanceError> {
    let finite: [(&'static str, f64); 5] = [
        ("la_m", x.la_m),
        ("l_m", x.l_m),
        ("dla_m_per_s", x.dla_m_per_s),
        ("dl_m_per_s", x.dl_m_per_s),
        ("u_a", u_a),
    ];
    for (what, value) in finite {
        if !value.is_finite() {
            return Err(StanceError::InvalidInput {
                what,
                value,
                rule: "must be finite",
            });
        }
    }
    if x.l_m > p.l0_m {
        return Err(StanceError::InvalidInput {
            what: "l_m",
            value: x.l_m,
            rule: "leg length must be <= L0 in stance",
        });
    }
    if x.l_m <= 0.0 {
        return Err(StanceError::InvalidInput {
            what: "l_m",
            value: x.l_m,
            rule: "must be > 0",
        });
    }
    if x.la_m < 0.0 || x.la_m > p.la_max_m {
        return Err(StanceError::InvalidInput {
            what: "la_m",
            value: x.la_m,
            rule: "carriage must be inside [0, la_max_m]",
        });
    }
    Ok(())
}
