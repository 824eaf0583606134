//! The hopperd process around the library: command line, setup, the RT thread's loop, the I/O
//! thread that publishes for it, systemd notification, signals. `src/bin/hopperd.rs` calls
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
pub mod signals;
pub mod watchdog;
