//! The closed form of every piece against a brute-force RK4 integration of the same mode's ODE,
//! and the located event times against their event functions.

#![allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report

use control::ModelParams;
use control::flight::touchdown_from_apex;
use control::stance::{
    CarriageMode, LegMode, Mode, Piece, PieceEnd, StanceModel, StanceSolution, StanceState,
};

const P: ModelParams = ModelParams::HOPPER_C;

mod support;
use support::rhs;

fn rk4(p: &ModelParams, mode: Mode, case: &Case, x0: [f64; 5], t: f64, n: usize) -> [f64; 5] {
    let h = t / n as f64;
    let mut x = x0;
    let add = |x: [f64; 5], k: [f64; 5], s: f64| std::array::from_fn(|i| x[i] + s * k[i]);
    let f = |x| rhs(p, mode, case.u, case.omega, x);
    for _ in 0..n {
        let k1 = f(x);
        let k2 = f(add(x, k1, h / 2.0));
        let k3 = f(add(x, k2, h / 2.0));
        let k4 = f(add(x, k3, h));
        x = std::array::from_fn(|i| x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
    }
    x
}

fn arr(s: StanceState, i_a: f64) -> [f64; 5] {
    [s.la_m, s.l_m, s.dla_m_per_s, s.dl_m_per_s, i_a]
}

/// A stance from `apex` onto flat ground at command `u` from touchdown current `i0`, with a
/// current loop of bandwidth `omega` (0: none, the current is `u` throughout).
#[derive(Debug, Clone, Copy)]
struct Case {
    apex: f64,
    u: f64,
    i0: f64,
    omega: f64,
}

/// Every case with its solved stance.
fn solved_cases() -> impl Iterator<Item = (Case, StanceSolution)> {
    let plain = StanceModel::new(&P).unwrap();
    cases().into_iter().map(move |case| {
        let td = touchdown_from_apex(&P, case.apex, 0.0).unwrap();
        let sol = if case.omega == 0.0 {
            plain.solve(&td, case.u).unwrap()
        } else {
            StanceModel::with_current_loop(&P, case.omega)
                .unwrap()
                .solve_from_current(&td, case.i0, case.u)
                .unwrap()
        };
        (case, sol)
    })
}

/// The paper's stances (no current loop) and, with the drive's loop at 1000 rad/s (ODrive's
/// default) and a slow 150 rad/s one, from a current at rest (0 A: after a flight at 0 A) and
/// from a current above the command.
fn cases() -> Vec<Case> {
    let mut v = Vec::new();
    for apex in [0.55, 0.65, 0.8] {
        for u in [0.0, 1.0, 2.0, 4.0, 6.0, 12.0, 18.0, 20.0] {
            v.push(Case {
                apex,
                u,
                i0: u,
                omega: 0.0,
            });
            for (omega, i0) in [(1000.0, 0.0), (150.0, 0.0), (1000.0, 20.0)] {
                v.push(Case { apex, u, i0, omega });
            }
        }
    }
    v
}

#[test]
fn every_piece_matches_rk4_of_its_mode() {
    let mut checked = 0;
    for (case, sol) in solved_cases() {
        for (i, piece) in sol.pieces().iter().enumerate() {
            let dur = piece.t_end_s - piece.t_start_s;
            if dur <= 0.0 {
                continue;
            }
            let x0 = arr(piece.start, sol.current_at(piece.t_start_s));
            for frac in [0.3, 1.0] {
                let t = piece.t_start_s + frac * dur;
                let want = rk4(&P, piece.mode, &case, x0, t - piece.t_start_s, 20_000);
                let got = arr(piece.state_at(t), sol.current_at(t));
                for k in 0..5 {
                    assert!(
                        (want[k] - got[k]).abs() < 1e-9,
                        "{case:?} piece {i} ({}) t {t}: component {k} closed form {} vs RK4 {}",
                        piece.mode,
                        got[k],
                        want[k]
                    );
                }
                checked += 1;
            }
        }
    }
    assert!(checked > 200, "only {checked} comparisons");
}

/// The event function of a piece's end, as the test reads the physics (not the solver's signals).
fn event_value(p: &ModelParams, piece: &Piece, i: f64, t: f64) -> f64 {
    let x = piece.state_at(t);
    let carriage = p.k_n_per_m * (x.l_m - x.la_m - p.l0_m - p.c_m) + p.gamma_n_per_a * i;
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
    for (case, sol) in solved_cases() {
        for piece in sol.pieces() {
            let (lo, hi) = piece.end_bracket_s();
            let ctx = format!(
                "{case:?} {} ends by {:?} at {}",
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
            let g_at = |t: f64| event_value(&P, piece, sol.current_at(t), t);
            let (g_lo, g_hi) = (g_at(lo), g_at(hi));
            // Re-evaluating at t_start + τ rounds τ by ~1e-17 s, so a value within 1e-12 of zero
            // at a bracket end counts as the crossing.
            let crossed = g_lo * g_hi <= 0.0 || g_lo.abs().min(g_hi.abs()) < 1e-12;
            assert!(
                crossed,
                "{ctx}: no sign change over the bracket ({g_lo}, {g_hi})"
            );
            let g = g_at(piece.t_end_s);
            assert!(
                g.abs() < 1e-9,
                "{ctx}: event function {g} at the located time"
            );
            checked += 1;
        }
    }
    assert!(checked > 200, "only {checked} events checked");
}

/// Without a current loop (or with an infinite bandwidth) the touchdown current is ignored and
/// the solution is the loop-less one, bit for bit; with one, the current starts at i0 and
/// approaches u as e^{−ω_c t}.
#[test]
fn the_current_loop_off_or_infinite_is_the_plain_solution_bit_for_bit() {
    let plain = StanceModel::new(&P).unwrap();
    let infinite = StanceModel::with_current_loop(&P, f64::INFINITY).unwrap();
    assert_eq!(infinite.omega_c_rad_per_s(), f64::INFINITY);
    for apex in [0.55, 0.7] {
        let td = touchdown_from_apex(&P, apex, 0.0).unwrap();
        for u in [0.0, 5.0, 20.0] {
            let want = plain.solve(&td, u).unwrap();
            for got in [
                plain.solve_from_current(&td, 3.0, u).unwrap(),
                infinite.solve_from_current(&td, 3.0, u).unwrap(),
            ] {
                assert_eq!(format!("{got:?}"), format!("{want:?}"));
                assert_eq!(got.energy(), want.energy());
                assert_eq!(got.current_at(0.0), u);
            }
        }
    }
    let lagged = StanceModel::with_current_loop(&P, 1000.0).unwrap();
    let td = touchdown_from_apex(&P, 0.7, 0.0).unwrap();
    let sol = lagged.solve_from_current(&td, 0.0, 10.0).unwrap();
    assert_eq!(sol.current_at(0.0), 0.0);
    let at_tau = sol.current_at(1e-3);
    assert!(
        (at_tau - 10.0 * (1.0 - (-1.0f64).exp())).abs() < 1e-12,
        "{at_tau}"
    );
}

/// The energy ledger closes with the current loop too: the actuator's work is γ∫i·dLa with the
/// lagged current, in closed form.
#[test]
fn the_energy_ledger_closes_with_the_current_loop() {
    let lagged = StanceModel::with_current_loop(&P, 1000.0).unwrap();
    let plain = StanceModel::new(&P).unwrap();
    for apex in [0.55, 0.65, 0.8] {
        let td = touchdown_from_apex(&P, apex, 0.0).unwrap();
        for u in [4.0, 12.0, 20.0] {
            let sol = lagged.solve_from_current(&td, 0.0, u).unwrap();
            let e = sol.energy();
            assert!(
                e.closure_error_j().abs() < 1e-9,
                "apex {apex} u {u}: closure {}",
                e.closure_error_j()
            );
            // The lag delays the push, so the actuator does less work than the step current.
            let step = plain.solve(&td, u).unwrap().energy();
            assert!(
                e.actuator_work_j < step.actuator_work_j,
                "apex {apex} u {u}: {} vs {}",
                e.actuator_work_j,
                step.actuator_work_j
            );
        }
    }
    for omega in [0.0, -1.0, f64::NAN] {
        assert!(
            StanceModel::with_current_loop(&P, omega).is_err(),
            "{omega}"
        );
    }
}

/// No event is skipped inside a piece: at 400 times inside each piece its mode still holds (the
/// velocities keep their signs, the carriage stays between its stops, a held coordinate's net
/// force stays within its friction), with the current of that instant.
#[test]
fn every_mode_holds_inside_its_piece() {
    let p = &P;
    let tol = 1e-9;
    for (case, sol) in solved_cases() {
        for piece in sol.pieces() {
            for k in 1..400 {
                let t = piece.t_start_s + (piece.t_end_s - piece.t_start_s) * f64::from(k) / 400.0;
                let x = piece.state_at(t);
                let carriage = p.k_n_per_m * (x.l_m - x.la_m - p.l0_m - p.c_m)
                    + p.gamma_n_per_a * sol.current_at(t);
                let leg = p.k_n_per_m * (x.la_m - x.l_m + p.l0_m + p.c_m) - p.ms_kg * p.g_m_per_s2;
                let carriage_ok = match piece.mode.carriage {
                    CarriageMode::SlidingPositive => {
                        x.dla_m_per_s >= -tol && x.la_m <= p.la_max_m + tol
                    }
                    CarriageMode::SlidingNegative => x.dla_m_per_s <= tol && x.la_m >= -tol,
                    CarriageMode::Stuck => carriage.abs() <= p.f1_n + tol,
                    CarriageMode::AtHomeStop => carriage <= p.f1_n + tol,
                    CarriageMode::AtTravelStop => carriage >= -p.f1_n - tol,
                };
                let leg_ok = match piece.mode.leg {
                    LegMode::Compressing => x.dl_m_per_s <= tol,
                    LegMode::Extending => x.dl_m_per_s >= -tol && x.l_m <= p.l0_m + tol,
                    LegMode::Stuck => leg.abs() <= p.f2_n + tol,
                };
                assert!(
                    carriage_ok && leg_ok,
                    "{case:?}: {} does not hold at t {t} ({x:?}, carriage force {carriage}, leg force {leg})",
                    piece.mode
                );
            }
        }
    }
}
