//! One whole hop integrated numerically: fall from an apex, stance at constant current, flight
//! to the next apex.

use control::ModelParams;

use crate::dynamics::validate_params;
use crate::error::{PlantError, check_input};
use crate::hybrid::{DEFAULT_STEP_S, Fired, Hybrid1d};
use crate::modes::Phase;
use crate::stance_sim::{NumericStance, run_stance};

/// The outcome of one numerical hop.
#[derive(Debug, Clone, PartialEq)]
pub struct HopResult {
    /// L̇ when the rod hits its stop (before the momentum map).
    pub liftoff_velocity_m_s: f64,
    pub stance_time_s: f64,
    /// World-frame hip height at the top of the following flight.
    pub next_apex_m: f64,
    pub la_max_m: f64,
    pub mode_changes: usize,
    /// The touchdown state [La, L, L̇a, L̇] the fall produced.
    pub touchdown: [f64; 4],
    /// The stance in detail (modes, lift-off state).
    pub stance: NumericStance,
    /// max |total energy − its apex value| over the whole hop, in joules.
    pub energy_drift_j: f64,
}

/// Falls from `apex_m` (hip height, at rest, carriage home, u = 0) onto `ground_m`, holds `u_a`
/// from touchdown to lift-off, and flies with u = 0 to the next apex. All numerical.
pub fn hop(
    params: &ModelParams,
    apex_m: f64,
    ground_m: f64,
    u_a: f64,
) -> Result<HopResult, PlantError> {
    hop_with_step(params, apex_m, ground_m, u_a, DEFAULT_STEP_S)
}

/// `hop` with an explicit internal RK4 step.
pub fn hop_with_step(
    params: &ModelParams,
    apex_m: f64,
    ground_m: f64,
    u_a: f64,
    step_s: f64,
) -> Result<HopResult, PlantError> {
    validate_params(params)?;
    check_input("ground_m", ground_m, true, "must be finite")?;
    let clears = apex_m > ground_m + params.l0_m;
    check_input("apex_m", apex_m, clears, "must be above ground_m + l0_m")?;
    check_input("u_a", u_a, true, "must be finite")?;
    check_input("step_s", step_s, step_s > 0.0, "must be finite and > 0")?;

    let mut sim = Hybrid1d::at_apex(*params, apex_m, ground_m, step_s);
    let e0 = sim.energy().total_j();
    let mut drift = 0.0f64;
    // Falling takes sqrt(2h/g); twice that plus a second is a safe bound for the loop.
    let fall_limit_s = 2.0 * (2.0 * (apex_m - ground_m) / params.g_m_per_s2).sqrt() + 1.0;
    while sim.field.mode.phase == Phase::Flight && sim.t_s < fall_limit_s {
        sim.step_until(fall_limit_s);
        drift = drift.max((sim.energy().total_j() - e0).abs());
    }
    sim.set_current(u_a);
    let touchdown = Hybrid1d::stance_vector(&sim.field, &sim.x);
    let stance = run_stance(&mut sim, None, e0)?;
    sim.set_current(0.0);
    let next_apex_m = fly_to_apex(&mut sim, e0, &mut drift);
    Ok(HopResult {
        liftoff_velocity_m_s: stance.liftoff[3],
        stance_time_s: stance.stance_time_s,
        next_apex_m,
        la_max_m: stance.la_max_m,
        mode_changes: stance.mode_changes,
        touchdown,
        energy_drift_j: drift.max(stance.energy_drift_j),
        stance,
    })
}

/// Flies from just after lift-off to the apex; returns its height.
fn fly_to_apex(sim: &mut Hybrid1d, e0: f64, drift: &mut f64) -> f64 {
    // Rising at v takes v/g; the loop ends at the apex event well before this bound.
    let v = sim.x[crate::dynamics::DY].max(0.0);
    let t_limit = sim.t_s + 2.0 * v / sim.field.p.g_m_per_s2 + 1.0;
    while sim.t_s < t_limit {
        let taken = sim.step_until(t_limit);
        *drift = drift.max((sim.energy().total_j() - e0).abs());
        if let Some(Fired::Apex { height_m }) = taken.fired {
            return height_m;
        }
    }
    sim.x[crate::dynamics::Y]
}
