//! The planar (2D) hopper of the paper's Section V, body locked by the boom: the parameters, the
//! equations of motion as pure functions, the touchdown and lift-off maps, the energy, the
//! flight leg-angle law (eq. 17 with partial feedback linearisation) and the energy-offset
//! correction of eqs. (18)–(21). The derivation is in `docs/model-2d.md`.
//!
//! Coordinates (SI, world frame, x forward, y up): the hip (x, y); the leg angle θ of the
//! foot→hip vector from the vertical, positive when the hip is ahead of the foot, so that the
//! hip is at `foot + L·(sin θ, cos θ)`; the leg length L (foot to hip) and the carriage La of the
//! 1D model. With θ ≡ 0 every equation here is the 1D equation of docs/hopper-model.md §2.

pub mod controller;
pub mod correction;
pub mod dynamics;
pub mod leg_angle;
pub mod params;

pub use dynamics::{FlightState, StanceState2d};
pub use params::{FlightGains, LegParams, PlanarParams};
