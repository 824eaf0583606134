//! Starts the stack (hopper-sim, hopper-planner, hopperd) as child processes that cannot outlive
//! their parent, and collects the hops they make over iceoryx2. Used by `hopper run` and by the
//! multi-process tests in `tests/`. Each child is a `proc_rt::child::ChildProcess` (own process
//! group, PR_SET_PDEATHSIG, SIGTERM then SIGKILL, output collected).
//!
//! - [`arming`]: what the kernel says a bus is, and what a real bus may get (no simulator, no
//!   `--allow-non-rt`, `--arm` only on a person's intent);
//! - [`binaries`]: where the executables are found, and the command that builds them;
//! - [`hops`]: plans, stances and apexes joined into hop records, AE as the in-process study;
//! - [`collector`]: the launcher's iceoryx2 subscribers feeding the hop book;
//! - [`config`]: a relaxed daemon config for machines that stall;
//! - [`stack`]: start the three, wait for hops, stop, and the run's report.

pub mod arming;
pub mod binaries;
pub mod collector;
pub mod config;
pub mod hops;
pub mod stack;

pub use binaries::Binaries;
pub use stack::{Stack, StackReport, StackSpec, Timing};

/// Hides iceoryx2's warnings (e.g. "no config file was loaded", expected here) unless
/// `IOX2_LOG_LEVEL` asks for them. Process-wide: for programs and tests, not libraries.
pub fn quiet_ipc_logs() {
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
}
