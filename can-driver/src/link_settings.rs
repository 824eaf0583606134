//! A CAN interface's settings as the kernel holds them (`ip -details link show can0`): up or
//! down, bitrate, restart-ms, controller state. Read over rtnetlink by the `socketcan` crate;
//! no privilege needed. `hopper hw check` compares them with what docs/hardware.md asks.

use std::io;

/// What the kernel reports for one CAN interface (None: the driver does not report it, as vcan
/// reports no bitrate and no state).
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct LinkSettings {
    pub up: bool,
    pub bitrate_bps: Option<u32>,
    /// Automatic restart after bus-off, ms (0: off).
    pub restart_ms: Option<u32>,
    /// `error-active`, `error-warning`, `error-passive`, `bus-off`, `stopped`, `sleeping`.
    pub state: Option<&'static str>,
}

#[cfg(target_os = "linux")]
pub fn link_settings(iface: &str) -> io::Result<LinkSettings> {
    use socketcan::CanInterface;
    use socketcan::nl::CanState;
    let nl = |e: socketcan::Error| io::Error::other(format!("{iface}: rtnetlink: {e}"));
    let link = CanInterface::open(iface).map_err(nl)?;
    let state = link.state().map_err(nl)?.map(|s| match s {
        CanState::ErrorActive => "error-active",
        CanState::ErrorWarning => "error-warning",
        CanState::ErrorPassive => "error-passive",
        CanState::BusOff => "bus-off",
        CanState::Stopped => "stopped",
        CanState::Sleeping => "sleeping",
    });
    Ok(LinkSettings {
        up: link.details().map_err(nl)?.is_up,
        bitrate_bps: link.bit_rate().map_err(nl)?,
        restart_ms: link.restart_ms().map_err(nl)?,
        state,
    })
}

#[cfg(not(target_os = "linux"))]
pub fn link_settings(iface: &str) -> io::Result<LinkSettings> {
    Err(io::Error::new(
        io::ErrorKind::Unsupported,
        format!("{iface}: CAN settings are read from Linux's rtnetlink"),
    ))
}

impl LinkSettings {
    /// Why these settings are wrong for the robot's bus at `bitrate_bps` (empty: right). A bus
    /// that is down, at another bitrate, or whose controller is not error-active fails; a
    /// missing restart-ms is not a failure (a bus-off then keeps the bus down, which hopperd sees
    /// as stale encoders: safe, but it needs a person) and is in [`LinkSettings::notes`].
    pub fn problems(&self, bitrate_bps: u32) -> Vec<String> {
        let mut p = Vec::new();
        if !self.up {
            p.push("the interface is down (ip link set <iface> up)".to_string());
        }
        match self.bitrate_bps {
            Some(b) if b != bitrate_bps => {
                p.push(format!("bitrate {b} bit/s, the drives use {bitrate_bps}"));
            }
            None => p.push("no bitrate set".to_string()),
            Some(_) => {}
        }
        if let Some(s) = self.state.filter(|s| *s != "error-active") {
            p.push(format!("controller {s} (wiring, termination, bitrate?)"));
        }
        p
    }

    pub fn notes(&self) -> Vec<String> {
        match self.restart_ms {
            Some(ms) if ms > 0 => Vec::new(),
            _ => {
                vec!["restart-ms is off: after a bus-off the bus stays down until restarted".into()]
            }
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)
mod tests {
    use super::*;

    fn good() -> LinkSettings {
        LinkSettings {
            up: true,
            bitrate_bps: Some(1_000_000),
            restart_ms: Some(100),
            state: Some("error-active"),
        }
    }

    #[test]
    fn the_documented_settings_pass_and_each_departure_is_named() {
        assert!(good().problems(1_000_000).is_empty());
        assert!(good().notes().is_empty());
        let down = LinkSettings {
            up: false,
            ..good()
        };
        assert!(down.problems(1_000_000)[0].contains("down"));
        let slow = LinkSettings {
            bitrate_bps: Some(500_000),
            ..good()
        };
        assert_eq!(
            slow.problems(1_000_000),
            vec!["bitrate 500000 bit/s, the drives use 1000000".to_string()]
        );
        let passive = LinkSettings {
            state: Some("error-passive"),
            ..good()
        };
        assert!(passive.problems(1_000_000)[0].contains("error-passive"));
        let no_restart = LinkSettings {
            restart_ms: Some(0),
            ..good()
        };
        assert!(no_restart.problems(1_000_000).is_empty());
        assert!(no_restart.notes()[0].contains("restart-ms"));
    }

    #[test]
    fn a_missing_interface_is_an_error() {
        assert!(link_settings("nosuchcan9").is_err());
    }
}
