//! Analytic (`control::stance`, closed form) against numeric (`plant_sim::hop`, RK4 with event
//! location) over a grid of apexes and currents on flat ground: lift-off velocity and next apex
//! agree to 1e-6, the numeric energy closes to 1e-6 J, and every mode occurs somewhere.

#![allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report

use std::sync::LazyLock;

use control::ModelParams;
use control::flight::touchdown_from_apex;
use control::stance::{StanceModel, StanceSolution};
use plant_sim::{CarriageMode, HopResult, LegMode, hop};

const P: ModelParams = ModelParams::HOPPER_C;
const TOL_VELOCITY_M_S: f64 = 1e-6;
const TOL_APEX_M: f64 = 1e-6;
const TOL_ENERGY_J: f64 = 1e-6;

fn apexes_m() -> Vec<f64> {
    (0..=5).map(|i| 0.55 + 0.05 * i as f64).collect()
}

/// 0–20 A in 1 A steps, plus the current that just breaks the carriage away from its home stop at
/// touchdown (net force f1 + f1 above the pre-load, γu = kc + 2 f1): it slides a little and sticks
/// again. The stuck window, kc + f1 < γu ≤ kc + 3 f1, is only 0.06 A wide and a uniform grid of
/// reasonable size misses it.
fn currents_a() -> Vec<f64> {
    let mut u: Vec<f64> = (0..=20).map(f64::from).collect();
    u.push((P.k_n_per_m * P.c_m + 2.0 * P.f1_n) / P.gamma_n_per_a);
    u
}

struct Cell {
    apex_m: f64,
    u_a: f64,
    analytic: StanceSolution,
    numeric: HopResult,
}

/// Solved once per test process and shared by the tests (`cargo test` runs them as threads).
static GRID: LazyLock<Vec<Cell>> = LazyLock::new(solve_grid);

fn solve_grid() -> Vec<Cell> {
    let model = StanceModel::new(&P).unwrap();
    let mut cells = Vec::new();
    for apex_m in apexes_m() {
        for u_a in currents_a() {
            let td = touchdown_from_apex(&P, apex_m, 0.0).unwrap();
            let analytic = model.solve(&td, u_a).unwrap();
            let numeric = hop(&P, apex_m, 0.0, u_a).unwrap();
            let td_numeric = [td.la_m, td.l_m, td.dla_m_per_s, td.dl_m_per_s];
            for (a, n) in td_numeric.iter().zip(numeric.touchdown) {
                assert!(
                    (a - n).abs() < 1e-12,
                    "touchdown apex {apex_m}: {td:?} vs {:?}",
                    numeric.touchdown
                );
            }
            cells.push(Cell {
                apex_m,
                u_a,
                analytic,
                numeric,
            });
        }
    }
    cells
}

#[test]
fn analytic_and_numeric_stances_agree_over_the_grid() {
    let cells = &*GRID;
    let mut failures = Vec::new();
    let (mut worst_v, mut worst_apex, mut worst_e) = (0.0f64, 0.0f64, 0.0f64);
    for c in cells {
        let va = c.analytic.liftoff_velocity_m_s();
        let vn = c.numeric.liftoff_velocity_m_s;
        let ha = c.analytic.next_apex_m(0.0);
        let hn = c.numeric.next_apex_m;
        worst_v = worst_v.max((va - vn).abs());
        worst_apex = worst_apex.max((ha - hn).abs());
        worst_e = worst_e.max(c.numeric.energy_drift_j);
        let cell = format!("apex {:.2} m, u {:.4} A", c.apex_m, c.u_a);
        if (va - vn).abs() >= TOL_VELOCITY_M_S {
            failures.push(format!(
                "{cell}: lift-off velocity analytic {va:.12} numeric {vn:.12}"
            ));
        }
        if (ha - hn).abs() >= TOL_APEX_M {
            failures.push(format!(
                "{cell}: next apex analytic {ha:.12} numeric {hn:.12}"
            ));
        }
        if c.numeric.energy_drift_j >= TOL_ENERGY_J {
            failures.push(format!(
                "{cell}: energy drift {:.3e} J",
                c.numeric.energy_drift_j
            ));
        }
    }
    println!(
        "{} cells: worst |Δ lift-off velocity| {worst_v:.2e} m/s, |Δ next apex| {worst_apex:.2e} m, \
         numeric energy drift {worst_e:.2e} J",
        cells.len()
    );
    assert!(
        failures.is_empty(),
        "{} disagreements:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

/// Both solutions go through the same modes in the same order.
#[test]
fn analytic_and_numeric_visit_the_same_modes() {
    let mut failures = Vec::new();
    for c in GRID.iter() {
        let analytic: Vec<&str> = c.analytic.pieces().iter().map(|p| p.mode.label()).collect();
        if analytic != c.numeric.stance.mode_sequence {
            failures.push(format!(
                "apex {:.2} m, u {:.4} A: analytic {analytic:?}, numeric {:?}",
                c.apex_m, c.u_a, c.numeric.stance.mode_sequence
            ));
        }
    }
    assert!(
        failures.is_empty(),
        "mode sequences differ:\n{}",
        failures.join("\n")
    );
}

#[test]
fn every_mode_occurs_somewhere_in_the_grid() {
    let cells = &*GRID;
    let mut missing = Vec::new();
    let wanted = CarriageMode::ALL
        .iter()
        .map(|m| ("carriage", m.label(), Some(*m), None))
        .chain(
            [LegMode::Compress, LegMode::Extend]
                .iter()
                .map(|m| ("leg", m.label(), None, Some(*m))),
        );
    for (part, label, carriage, leg) in wanted {
        let numeric = cells.iter().find(|c| {
            let seen = &c.numeric.stance.modes_seen;
            carriage.is_some_and(|m| seen.carriage(m)) || leg.is_some_and(|m| seen.leg(m))
        });
        let analytic = cells.iter().find(|c| {
            c.analytic.pieces().iter().any(|p| {
                let (cl, ll) = p.mode.label().split_once('/').unwrap();
                (part == "carriage" && cl == label) || (part == "leg" && ll == label)
            })
        });
        for (solver, found) in [("numeric", numeric), ("analytic", analytic)] {
            match found {
                Some(c) => println!(
                    "{part} mode {label:>8} ({solver}): first at apex {:.2} m, u {:.4} A",
                    c.apex_m, c.u_a
                ),
                None => missing.push(format!("{part} mode {label} never occurs ({solver})")),
            }
        }
    }
    assert!(missing.is_empty(), "{}", missing.join("\n"));
}

/// The numeric plant's integrated losses and actuator work over the stance equal the analytic
/// energy ledger (eqs. 7–8) term by term.
#[test]
fn numeric_losses_match_the_analytic_ledger() {
    let mut failures = Vec::new();
    let mut worst = 0.0f64;
    for c in GRID.iter() {
        let a = c.analytic.energy();
        let n = &c.numeric.stance.energy;
        let terms = [
            ("b1", a.loss_b1_j, n.b1_j),
            ("f1", a.loss_f1_j, n.f1_j),
            ("b2", a.loss_b2_j, n.b2_j),
            ("f2", a.loss_f2_j, n.f2_j),
            ("stop impacts", a.loss_stop_impact_j, n.stop_impacts_j),
            ("actuator work", a.actuator_work_j, n.actuator_work_j),
        ];
        for (name, va, vn) in terms {
            worst = worst.max((va - vn).abs());
            if (va - vn).abs() >= TOL_ENERGY_J {
                failures.push(format!(
                    "apex {:.2} m, u {:.4} A: {name} analytic {va:.12} J numeric {vn:.12} J",
                    c.apex_m, c.u_a
                ));
            }
        }
    }
    println!("worst |Δ energy term| {worst:.2e} J");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
