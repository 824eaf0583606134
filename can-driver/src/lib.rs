//! CanBus trait, transports and the CANSimple codec.
//!
//! - [`CanBus`]: one node on a CAN bus; [`open_bus`] opens `can0`/`vcan0` (SocketCAN) or
//!   `shm:<name>` (shared memory between processes) from the name in config or on the command line.
//! - [`cansimple`]: ODrive's CANSimple messages, unit conversion and the node map.
//! - [`candump`]: can-utils' candump log format, both ways.
//! - [`link_kind`]: what kind of interface a SocketCAN name is (`vcan`, `can`, …), asked of the
//!   kernel; [`link_settings`]: its bitrate, restart-ms and controller state; [`bus_kind`]:
//!   whether a bus is a real one (drives on it) or a simulated one.
//! - [`calibration`]: the robot's encoder offsets and signs as `hopper calibrate` measured them.

pub mod bus;
pub mod bus_kind;
pub mod calibration;
pub mod candump;
pub mod cansimple;
pub mod frame;
pub mod layout;
pub mod link_kind;
pub mod link_settings;
pub mod shm;
#[cfg(target_os = "linux")]
pub mod socketcan_bus;
pub mod spec;
pub mod units;

pub use bus::{BusError, BusErrorKind, BusEvent, BusStats, CanBus};
pub use frame::{CanFrame, FrameBatch, FrameError};
pub use spec::{BusSpec, open_bus};
