//! Pure maths of the hopper, no I/O: parameters, the analytic stance solution, energy bookkeeping,
//! the feed-forward search and Extended Feedback Linearization, and the stance reference as the
//! table hopper/plan carries (`plan_table`: the payload type only, no channel).

pub mod apex_trim;
pub mod carriage_sim;
pub mod config;
pub mod controller;
pub mod current_loop;
pub mod efl;
pub mod energy;
pub mod ff;
pub mod flight;
pub mod footing;
pub mod gains;
pub mod identified;
pub mod identify;
pub mod launch;
pub mod observer;
pub mod observer_noise;
pub mod params;
pub mod plan_table;
pub mod planar;
pub mod reach;
pub mod receding;
pub mod stance;
pub mod stance_state;

pub use params::{
    CurrentLimits, EflParams, HopperConfig, ModelParams, PlanarParts, RobustnessGrid, SimParams,
};
