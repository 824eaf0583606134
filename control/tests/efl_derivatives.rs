//! Every derivative of L the EFL computes equals the finite difference of the previous one
//! along the smoothed ODE (relative error ≤ 1e-6 beyond the finite difference's rounding).

#![allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)

use control::ModelParams;
use control::efl::{EflState, SmoothedModel};
use proptest::prelude::*;

const MU_M_PER_S: f64 = 0.05;

fn add(x: &EflState, d: &EflState, h: f64) -> EflState {
    EflState {
        la_m: x.la_m + h * d.la_m,
        l_m: x.l_m + h * d.l_m,
        dla_m_per_s: x.dla_m_per_s + h * d.dla_m_per_s,
        dl_m_per_s: x.dl_m_per_s + h * d.dl_m_per_s,
    }
}

/// One classical RK4 step of the smoothed ODE (h may be negative).
fn rk4(m: &SmoothedModel, x: &EflState, u: f64, h: f64) -> EflState {
    let k1 = m.state_derivative(x, u);
    let k2 = m.state_derivative(&add(x, &k1, h / 2.0), u);
    let k3 = m.state_derivative(&add(x, &k2, h / 2.0), u);
    let k4 = m.state_derivative(&add(x, &k3, h), u);
    let mut y = *x;
    for (k, w) in [(k1, 1.0), (k2, 2.0), (k3, 2.0), (k4, 1.0)] {
        y = add(&y, &k, h * w / 6.0);
    }
    y
}

/// Time derivative of `f` along the flow, by Richardson-extrapolated central differences.
/// Returns the estimate and a bound on its rounding error: f is known to a few ulps of |f(x)|,
/// and a central difference divides that by h (the bound takes 100 ulps).
fn flow_derivative(
    m: &SmoothedModel,
    x: &EflState,
    u: f64,
    f: &dyn Fn(&EflState) -> f64,
) -> (f64, f64) {
    let central = |h: f64| {
        let mut fwd = *x;
        let mut back = *x;
        let n = 4;
        for _ in 0..n {
            fwd = rk4(m, &fwd, u, h / n as f64);
            back = rk4(m, &back, u, -h / n as f64);
        }
        (f(&fwd) - f(&back)) / (2.0 * h)
    };
    // h stays well below the fastest time scale of the smoothed friction, μ over the larger of
    // the two accelerations (a velocity crosses the band μ in that time); a fixed h of 2e-5 s
    // was too coarse at L'' ≈ 50 m/s² with L' inside the band (Richardson error 9e-6).
    let dx = m.state_derivative(x, u);
    let accel_m_per_s2 = dx.dla_m_per_s.abs().max(dx.dl_m_per_s.abs());
    let h = (MU_M_PER_S / accel_m_per_s2 / 400.0).min(2e-5);
    let rounding = 100.0 * f64::EPSILON * f(x).abs() / h;
    ((4.0 * central(h / 2.0) - central(h)) / 3.0, rounding)
}

/// Relative error beyond what rounding explains; a derivative that is itself below 1e-3 (SI) is
/// compared against 1e-3, so an exactly-zero value is held to an absolute 1e-9.
fn rel_err(exact: f64, approx: f64, rounding: f64) -> f64 {
    ((exact - approx).abs() - rounding).max(0.0) / exact.abs().max(1e-3)
}

/// A scalar function of the state, differentiated along the flow.
type StateFn<'a> = Box<dyn Fn(&EflState) -> f64 + 'a>;

fn check_state(m: &SmoothedModel, x: &EflState, u: f64) {
    let d = m.derivatives(x);
    let pairs: [(&str, f64, StateFn); 4] = [
        ("L'", d.dl_m_per_s, Box::new(|s: &EflState| s.l_m)),
        ("L''", d.ddl_m_per_s2, Box::new(|s: &EflState| s.dl_m_per_s)),
        (
            "L'''",
            d.dddl_m_per_s3,
            Box::new(|s: &EflState| m.derivatives(s).ddl_m_per_s2),
        ),
        (
            "L''''",
            d.jounce_m_per_s4(u),
            Box::new(|s: &EflState| m.derivatives(s).dddl_m_per_s3),
        ),
    ];
    for (name, exact, f) in pairs {
        let (fd, rounding) = flow_derivative(m, x, u, &*f);
        let e = rel_err(exact, fd, rounding);
        assert!(
            e <= 1e-6,
            "{name}: exact {exact}, finite difference {fd} (rounding {rounding:e}), rel err {e:e} \
             at {x:?}, u {u}"
        );
    }
}

#[test]
fn derivatives_match_finite_differences_at_touchdown_and_near_zero_leg_velocity() {
    let m = SmoothedModel::new(&ModelParams::HOPPER_C, MU_M_PER_S).unwrap();
    let l0 = ModelParams::HOPPER_C.l0_m;
    let states = [
        // touchdown from 0.7 m apex
        EflState {
            la_m: 0.0,
            l_m: l0,
            dla_m_per_s: 0.0,
            dl_m_per_s: -1.5,
        },
        // bottom of stance: L' crosses zero inside the smoothing band
        EflState {
            la_m: 0.03,
            l_m: l0 - 0.08,
            dla_m_per_s: 0.2,
            dl_m_per_s: 0.01,
        },
        EflState {
            la_m: 0.05,
            l_m: l0 - 0.06,
            dla_m_per_s: -0.03,
            dl_m_per_s: -0.02,
        },
        // carriage velocity inside its smoothing band
        EflState {
            la_m: 0.02,
            l_m: l0 - 0.03,
            dla_m_per_s: 0.004,
            dl_m_per_s: 0.9,
        },
    ];
    for x in &states {
        for u in [0.0, 3.0, 12.5] {
            check_state(&m, x, u);
        }
    }
}

/// 200 cases by default; `EFL_PROPTEST_CASES` runs more (a soak before changing the EFL).
fn cases() -> u32 {
    std::env::var("EFL_PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(200)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases()))]
    #[test]
    fn derivatives_match_finite_differences_anywhere_in_stance(
        la in 0.0..0.1f64,
        comp in 0.0..0.12f64,
        dla in -1.0..1.0f64,
        dl in -2.5..2.5f64,
        u in 0.0..20.0f64,
        f1 in 0.0..1.75f64,
        b1 in 0.0..30.0f64,
    ) {
        let p = ModelParams { f1_n: f1, b1_n_s_per_m: b1, ..ModelParams::HOPPER_C };
        let m = SmoothedModel::new(&p, MU_M_PER_S).unwrap();
        let x = EflState { la_m: la, l_m: p.l0_m - comp, dla_m_per_s: dla, dl_m_per_s: dl };
        check_state(&m, &x, u);
    }
}

#[test]
fn beta_is_the_input_gain_of_the_jounce() {
    let p = ModelParams::HOPPER_C;
    let m = SmoothedModel::new(&p, MU_M_PER_S).unwrap();
    let x = EflState {
        la_m: 0.01,
        l_m: p.l0_m - 0.05,
        dla_m_per_s: 0.3,
        dl_m_per_s: -0.4,
    };
    let d = m.derivatives(&x);
    // L'''' depends on u only through La'' = G1, whose input gain is γ/m_e.
    let dg1_du = m.carriage_accel(&x, 1.0) - m.carriage_accel(&x, 0.0);
    let want = p.k_n_per_m / p.ms_kg * dg1_du;
    assert!((d.beta_m_per_s4_per_a - want).abs() <= 1e-12 * want);
}

#[test]
fn bad_parameters_are_refused() {
    let p = ModelParams {
        ms_kg: 0.0,
        ..ModelParams::HOPPER_C
    };
    assert!(SmoothedModel::new(&p, MU_M_PER_S).is_err());
    assert!(SmoothedModel::new(&ModelParams::HOPPER_C, 0.0).is_err());
    let p = ModelParams {
        f1_n: -1.0,
        ..ModelParams::HOPPER_C
    };
    assert!(SmoothedModel::new(&p, MU_M_PER_S).is_err());
}
