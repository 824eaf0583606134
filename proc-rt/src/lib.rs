//! The process plumbing the hopper programs share, below every domain crate (it knows nothing of
//! the robot, the bus or the IPC):
//!
//! - [`rt`]: the real-time thread (pinning, SCHED_FIFO, mlockall, pre-faulted stack), the
//!   absolute-deadline clock and the wake-up latency histogram;
//! - [`signals`]: SIGINT/SIGTERM → a stop flag the loops read;
//! - [`watchdog`]: systemd READY=1 / WATCHDOG=1 while a loop advances;
//! - [`exit`]: a failure and its exit code (2 bad input, 1 runtime);
//! - [`args`]: the options the helper processes share (`--stats-json`, `--rt-priority`);
//! - [`child`]: a child process that cannot outlive its parent, its output collected (the
//!   launcher's children and the test crates' ones);
//! - [`testing`]: what the test crates share besides [`child`] (unique names, a child without RT
//!   rights).
//!
//! Used by hopperd (daemon), hopper-planner (planner), hopper-sim (plant-sim), the launcher and
//! the `hopper` tools. See README.md and README-rt.md.
#![deny(clippy::unwrap_used, clippy::expect_used)]

pub mod args;
pub mod child;
pub mod exit;
pub mod lock;
pub mod rt;
pub mod signals;
pub mod testing;
pub mod watchdog;
