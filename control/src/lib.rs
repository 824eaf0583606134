//! Pure maths of the hopper, no I/O: parameters, the analytic stance solution, energy bookkeeping,
//! the feed-forward search and Extended Feedback Linearization.

pub mod params;

pub use params::{CurrentLimits, EflParams, HopperConfig, ModelParams, RobustnessGrid, SimParams};
