//! The hopper plant, integrated numerically: hybrid dynamics with stick-slip friction, stops,
//! touchdown and lift-off maps, flight, and terrain, for the 1D robot and the planar one (the
//! 1D robot plus the leg angle and the forward travel). It shares no solver code with
//! `control::stance`, so that the two check each other.
//!
//! - [`Plant`]: either robot in closed-loop use, one stepping loop; [`closed_loop`]: the
//!   in-process closed loop over either robot;
//! - `dynamics` (the 1D robot's field) and [`planar`] (the planar robot's), each a
//!   `hybrid::HybridField`: the equations of one smooth mode and the jump maps; the mode rules
//!   they share are `dynamics::ModeField`'s, the event search `integrator`'s;
//! - [`realism`]: the robot as it is around the plant (the drive's current loop, sensing, the
//!   bus's timing, the mechanics off nominal), from a profile file;
//! - [`simulate_stance`] and [`hop`]: one-stance and one-hop maps of the 1D robot, to compare with
//!   the analytic solution; [`emulator`]: hopper-sim's CAN nodes around the plant.
//!
//! Each smooth mode is integrated with fixed-step RK4 (`DEFAULT_STEP_S`); mode switches are
//! located by bisection on re-integration from the step start (to 1e-14 s) and the jump maps of
//! docs/hopper-model.md §2 applied there. Results are deterministic: the same inputs give bit-identical output.

pub mod closed_loop;
mod dynamics;
pub mod emulator;
pub mod energy;
pub mod error;
mod ground;
mod hop;
mod hybrid;
mod integrator;
pub mod modes;
pub mod planar;
mod planar_ground;
mod plant;
pub mod realism;
mod run_result;
mod stance_sim;
pub mod terrain;

pub use dynamics::validate_params;
pub use energy::EnergyAccount;
pub use error::PlantError;
pub use ground::{FloorState, GroundContact};
pub use hop::{HopResult, hop, hop_with_step};
pub use hybrid::{DEFAULT_STEP_S, ROD_STOP_REST_RISE_M};
pub use modes::{CarriageFriction, CarriageMode, LegMode, ModesSeen, Phase, stance_label};
pub use planar::{FALLEN_LEG_RAD, PlanarStart};
pub use plant::{
    EVENT_BUDGET_PER_MS, MAX_EVENTS_PER_STEP, Plant, PlantEvent, PlantState, StepReport,
    event_budget,
};
pub use stance_sim::{
    MIN_RECORD_DT_S, NumericStance, STANCE_TIME_LIMIT_S, StanceSample, simulate_stance,
    simulate_stance_with_step,
};
pub use terrain::Terrain;
