//! The FF root search on residuals with known roots: the smallest rising crossing is found by
//! both refinements, dips hidden between scan points are found, unreachable targets are flagged.

#![allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)

use control::ff::{RootReach, SearchMethod, find_current};
use std::convert::Infallible;

const METHODS: [SearchMethod; 2] = [SearchMethod::Bisection, SearchMethod::Illinois];

fn search(f: impl Fn(f64) -> f64, method: SearchMethod) -> (f64, RootReach) {
    let mut g = |u: f64| Ok::<f64, Infallible>(f(u));
    let r = find_current(&mut g, 0.0, 20.0, method).unwrap();
    (r.u_a, r.reach)
}

/// An apex-like curve: flat below the breakaway current 1 A, a dip to A0 − 0.01 m at 2 A,
/// rising after: A0 + 0.01·((u − 1)² − 2(u − 1)) for u > 1.
fn dip_apex(u: f64) -> f64 {
    let a0 = 0.7;
    if u < 1.0 {
        a0
    } else {
        let x = u - 1.0;
        a0 + 0.01 * (x * x - 2.0 * x)
    }
}

#[test]
fn monotone_residual_root_is_found_by_both_methods() {
    for method in METHODS {
        let (u, reach) = search(|u| 0.02 * (u - 7.3), method);
        assert_eq!(reach, RootReach::Reached);
        assert!((u - 7.3).abs() < 1e-6, "{method:?}: {u}");
    }
}

#[test]
fn target_inside_the_dip_takes_the_rising_root() {
    // 0.01·(x² − 2x) = −0.005 → x = 1 ± √0.5; the rising root is x = 1 + √0.5.
    let want = 2.0 + 0.5f64.sqrt();
    for method in METHODS {
        let (u, reach) = search(|u| dip_apex(u) - 0.695, method);
        assert_eq!(reach, RootReach::Reached);
        assert!((u - want).abs() < 1e-6, "{method:?}: {u} vs {want}");
    }
}

#[test]
fn target_above_the_flat_apex_takes_the_single_rising_root() {
    // 0.01·(x² − 2x) = 0.3 → x = 1 + √31.
    let want = 2.0 + 31f64.sqrt();
    for method in METHODS {
        let (u, _) = search(|u| dip_apex(u) - 1.0, method);
        assert!((u - want).abs() < 1e-6, "{method:?}: {u} vs {want}");
    }
}

#[test]
fn a_narrow_dip_between_scan_points_is_found() {
    // Scan points are 0.5 A apart (2.0, 2.5, ...); the dip is 0.3 A wide around 2.25 A and 4 mm
    // deep on a gentle V (so the scan's lowest points are its neighbours), rising after 4 A.
    let (centre, half) = (2.25, 0.15);
    let narrow = |u: f64| {
        let x: f64 = (u - centre) / half;
        0.7 + 0.0005 * (u - centre).abs() - 0.004 * (1.0 - x * x).max(0.0)
            + if u > 4.0 { 0.01 * (u - 4.0) } else { 0.0 }
    };
    let target = 0.697;
    // Rising side, u = centre + half·x, x > 0: 0.004x² + 0.0005·half·x − 0.001 = 0.
    let b = 0.0005 * half;
    let x = (-b + (b * b + 4.0 * 0.004 * 0.001).sqrt()) / (2.0 * 0.004);
    let want = centre + half * x;
    for method in METHODS {
        assert!(narrow(2.0) > target && narrow(2.5) > target);
        let (u, reach) = search(|u| narrow(u) - target, method);
        assert_eq!(reach, RootReach::Reached, "{method:?}");
        assert!((u - want).abs() < 1e-6, "{method:?}: {u} vs {want}");
    }
}

#[test]
fn unreachable_targets_are_flagged_with_the_nearest_extremum() {
    for method in METHODS {
        let (u, reach) = search(|u| dip_apex(u) - 5.0, method);
        assert_eq!(reach, RootReach::TooHigh);
        assert!(
            (u - 20.0).abs() < 1e-6,
            "{method:?}: highest apex at u_max, got {u}"
        );
        let (u, reach) = search(|u| dip_apex(u) - 0.6, method);
        assert_eq!(reach, RootReach::TooLow);
        assert!(
            (u - 2.0).abs() < 1e-4,
            "{method:?}: lowest apex at the dip bottom, got {u}"
        );
    }
}

#[test]
fn both_methods_agree_over_many_targets() {
    for i in 0..400 {
        let target = 0.691 + 0.6 * i as f64 / 400.0;
        let (a, ra) = search(|u| dip_apex(u) - target, SearchMethod::Bisection);
        let (b, rb) = search(|u| dip_apex(u) - target, SearchMethod::Illinois);
        assert_eq!(ra, rb);
        assert!((a - b).abs() <= 1e-4, "target {target}: {a} vs {b}");
    }
}

#[test]
fn errors_of_the_residual_are_passed_on() {
    let mut g = |u: f64| {
        if u > 5.0 {
            Err("no lift-off")
        } else {
            Ok(u - 10.0)
        }
    };
    assert_eq!(
        find_current(&mut g, 0.0, 20.0, SearchMethod::Illinois),
        Err("no lift-off")
    );
}
