//! SocketCAN backend (`can0`, `vcan0`, any CAN interface) through the `socketcan` crate.
//!
//! Error frames are switched on (all classes) and come out as `BusEvent::Error`/`BusOff`.
//! The socket is non-blocking; `recv_timeout` waits with `poll(2)`.

use crate::bus::{BusError, BusEvent, BusStats, CanBus, classify};
use crate::frame::CanFrame;
use socketcan::frame::can_frame_default;
use socketcan::{CanSocket, Socket, SocketOptions};
use std::io::{self, ErrorKind};
use std::os::fd::AsRawFd;
use std::time::{Duration, Instant};

/// All error classes (linux/can/error.h `CAN_ERR_MASK`).
const ERR_MASK_ALL: u32 = 0x1FFF_FFFF;

/// A node on a SocketCAN interface.
pub struct SocketCanBus {
    iface: String,
    socket: CanSocket,
    stats: BusStats,
}

/// Whether this kernel has AF_CAN at all; distinguishes "no CAN here" from "no such interface".
pub fn kernel_has_can() -> Result<(), io::Error> {
    // SAFETY: plain socket(2) call; the descriptor is closed right away.
    let fd = unsafe { libc::socket(libc::AF_CAN, libc::SOCK_RAW, libc::CAN_RAW) };
    if fd < 0 {
        return Err(io::Error::last_os_error());
    }
    // SAFETY: `fd` is a descriptor we own.
    unsafe { libc::close(fd) };
    Ok(())
}

impl SocketCanBus {
    /// Opens a raw CAN socket on `iface` with error frames enabled.
    pub fn open(iface: &str) -> Result<Self, BusError> {
        kernel_has_can().map_err(BusError::NoCanSupport)?;
        let socket = CanSocket::open(iface).map_err(|source| match source.raw_os_error() {
            Some(libc::ENODEV) | Some(libc::ENXIO) => BusError::NoSuchInterface {
                iface: iface.to_string(),
                source,
            },
            Some(libc::EAFNOSUPPORT) => BusError::NoCanSupport(source),
            _ => io_err(iface, "opening the socket", source),
        })?;
        socket
            .set_error_filter(ERR_MASK_ALL)
            .map_err(|e| io_err(iface, "enabling error frames", e))?;
        socket
            .set_nonblocking(true)
            .map_err(|e| io_err(iface, "making the socket non-blocking", e))?;
        Ok(Self {
            iface: iface.to_string(),
            socket,
            stats: BusStats::default(),
        })
    }

    fn read_one(&mut self) -> Result<Option<BusEvent>, BusError> {
        let raw = match self.socket.read_raw_frame() {
            Ok(raw) => raw,
            Err(e) if e.kind() == ErrorKind::WouldBlock => return Ok(None),
            Err(e) if e.kind() == ErrorKind::Interrupted => return Ok(None),
            Err(e) => return Err(io_err(&self.iface, "reading a frame", e)),
        };
        let Ok(frame) = CanFrame::from_raw(raw.can_id, usize::from(raw.can_dlc), &raw.data) else {
            self.stats.malformed += 1;
            return Ok(None);
        };
        let event = classify(frame);
        self.stats.count_received(&event);
        Ok(Some(event))
    }

    /// Waits until the socket is readable or `timeout` passed; true when readable.
    fn wait_readable(&self, timeout: Duration) -> Result<bool, BusError> {
        let mut pfd = libc::pollfd {
            fd: self.socket.as_raw_fd(),
            events: libc::POLLIN,
            revents: 0,
        };
        // Round up so a sub-millisecond wait does not become a busy loop.
        let ms = timeout.as_micros().div_ceil(1000).min(i32::MAX as u128) as i32;
        // SAFETY: one valid pollfd, count 1.
        let n = unsafe { libc::poll(&mut pfd, 1, ms) };
        if n < 0 {
            let e = io::Error::last_os_error();
            if e.kind() == ErrorKind::Interrupted {
                return Ok(false);
            }
            return Err(io_err(&self.iface, "poll", e));
        }
        Ok(n > 0)
    }
}

fn io_err(iface: &str, op: &'static str, source: io::Error) -> BusError {
    BusError::Io {
        iface: iface.to_string(),
        op,
        source,
    }
}

impl CanBus for SocketCanBus {
    fn send(&mut self, frame: &CanFrame) -> Result<(), BusError> {
        let mut raw = can_frame_default();
        raw.can_id = frame.id_word();
        raw.can_dlc = frame.len() as u8;
        raw.data = *frame.raw_data();
        self.socket
            .write_frame(&socketcan::CanFrame::from(raw))
            .map_err(|e| io_err(&self.iface, "sending a frame", e))?;
        self.stats.tx_frames += 1;
        Ok(())
    }

    fn try_recv(&mut self) -> Result<Option<BusEvent>, BusError> {
        self.read_one()
    }

    fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<BusEvent>, BusError> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(event) = self.read_one()? {
                return Ok(Some(event));
            }
            let Some(left) = crate::bus::remaining(deadline) else {
                return Ok(None);
            };
            self.wait_readable(left)?;
        }
    }

    fn stats(&self) -> BusStats {
        self.stats
    }

    fn name(&self) -> &str {
        &self.iface
    }
}
