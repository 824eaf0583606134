//! The planar (2D) hopper plant of the paper's Section V, body locked: the hip (x, y), the leg
//! angle θ, the leg length L and the carriage La, integrated numerically with the 1D plant's
//! scheme and event machinery (`integrator::rk4_step`, bisection to 1e-14 s, the same modes and
//! guards), on the equations of `control::planar::dynamics` (derived in docs/model-2d.md).
//! With θ ≡ 0 it takes the 1D plant's steps exactly (a test compares the two).

pub mod closed_loop;
mod field;
mod hybrid;
mod plant;

pub use plant::{
    FALLEN_LEG_RAD, PlanarEnergy, PlanarPlant, PlanarReport, PlanarStart, PlanarState,
};
