//! hopperd, the real-time control daemon, as a library: what it computes each cycle, without I/O
//! (the estimator, the phase machine, the safety checks and the per-cycle step [`cycle::Cycle`]
//! that ties them together, for either robot), and [`service`], the process around them (its RT
//! thread drains the bus, calls [`cycle::Cycle::step`] and sends what it returns; its I/O thread
//! publishes). Its config is the `stack-config` crate's (one loader for every process); the
//! process plumbing shared with the other hopper programs (RT setup, clock, signals, watchdog,
//! exit codes) is in the `proc-rt` crate; the controllers and the plan table are `control`'s.
#![deny(clippy::unwrap_used, clippy::expect_used)]

pub mod cycle;
pub mod estimator;
pub mod landing;
pub mod observing;
pub mod phase;
pub mod safety;
pub mod service;
pub mod supervision;
