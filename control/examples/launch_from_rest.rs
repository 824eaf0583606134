//! How high one constant-current stance launches Hopper C from rest on its foot: the figures
//! behind docs/hardware.md's note on bring-up from standstill (not built yet).
//!
//! At rest the body's weight compresses the spring past its pre-load:
//! δ = (ms·g − k·c) / k. From [La, L, L̇a, L̇] = [0, L0 − δ, 0, 0] on flat ground, the analytic
//! stance solution (the FF planner's own) gives the next apex for each current.
//!
//! `cargo run -p control --example launch_from_rest`

use control::HopperConfig;
use control::ff::{FfPlanner, SearchMethod};
use control::stance_state::StanceState;

fn main() {
    let cfg = HopperConfig::HOPPER_C;
    let p = cfg.model;
    let delta_m = (p.ms_kg * p.g_m_per_s2 - p.k_n_per_m * p.c_m) / p.k_n_per_m;
    let Ok(ff) = FfPlanner::new(&p, cfg.limits, SearchMethod::Illinois) else {
        eprintln!("launch_from_rest: the embedded Hopper C config does not build a planner");
        std::process::exit(1);
    };
    let rest = StanceState {
        la_m: 0.0,
        l_m: p.l0_m - delta_m,
        dla_m_per_s: 0.0,
        dl_m_per_s: 0.0,
    };
    println!(
        "Hopper C at rest: static compression {:.2} mm (L = {:.4} m); next apex for a constant current:",
        1e3 * delta_m,
        rest.l_m
    );
    for u_a in [0.0, 1.0, 1.5, 2.0, 4.0, 6.0, 10.0, 15.0, 20.0] {
        match ff.apex_for(&rest, 0.0, u_a) {
            Ok(apex_m) => println!(
                "  u {u_a:5.1} A: apex {apex_m:.4} m (clearance {:5.1} mm)",
                1e3 * (apex_m - p.l0_m)
            ),
            Err(e) => println!("  u {u_a:5.1} A: {e}"),
        }
    }
}
