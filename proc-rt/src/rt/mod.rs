//! The real-time primitives (hopperd's loop thread, and hopper-planner's and hopper-sim's
//! SCHED_FIFO): putting the loop thread under SCHED_FIFO on a pinned core
//! with locked memory ([`setup`]), sleeping to absolute CLOCK_MONOTONIC deadlines with deadline-miss
//! accounting ([`clock`]) and the fixed wake-up latency histogram ([`histogram`]). See
//! `proc-rt/README-rt.md` for the policies and the measured figures.

pub mod clock;
pub mod histogram;
pub mod setup;
