//! Random touchdown states and currents (including states a real touchdown never has: carriage
//! away from home and moving, leg part-compressed): solve either succeeds with a closing ledger and
//! lift-off at L0 with dL > 0, or returns an error; it never panics.

#![allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report

use control::ModelParams;
use control::stance::{StanceError, StanceModel, StanceState};
use proptest::prelude::*;

const P: ModelParams = ModelParams::HOPPER_C;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]
    #[test]
    fn any_valid_state_solves_or_says_why(
        la in 0.0..=P.la_max_m,
        l in (P.l0_m - 0.12)..=P.l0_m,
        dla in -1.5f64..1.5,
        dl in -3.0f64..1.0,
        u in -5.0f64..25.0,
    ) {
        let model = StanceModel::new(&P).unwrap();
        let x = StanceState { la_m: la, l_m: l, dla_m_per_s: dla, dl_m_per_s: dl };
        match model.solve(&x, u) {
            Ok(sol) => {
                let lo = sol.liftoff();
                prop_assert!((lo.l_m - P.l0_m).abs() < 1e-12, "lift-off at L = {}", lo.l_m);
                prop_assert!(lo.dl_m_per_s >= 0.0, "lift-off with dL = {}", lo.dl_m_per_s);
                let err = sol.energy().closure_error_j();
                prop_assert!(err.abs() <= 1e-9, "closure {err:e} J for {x:?}, u {u}");
                for p in sol.pieces() {
                    prop_assert!(p.t_end_s >= p.t_start_s);
                    let s = p.start;
                    prop_assert!(s.la_m >= -1e-9 && s.la_m <= P.la_max_m + 1e-9, "La {} out of travel", s.la_m);
                    prop_assert!(s.l_m <= P.l0_m + 1e-12, "L {} above L0", s.l_m);
                }
            }
            Err(StanceError::NoLiftoff { .. }) | Err(StanceError::TooManyPieces { .. }) => {}
            Err(e) => prop_assert!(false, "unexpected error {e} for {x:?}, u {u}"),
        }
    }
}
