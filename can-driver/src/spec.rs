//! Naming a bus: `can0`, `vcan0` (SocketCAN) or `shm:<name>` (shared memory), and opening it.

use crate::bus::{BusError, CanBus};
use std::fmt;
use std::str::FromStr;

/// Longest Linux interface name (IFNAMSIZ − 1).
const MAX_IFACE_LEN: usize = 15;
/// Longest shm bus name; it becomes part of iceoryx2 service names.
const MAX_SHM_NAME_LEN: usize = 64;

/// Which transport and which bus.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum BusSpec {
    /// A SocketCAN interface (`can0`, `vcan0`, any valid interface name).
    SocketCan(String),
    /// A shared-memory bus among processes on this machine.
    Shm(String),
}

impl FromStr for BusSpec {
    type Err = BusError;

    fn from_str(spec: &str) -> Result<Self, Self::Err> {
        let bad = |reason: &str| BusError::BadSpec {
            spec: spec.to_string(),
            reason: reason.to_string(),
        };
        if let Some(name) = spec.strip_prefix("shm:") {
            validate_shm_name(name).map_err(bad)?;
            return Ok(BusSpec::Shm(name.to_string()));
        }
        validate_iface(spec).map_err(bad)?;
        Ok(BusSpec::SocketCan(spec.to_string()))
    }
}

fn validate_shm_name(name: &str) -> Result<(), &'static str> {
    if name.is_empty() {
        return Err("the shared-memory bus needs a name after `shm:`, e.g. `shm:hopper`");
    }
    if name.len() > MAX_SHM_NAME_LEN {
        return Err("shared-memory bus names are at most 64 characters");
    }
    if !name
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'))
    {
        return Err(
            "shared-memory bus names may hold only ASCII letters, digits, '_', '-' and '.'",
        );
    }
    Ok(())
}

fn validate_iface(name: &str) -> Result<(), &'static str> {
    if name.is_empty() {
        return Err("empty bus name; expected an interface such as `can0`/`vcan0` or `shm:<name>`");
    }
    if name.len() > MAX_IFACE_LEN {
        return Err("interface names are at most 15 characters");
    }
    if name.contains(':') {
        return Err(
            "unknown transport prefix; the only one is `shm:` (SocketCAN takes a bare interface name)",
        );
    }
    if !name
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'))
    {
        return Err("interface names may hold only ASCII letters, digits, '_', '-' and '.'");
    }
    Ok(())
}

impl fmt::Display for BusSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            BusSpec::SocketCan(iface) => f.write_str(iface),
            BusSpec::Shm(name) => write!(f, "shm:{name}"),
        }
    }
}

impl BusSpec {
    /// Open this bus as a new node on it.
    pub fn open(&self) -> Result<Box<dyn CanBus>, BusError> {
        match self {
            BusSpec::Shm(name) => Ok(Box::new(crate::shm::ShmBus::open(name)?)),
            BusSpec::SocketCan(iface) => open_socketcan(iface),
        }
    }

    /// As [`BusSpec::open`], for a node that only listens and must not lose frames while it is
    /// not scheduled (a recorder): on `shm:` a receive queue of
    /// [`MAX_QUEUE_FRAMES`](crate::shm::MAX_QUEUE_FRAMES) frames instead of
    /// [`QUEUE_FRAMES`](crate::shm::QUEUE_FRAMES); SocketCAN's queue is the kernel's socket
    /// buffer, as for every node.
    pub fn open_listener(&self) -> Result<Box<dyn CanBus>, BusError> {
        match self {
            BusSpec::Shm(name) => Ok(Box::new(crate::shm::ShmBus::open_with_queue(
                name,
                crate::shm::MAX_QUEUE_FRAMES,
            )?)),
            BusSpec::SocketCan(iface) => open_socketcan(iface),
        }
    }
}

#[cfg(target_os = "linux")]
fn open_socketcan(iface: &str) -> Result<Box<dyn CanBus>, BusError> {
    Ok(Box::new(crate::socketcan_bus::SocketCanBus::open(iface)?))
}

#[cfg(not(target_os = "linux"))]
fn open_socketcan(iface: &str) -> Result<Box<dyn CanBus>, BusError> {
    Err(BusError::Unsupported(iface.to_string()))
}

/// Parse a bus name and open it: the one call the layers above need.
pub fn open_bus(spec: &str) -> Result<Box<dyn CanBus>, BusError> {
    spec.parse::<BusSpec>()?.open()
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)
mod tests {
    use super::*;

    #[test]
    fn names_parse_to_their_transport() {
        assert_eq!(
            "can0".parse::<BusSpec>().unwrap(),
            BusSpec::SocketCan("can0".into())
        );
        assert_eq!(
            "vcan0".parse::<BusSpec>().unwrap(),
            BusSpec::SocketCan("vcan0".into())
        );
        assert_eq!(
            "shm:hopper".parse::<BusSpec>().unwrap(),
            BusSpec::Shm("hopper".into())
        );
        for s in ["can0", "shm:hopper", "vcan-test.1"] {
            assert_eq!(s.parse::<BusSpec>().unwrap().to_string(), s);
        }
    }

    #[test]
    fn bad_names_are_refused_with_a_reason() {
        for s in [
            "",
            "shm:",
            "shm:a/b",
            "tcp:host",
            "a very long interface",
            "can 0",
            "sixteen-chars-xx",
        ] {
            match s.parse::<BusSpec>() {
                Err(BusError::BadSpec { spec, reason }) => {
                    assert_eq!(spec, s);
                    assert!(!reason.is_empty());
                }
                other => panic!("{s:?} gave {other:?}"),
            }
        }
    }
}
