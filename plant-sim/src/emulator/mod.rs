//! hopper-sim's drive emulator: the robot's CAN nodes (actuator drive, leg encoder, body
//! encoder) speaking ODrive CANSimple around the numerical plant.
//!
//! - [`drive`]: one axis's state machine (axis state, errors, torque, watchdog);
//! - [`nodes`]: all nodes and the plant, frame in, the plant's tick, on simulated time;
//! - [`send`]: what the nodes send each tick (estimates, Iq, heartbeats) into an [`Outbox`];
//! - [`inject`]: faults the robot can be told to have at a simulated time (`--inject`);
//! - [`mounting`]: encoders mounted otherwise than the layout says (`--offset-error-m`,
//!   `--flip-sign`), the robot before its calibration;
//! - [`stats`]: what a run counts (every received frame applied or rejected for one reason);
//! - [`clock`]: the real-time pacing (absolute 1 ms deadlines).

pub mod clock;
pub mod drive;
pub mod inject;
pub mod mounting;
pub mod nodes;
pub mod send;
pub mod stats;
#[cfg(test)]
mod test_rig;

pub use drive::{AxisState, Drive, DriveRefusal};
pub use inject::{InjectKind, Injection};
pub use nodes::{Emulator, EmulatorConfig, EmulatorError, Handled};
pub use send::{OUTBOX_CAPACITY, Outbox};
pub use stats::{EmulatorStats, Rejections};
