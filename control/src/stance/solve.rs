//! The stance loop: build a piece for the current mode, find its first event, apply the event's
//! transition (stick/slip decision, stop impact, lift-off), repeat.

use super::events::{EventFn, EventSet, Found};
use super::kinds::Kind;
use super::signal::{Basis, NB, Signal, StepFactors};
use super::{
    CarriageMode, LegMode, MAX_PIECES, MAX_STANCE_TIME_S, Mode, Piece, PieceEnd, StanceError,
    StanceModel, StanceSolution, StanceState,
};
use crate::params::ModelParams;

/// A piece before its end is known.
struct Draft {
    basis: Basis,
    step: StepFactors,
    la: Signal,
    l: Signal,
    events: [EventFn; 4],
    n_events: usize,
}

impl Draft {
    /// One more event function for the piece being built.
    fn add_event(&mut self, end: PieceEnd, g: Signal) {
        self.events[self.n_events].set(end, g, &self.basis);
        self.n_events += 1;
    }
}

/// The state right after an event (or at touchdown), before the next piece starts.
struct Next {
    state: StanceState,
    mode: Mode,
    impact_loss_j: f64,
}

const EMPTY_EVENT: EventFn = EventFn {
    end: PieceEnd::Liftoff,
    g: Signal([0.0; NB]),
    dg: Signal([0.0; NB]),
    d2g: Signal([0.0; NB]),
};

/// The actuator's current over a piece: `u_a + lag_a·e^{μτ}` (docs/model.md §5), `lag_a` the
/// current's distance from its command at the piece's start (0 without a current loop).
#[derive(Debug, Clone, Copy)]
pub(super) struct Current {
    pub u_a: f64,
    pub lag_a: f64,
}

impl Current {
    /// The current now (at the piece's start): what a stick/slip decision sees.
    fn now_a(&self) -> f64 {
        self.u_a + self.lag_a
    }
}

/// Net carriage force without friction: k(L − La − L0 − c) + γi.
fn carriage_force(p: &ModelParams, x: &StanceState, i_a: f64) -> f64 {
    p.k_n_per_m * (x.l_m - x.la_m - p.l0_m - p.c_m) + p.gamma_n_per_a * i_a
}

/// Net leg force without friction: k(La − L + L0 + c) − ms·g.
fn leg_force(p: &ModelParams, x: &StanceState) -> f64 {
    p.k_n_per_m * (x.la_m - x.l_m + p.l0_m + p.c_m) - p.ms_kg * p.g_m_per_s2
}

/// The carriage mode of a carriage at rest at `la_m` under net force `force_n`.
fn carriage_from_rest(p: &ModelParams, la_m: f64, force_n: f64) -> CarriageMode {
    if force_n > p.f1_n && la_m < p.la_max_m {
        CarriageMode::SlidingPositive
    } else if force_n < -p.f1_n && la_m > 0.0 {
        CarriageMode::SlidingNegative
    } else if la_m <= 0.0 {
        CarriageMode::AtHomeStop
    } else if la_m >= p.la_max_m {
        CarriageMode::AtTravelStop
    } else {
        CarriageMode::Stuck
    }
}

/// The leg mode of a leg at rest under net force `force_n`.
fn leg_from_rest(p: &ModelParams, force_n: f64) -> LegMode {
    if force_n > p.f2_n {
        LegMode::Extending
    } else if force_n < -p.f2_n {
        LegMode::Compressing
    } else {
        LegMode::Stuck
    }
}

fn carriage_sign(c: CarriageMode) -> f64 {
    match c {
        CarriageMode::SlidingPositive => 1.0,
        CarriageMode::SlidingNegative => -1.0,
        _ => 0.0,
    }
}

fn leg_sign(l: LegMode) -> f64 {
    match l {
        LegMode::Extending => 1.0,
        LegMode::Compressing => -1.0,
        LegMode::Stuck => 0.0,
    }
}

/// Inelastic impact if the carriage is at a stop moving into it; returns the lost energy.
fn stop_impact(p: &ModelParams, x: &mut StanceState) -> f64 {
    let into_home = x.la_m <= 0.0 && x.dla_m_per_s < 0.0;
    let into_travel = x.la_m >= p.la_max_m && x.dla_m_per_s > 0.0;
    if into_home || into_travel {
        let lost = 0.5 * p.me_kg * x.dla_m_per_s * x.dla_m_per_s;
        x.dla_m_per_s = 0.0;
        x.la_m = if into_home { 0.0 } else { p.la_max_m };
        lost
    } else {
        0.0
    }
}

/// The mode of a touchdown state with the actuator's current `i_a`.
fn initial(p: &ModelParams, touchdown: &StanceState, i_a: f64) -> Next {
    let mut x = *touchdown;
    let impact_loss_j = stop_impact(p, &mut x);
    let carriage = if x.dla_m_per_s > 0.0 {
        CarriageMode::SlidingPositive
    } else if x.dla_m_per_s < 0.0 {
        CarriageMode::SlidingNegative
    } else {
        carriage_from_rest(p, x.la_m, carriage_force(p, &x, i_a))
    };
    let leg = if x.dl_m_per_s > 0.0 {
        LegMode::Extending
    } else if x.dl_m_per_s < 0.0 {
        LegMode::Compressing
    } else {
        leg_from_rest(p, leg_force(p, &x))
    };
    Next {
        state: x,
        mode: Mode { carriage, leg },
        impact_loss_j,
    }
}

/// The state and mode right after `end` happened in state `x` with the actuator's current `i_a`.
fn transition(p: &ModelParams, end: PieceEnd, mode: Mode, mut x: StanceState, i_a: f64) -> Next {
    let mut next = mode;
    let mut impact_loss_j = 0.0;
    match end {
        PieceEnd::CarriageReversal => {
            x.dla_m_per_s = 0.0;
            next.carriage = carriage_from_rest(p, x.la_m, carriage_force(p, &x, i_a));
        }
        PieceEnd::HomeStop | PieceEnd::TravelStop => {
            x.la_m = if end == PieceEnd::HomeStop {
                0.0
            } else {
                p.la_max_m
            };
            impact_loss_j = 0.5 * p.me_kg * x.dla_m_per_s * x.dla_m_per_s;
            x.dla_m_per_s = 0.0;
            next.carriage = carriage_from_rest(p, x.la_m, carriage_force(p, &x, i_a));
        }
        PieceEnd::CarriageBreakawayPositive => next.carriage = CarriageMode::SlidingPositive,
        PieceEnd::CarriageBreakawayNegative => next.carriage = CarriageMode::SlidingNegative,
        PieceEnd::LegReversal => {
            x.dl_m_per_s = 0.0;
            next.leg = leg_from_rest(p, leg_force(p, &x));
        }
        PieceEnd::LegBreakawayPositive => next.leg = LegMode::Extending,
        PieceEnd::LegBreakawayNegative => next.leg = LegMode::Compressing,
        PieceEnd::Liftoff => x.l_m = p.l0_m,
    }
    Next {
        state: x,
        mode: next,
        impact_loss_j,
    }
}

impl StanceModel {
    /// The closed form of one piece and its event functions, or None when nothing moves.
    /// Writes the closed form of one piece and its event functions into `d` (reused across the
    /// pieces of a stance, so nothing large is moved); false when nothing moves.
    fn draft(&self, d: &mut Draft, mode: Mode, x: &StanceState, cur: &Current) -> bool {
        let p = &self.params;
        let (k, l0c) = (p.k_n_per_m, p.l0_m + p.c_m);
        let s1 = carriage_sign(mode.carriage);
        let s2 = leg_sign(mode.leg);
        // Constant parts of the accelerations of the carriage and the leg.
        let acc_la = |l_term: f64| (l_term + p.gamma_n_per_a * cur.u_a - p.f1_n * s1) / p.me_kg;
        let acc_l = |la_term: f64| (la_term - p.ms_kg * p.g_m_per_s2 - p.f2_n * s2) / p.ms_kg;
        // The carriage's acceleration from the current's approach to its command.
        let acc_lag = p.gamma_n_per_a * cur.lag_a / p.me_kg;
        let (kind, la, l): (&Kind, Signal, Signal) =
            match (mode.carriage.is_moving(), mode.leg.is_moving()) {
                (true, true) => {
                    let kind = &self.kinds.free;
                    let x0 = [x.la_m, x.l_m, x.dla_m_per_s, x.dl_m_per_s];
                    let b = [0.0, 0.0, acc_la(-k * l0c), acc_l(k * l0c)];
                    let [la, l] = kind.positions(&x0, &b, &[0.0, 0.0, acc_lag, 0.0]);
                    (kind, la, l)
                }
                (false, true) => {
                    let kind = &self.kinds.carriage_held;
                    let b = [0.0, acc_l(k * (x.la_m + l0c)), 0.0, 0.0];
                    let x0 = [x.l_m, x.dl_m_per_s, 0.0, 0.0];
                    let [l, _] = kind.positions(&x0, &b, &[0.0; 4]);
                    (kind, Signal::constant(x.la_m), l)
                }
                (true, false) => {
                    let kind = &self.kinds.leg_held;
                    let b = [0.0, acc_la(k * (x.l_m - l0c)), 0.0, 0.0];
                    let x0 = [x.la_m, x.dla_m_per_s, 0.0, 0.0];
                    let [la, _] = kind.positions(&x0, &b, &[0.0, acc_lag, 0.0, 0.0]);
                    (kind, la, Signal::constant(x.l_m))
                }
                (false, false) => return false,
            };
        d.basis = kind.basis;
        d.step = kind.step;
        d.la = la;
        d.l = l;
        d.n_events = 0;
        self.add_carriage_events(d, mode.carriage, x, cur);
        self.add_leg_events(d, mode.leg, x);
        true
    }

    fn add_carriage_events(&self, d: &mut Draft, c: CarriageMode, x: &StanceState, cur: &Current) {
        let p = &self.params;
        let dla = d.basis.derivative(&d.la);
        // Net force on a held carriage: k(L − La − L0 − c) + γi with La fixed.
        let mut force = d.l.affine(
            p.k_n_per_m,
            p.k_n_per_m * (-x.la_m - p.l0_m - p.c_m) + p.gamma_n_per_a * cur.u_a,
        );
        force.0[NB - 1] += p.gamma_n_per_a * cur.lag_a;
        match c {
            CarriageMode::SlidingPositive => {
                d.add_event(PieceEnd::CarriageReversal, dla);
                d.add_event(PieceEnd::TravelStop, d.la.affine(-1.0, p.la_max_m));
            }
            CarriageMode::SlidingNegative => {
                d.add_event(PieceEnd::CarriageReversal, dla.scaled(-1.0));
                d.add_event(PieceEnd::HomeStop, d.la);
            }
            CarriageMode::Stuck => {
                d.add_event(
                    PieceEnd::CarriageBreakawayPositive,
                    force.affine(-1.0, p.f1_n),
                );
                d.add_event(
                    PieceEnd::CarriageBreakawayNegative,
                    force.affine(1.0, p.f1_n),
                );
            }
            CarriageMode::AtHomeStop => {
                d.add_event(
                    PieceEnd::CarriageBreakawayPositive,
                    force.affine(-1.0, p.f1_n),
                );
            }
            CarriageMode::AtTravelStop => {
                d.add_event(
                    PieceEnd::CarriageBreakawayNegative,
                    force.affine(1.0, p.f1_n),
                );
            }
        }
    }

    fn add_leg_events(&self, d: &mut Draft, leg: LegMode, x: &StanceState) {
        let p = &self.params;
        let dl = d.basis.derivative(&d.l);
        // Net force on a stuck leg: k(La − L + L0 + c) − ms·g with L fixed.
        let force = d.la.affine(
            p.k_n_per_m,
            p.k_n_per_m * (-x.l_m + p.l0_m + p.c_m) - p.ms_kg * p.g_m_per_s2,
        );
        match leg {
            LegMode::Compressing => d.add_event(PieceEnd::LegReversal, dl.scaled(-1.0)),
            LegMode::Extending => {
                d.add_event(PieceEnd::LegReversal, dl);
                d.add_event(PieceEnd::Liftoff, d.l.affine(-1.0, p.l0_m));
            }
            LegMode::Stuck => {
                d.add_event(PieceEnd::LegBreakawayPositive, force.affine(-1.0, p.f2_n));
                d.add_event(PieceEnd::LegBreakawayNegative, force.affine(1.0, p.f2_n));
            }
        }
    }

    /// Fills `sol` (already reset) with the pieces from `touchdown` to lift-off.
    pub(super) fn fill(
        &self,
        touchdown: &StanceState,
        i0_a: f64,
        u_a: f64,
        sol: &mut StanceSolution,
    ) -> Result<(), StanceError> {
        let p = &self.params;
        let mut cur = Current {
            u_a,
            lag_a: i0_a - u_a,
        };
        let mut next = initial(p, touchdown, cur.now_a());
        let mut t = 0.0;
        let mut draft = Draft {
            basis: Basis::STATIC,
            step: self.kinds.free.step,
            la: Signal::default(),
            l: Signal::default(),
            events: [EMPTY_EVENT; 4],
            n_events: 0,
        };
        loop {
            if sol.n_pieces == MAX_PIECES {
                return Err(StanceError::TooManyPieces { max: MAX_PIECES });
            }
            let x = next.state;
            if !self.draft(&mut draft, next.mode, &x, &cur) {
                return Err(StanceError::NoLiftoff { t_s: t });
            }
            let found = if next.mode.leg == LegMode::Extending && x.l_m >= p.l0_m {
                Found {
                    end: PieceEnd::Liftoff,
                    tau_s: 0.0,
                    bracket_s: (0.0, 0.0),
                    anchor: None,
                }
            } else {
                let set = EventSet {
                    basis: &draft.basis,
                    step: &draft.step,
                    events: &draft.events[..draft.n_events],
                };
                set.first(MAX_STANCE_TIME_S - t)
                    .ok_or(StanceError::NoLiftoff {
                        t_s: MAX_STANCE_TIME_S,
                    })?
            };
            let piece = sol.push(Piece {
                t_start_s: t,
                t_end_s: t + found.tau_s,
                mode: next.mode,
                start: x,
                basis: draft.basis,
                la: draft.la,
                l: draft.l,
                end: found.end,
                bracket_s: (t + found.bracket_s.0, t + found.bracket_s.1),
                impact_loss_j: next.impact_loss_j,
                current_lag_a: cur.lag_a,
            });
            let tau_end = piece.t_end_s - piece.t_start_s;
            let at_end = match &found.anchor {
                // The refinement evaluated the basis a tiny shift from the end already.
                Some((tau0, v0)) => {
                    piece.state_from_values(&piece.basis.values_near(v0, *tau0, tau_end - tau0))
                }
                None => piece.state_at(piece.t_end_s),
            };
            t = piece.t_end_s;
            sol.la_max_m = sol.la_max_m.max(at_end.la_m);
            cur.lag_a = sol.current_lag_at(t);
            next = transition(p, found.end, next.mode, at_end, cur.now_a());
            if found.end == PieceEnd::Liftoff {
                sol.liftoff = next.state;
                return Ok(());
            }
        }
    }
}
