//! hopper-planner: listens to hopper/state and hopper/events, solves the feed-forward for each
//! stance with the analytic stance solution and publishes the plan on hopper/plan.
//!
//! The library is the planner without its ports, so it can be tested on scripts:
//! - [`config`]: period and believed model from hopperd.toml;
//! - [`tracker`]: which state sample is a touchdown to plan from;
//! - [`solve`]: the FF solve and the plan table for one stance;
//! - [`footing`]: the ground a stance is planned on, the foot's sink into the floor learned;
//! - [`trim`]: the apex a stance is aimed at, the apexes' systematic miss learned;
//! - [`online_model`]: the belief of γ, b1, f1 and its online estimate (hopper/model);
//! - [`persist`]: the saved estimate (`identified.toml` in the state directory);
//! - [`core`]: samples in, plans out, counted;
//! - [`stats`]: the counters and the `--stats-json` line.

pub mod config;
pub mod core;
pub mod footing;
pub mod online_model;
pub mod persist;
pub mod solve;
pub mod stats;
pub mod tracker;
pub mod trim;
