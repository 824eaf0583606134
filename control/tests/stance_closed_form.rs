//! The closed form of every piece against a brute-force RK4 integration of the same mode's ODE,
//! and the located event times against their event functions.

#![allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report

use control::ModelParams;
use control::flight::touchdown_from_apex;
use control::stance::{
    CarriageMode, LegMode, Mode, Piece, PieceEnd, StanceModel, StanceSolution, StanceState,
};

const P: ModelParams = ModelParams::HOPPER_C;

/// The mode's ODE (fixed friction signs, held coordinates frozen) written out independently.
fn rhs(p: &ModelParams, mode: Mode, u: f64, x: [f64; 4]) -> [f64; 4] {
    let [la, l, dla, dl] = x;
    let s1 = match mode.carriage {
        CarriageMode::SlidingPositive => 1.0,
        CarriageMode::SlidingNegative => -1.0,
        _ => 0.0,
    };
    let s2 = match mode.leg {
        LegMode::Extending => 1.0,
        LegMode::Compressing => -1.0,
        LegMode::Stuck => 0.0,
    };
    let spring = p.k_n_per_m * (l - la - p.l0_m - p.c_m);
    let dd_la = if s1 == 0.0 {
        0.0
    } else {
        (spring - p.b1_n_s_per_m * dla + p.gamma_n_per_a * u - p.f1_n * s1) / p.me_kg
    };
    let dd_l = if s2 == 0.0 {
        0.0
    } else {
        (-spring - p.b2_n_s_per_m * dl - p.ms_kg * p.g_m_per_s2 - p.f2_n * s2) / p.ms_kg
    };
    [dla, dl, dd_la, dd_l]
}

fn rk4(p: &ModelParams, mode: Mode, u: f64, x0: [f64; 4], t: f64, n: usize) -> [f64; 4] {
    let h = t / n as f64;
    let mut x = x0;
    let add = |x: [f64; 4], k: [f64; 4], s: f64| std::array::from_fn(|i| x[i] + s * k[i]);
    for _ in 0..n {
        let k1 = rhs(p, mode, u, x);
        let k2 = rhs(p, mode, u, add(x, k1, h / 2.0));
        let k3 = rhs(p, mode, u, add(x, k2, h / 2.0));
        let k4 = rhs(p, mode, u, add(x, k3, h));
        x = std::array::from_fn(|i| x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
    }
    x
}

fn arr(s: StanceState) -> [f64; 4] {
    [s.la_m, s.l_m, s.dla_m_per_s, s.dl_m_per_s]
}

/// Every case with its solved stance (from the apex, onto flat ground).
fn solved_cases() -> impl Iterator<Item = (f64, f64, StanceSolution)> {
    let model = StanceModel::new(&P).unwrap();
    cases().into_iter().map(move |(apex, u)| {
        let td = touchdown_from_apex(&P, apex, 0.0).unwrap();
        let sol = model.solve(&td, u).unwrap();
        (apex, u, sol)
    })
}

fn cases() -> Vec<(f64, f64)> {
    let mut v = Vec::new();
    for apex in [0.55, 0.65, 0.8] {
        for u in [0.0, 1.0, 2.0, 4.0, 6.0, 12.0, 18.0, 20.0] {
            v.push((apex, u));
        }
    }
    v
}

#[test]
fn every_piece_matches_rk4_of_its_mode() {
    let mut checked = 0;
    for (apex, u, sol) in solved_cases() {
        for (i, piece) in sol.pieces().iter().enumerate() {
            let dur = piece.t_end_s - piece.t_start_s;
            if dur <= 0.0 {
                continue;
            }
            for frac in [0.3, 1.0] {
                let t = piece.t_start_s + frac * dur;
                let want = rk4(
                    &P,
                    piece.mode,
                    u,
                    arr(piece.start),
                    t - piece.t_start_s,
                    20_000,
                );
                let got = arr(piece.state_at(t));
                for k in 0..4 {
                    assert!(
                        (want[k] - got[k]).abs() < 1e-9,
                        "apex {apex} u {u} piece {i} ({}) t {t}: component {k} closed form {} vs RK4 {}",
                        piece.mode,
                        got[k],
                        want[k]
                    );
                }
                checked += 1;
            }
        }
    }
    assert!(checked > 50, "only {checked} comparisons");
}

/// The event function of a piece's end, as the test reads the physics (not the solver's signals).
fn event_value(p: &ModelParams, piece: &Piece, u: f64, t: f64) -> f64 {
    let x = piece.state_at(t);
    let carriage = p.k_n_per_m * (x.l_m - x.la_m - p.l0_m - p.c_m) + p.gamma_n_per_a * u;
    let leg = p.k_n_per_m * (x.la_m - x.l_m + p.l0_m + p.c_m) - p.ms_kg * p.g_m_per_s2;
    match piece.end() {
        PieceEnd::CarriageReversal => x.dla_m_per_s,
        PieceEnd::HomeStop => x.la_m,
        PieceEnd::TravelStop => x.la_m - p.la_max_m,
        PieceEnd::CarriageBreakawayPositive => carriage - p.f1_n,
        PieceEnd::CarriageBreakawayNegative => carriage + p.f1_n,
        PieceEnd::LegReversal => x.dl_m_per_s,
        PieceEnd::LegBreakawayPositive => leg - p.f2_n,
        PieceEnd::LegBreakawayNegative => leg + p.f2_n,
        PieceEnd::Liftoff => x.l_m - p.l0_m,
    }
}

#[test]
fn event_times_are_roots_inside_tight_brackets() {
    let mut checked = 0;
    for (apex, u, sol) in solved_cases() {
        for piece in sol.pieces() {
            let (lo, hi) = piece.end_bracket_s();
            let ctx = format!(
                "apex {apex} u {u} {} ends by {:?} at {}",
                piece.mode,
                piece.end(),
                piece.t_end_s
            );
            assert!(
                hi - lo <= 1e-9,
                "{ctx}: bracket [{lo}, {hi}] wider than 1e-9 s"
            );
            assert!(
                lo <= piece.t_end_s && piece.t_end_s <= hi,
                "{ctx}: outside [{lo}, {hi}]"
            );
            if hi == lo {
                continue;
            }
            let (g_lo, g_hi) = (event_value(&P, piece, u, lo), event_value(&P, piece, u, hi));
            // Re-evaluating at t_start + τ rounds τ by ~1e-17 s, so a value within 1e-12 of zero
            // at a bracket end counts as the crossing.
            let crossed = g_lo * g_hi <= 0.0 || g_lo.abs().min(g_hi.abs()) < 1e-12;
            assert!(
                crossed,
                "{ctx}: no sign change over the bracket ({g_lo}, {g_hi})"
            );
            let g = event_value(&P, piece, u, piece.t_end_s);
            assert!(
                g.abs() < 1e-9,
                "{ctx}: event function {g} at the located time"
            );
            checked += 1;
        }
    }
    assert!(checked > 50, "only {checked} events checked");
}
