//! Eq. (15): the closed-loop polynomial has exactly the roots the pole parameters choose.

#![allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)

use control::gains::{EflGains, EflGains5, GainError};
use control::{EflParams, HopperConfig};
use nalgebra::{Complex, DMatrix};

/// Roots of the monic polynomial sⁿ + c[0]·sⁿ⁻¹ + … + c[n−1], as the eigenvalues of its
/// companion matrix.
fn roots(c: &[f64]) -> Vec<Complex<f64>> {
    let n = c.len();
    let m = DMatrix::from_fn(n, n, |i, j| {
        if i == 0 {
            -c[j]
        } else if i == j + 1 {
            1.0
        } else {
            0.0
        }
    });
    m.complex_eigenvalues().iter().copied().collect()
}

/// Eq. (15)'s four chosen roots.
fn chosen_roots(p: &EflParams) -> Vec<Complex<f64>> {
    let (w, z) = (p.omega_n_rad_per_s, p.zeta);
    let im = w * (1.0 - z * z).sqrt();
    vec![
        Complex::new(-z * w, im),
        Complex::new(-z * w, -im),
        Complex::new(-p.p3_rad_per_s, 0.0),
        Complex::new(-p.p4_rad_per_s, 0.0),
    ]
}

/// Every wanted root is matched by a distinct root of the polynomial `c`.
fn assert_roots_are(c: &[f64], want: &[Complex<f64>]) {
    let got = roots(c);
    assert_eq!(got.len(), want.len());
    let scale = want.iter().map(|r| r.norm()).fold(1.0, f64::max);
    let mut used = vec![false; got.len()];
    for w in want {
        let (i, d) = got
            .iter()
            .enumerate()
            .filter(|(i, _)| !used[*i])
            .map(|(i, g)| (i, (g - w).norm()))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap();
        used[i] = true;
        assert!(d <= 1e-9 * scale, "root {w} missed by {d} in {got:?}");
    }
}

fn assert_same_roots(p: &EflParams) {
    let gains = EflGains::from_poles(p).unwrap();
    assert_roots_are(&gains.characteristic(), &chosen_roots(p));
}

/// The fifth-order gains: eq. (15)'s four roots and −p5.
#[test]
fn fifth_order_gains_place_the_chosen_poles_and_p5() {
    let base = HopperConfig::HOPPER_C.efl;
    for (p, p5) in [
        (base, 1000.0),
        (base, 150.0),
        (
            EflParams {
                omega_n_rad_per_s: 5.0,
                zeta: 0.3,
                p3_rad_per_s: 40.0,
                p4_rad_per_s: 60.0,
                ..base
            },
            800.0,
        ),
    ] {
        let gains = EflGains5::from_poles(&p, p5).unwrap();
        let mut want = chosen_roots(&p);
        want.push(Complex::new(-p5, 0.0));
        assert_roots_are(&gains.characteristic(), &want);
    }
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(matches!(
            EflGains5::from_poles(&base, bad),
            Err(GainError::NotPositive {
                name: "p5_rad_per_s",
                ..
            })
        ));
    }
}

#[test]
fn table_one_gains_place_the_chosen_poles() {
    assert_same_roots(&HopperConfig::HOPPER_C.efl);
}

#[test]
fn other_pole_choices_are_placed_too() {
    for (w, z, p3, p4) in [
        (5.0, 0.3, 40.0, 60.0),
        (20.0, 0.95, 50.0, 200.0),
        (1.0, 0.5, 2.0, 3.0),
    ] {
        let p = EflParams {
            omega_n_rad_per_s: w,
            zeta: z,
            p3_rad_per_s: p3,
            p4_rad_per_s: p4,
            mu_m_per_s: 0.05,
        };
        assert_same_roots(&p);
    }
}

#[test]
fn unstable_or_degenerate_poles_are_refused() {
    let base = HopperConfig::HOPPER_C.efl;
    let bad_zeta = EflParams { zeta: 1.2, ..base };
    assert!(matches!(
        EflGains::from_poles(&bad_zeta),
        Err(GainError::Damping(_))
    ));
    let bad_p3 = EflParams {
        p3_rad_per_s: -75.0,
        ..base
    };
    assert!(matches!(
        EflGains::from_poles(&bad_p3),
        Err(GainError::NotPositive {
            name: "p3_rad_per_s",
            ..
        })
    ));
    let nan_w = EflParams {
        omega_n_rad_per_s: f64::NAN,
        ..base
    };
    assert!(EflGains::from_poles(&nan_w).is_err());
}
