//! The hopperd process around the library: command line, setup, the RT thread's loop, the I/O
//! thread that publishes for it. The plumbing every hopper process shares (RT setup, clock,
//! signals, systemd watchdog, exit codes) is the `proc-rt` crate's. `src/bin/hopperd.rs` calls
//! [`run::main`].

pub mod accounting;
pub mod doorbell;
pub mod drives;
pub mod io_thread;
pub mod options;
pub mod outlet;
pub mod rt_loop;
pub mod run;
pub mod setup;
