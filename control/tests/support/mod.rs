//! The stance ODE of one mode written out independently of the solver, for the tests that check
//! the closed form against RK4 (each test binary includes this module).

use control::ModelParams;
use control::stance::{CarriageMode, LegMode, Mode};

/// The mode's ODE (fixed friction signs, held coordinates frozen) with the actuator's current as
/// a fifth state, di/dt = ω_c(u − i) (ω_c = 0: the current stays where it starts), written out
/// independently.
pub fn rhs(p: &ModelParams, mode: Mode, u: f64, omega: f64, x: [f64; 5]) -> [f64; 5] {
    let [la, l, dla, dl, i] = x;
    let s1 = match mode.carriage {
        CarriageMode::SlidingPositive => 1.0,
        CarriageMode::SlidingNegative => -1.0,
        _ => 0.0,
    };
    let s2 = match mode.leg {
        LegMode::Extending => 1.0,
        LegMode::Compressing => -1.0,
        LegMode::Stuck => 0.0,
    };
    let spring = p.k_n_per_m * (l - la - p.l0_m - p.c_m);
    let dd_la = if s1 == 0.0 {
        0.0
    } else {
        (spring - p.b1_n_s_per_m * dla + p.gamma_n_per_a * i - p.f1_n * s1) / p.me_kg
    };
    let dd_l = if s2 == 0.0 {
        0.0
    } else {
        (-spring - p.b2_n_s_per_m * dl - p.ms_kg * p.g_m_per_s2 - p.f2_n * s2) / p.ms_kg
    };
    [dla, dl, dd_la, dd_l, omega * (u - i)]
}
