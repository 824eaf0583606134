//! Whether a bus is the robot's: the kind of bus asked of the kernel ([`crate::link_kind`]),
//! never read from its name. `shm:` buses and `vcan` interfaces carry only software; every other
//! SocketCAN interface (`can`, `vxcan`, `slcan`, one whose kind the kernel does not tell) may have
//! drives on it and is a **real bus**. The launcher (`launcher::arming`) decides from it what a
//! stack may do there; hopperd arms a real bus only with a calibration file.

use std::io;

/// What the kernel says the bus is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum BusKind {
    /// `shm:<name>`: processes on this machine.
    SharedMemory,
    /// A `vcan` interface.
    Virtual,
    /// Any other SocketCAN interface; `why` says what the kernel answered.
    Real { why: String },
}

impl BusKind {
    pub fn is_real(&self) -> bool {
        matches!(self, BusKind::Real { .. })
    }
}

/// Why a bus could not be classified (the interface does not exist, or the name is bad).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum BusKindError {
    #[error("--bus {spec}: {reason}")]
    BadSpec { spec: String, reason: String },
    #[error("--bus {iface}: there is no such network interface (`ip link show` lists them)")]
    NoInterface { iface: String },
}

/// The kind of bus `spec` names, from `query` (the kernel's link kind of an interface).
/// A query that fails for another reason than a missing interface makes the bus real: when the
/// kernel cannot say, the bus is treated as the one with drives on it.
pub fn bus_kind(
    spec: &str,
    query: &dyn Fn(&str) -> io::Result<Option<String>>,
) -> Result<BusKind, BusKindError> {
    let parsed = spec
        .parse::<crate::BusSpec>()
        .map_err(|e| BusKindError::BadSpec {
            spec: spec.to_string(),
            reason: e.to_string(),
        })?;
    let iface = match parsed {
        crate::BusSpec::Shm(_) => return Ok(BusKind::SharedMemory),
        crate::BusSpec::SocketCan(iface) => iface,
    };
    match query(&iface) {
        Ok(Some(k)) if k == "vcan" => Ok(BusKind::Virtual),
        Ok(Some(k)) => Ok(BusKind::Real {
            why: format!("the kernel reports {iface} as a {k:?} interface, not vcan"),
        }),
        Ok(None) => Ok(BusKind::Real {
            why: format!("the kernel reports no link kind for {iface}"),
        }),
        Err(e) if e.kind() == io::ErrorKind::NotFound || e.raw_os_error() == Some(ENODEV) => {
            Err(BusKindError::NoInterface { iface })
        }
        Err(e) => Ok(BusKind::Real {
            why: format!("the kernel could not be asked what {iface} is ({e})"),
        }),
    }
}

/// Linux's ENODEV (asm-generic/errno-base.h), the errno rtnetlink gives for a vanished index.
const ENODEV: i32 = 19;

/// The kind of bus `spec` names, asked of this machine's kernel.
pub fn kernel_bus_kind(spec: &str) -> Result<BusKind, BusKindError> {
    bus_kind(spec, &crate::link_kind::link_kind)
}
