//! hopper-sim's drive emulator: the robot's CAN nodes (actuator drive, leg encoder, body
//! encoder) speaking ODrive CANSimple around the numerical plant.
//!
//! - [`drive`]: one axis's state machine (axis state, errors, torque, watchdog);
//! - [`nodes`]: all nodes and the plant, frame in, frames out, on simulated time;
//! - [`stats`]: what a run counts (every received frame applied or rejected for one reason);
//! - [`clock`]: the real-time pacing (absolute 1 ms deadlines).

pub mod clock;
pub mod drive;
pub mod nodes;
pub mod stats;

pub use drive::{AxisState, Drive, DriveRefusal};
pub use nodes::{Emulator, EmulatorConfig, EmulatorError, Handled, Outbox};
pub use stats::{EmulatorStats, Rejections};
