//! The `CanBus` trait every transport implements, its events, counters and errors.

use crate::frame::CanFrame;
use std::time::Duration;
use thiserror::Error;

/// A node on a CAN bus. Code above this trait never knows which transport carries the frames.
///
/// `send` and the receive calls do not allocate once the bus is open (the real-time loop relies
/// on it; the shm backend has a counting-allocator test).
pub trait CanBus: Send {
    /// Queue one frame for transmission.
    fn send(&mut self, frame: &CanFrame) -> Result<(), BusError>;
    /// Wait up to `timeout` for the next event; `Ok(None)` when none came.
    fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<BusEvent>, BusError>;
    /// The next event if one is waiting, without blocking.
    fn try_recv(&mut self) -> Result<Option<BusEvent>, BusError>;
    /// Counters since the bus was opened.
    fn stats(&self) -> BusStats;
    /// The bus as named on the command line (`vcan0`, `shm:hopper`).
    fn name(&self) -> &str;
}

/// What a receive yields: a frame, or what the controller said about the bus.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BusEvent {
    /// A data or remote frame from another node.
    Frame(CanFrame),
    /// An error frame: its main class, and the raw frame so a capture can keep it.
    Error { kind: BusErrorKind, frame: CanFrame },
    /// The controller went bus-off (it stops sending until restarted).
    BusOff { frame: CanFrame },
}

/// The main class of an error frame (Linux `CAN_ERR_*` classes; the first one set, in this order).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BusErrorKind {
    TxTimeout,
    LostArbitration,
    /// Controller problems, `data[1]`: overflow, warning and passive levels.
    Controller(u8),
    /// Protocol violation: type `data[2]`, location `data[3]`.
    Protocol {
        kind: u8,
        location: u8,
    },
    Transceiver(u8),
    NoAck,
    BusError,
    Restarted,
    /// Only the error-counter bit or an unknown class was set.
    Other(u32),
}

/// Linux error classes (linux/can/error.h), kept here so the mapping works on every backend.
mod err_class {
    pub const TX_TIMEOUT: u32 = 0x001;
    pub const LOSTARB: u32 = 0x002;
    pub const CRTL: u32 = 0x004;
    pub const PROT: u32 = 0x008;
    pub const TRX: u32 = 0x010;
    pub const ACK: u32 = 0x020;
    pub const BUSOFF: u32 = 0x040;
    pub const BUSERROR: u32 = 0x080;
    pub const RESTARTED: u32 = 0x100;
}

/// Turns a received frame into an event: error frames are classified, the rest pass through.
pub fn classify(frame: CanFrame) -> BusEvent {
    if !frame.is_error() {
        return BusEvent::Frame(frame);
    }
    let class = frame.id();
    let d = frame.raw_data();
    if class & err_class::BUSOFF != 0 {
        return BusEvent::BusOff { frame };
    }
    let kind = if class & err_class::TX_TIMEOUT != 0 {
        BusErrorKind::TxTimeout
    } else if class & err_class::LOSTARB != 0 {
        BusErrorKind::LostArbitration
    } else if class & err_class::CRTL != 0 {
        BusErrorKind::Controller(d[1])
    } else if class & err_class::PROT != 0 {
        BusErrorKind::Protocol {
            kind: d[2],
            location: d[3],
        }
    } else if class & err_class::TRX != 0 {
        BusErrorKind::Transceiver(d[4])
    } else if class & err_class::ACK != 0 {
        BusErrorKind::NoAck
    } else if class & err_class::BUSERROR != 0 {
        BusErrorKind::BusError
    } else if class & err_class::RESTARTED != 0 {
        BusErrorKind::Restarted
    } else {
        BusErrorKind::Other(class)
    };
    BusEvent::Error { kind, frame }
}

impl BusEvent {
    /// The frame behind the event (for capture).
    pub fn frame(&self) -> &CanFrame {
        match self {
            BusEvent::Frame(f)
            | BusEvent::Error { frame: f, .. }
            | BusEvent::BusOff { frame: f } => f,
        }
    }
}

/// Counters of one node's view of the bus.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BusStats {
    /// Frames this node sent.
    pub tx_frames: u64,
    /// Data and remote frames received from other nodes.
    pub rx_frames: u64,
    /// Frames another node sent that this node never saw (a full receive queue), as far as known.
    pub lost_frames: u64,
    /// Error frames received (bus-off included).
    pub error_frames: u64,
    /// Bus-off events received.
    pub bus_off_events: u64,
    /// Received records that were not a valid classic CAN frame (shm: a corrupted slot).
    pub malformed: u64,
}

impl BusStats {
    /// Counts one received event: every backend classifies what it reads the same way.
    pub fn count_received(&mut self, event: &BusEvent) {
        match event {
            BusEvent::Frame(_) => self.rx_frames += 1,
            BusEvent::Error { .. } => self.error_frames += 1,
            BusEvent::BusOff { .. } => {
                self.error_frames += 1;
                self.bus_off_events += 1;
            }
        }
    }
}

/// Why a bus could not be opened or used.
#[derive(Debug, Error)]
pub enum BusError {
    #[error("bad bus name {spec:?}: {reason}")]
    BadSpec { spec: String, reason: String },
    #[error(
        "no CAN support in this kernel (socket(AF_CAN) failed: {0}); use a shared-memory bus such as `shm:hopper`, or a kernel with the can/can-raw/vcan modules"
    )]
    NoCanSupport(std::io::Error),
    #[error("CAN interface {iface:?} does not exist or is down: {source}")]
    NoSuchInterface {
        iface: String,
        source: std::io::Error,
    },
    #[error("CAN interface {iface:?}: {op} failed: {source}")]
    Io {
        iface: String,
        op: &'static str,
        source: std::io::Error,
    },
    #[error("shared-memory bus {name:?}: {op} failed: {detail}")]
    Shm {
        name: String,
        op: &'static str,
        detail: String,
    },
    #[error("bus {0:?} is not available on this platform")]
    Unsupported(String),
}

/// Receive-wait helper shared by the backends: how long is left until `deadline`.
pub(crate) fn remaining(deadline: std::time::Instant) -> Option<Duration> {
    deadline
        .checked_duration_since(std::time::Instant::now())
        .filter(|d| !d.is_zero())
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)
mod tests {
    use super::*;

    #[test]
    fn error_frames_are_classified_and_data_frames_pass_through() {
        let data = CanFrame::new(0x10, &[1]).unwrap();
        assert_eq!(classify(data), BusEvent::Frame(data));
        let off = CanFrame::new_error(err_class::BUSOFF | err_class::CRTL, &[0; 8]).unwrap();
        assert_eq!(classify(off), BusEvent::BusOff { frame: off });
        let crtl = CanFrame::new_error(err_class::CRTL, &[0, 0x10, 0, 0, 0, 0, 0, 0]).unwrap();
        assert_eq!(
            classify(crtl),
            BusEvent::Error {
                kind: BusErrorKind::Controller(0x10),
                frame: crtl
            }
        );
        let prot = CanFrame::new_error(err_class::PROT, &[0, 0, 0x04, 0x0F, 0, 0, 0, 0]).unwrap();
        assert_eq!(
            classify(prot),
            BusEvent::Error {
                kind: BusErrorKind::Protocol {
                    kind: 0x04,
                    location: 0x0F
                },
                frame: prot
            }
        );
        let other = CanFrame::new_error(0x200, &[]).unwrap();
        assert!(matches!(
            classify(other),
            BusEvent::Error {
                kind: BusErrorKind::Other(0x200),
                ..
            }
        ));
    }
}
