//! Whether a bus may get the simulator, hopperd's `--allow-non-rt`, and hopperd's `--arm`.
//!
//! The kind of bus is asked of the kernel ([`can_driver::link_kind`]), never read from its
//! name: `shm:` buses and `vcan` interfaces carry only software, so the simulator runs there and
//! hopperd may arm itself; every other SocketCAN interface (`can`, `vxcan`, `slcan`, one whose
//! kind the kernel does not tell) may have drives on it and is a **real bus**:
//!
//! - no hopper-sim (it would answer as the drives, beside them);
//! - no `--allow-non-rt` (hopperd refuses to run the robot without its real-time rights);
//! - armed only on a person's explicit intent ([`Arming::Operator`]: `hopper run --arm`, or a
//!   confirmation typed at the terminal); otherwise hopperd starts disarmed.
//!
//! [`decide`] is the rule, with the kernel's answer passed in so that it is tested without
//! one; [`Stack::start`](crate::Stack::start) applies it to every stack it starts.

pub use can_driver::bus_kind::{BusKind, BusKindError, bus_kind, kernel_bus_kind};

/// How hopperd is to be armed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Arming {
    /// hopperd arms itself once every node is heard (`--arm`): simulated buses only.
    Auto,
    /// hopperd starts disarmed; a person arms it later (`hopper cmd arm`).
    Off,
    /// A person asked for it on this run.
    Operator(Intent),
}

/// How a person said "arm".
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Intent {
    /// `hopper run --arm`.
    Flag,
    /// Typed at the terminal after being shown the bus, the drives found and the targets.
    Confirmed,
}

/// What hopperd gets.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HopperdRights {
    pub arm: bool,
    pub allow_non_rt: bool,
}

/// Why a stack may not start on a real bus.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Refusal {
    #[error(
        "{bus} is a real CAN bus ({why}): hopper-sim is never started there (it would answer as \
         the drives); for the simulator use a vcan interface or shm:NAME"
    )]
    SimulatorOnRealBus { bus: String, why: String },
    #[error(
        "{bus} is a real CAN bus ({why}): hopperd runs the robot only with its real-time rights \
         (no --allow-non-rt); give them (see the README, \"On the robot\")"
    )]
    NonRtOnRealBus { bus: String, why: String },
    #[error(
        "{bus} is a real CAN bus ({why}): the drives are armed only when a person asks: pass \
         --arm, or confirm at a terminal"
    )]
    NoArmIntent { bus: String, why: String },
}

/// The rule (module docs): what hopperd gets on `bus` of kind `kind`, or why the stack may not
/// start there.
pub fn decide(
    bus: &str,
    kind: &BusKind,
    start_sim: bool,
    allow_non_rt: bool,
    arming: Arming,
) -> Result<HopperdRights, Refusal> {
    let BusKind::Real { why } = kind else {
        return Ok(HopperdRights {
            arm: arming != Arming::Off,
            allow_non_rt,
        });
    };
    let (bus, why) = (bus.to_string(), why.clone());
    if start_sim {
        return Err(Refusal::SimulatorOnRealBus { bus, why });
    }
    if allow_non_rt {
        return Err(Refusal::NonRtOnRealBus { bus, why });
    }
    match arming {
        Arming::Auto => Err(Refusal::NoArmIntent { bus, why }),
        Arming::Off => Ok(HopperdRights {
            arm: false,
            allow_non_rt: false,
        }),
        Arming::Operator(_) => Ok(HopperdRights {
            arm: true,
            allow_non_rt: false,
        }),
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)
mod tests {
    use super::*;
    use std::io;

    /// A kernel that knows vcan0 (vcan), can0 and can1 (can), vxcan0, eth0 (no kind), and
    /// fails to answer for `weird0`.
    fn kernel(iface: &str) -> io::Result<Option<String>> {
        match iface {
            "vcan0" | "robot" => Ok(Some("vcan".into())),
            "can0" | "can1" | "vcan7" => Ok(Some("can".into())),
            "vxcan0" => Ok(Some("vxcan".into())),
            "eth0" => Ok(None),
            "weird0" => Err(io::Error::from_raw_os_error(13)),
            _ => Err(io::Error::new(io::ErrorKind::NotFound, "no such interface")),
        }
    }

    fn kind(spec: &str) -> Result<BusKind, BusKindError> {
        bus_kind(spec, &kernel)
    }

    #[test]
    fn the_kind_comes_from_the_kernel_not_the_name() {
        assert_eq!(kind("shm:can0").unwrap(), BusKind::SharedMemory);
        assert_eq!(kind("vcan0").unwrap(), BusKind::Virtual);
        // A vcan named like anything is virtual; a real controller named vcan7 is real.
        assert_eq!(kind("robot").unwrap(), BusKind::Virtual);
        for real in ["can0", "can1", "vcan7", "vxcan0", "eth0", "weird0"] {
            assert!(kind(real).unwrap().is_real(), "{real}");
        }
        let BusKind::Real { why } = kind("weird0").unwrap() else {
            unreachable!()
        };
        assert!(why.contains("could not be asked"), "{why}");
        assert_eq!(
            kind("can9").unwrap_err(),
            BusKindError::NoInterface {
                iface: "can9".into()
            }
        );
        assert!(matches!(kind("tcp:x"), Err(BusKindError::BadSpec { .. })));
    }

    #[test]
    fn a_real_bus_gets_no_simulator_no_non_rt_and_no_arming_without_a_person() {
        let real = kind("can1").unwrap();
        let op = Arming::Operator(Intent::Flag);
        assert!(matches!(
            decide("can1", &real, true, false, op),
            Err(Refusal::SimulatorOnRealBus { .. })
        ));
        assert!(matches!(
            decide("can1", &real, false, true, op),
            Err(Refusal::NonRtOnRealBus { .. })
        ));
        let e = decide("can1", &real, false, false, Arming::Auto).unwrap_err();
        assert!(e.to_string().contains("--arm"), "{e}");
        let off = decide("can1", &real, false, false, Arming::Off).unwrap();
        assert_eq!(
            off,
            HopperdRights {
                arm: false,
                allow_non_rt: false
            }
        );
        for intent in [Intent::Flag, Intent::Confirmed] {
            let r = decide("can1", &real, false, false, Arming::Operator(intent)).unwrap();
            assert!(r.arm && !r.allow_non_rt);
        }
    }

    #[test]
    fn simulated_buses_keep_the_simulation_defaults() {
        for bus in ["shm:x", "vcan0"] {
            let k = kind(bus).unwrap();
            let r = decide(bus, &k, true, true, Arming::Auto).unwrap();
            assert!(r.arm && r.allow_non_rt, "{bus}");
            let r = decide(bus, &k, true, true, Arming::Off).unwrap();
            assert!(!r.arm, "{bus}");
        }
    }
}
