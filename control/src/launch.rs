//! A launch from standstill: the FF plan of a stance that begins with the robot at rest on its
//! foot instead of at a touchdown.
//!
//! At rest the body's weight holds the spring compressed past its pre-load
//! ([`static_compression_m`]: 13.8 mm on Hopper C) and nothing moves; below some current the
//! carriage cannot lift the robot off at all, and the stance solution reports "no lift-off".
//! [`FfPlanner::plan`] scans from the lower current limit and stops at that error, so a launch
//! first finds the lowest current that lifts off ([`lowest_liftoff_current_a`], by bisection on
//! the same analytic solution) and plans within [that current, `u_max_a`].
//!
//! On Hopper C one constant-current stance from rest reaches at most 0.561 m (20 A), so a target
//! above that is [`Reach::TooHigh`] and the start needs more stances (a pump-up). Nothing in the
//! stack calls this yet: hopperd has no start sequence from rest (docs/hardware.md).
//!
//! [`Reach::TooHigh`]: crate::ff::Reach::TooHigh

use crate::ff::{FfError, FfPlan, FfPlanner, SearchMethod};
use crate::flight::touchdown_from_apex;
use crate::params::{CurrentLimits, ModelParams};
use crate::stance::{StanceError, StanceState};

/// How close to the lowest lift-off current the bisection gets (A).
pub const LIFTOFF_CURRENT_TOL_A: f64 = 1e-3;

/// The spring's compression beyond its pre-load with the robot at rest on its foot and the
/// carriage on its home stop: (ms·g − k·c) / k; 0 when the pre-load carries the body.
pub fn static_compression_m(p: &ModelParams) -> f64 {
    ((p.ms_kg * p.g_m_per_s2 - p.k_n_per_m * p.c_m) / p.k_n_per_m).max(0.0)
}

/// The robot at rest on its foot: carriage home, leg compressed by [`static_compression_m`].
pub fn rest_state(p: &ModelParams) -> StanceState {
    StanceState {
        la_m: 0.0,
        l_m: p.l0_m - static_compression_m(p),
        dla_m_per_s: 0.0,
        dl_m_per_s: 0.0,
    }
}

/// Whether a constant `u_a` lifts the robot off from `start` in a stance the solution can
/// describe: just above the threshold the carriage sticks and slips more times than
/// [`crate::stance::MAX_PIECES`] allows, which is no usable launch either. Other solve errors
/// are errors.
fn lifts_off(ff: &FfPlanner, start: &StanceState, u_a: f64) -> Result<bool, FfError> {
    match ff.apex_for(start, 0.0, u_a) {
        Ok(_) => Ok(true),
        Err(FfError::Stance {
            source: StanceError::NoLiftoff { .. } | StanceError::TooManyPieces { .. },
            ..
        }) => Ok(false),
        Err(e) => Err(e),
    }
}

/// The lowest current within `ff`'s limits that lifts off from `start` ([`lifts_off`]), to
/// [`LIFTOFF_CURRENT_TOL_A`]; the no-lift-off error of `u_max_a` when none does.
pub fn lowest_liftoff_current_a(ff: &FfPlanner, start: &StanceState) -> Result<f64, FfError> {
    let (mut lo, mut hi) = (ff.limits().u_min_a, ff.limits().u_max_a);
    if lifts_off(ff, start, lo)? {
        return Ok(lo);
    }
    if !lifts_off(ff, start, hi)? {
        return ff.apex_for(start, 0.0, hi).map(|_| hi);
    }
    while hi - lo > LIFTOFF_CURRENT_TOL_A {
        let mid = 0.5 * (lo + hi);
        if lifts_off(ff, start, mid)? {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Ok(hi)
}

/// The FF plan of a launch from `start` (a rest, e.g. [`rest_state`]) on ground `ground_m`
/// towards the apex `h_des_m`, with `believed` parameters and `limits`: planned by `method`
/// within [the lowest lift-off current, `u_max_a`].
pub fn plan_launch(
    believed: &ModelParams,
    limits: CurrentLimits,
    method: SearchMethod,
    start: &StanceState,
    ground_m: f64,
    h_des_m: f64,
) -> Result<FfPlan, FfError> {
    let ff = FfPlanner::new(believed, limits, method)?;
    let u_lo = lowest_liftoff_current_a(&ff, start)?;
    let narrowed = CurrentLimits {
        u_min_a: u_lo,
        u_max_a: limits.u_max_a,
    };
    FfPlanner::new(believed, narrowed, method)?.plan(start, ground_m, h_des_m)
}

/// Share of the highest reachable clearance a pump-up aims at, so that the model's best is not
/// needed to the last millimetre.
pub const PUMP_UP_SHARE: f64 = 0.9;
/// More pump-up stances than any reachable first target needs.
const MAX_PUMP_UP_STANCES: usize = 10;

/// Why no pump-up reaches the first target.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum PumpUpError {
    #[error(transparent)]
    Plan(#[from] FfError),
    #[error(
        "from rest, {stances} stances do not reach the first target {target_m} m (last apex {apex_m} m)"
    )]
    Unreachable {
        stances: usize,
        target_m: f64,
        apex_m: f64,
    },
}

/// The highest apex one stance reaches from `start` on ground 0 (the FF's nearest apex to a
/// target above reach).
fn highest_apex_m(
    believed: &ModelParams,
    limits: CurrentLimits,
    start: &StanceState,
) -> Result<f64, FfError> {
    let above_reach_m = 10.0;
    let plan = plan_launch(
        believed,
        limits,
        SearchMethod::Illinois,
        start,
        0.0,
        above_reach_m,
    )?;
    Ok(plan.predicted_apex_m)
}

/// The apexes of a start from rest into `first_target_m` (world frame, nominal ground 0): each
/// at [`PUMP_UP_SHARE`] of the highest clearance reachable from the one before (the first from
/// rest), less `terrain_m` (the steps' amplitude, which the plan cannot know in advance), until
/// the highest next apex is above the first target. Empty when one launch reaches it.
pub fn pump_up_m(
    believed: &ModelParams,
    limits: CurrentLimits,
    first_target_m: f64,
    terrain_m: f64,
) -> Result<Vec<f64>, PumpUpError> {
    let l0 = believed.l0_m;
    let mut start = rest_state(believed);
    let mut apexes = Vec::new();
    for _ in 0..MAX_PUMP_UP_STANCES {
        let highest_m = highest_apex_m(believed, limits, &start)?;
        if highest_m - terrain_m >= first_target_m {
            return Ok(apexes);
        }
        let apex_m = l0 + PUMP_UP_SHARE * (highest_m - l0) - terrain_m;
        apexes.push(apex_m);
        start =
            touchdown_from_apex(believed, apex_m, 0.0).map_err(|_| PumpUpError::Unreachable {
                stances: apexes.len(),
                target_m: first_target_m,
                apex_m,
            })?;
    }
    Err(PumpUpError::Unreachable {
        stances: MAX_PUMP_UP_STANCES,
        target_m: first_target_m,
        apex_m: apexes.last().copied().unwrap_or(l0),
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report
mod tests {
    use super::*;
    use crate::HopperConfig;
    use crate::ff::Reach;

    const C: HopperConfig = HopperConfig::HOPPER_C;

    #[test]
    fn hopper_c_rests_13_8_mm_compressed_and_the_plain_plan_fails_there() {
        let p = C.model;
        assert!((static_compression_m(&p) - 0.013_801).abs() < 1e-6);
        let ff = FfPlanner::new(&p, C.limits, SearchMethod::Illinois).unwrap();
        let e = ff.plan(&rest_state(&p), 0.0, 0.55).unwrap_err();
        assert!(e.to_string().contains("no lift-off"), "{e}");
    }

    #[test]
    fn a_launch_is_planned_from_the_lowest_current_that_lifts_off() {
        let p = C.model;
        let rest = rest_state(&p);
        let ff = FfPlanner::new(&p, C.limits, SearchMethod::Illinois).unwrap();
        let u_lo = lowest_liftoff_current_a(&ff, &rest).unwrap();
        assert!((1.5..2.0).contains(&u_lo), "{u_lo}");
        assert!(!lifts_off(&ff, &rest, u_lo - 2.0 * LIFTOFF_CURRENT_TOL_A).unwrap());
        for method in [SearchMethod::Illinois, SearchMethod::Table] {
            let plan = plan_launch(&p, C.limits, method, &rest, 0.0, 0.55).unwrap();
            assert_eq!(plan.reach, Reach::Reached, "{method:?}");
            assert!((plan.predicted_apex_m - 0.55).abs() < 1e-9, "{method:?}");
            assert!(plan.u_ff_a > u_lo && plan.u_ff_a < C.limits.u_max_a);
        }
    }

    #[test]
    fn a_pump_up_climbs_to_the_first_target_each_apex_within_reach() {
        let (p, limits) = (C.model, C.limits);
        let ramp = pump_up_m(&p, limits, 0.674, 0.01).unwrap();
        assert!(!ramp.is_empty() && ramp.len() <= 4, "{ramp:?}");
        // Rising, the first within one launch (0.561 m at most), each below the highest from
        // the one before.
        assert!(ramp.windows(2).all(|w| w[1] > w[0]), "{ramp:?}");
        assert!(ramp[0] < 0.5608, "{ramp:?}");
        let mut start = rest_state(&p);
        for h in &ramp {
            assert!(
                highest_apex_m(&p, limits, &start).unwrap() > *h + 0.009,
                "{ramp:?}"
            );
            start = touchdown_from_apex(&p, *h, 0.0).unwrap();
        }
        assert!(highest_apex_m(&p, limits, &start).unwrap() > 0.684);
        assert!(
            pump_up_m(&p, limits, 0.55, 0.0).unwrap().is_empty(),
            "one launch reaches 0.55"
        );
    }

    #[test]
    fn a_target_above_one_launch_is_too_high_at_the_current_limit() {
        let p = C.model;
        let plan = plan_launch(
            &p,
            C.limits,
            SearchMethod::Illinois,
            &rest_state(&p),
            0.0,
            0.674,
        )
        .unwrap();
        let Reach::TooHigh { nearest_apex_m } = plan.reach else {
            panic!("{:?}", plan.reach);
        };
        assert!((nearest_apex_m - 0.5608).abs() < 1e-3, "{nearest_apex_m}");
        assert!((plan.u_ff_a - C.limits.u_max_a).abs() < 1e-6);
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod controller_tests {
    use super::*;
    use crate::HopperConfig;
    use crate::controller::ControllerKind;

    /// The controller's touchdown plan (what hopper-planner calls) plans a stance that begins
    /// at rest as a launch, and the same as `plan_launch`.
    #[test]
    fn the_controllers_plan_of_a_stance_at_rest_is_the_launch() {
        let c = HopperConfig::HOPPER_C;
        let ctl = crate::controller::controller_for(ControllerKind::FfEfl, &c, c.limits).unwrap();
        let rest = rest_state(&c.model);
        let plan = ctl.on_touchdown(&rest, 0.0, 0.55).unwrap();
        let direct =
            plan_launch(&c.model, c.limits, SearchMethod::Table, &rest, 0.0, 0.55).unwrap();
        assert!(
            (plan.u_ff_a - direct.u_ff_a).abs() < 1e-9,
            "{} {}",
            plan.u_ff_a,
            direct.u_ff_a
        );
        assert!((plan.predicted_apex_m - 0.55).abs() < 1e-9);
    }
}
