//! Event location on the closed form: bracketing by fixed steps, then safeguarded Halley/Newton.
//!
//! Every event function g of a piece is a [`Signal`] on the piece's basis, oriented so that g > 0
//! inside the mode and the event is the first τ > 0 with g(τ) ≤ 0. Bracketing steps by the kind's
//! step h (1 rad of its fastest eigenvalue) and advances the basis values by multiplication, so a
//! step costs a few multiplications; g, g' and g'' at a step point are dot products.
//!
//! * A step whose end points are both positive but which may hold a local minimum (g' ≤ 0 at its
//!   start and ≥ 0 at its end, up to rounding) is checked for a pair of close crossings (a near
//!   tangency): the cubic Hermite interpolant of g minus its rigorous error bound
//!   (b − a)⁴/384·max|g⁗| clears most such steps without an evaluation; the others are halved (one
//!   evaluation each) and the halves checked the same way.
//! * A function that is zero at τ = 0 (the quantity whose event started the piece) is anchored at the
//!   first point where it is positive.
//! * A crossing is refined from the root of the quintic Hermite interpolant (values, slopes and
//!   curvatures at both ends, error O(h⁶)) by Halley steps kept inside the bracket, to
//!   [`TOLERANCE_S`]. When several events cross in one step, only the earliest estimate is refined
//!   first; the others are refined only if they have already crossed at that time.

use super::PieceEnd;
use super::signal::{Basis, NB, Signal, StepFactors};

/// Width every event bracket is refined to.
pub(crate) const TOLERANCE_S: f64 = super::EVENT_TOLERANCE_S;
/// Halvings of a step that may hide a dip below zero before it is declared clear (h/2¹² ≈ 1e-5 s).
const MAX_DIP_DEPTH: usize = 12;
/// Bracket refinement gives up after this many evaluations (bisection alone needs < 60).
const MAX_REFINE: usize = 100;
/// Halvings of the first step when anchoring a function that starts at zero.
const MAX_ANCHOR_HALVINGS: usize = 50;
/// See [`EventSet::narrow_lag`]: the current's term is small enough for the quintic start once its
/// curvature over the bracket is below this share of the event function's value.
const LAG_NARROW_SHARE: f64 = 1e-3;
/// Most events a piece has (two for the carriage, two for the leg).
pub(crate) const MAX_EVENTS: usize = 4;

/// One event function of a piece with its first two derivatives.
#[derive(Debug, Clone, Copy)]
pub(crate) struct EventFn {
    pub end: PieceEnd,
    pub g: Signal,
    pub dg: Signal,
    pub d2g: Signal,
}

impl EventFn {
    /// Overwrites this event function in place (no temporary to move).
    pub fn set(&mut self, end: PieceEnd, g: Signal, basis: &Basis) {
        self.end = end;
        self.g = g;
        self.dg = basis.derivative(&g);
        self.d2g = basis.derivative(&self.dg);
    }

    /// g, g' and g'' at the given basis values.
    fn sample(&self, v: &[f64; NB]) -> Sample {
        Sample {
            g: self.g.at(v),
            dg: self.dg.at(v),
            d2g: self.d2g.at(v),
        }
    }

    /// g and g' only (the bracketing scan); g'' is filled in for a candidate.
    fn sample_scan(&self, v: &[f64; NB]) -> Sample {
        Sample {
            g: self.g.at(v),
            dg: self.dg.at(v),
            d2g: f64::NAN,
        }
    }
}

/// The located first event of a piece.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Found {
    pub end: PieceEnd,
    pub tau_s: f64,
    pub bracket_s: (f64, f64),
    /// A local time near `tau_s` and the basis values there, from the refinement: the end state
    /// is derived from them by [`Basis::values_near`].
    pub anchor: Option<(f64, [f64; NB])>,
}

/// The events of one piece and the basis they live on.
pub(crate) struct EventSet<'a> {
    pub basis: &'a Basis,
    pub step: &'a StepFactors,
    pub events: &'a [EventFn],
}

#[derive(Debug, Clone, Copy, Default)]
struct Sample {
    g: f64,
    dg: f64,
    d2g: f64,
}

/// A bracketed crossing not yet refined.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    event: usize,
    lo: f64,
    s_lo: Sample,
    hi: f64,
    s_hi: Sample,
}

impl Candidate {
    /// A cheap estimate of the crossing (regula falsi) to order several candidates.
    fn falsi(&self) -> f64 {
        self.lo + self.s_lo.g * (self.hi - self.lo) / (self.s_lo.g - self.s_hi.g)
    }
}

impl EventSet<'_> {
    /// The first event in (0, limit_s], or None if none happens by then.
    pub fn first(&self, limit_s: f64) -> Option<Found> {
        let n = self.events.len().min(MAX_EVENTS);
        let mut prev = [Sample::default(); MAX_EVENTS];
        let v0 = self.basis.values_at_zero();
        let mut anchored = [true; MAX_EVENTS];
        // g(0) at rounding level: the quantity whose event started this piece.
        let mut zero_start = [false; MAX_EVENTS];
        for (i, e) in self.events.iter().enumerate().take(n) {
            prev[i] = e.sample_scan(&v0);
            anchored[i] = prev[i].g > 0.0;
            zero_start[i] = prev[i].g.abs() <= 1e-12 * e.g.magnitude();
        }
        let mut a = 0.0;
        let mut va = v0;
        while a < limit_s {
            let (b, vb) = self.next_step(a, &va, limit_s);
            let mut candidates = [None; MAX_EVENTS];
            for (i, e) in self.events.iter().enumerate().take(n) {
                let s = e.sample_scan(&vb);
                candidates[i] = if zero_start[i] && anchored[i] && s.g > 0.0 {
                    zero_start[i] = false;
                    self.zero_start_turn(i, b, &vb, s)
                } else if anchored[i] {
                    zero_start[i] = false;
                    self.in_step(i, (a, &va, prev[i]), (b, &vb, s))
                } else {
                    anchored[i] = true;
                    self.zero_start_first_step(i, b, &vb, s)
                };
                prev[i] = s;
            }
            if let Some(found) = self.earliest(&mut candidates[..n]) {
                return Some(found);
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

    fn sample(&self, event: usize, tau: f64) -> Sample {
        self.events[event].sample(&self.basis.values(tau))
    }

    /// A crossing in [a, b] where g(a) > 0.
    fn in_step(
        &self,
        event: usize,
        (a, va, sa): (f64, &[f64; NB], Sample),
        (b, vb, sb): (f64, &[f64; NB], Sample),
    ) -> Option<Candidate> {
        if sb.g <= 0.0 {
            return Some(self.crossing(event, (a, va, sa), (b, vb, sb)));
        }
        // Both ends positive. A dip below zero needs a local minimum inside: g' ≤ 0 at a and ≥ 0 at b
        // (up to rounding; g' = 0 at a is the common case of a piece that starts at a velocity zero).
        let e = &self.events[event];
        let slack = 1e-9 * e.dg.magnitude();
        if sa.dg <= slack && sb.dg >= -slack {
            return self.dip(event, (a, va, sa), (b, vb, sb), 0);
        }
        None
    }

    /// A candidate for a crossing in [a, b] with g(a) > 0 ≥ g(b): adds g'' at both ends.
    fn crossing(
        &self,
        event: usize,
        (a, va, sa): (f64, &[f64; NB], Sample),
        (b, vb, sb): (f64, &[f64; NB], Sample),
    ) -> Candidate {
        let e = &self.events[event];
        let s_lo = Sample {
            d2g: e.d2g.at(va),
            ..sa
        };
        let s_hi = Sample {
            d2g: e.d2g.at(vb),
            ..sb
        };
        Candidate {
            event,
            lo: a,
            s_lo,
            hi: b,
            s_hi,
        }
    }

    /// Whether g, positive at both ends of [a, b], dips to ≤ 0 inside. The cubic Hermite
    /// interpolant minus its rigorous error bound clears the interval; otherwise it is halved (one
    /// evaluation at the midpoint) and each half checked, down to [`MAX_DIP_DEPTH`] levels.
    fn dip(
        &self,
        event: usize,
        (a, va, sa): (f64, &[f64; NB], Sample),
        (b, vb, sb): (f64, &[f64; NB], Sample),
        depth: usize,
    ) -> Option<Candidate> {
        let e = &self.events[event];
        let cubic_min = cubic_hermite_minimum(sa, sb, b - a);
        let error = (b - a).powi(4) / 384.0 * self.basis.fourth_derivative_bound(&e.g, va, vb);
        if cubic_min - error > 0.0 || depth >= MAX_DIP_DEPTH {
            return None;
        }
        let m = 0.5 * (a + b);
        let vm = self.basis.values(m);
        let sm = e.sample_scan(&vm);
        if sm.g <= 0.0 {
            return Some(self.crossing(event, (a, va, sa), (m, &vm, sm)));
        }
        self.dip(event, (a, va, sa), (m, &vm, sm), depth + 1)
            .or_else(|| self.dip(event, (m, &vm, sm), (b, vb, sb), depth + 1))
    }

    /// The first step of a function that is zero (or, by rounding, slightly negative) at τ = 0.
    fn zero_start_first_step(
        &self,
        event: usize,
        b: f64,
        vb: &[f64; NB],
        sb: Sample,
    ) -> Option<Candidate> {
        if sb.g > 0.0 {
            return self.zero_start_turn(event, b, vb, sb);
        }
        let mut lo = b;
        for _ in 0..MAX_ANCHOR_HALVINGS {
            lo *= 0.5;
            let s = self.sample(event, lo);
            if s.g > 0.0 {
                let sb = self.sample(event, b);
                return Some(Candidate {
                    event,
                    lo,
                    s_lo: s,
                    hi: b,
                    s_hi: sb,
                });
            }
        }
        // Never positive: the mode is inconsistent with its own event (a tie at a threshold), so
        // the event happens at once.
        let zero = Sample::default();
        Some(Candidate {
            event,
            lo: 0.0,
            s_lo: zero,
            hi: 0.0,
            s_hi: zero,
        })
    }

    /// A function that starts at zero with a weak push (g' > 0 small, g'' < 0) turns back within
    /// g ≈ g'τ + g''τ²/2, i.e. by τ* = −2g'/g''. If that is within the first step, the step is
    /// checked for a dip from an anchor at τ*/4, where g is still clearly positive.
    fn zero_start_turn(
        &self,
        event: usize,
        b: f64,
        vb: &[f64; NB],
        sb: Sample,
    ) -> Option<Candidate> {
        let e = &self.events[event];
        let s0 = e.sample(&self.basis.values_at_zero());
        if !(s0.dg > 0.0 && s0.d2g < 0.0) {
            return None;
        }
        let turn = -2.0 * s0.dg / s0.d2g;
        if turn >= 2.0 * b {
            return None;
        }
        let ta = 0.25 * turn.min(b);
        let va = self.basis.values(ta);
        let sa = e.sample_scan(&va);
        if sa.g <= 0.0 {
            // Crossed back already: the crossing lies in (0, ta]; anchor by halving.
            return self.zero_start_first_step(event, ta, &va, sa);
        }
        self.dip(event, (ta, &va, sa), (b, vb, sb), 0)
    }

    /// Refines the candidate with the earliest estimate; a later candidate is refined only if it
    /// has already crossed at that time (read from one evaluation).
    fn earliest(&self, candidates: &mut [Option<Candidate>]) -> Option<Found> {
        let mut best: Option<Found> = None;
        let mut v_best = [0.0; NB];
        loop {
            // The unrefined candidate with the earliest estimate.
            let mut pick: Option<(usize, f64)> = None;
            for (i, c) in candidates.iter().enumerate() {
                if let Some(c) = c {
                    let est = c.falsi();
                    if pick.is_none_or(|(_, e)| est < e) {
                        pick = Some((i, est));
                    }
                }
            }
            let Some((i, _)) = pick else { return best };
            let Some(mut c) = candidates[i].take() else {
                return best;
            };
            if let Some(found) = best {
                if c.lo >= found.tau_s {
                    continue;
                }
                let s = self.events[c.event].sample(&v_best);
                if s.g > 0.0 {
                    continue;
                }
                c.hi = found.tau_s;
                c.s_hi = s;
            }
            let f = self.refine(&c);
            if best.is_none_or(|b| f.tau_s < b.tau_s) {
                best = Some(f);
                if candidates.iter().any(Option::is_some) {
                    v_best = match &f.anchor {
                        Some((x0, v0)) => self.basis.values_near(v0, *x0, f.tau_s - x0),
                        None => self.basis.values(f.tau_s),
                    };
                }
            }
        }
    }

    /// With the current loop a crossing's bracket (a step of 1 rad of the mode's own fastest
    /// eigenvalue) can span tens of radians of the current's e^{μτ}. While that term is large,
    /// the quintic Hermite interpolant through the bracket's ends is poor (the slope and the
    /// curvature at `lo` are the current's), and the refinement starts far from the root: ≈ 10
    /// evaluations instead of 3 for a carriage breaking away from its home stop as the current
    /// rises, the first event of nearly every stance planned with the loop. So such a bracket is
    /// first narrowed by probing g at lo + 1, 2, 4, … rad of μ until it crosses, for as long as
    /// the term's share of the curvature the quintic sees, |c_μ e^{μ lo}|·(μ·width)², is above
    /// [`LAG_NARROW_SHARE`] of |g(lo)|. Only the start point depends on this: the bracket stays
    /// a bracket (g(lo) > 0 ≥ g(hi)) and the refinement is the same.
    fn narrow_lag(&self, mut c: Candidate) -> Candidate {
        let mu = self.basis.lag;
        let coefficient = self.events[c.event].g.lag_coefficient();
        if mu == 0.0 || coefficient == 0.0 {
            return c;
        }
        let origin = c.lo;
        let mut offset = -1.0 / mu;
        loop {
            let radians = -mu * (c.hi - c.lo);
            let share = (coefficient * (mu * c.lo).exp()).abs() * radians * radians;
            let x = origin + offset;
            if radians <= 1.0 || share <= LAG_NARROW_SHARE * c.s_lo.g.abs() || x >= c.hi {
                return c;
            }
            let s = self.sample(c.event, x);
            if s.g <= 0.0 {
                c.hi = x;
                c.s_hi = s;
                return c;
            }
            c.lo = x;
            c.s_lo = s;
            offset *= 2.0;
        }
    }

    fn refine(&self, c: &Candidate) -> Found {
        let e = &self.events[c.event];
        if c.hi <= c.lo {
            return Found {
                end: e.end,
                tau_s: c.lo,
                bracket_s: (c.lo, c.lo),
                anchor: None,
            };
        }
        let c = &self.narrow_lag(*c);
        let start = Quintic::new(c.lo, c.s_lo, c.hi, c.s_hi).root();
        let (lo, hi, root, anchor) = refine_bracket(self.basis, e, c.lo, c.hi, start, TOLERANCE_S);
        Found {
            end: e.end,
            tau_s: root,
            bracket_s: (lo, hi),
            anchor,
        }
    }
}

/// Shrinks [lo, hi] with g(lo) > 0 ≥ g(hi), from `start` inside, to width ≤ `tol` by Halley steps
/// kept inside the bracket (bisection when a step leaves it). Once a step is below tol/4, the next
/// point is put just past the predicted root so that the bracket closes. Returns the bracket and
/// the root: the Newton estimate from the evaluation with the smallest |g|, so that the quantity
/// snapped at the event (a velocity to 0, a position to a stop) moves by rounding only; and the
/// last point whose basis values were computed afresh, with those values.
fn refine_bracket(
    basis: &Basis,
    e: &EventFn,
    mut lo: f64,
    mut hi: f64,
    start: f64,
    tol: f64,
) -> (f64, f64, f64, Option<(f64, [f64; NB])>) {
    let mut x = if start > lo && start < hi {
        start
    } else {
        0.5 * (lo + hi)
    };
    let mut best = (f64::INFINITY, f64::NAN);
    // The last point evaluated afresh: later points, a tiny shift away, are derived from it.
    let mut anchor: Option<(f64, [f64; NB])> = None;
    for _ in 0..MAX_REFINE {
        if hi - lo <= tol {
            break;
        }
        let v = match &anchor {
            Some((x0, v0)) if basis.is_near(x - x0) => basis.values_near(v0, *x0, x - x0),
            _ => {
                let v = basis.values(x);
                anchor = Some((x, v));
                v
            }
        };
        // g' and g'' only where they are used (the last point usually needs g alone).
        let g = e.g.at(&v);
        let mut dg = None;
        if g.abs() < best.0 {
            let d = *dg.insert(e.dg.at(&v));
            best = (g.abs(), x - g / d);
        }
        if g > 0.0 {
            lo = x;
        } else {
            hi = x;
        }
        if hi - lo <= tol {
            break;
        }
        let dg = dg.unwrap_or_else(|| e.dg.at(&v));
        let d2g = e.d2g.at(&v);
        // Halley: cubic convergence for the cost of one more dot product.
        let denom = 2.0 * dg * dg - g * d2g;
        let step = if denom != 0.0 {
            -2.0 * g * dg / denom
        } else {
            -g / dg
        };
        x = if step.abs() < 0.25 * tol {
            // g decreases through the root: it lies right of x if g(x) > 0.
            let dir = if g > 0.0 { 1.0 } else { -1.0 };
            (x + dir * 0.5 * tol).clamp(lo, hi)
        } else if x + step > lo && x + step < hi {
            x + step
        } else {
            0.5 * (lo + hi)
        };
    }
    let root = if best.1 >= lo && best.1 <= hi {
        best.1
    } else {
        0.5 * (lo + hi)
    };
    (lo, hi, root, anchor)
}

/// The smallest value on [0, 1] of the cubic Hermite interpolant of g over a step of length h.
fn cubic_hermite_minimum(sa: Sample, sb: Sample, h: f64) -> f64 {
    let (ga, gb, da, db) = (sa.g, sb.g, h * sa.dg, h * sb.dg);
    let c = [
        ga,
        da,
        -3.0 * ga - 2.0 * da + 3.0 * gb - db,
        2.0 * ga + da - 2.0 * gb + db,
    ];
    let value = |s: f64| ((c[3] * s + c[2]) * s + c[1]) * s + c[0];
    let mut m = ga.min(gb);
    let mut check = |s: f64| {
        if (0.0..=1.0).contains(&s) {
            m = m.min(value(s));
        }
    };
    // H'(s) = 3c3 s² + 2c2 s + c1.
    let (qa, qb, qc) = (3.0 * c[3], 2.0 * c[2], c[1]);
    if qa == 0.0 {
        if qb != 0.0 {
            check(-qc / qb);
        }
    } else {
        let disc = qb * qb - 4.0 * qa * qc;
        if disc >= 0.0 {
            let r = disc.sqrt();
            check((-qb - r) / (2.0 * qa));
            check((-qb + r) / (2.0 * qa));
        }
    }
    m
}

/// The quintic Hermite interpolant of g on [a, b] from values, slopes and curvatures at both ends.
struct Quintic {
    a: f64,
    h: f64,
    /// H(s) = Σ c_k s^k, s = (τ − a)/h.
    c: [f64; 6],
}

impl Quintic {
    fn new(a: f64, sa: Sample, b: f64, sb: Sample) -> Quintic {
        let h = b - a;
        let (f0, d0, e0) = (sa.g, h * sa.dg, h * h * sa.d2g);
        let (f1, d1, e1) = (sb.g, h * sb.dg, h * h * sb.d2g);
        let c = [
            f0,
            d0,
            0.5 * e0,
            -10.0 * f0 - 6.0 * d0 - 1.5 * e0 + 10.0 * f1 - 4.0 * d1 + 0.5 * e1,
            15.0 * f0 + 8.0 * d0 + 1.5 * e0 - 15.0 * f1 + 7.0 * d1 - e1,
            -6.0 * f0 - 3.0 * d0 - 0.5 * e0 + 6.0 * f1 - 3.0 * d1 + 0.5 * e1,
        ];
        Quintic { a, h, c }
    }

    fn value_slope(&self, s: f64) -> (f64, f64) {
        let c = &self.c;
        let mut v = c[5];
        let mut d = 0.0;
        for k in (0..5).rev() {
            d = d * s + v;
            v = v * s + c[k];
        }
        (v, d)
    }

    /// A root of H in [a, b] (H(0) > 0 ≥ H(1)) by bisection-guarded Newton on the polynomial: no
    /// evaluation of g, and close to g's root because the interpolant is accurate to O(h⁶).
    fn root(&self) -> f64 {
        let (mut lo, mut hi) = (0.0, 1.0);
        let f1 = self.c.iter().sum::<f64>();
        let mut s = if self.c[0] > f1 {
            self.c[0] / (self.c[0] - f1)
        } else {
            0.5
        };
        for _ in 0..16 {
            let (v, d) = self.value_slope(s);
            if v > 0.0 {
                lo = s;
            } else {
                hi = s;
            }
            let next = s - v / d;
            if (next - s).abs() < 1e-13 {
                s = next.clamp(lo, hi);
                break;
            }
            s = if next > lo && next < hi {
                next
            } else {
                0.5 * (lo + hi)
            };
        }
        self.a + s * self.h
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(g: f64, dg: f64, d2g: f64) -> Sample {
        Sample { g, dg, d2g }
    }

    #[test]
    fn quintic_interpolates_values_slopes_and_curvatures() {
        let sa = sample(0.7, -1.3, 2.1);
        let sb = sample(-0.4, 0.9, -3.3);
        let (a, b) = (0.2, 0.5);
        let q = Quintic::new(a, sa, b, sb);
        let h = b - a;
        let (v0, d0) = q.value_slope(0.0);
        let (v1, d1) = q.value_slope(1.0);
        assert!((v0 - sa.g).abs() < 1e-14 && (v1 - sb.g).abs() < 1e-14);
        assert!((d0 / h - sa.dg).abs() < 1e-13 && (d1 / h - sb.dg).abs() < 1e-13);
        let c = &q.c;
        let end_curvature: f64 = (2..6).map(|k| (k * (k - 1)) as f64 * c[k]).sum();
        assert!((2.0 * c[2] / (h * h) - sa.d2g).abs() < 1e-12);
        assert!(
            (end_curvature / (h * h) - sb.d2g).abs() < 1e-11,
            "{end_curvature}"
        );
        let r = q.root();
        assert!(r > a && r < b && q.value_slope((r - a) / h).0.abs() < 1e-12);
    }

    #[test]
    fn cubic_minimum_finds_an_interior_dip() {
        // g = (τ − 0.5)² − 0.01 on [0, 1]: minimum −0.01 at 0.5.
        let sa = sample(0.24, -1.0, 2.0);
        let sb = sample(0.24, 1.0, 2.0);
        assert!((cubic_hermite_minimum(sa, sb, 1.0) + 0.01).abs() < 1e-12);
    }
}
