//! Over the grid of touchdown apexes 0.55–0.80 m × currents 0–20 A: the energy ledger closes, the
//! AED identity holds, and every carriage and leg mode occurs somewhere (the cell is named).

#![allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report

use std::collections::BTreeMap;

use control::ModelParams;
use control::energy::touchdown_energy_j;
use control::flight::touchdown_from_apex;
use control::stance::{CarriageMode, LegMode, PieceEnd, StanceModel, StanceSolution};

const P: ModelParams = ModelParams::HOPPER_C;

/// The grid: apexes every 0.01 m, currents every 0.25 A.
fn grid() -> impl Iterator<Item = (f64, f64)> {
    (0..=25)
        .flat_map(|ia| (0..=80).map(move |iu| (0.55 + 0.01 * f64::from(ia), 0.25 * f64::from(iu))))
}

fn solve(model: &StanceModel, apex: f64, u: f64) -> StanceSolution {
    let td = touchdown_from_apex(&P, apex, 0.0).unwrap();
    model
        .solve(&td, u)
        .unwrap_or_else(|e| panic!("apex {apex} m, u {u} A: {e}"))
}

#[test]
fn energy_ledger_closes_over_the_grid() {
    let model = StanceModel::new(&P).unwrap();
    let mut worst = (0.0f64, 0.0, 0.0);
    for (apex, u) in grid() {
        let sol = solve(&model, apex, u);
        let e = sol.energy();
        let err = e.closure_error_j().abs();
        if err > worst.0 {
            worst = (err, apex, u);
        }
        assert!(
            err <= 1e-9,
            "apex {apex} m, u {u} A: ledger does not close by {err:e} J ({e:?})"
        );
        // Every loss is a dissipation.
        for (name, loss) in [
            ("b1", e.loss_b1_j),
            ("b2", e.loss_b2_j),
            ("f1", e.loss_f1_j),
            ("f2", e.loss_f2_j),
            ("impact", e.loss_stop_impact_j),
        ] {
            assert!(
                loss >= -1e-12,
                "apex {apex} u {u}: negative {name} loss {loss}"
            );
        }
        // The AED is the lift-off kinetic energy of the sprung mass minus E_td (L = L0 at both ends).
        let td = sol.touchdown();
        let e_lo = 0.5 * P.ms_kg * sol.liftoff_velocity_m_s().powi(2);
        let gap = e_lo - (touchdown_energy_j(&P, &td) + e.e_delta_j());
        assert!(
            gap.abs() <= 1e-9,
            "apex {apex} u {u}: E_td + AED misses the lift-off energy by {gap:e} J"
        );
    }
    println!(
        "worst closure {:e} J at apex {} m, u {} A",
        worst.0, worst.1, worst.2
    );
}

#[test]
fn ledger_until_t_closes_mid_stance() {
    let model = StanceModel::new(&P).unwrap();
    for (apex, u) in [(0.65, 2.0), (0.65, 6.0), (0.7, 18.0)] {
        let sol = solve(&model, apex, u);
        for frac in [0.1, 0.37, 0.5, 0.83] {
            let t = frac * sol.stance_time_s();
            let err = sol.energy_until(t).closure_error_j();
            assert!(
                err.abs() <= 1e-9,
                "apex {apex} u {u} t {t}: closure {err:e} J"
            );
        }
    }
}

#[test]
fn every_mode_occurs_somewhere_in_the_grid() {
    let model = StanceModel::new(&P).unwrap();
    let mut carriage: BTreeMap<String, (f64, f64)> = BTreeMap::new();
    let mut leg: BTreeMap<String, (f64, f64)> = BTreeMap::new();
    let mut ends: BTreeMap<String, (f64, f64)> = BTreeMap::new();
    for (apex, u) in grid() {
        let sol = solve(&model, apex, u);
        for piece in sol.pieces() {
            carriage
                .entry(format!("{:?}", piece.mode.carriage))
                .or_insert((apex, u));
            leg.entry(format!("{:?}", piece.mode.leg))
                .or_insert((apex, u));
            ends.entry(format!("{:?}", piece.end()))
                .or_insert((apex, u));
        }
    }
    let report = |kind: &str, seen: &BTreeMap<String, (f64, f64)>, wanted: &[String]| {
        for w in wanted {
            match seen.get(w) {
                Some((apex, u)) => println!("{kind} {w}: first at apex {apex:.2} m, u {u:.2} A"),
                None => panic!(
                    "{kind} {w} never occurs in the grid (seen: {:?})",
                    seen.keys()
                ),
            }
        }
    };
    let carriage_modes = [
        CarriageMode::SlidingPositive,
        CarriageMode::SlidingNegative,
        CarriageMode::Stuck,
        CarriageMode::AtHomeStop,
        CarriageMode::AtTravelStop,
    ];
    report(
        "carriage",
        &carriage,
        &carriage_modes.map(|m| format!("{m:?}")),
    );
    report(
        "leg",
        &leg,
        &[LegMode::Compressing, LegMode::Extending].map(|m| format!("{m:?}")),
    );
    let end_kinds = [
        PieceEnd::CarriageReversal,
        PieceEnd::HomeStop,
        PieceEnd::TravelStop,
        PieceEnd::CarriageBreakawayPositive,
        PieceEnd::LegReversal,
        PieceEnd::Liftoff,
    ];
    report("event", &ends, &end_kinds.map(|m| format!("{m:?}")));
}

#[test]
fn leg_derivatives_agree_with_finite_differences_of_the_state() {
    let model = StanceModel::new(&P).unwrap();
    let sol = solve(&model, 0.65, 6.0);
    let t = 0.3 * sol.stance_time_s();
    let d = sol.leg_derivatives_at(t);
    let h = 1e-5;
    let l = |t: f64| sol.state_at(t).l_m;
    let dl = |t: f64| sol.state_at(t).dl_m_per_s;
    assert!((d[0] - l(t)).abs() < 1e-15);
    assert!((d[1] - dl(t)).abs() < 1e-15);
    // Derivative `order` of L against the central difference of `lower`, relative tolerance `tol`.
    let check = |order: usize, lower: &dyn Fn(f64) -> f64, tol: f64| {
        let fd = (lower(t + h) - lower(t - h)) / (2.0 * h);
        assert!(
            (d[order] - fd).abs() < tol * (1.0 + fd.abs()),
            "L{} {} vs {fd}",
            "'".repeat(order),
            d[order]
        );
    };
    check(2, &dl, 1e-6);
    check(3, &|t| sol.leg_derivatives_at(t)[2], 1e-5);
    check(4, &|t| sol.leg_derivatives_at(t)[3], 1e-4);
    // The ODE itself: ms L'' = k(La − L + L0 + c) − b2 L' − ms g − f2 sgn(L').
    let x = sol.state_at(t);
    let rhs = P.k_n_per_m * (x.la_m - x.l_m + P.l0_m + P.c_m)
        - P.b2_n_s_per_m * x.dl_m_per_s
        - P.ms_kg * P.g_m_per_s2
        - P.f2_n * x.dl_m_per_s.signum();
    assert!(
        (P.ms_kg * d[2] - rhs).abs() < 1e-9,
        "ms·L'' {} vs {rhs}",
        P.ms_kg * d[2]
    );
}

#[test]
fn state_and_mode_queries_clamp_to_the_stance() {
    let model = StanceModel::new(&P).unwrap();
    let sol = solve(&model, 0.65, 6.0);
    assert_eq!(sol.state_at(-1.0), sol.state_at(0.0));
    let (s0, td) = (sol.state_at(0.0), sol.touchdown());
    for (a, b) in [
        (s0.la_m, td.la_m),
        (s0.l_m, td.l_m),
        (s0.dla_m_per_s, td.dla_m_per_s),
        (s0.dl_m_per_s, td.dl_m_per_s),
    ] {
        assert!(
            (a - b).abs() < 1e-12,
            "closed form at 0: {s0:?} vs touchdown {td:?}"
        );
    }
    let end = sol.state_at(10.0);
    assert!((end.l_m - P.l0_m).abs() < 1e-12 && end.dl_m_per_s > 0.0);
    assert!((end.dl_m_per_s - sol.liftoff_velocity_m_s()).abs() < 1e-12);
    assert_eq!(sol.mode_at(1e9), sol.pieces().last().unwrap().mode);
    assert!(sol.la_max_m() >= sol.state_at(0.5 * sol.stance_time_s()).la_m);
}

#[test]
fn robustness_grid_corners_solve_and_close() {
    // The controller-assumed parameters of the robustness study: f1 ∈ [0, 1.75], b1 ∈ [0, 30].
    for f1 in [0.0, 1.75] {
        for b1 in [0.0, 30.0] {
            let p = ModelParams {
                f1_n: f1,
                b1_n_s_per_m: b1,
                ..P
            };
            let model = StanceModel::new(&p).unwrap_or_else(|e| panic!("f1 {f1} b1 {b1}: {e}"));
            for (apex, u) in [(0.55, 0.0), (0.65, 2.0), (0.65, 6.0), (0.8, 20.0)] {
                let td = touchdown_from_apex(&p, apex, 0.0).unwrap();
                let sol = model
                    .solve(&td, u)
                    .unwrap_or_else(|e| panic!("f1 {f1} b1 {b1} apex {apex} u {u}: {e}"));
                let err = sol.energy().closure_error_j();
                assert!(
                    err.abs() <= 1e-9,
                    "f1 {f1} b1 {b1} apex {apex} u {u}: closure {err:e}"
                );
            }
        }
    }
}
