//! Analytic against numeric stance from random touchdown states (carriage anywhere, moving
//! either way), currents and the controller-side friction values of the robustness grid:
//! lift-off state, stance time and mode sequence agree.

#![allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report

use control::ModelParams;
use control::stance::{StanceError, StanceModel, StanceState};
use plant_sim::{PlantError, simulate_stance};
use proptest::prelude::*;

const P: ModelParams = ModelParams::HOPPER_C;

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn random_stances_agree(
        la_frac in 0.0f64..1.0,
        dla in -1.0f64..1.0,
        dl in -3.0f64..-0.05,
        u in 0.0f64..20.0,
        f1 in 0.0f64..1.75,
        b1 in 0.0f64..30.0,
    ) {
        let p = ModelParams { f1_n: f1, b1_n_s_per_m: b1, ..P };
        let la = la_frac * p.la_max_m;
        let td = StanceState { la_m: la, l_m: p.l0_m, dla_m_per_s: dla, dl_m_per_s: dl };
        // A carriage on its home stop cannot move into it (the numeric side refuses that input).
        prop_assume!(!(la == 0.0 && dla < 0.0));
        let analytic = StanceModel::new(&p).unwrap().solve(&td, u);
        let numeric = simulate_stance(&p, [la, p.l0_m, dla, dl], u, None);
        // Too little energy to return to L0: both must say there is no lift-off.
        let (analytic, numeric) = match (analytic, numeric) {
            (Ok(a), Ok(n)) => (a, n),
            (Err(StanceError::NoLiftoff { .. }), Err(PlantError::StanceAtRest { .. })) => return Ok(()),
            (a, n) => return Err(TestCaseError::fail(format!("analytic {a:?}\nnumeric {n:?}"))),
        };
        let a = analytic.liftoff();
        let a = [a.la_m, a.l_m, a.dla_m_per_s, a.dl_m_per_s];
        for (i, (x, y)) in a.iter().zip(numeric.liftoff).enumerate() {
            prop_assert!((x - y).abs() < 1e-6, "lift-off component {i}: analytic {x} numeric {y}");
        }
        let dt = (analytic.stance_time_s() - numeric.stance_time_s).abs();
        prop_assert!(dt < 1e-9, "stance time analytic {} numeric {}", analytic.stance_time_s(), numeric.stance_time_s);
        let labels: Vec<&str> = analytic.pieces().iter().map(|p| p.mode.label()).collect();
        prop_assert_eq!(labels, numeric.mode_sequence);
    }
}
