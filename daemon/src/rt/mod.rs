//! The real-time primitives of hopperd: putting the loop thread under SCHED_FIFO on a pinned core
//! with locked memory ([`setup`]), sleeping to absolute CLOCK_MONOTONIC deadlines with deadline-miss
//! accounting ([`clock`]) and the fixed wake-up latency histogram ([`histogram`]). See
//! `daemon/README-rt.md` for the policies and the measured figures.

pub mod clock;
pub mod histogram;
pub mod setup;
