//! Event location on the closed form: bracketing by fixed steps, then safeguarded Newton.
//!
//! Every event function g of a piece is a [`Signal`] on the piece's basis, oriented so that g > 0
//! inside the mode and the event is the first τ > 0 with g(τ) ≤ 0. Bracketing steps by the kind's
//! step h (1 rad of its fastest eigenvalue) and advances the basis values by multiplication, so a step
//! costs a few multiplications. A step whose end points are both positive but which holds a local
//! minimum (g' goes from − to +) is searched for that minimum, so a pair of close crossings (a near
//! tangency) is not missed. A function that is zero at τ = 0 (the quantity whose event started the
//! piece) is anchored at the first point where it is positive.

use super::PieceEnd;
use super::signal::{Basis, NB, Signal, StepFactors};

/// Width every event bracket is refined to.
pub(crate) const TOLERANCE_S: f64 = super::EVENT_TOLERANCE_S;
/// A local minimum of an event function is located to this width before its sign is read.
const MINIMUM_TOLERANCE_S: f64 = 1e-9;
/// Bracket refinement gives up after this many evaluations (bisection alone needs < 60).
const MAX_REFINE: usize = 100;
/// Halvings of the first step when anchoring a function that starts at zero.
const MAX_ANCHOR_HALVINGS: usize = 50;

/// One event function of a piece.
#[derive(Debug, Clone, Copy)]
pub(crate) struct EventFn {
    pub end: PieceEnd,
    pub g: Signal,
    pub dg: Signal,
}

impl EventFn {
    pub fn new(end: PieceEnd, g: Signal, basis: &Basis) -> EventFn {
        EventFn {
            end,
            g,
            dg: basis.derivative(&g),
        }
    }
}

/// The located first event of a piece.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Found {
    pub end: PieceEnd,
    pub tau_s: f64,
    pub bracket_s: (f64, f64),
}

/// The events of one piece and the basis they live on.
pub(crate) struct EventSet<'a> {
    pub basis: &'a Basis,
    pub step: &'a StepFactors,
    pub events: &'a [EventFn],
}

#[derive(Clone, Copy)]
struct Sample {
    g: f64,
    dg: f64,
}

impl EventSet<'_> {
    /// The first event in (0, limit_s], or None if none happens by then.
    pub fn first(&self, limit_s: f64) -> Option<Found> {
        let n = self.events.len();
        let mut prev = [Sample { g: 0.0, dg: 0.0 }; 4];
        let v0 = self.basis.values(0.0);
        let mut anchored = [true; 4];
        for (i, e) in self.events.iter().enumerate() {
            prev[i] = Sample {
                g: e.g.at(&v0),
                dg: e.dg.at(&v0),
            };
            anchored[i] = prev[i].g > 0.0;
        }
        let mut a = 0.0;
        let mut va = v0;
        while a < limit_s {
            let (b, vb) = self.next_step(a, &va, limit_s);
            let mut best: Option<Found> = None;
            for (i, e) in self.events.iter().enumerate().take(n) {
                let s = Sample {
                    g: e.g.at(&vb),
                    dg: e.dg.at(&vb),
                };
                let found = if anchored[i] {
                    self.in_step(e, a, prev[i], b, s)
                } else {
                    anchored[i] = true;
                    self.zero_start_first_step(e, b, s)
                };
                if let Some(f) = found
                    && best.is_none_or(|x| f.tau_s < x.tau_s)
                {
                    best = Some(f);
                }
                prev[i] = s;
            }
            if best.is_some() {
                return best;
            }
            a = b;
            va = vb;
        }
        None
    }

    fn next_step(&self, a: f64, va: &[f64; NB], limit_s: f64) -> (f64, [f64; NB]) {
        let b = a + self.step.h;
        if b < limit_s {
            (b, self.step.advance(va))
        } else {
            (limit_s, self.basis.values(limit_s))
        }
    }

    fn sample(&self, e: &EventFn, tau: f64) -> Sample {
        let v = self.basis.values(tau);
        Sample {
            g: e.g.at(&v),
            dg: e.dg.at(&v),
        }
    }

    /// A crossing in [a, b] where g(a) > 0.
    fn in_step(&self, e: &EventFn, a: f64, sa: Sample, b: f64, sb: Sample) -> Option<Found> {
        if sb.g <= 0.0 {
            return Some(self.refine(e, a, sa, b, sb));
        }
        if sa.dg < 0.0 && sb.dg > 0.0 {
            let m = self.minimum(e, a, sa, b, sb);
            let sm = self.sample(e, m);
            if sm.g <= 0.0 {
                return Some(self.refine(e, a, sa, m, sm));
            }
        }
        None
    }

    /// The first step of a function that is zero (or, by rounding, slightly negative) at τ = 0.
    fn zero_start_first_step(&self, e: &EventFn, b: f64, sb: Sample) -> Option<Found> {
        if sb.g > 0.0 {
            return None;
        }
        let mut lo = b;
        for _ in 0..MAX_ANCHOR_HALVINGS {
            lo *= 0.5;
            let s = self.sample(e, lo);
            if s.g > 0.0 {
                return Some(self.refine(e, lo, s, b, sb));
            }
        }
        // Never positive: the mode is inconsistent with its own event (a tie at a threshold), so
        // the event happens at once.
        Some(Found {
            end: e.end,
            tau_s: 0.0,
            bracket_s: (0.0, 0.0),
        })
    }

    /// The local minimum of g in [a, b] where g'(a) < 0 < g'(b).
    fn minimum(&self, e: &EventFn, a: f64, sa: Sample, b: f64, sb: Sample) -> f64 {
        let d = EventFn {
            end: e.end,
            g: e.dg.scaled(-1.0),
            dg: self.basis.derivative(&e.dg).scaled(-1.0),
        };
        let (_, _, root) = refine_bracket(
            self.basis,
            &d,
            (a, -sa.dg),
            (b, -sb.dg),
            MINIMUM_TOLERANCE_S,
        );
        root
    }

    fn refine(&self, e: &EventFn, a: f64, sa: Sample, b: f64, sb: Sample) -> Found {
        let (lo, hi, root) = refine_bracket(self.basis, e, (a, sa.g), (b, sb.g), TOLERANCE_S);
        Found {
            end: e.end,
            tau_s: root,
            bracket_s: (lo, hi),
        }
    }
}

/// Shrinks [lo, hi] with g(lo) > 0 ≥ g(hi) to width ≤ `tol` by Newton steps kept inside the bracket
/// (bisection when Newton leaves it). When Newton has converged but one side of the bracket is still
/// far, the next point is put just past the predicted root so that the bracket closes.
fn refine_bracket(
    basis: &Basis,
    e: &EventFn,
    (mut lo, g_lo): (f64, f64),
    (mut hi, g_hi): (f64, f64),
    tol: f64,
) -> (f64, f64, f64) {
    // Regula falsi start: the functions are smooth on a step, so this is already close.
    let mut x = lo + g_lo * (hi - lo) / (g_lo - g_hi);
    if !(x > lo && x < hi) {
        x = 0.5 * (lo + hi);
    }
    // The Newton estimate from the evaluation with the smallest |g|: the root to rounding, so that
    // the quantity snapped at the event (a velocity to 0, a position to a stop) moves by ~1e-16 only.
    let mut best = (f64::INFINITY, f64::NAN);
    for _ in 0..MAX_REFINE {
        if hi - lo <= tol {
            break;
        }
        let v = basis.values(x);
        let (gx, dgx) = (e.g.at(&v), e.dg.at(&v));
        if gx.abs() < best.0 {
            best = (gx.abs(), x - gx / dgx);
        }
        if gx > 0.0 {
            lo = x;
        } else {
            hi = x;
        }
        if hi - lo <= tol {
            break;
        }
        let newton = x - gx / dgx;
        let mut xn = if newton > lo && newton < hi {
            newton
        } else {
            0.5 * (lo + hi)
        };
        if (xn - x).abs() < 0.25 * tol {
            // g decreases through the root: it lies right of x if g(x) > 0.
            let dir = if gx > 0.0 { 1.0 } else { -1.0 };
            xn = (x + dir * 0.5 * tol).clamp(lo, hi);
        }
        x = xn;
    }
    let root = if best.1 >= lo && best.1 <= hi {
        best.1
    } else {
        0.5 * (lo + hi)
    };
    (lo, hi, root)
}
