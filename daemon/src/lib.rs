//! hopperd's library: the daemon config, the estimator, the phase machine, the safety checks, the
//! plan reference and the per-cycle step that ties them together. No I/O here: the real-time
//! thread (a later step) drains the bus, calls [`cycle::Cycle::step`] and sends what it returns.
#![deny(clippy::unwrap_used, clippy::expect_used)]

pub mod config;
pub mod cycle;
pub mod estimator;
pub mod phase;
pub mod reference;
pub mod rt;
pub mod safety;
pub mod service;
