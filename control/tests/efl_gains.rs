//! Eq. (15): the closed-loop polynomial has exactly the roots the pole parameters choose.

#![allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)

use control::gains::{EflGains, GainError};
use control::{EflParams, HopperConfig};
use nalgebra::{Complex, Matrix4};

/// Roots of s⁴ + a3·s³ + a2·s² + a1·s + a0, as the eigenvalues of its companion matrix.
fn roots(c: [f64; 4]) -> Vec<Complex<f64>> {
    let [a3, a2, a1, a0] = c;
    let m = Matrix4::new(
        -a3, -a2, -a1, -a0, //
        1.0, 0.0, 0.0, 0.0, //
        0.0, 1.0, 0.0, 0.0, //
        0.0, 0.0, 1.0, 0.0,
    );
    m.complex_eigenvalues().iter().copied().collect()
}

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

fn assert_same_roots(p: &EflParams) {
    let gains = EflGains::from_poles(p).unwrap();
    let got = roots(gains.characteristic());
    let want = chosen_roots(p);
    let scale = want.iter().map(|r| r.norm()).fold(1.0, f64::max);
    // Every chosen root is matched by a distinct computed root.
    let mut used = [false; 4];
    for w in &want {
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
