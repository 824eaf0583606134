//! The FF planner on the analytic model: the methods agree, the chosen current is the smallest
//! rising crossing, the plan's apex is the target, unreachable targets are flagged, inputs checked.

#![allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)

use control::ff::{FfError, FfPlanner, Reach, SearchMethod};
use control::flight::touchdown_from_apex;
use control::stance::{StanceModel, StanceState};
use control::{CurrentLimits, HopperConfig, ModelParams};

const P: ModelParams = ModelParams::HOPPER_C;
const LIMITS: CurrentLimits = HopperConfig::HOPPER_C.limits;
const METHODS: [SearchMethod; 3] = [
    SearchMethod::Bisection,
    SearchMethod::Illinois,
    SearchMethod::Table,
];

fn planners() -> Vec<FfPlanner> {
    METHODS
        .iter()
        .map(|&m| FfPlanner::new(&P, LIMITS, m).unwrap())
        .collect()
}

/// Planning states: touchdowns, and the state 1 ms into stance (what a 1 kHz loop sees first).
fn starts() -> Vec<(f64, StanceState)> {
    let model = StanceModel::new(&P).unwrap();
    let mut out = Vec::new();
    for apex in [0.58, 0.64, 0.70, 0.76, 0.80] {
        let td = touchdown_from_apex(&P, apex, 0.0).unwrap();
        out.push((apex, td));
        out.push((apex, model.solve(&td, 0.0).unwrap().state_at(0.001)));
    }
    out
}

#[test]
fn all_methods_agree_to_1e_4_a_over_many_targets() {
    let planners = planners();
    let mut reached = 0;
    for (apex, start) in starts() {
        for i in 0..=40 {
            let target = apex - 0.12 + 0.30 * i as f64 / 40.0;
            let plans: Vec<_> = planners
                .iter()
                .map(|p| p.plan(&start, 0.0, target).unwrap())
                .collect();
            for p in &plans[1..] {
                assert!(
                    (p.u_ff_a - plans[0].u_ff_a).abs() <= 1e-4,
                    "apex {apex} target {target}: bisection {} A, other {} A",
                    plans[0].u_ff_a,
                    p.u_ff_a
                );
                assert_eq!(
                    std::mem::discriminant(&p.reach),
                    std::mem::discriminant(&plans[0].reach),
                    "apex {apex} target {target}"
                );
            }
            reached += usize::from(plans[0].reach == Reach::Reached);
        }
    }
    // The target range is wide enough to cover reachable and unreachable targets.
    assert!(reached > 100 && reached < 5 * 2 * 41, "{reached} reached");
}

#[test]
fn a_reached_plan_predicts_the_target_on_the_smallest_rising_crossing() {
    let planner = FfPlanner::new(&P, LIMITS, SearchMethod::Table).unwrap();
    let model = StanceModel::new(&P).unwrap();
    for (apex, start) in starts() {
        for target in [apex - 0.03, apex, apex + 0.05] {
            let plan = planner.plan(&start, 0.0, target).unwrap();
            if plan.reach != Reach::Reached {
                continue;
            }
            // The search stops once the next step would be below 1e-7 A: ≈ 1e-8 m at ≈ 0.1 m/A.
            let miss = plan.predicted_apex_m - target;
            assert!(
                miss.abs() < 1e-7,
                "apex {apex} target {target}: miss {miss}"
            );
            let f = |u: f64| model.solve(&start, u).unwrap().next_apex_m(0.0) - target;
            // Rising at the root.
            assert!(
                f(plan.u_ff_a - 1e-3) < 0.0 && f(plan.u_ff_a + 1e-3) > 0.0,
                "apex {apex} target {target}"
            );
            // No rising crossing at a smaller current (fine grid).
            let n = (plan.u_ff_a / 0.02) as usize;
            let mut prev = f(0.0);
            for k in 1..n {
                let cur = f(k as f64 * 0.02);
                assert!(
                    !(prev < 0.0 && cur >= 0.0),
                    "earlier rising crossing near {} A",
                    k as f64 * 0.02
                );
                prev = cur;
            }
        }
    }
}

#[test]
fn unreachable_targets_give_the_nearest_reachable_apex() {
    let model = StanceModel::new(&P).unwrap();
    let td = touchdown_from_apex(&P, 0.70, 0.0).unwrap();
    let grid: Vec<f64> = (0..=400)
        .map(|k| model.solve(&td, k as f64 * 0.05).unwrap().next_apex_m(0.0))
        .collect();
    let highest = grid.iter().copied().fold(f64::MIN, f64::max);
    let lowest = grid.iter().copied().fold(f64::MAX, f64::min);
    for planner in planners() {
        let plan = planner.plan(&td, 0.0, 2.0).unwrap();
        let Reach::TooHigh { nearest_apex_m } = plan.reach else {
            panic!("{:?}", plan.reach)
        };
        assert!(
            nearest_apex_m >= highest - 1e-6 && nearest_apex_m < 2.0,
            "{nearest_apex_m} vs grid {highest}"
        );
        let plan = planner.plan(&td, 0.0, 0.55).unwrap();
        let Reach::TooLow { nearest_apex_m } = plan.reach else {
            panic!("{:?}", plan.reach)
        };
        assert!(
            nearest_apex_m <= lowest + 1e-6 && nearest_apex_m > 0.55,
            "{nearest_apex_m} vs grid {lowest}"
        );
    }
}

#[test]
fn the_reference_starts_at_the_planning_state_and_ends_at_liftoff() {
    let planner = FfPlanner::new(&P, LIMITS, SearchMethod::Table).unwrap();
    let td = touchdown_from_apex(&P, 0.66, 0.0).unwrap();
    let plan = planner.plan(&td, 0.0, 0.70).unwrap();
    let r0 = plan.reference_at(0.0).derivatives;
    assert!((r0[0] - td.l_m).abs() < 1e-12 && (r0[1] - td.dl_m_per_s).abs() < 1e-12);
    let end = plan.reference_at(plan.stance_time_s()).derivatives;
    assert!((end[0] - P.l0_m).abs() < 1e-9 && end[1] > 0.0);
    let v_liftoff = plan.solution().liftoff_velocity_m_s();
    assert!((end[1] - v_liftoff).abs() < 1e-9);
}

#[test]
fn ground_height_shifts_the_target() {
    let planner = FfPlanner::new(&P, LIMITS, SearchMethod::Table).unwrap();
    let td = touchdown_from_apex(&P, 0.70, 0.01).unwrap();
    let on_raised = planner.plan(&td, 0.01, 0.72).unwrap();
    let on_zero = planner.plan(&td, 0.0, 0.71).unwrap();
    assert!((on_raised.u_ff_a - on_zero.u_ff_a).abs() < 1e-9);
}

#[test]
fn bad_inputs_are_refused() {
    let planner = FfPlanner::new(&P, LIMITS, SearchMethod::Table).unwrap();
    let td = touchdown_from_apex(&P, 0.70, 0.0).unwrap();
    assert!(matches!(
        planner.plan(&td, 0.0, f64::NAN),
        Err(FfError::NotFinite {
            what: "h_des_m",
            ..
        })
    ));
    assert!(matches!(
        planner.plan(&td, f64::INFINITY, 0.7),
        Err(FfError::NotFinite {
            what: "ground_m",
            ..
        })
    ));
    let bad = StanceState {
        dl_m_per_s: f64::NAN,
        ..td
    };
    assert!(matches!(
        planner.plan(&bad, 0.0, 0.7),
        Err(FfError::Stance { .. })
    ));
    let limits = CurrentLimits {
        u_min_a: 5.0,
        u_max_a: 1.0,
    };
    assert!(matches!(
        FfPlanner::new(&P, limits, SearchMethod::Table),
        Err(FfError::Limits { .. })
    ));
    let params = ModelParams {
        k_n_per_m: -1.0,
        ..P
    };
    assert!(matches!(
        FfPlanner::new(&params, LIMITS, SearchMethod::Table),
        Err(FfError::Params(_))
    ));
}
