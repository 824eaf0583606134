//! Faults the emulated robot can be told to have, at a simulated time (`hopper-sim --inject
//! KIND@SECONDS`, repeatable): what the fault campaign (tests/tests/faults.rs) injects to see
//! hopperd reach zero current. In lock-step the time is the plant's, so an injection lands on the
//! same cycle every run.
//!
//! | kind | what the robot does from then on |
//! |---|---|
//! | `axis-error` | the actuator's drive latches ODrive's DRV_FAULT (0x20) and goes idle; its heartbeat reports it |
//! | `axis-idle` | the actuator's drive goes idle by itself, without an error and without a frame on the bus saying why |
//! | `foreign-idle` | a Set_Axis_State IDLE for the actuator appears on the bus (`027#01000000`, as if another node sent it) and the drive obeys |
//! | `motor-lost` | the actuator's motor is disconnected: no torque, Get_Iq measures 0 A, Get_Error reports DRV_FAULT, the heartbeat still says closed loop and no error |
//! | `heartbeat-stop` | no node sends heartbeats |
//! | `estimates-stop` | no node sends encoder estimates (a stalled bus) |
//! | `nan-estimate` | the leg encoder's estimates carry a NaN position |
//! | `absurd-estimate` | the body encoder reports a hip height of −5e28 m |
//! | `bus-off` | one bus-off error frame (CAN_ERR_BUSOFF), as a controller reports it |
//! | `bus-restart` | one "controller restarted" error frame (CAN_ERR_RESTARTED): the bus is back |
//! | `error-frames` | a protocol-violation error frame every tick |

use std::fmt;
use std::str::FromStr;

/// What is injected.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InjectKind {
    AxisError,
    AxisIdle,
    ForeignIdle,
    MotorLost,
    HeartbeatStop,
    EstimatesStop,
    NanEstimate,
    AbsurdEstimate,
    BusOff,
    BusRestart,
    ErrorFrames,
}

impl InjectKind {
    pub const ALL: [InjectKind; 11] = [
        InjectKind::AxisError,
        InjectKind::AxisIdle,
        InjectKind::ForeignIdle,
        InjectKind::MotorLost,
        InjectKind::HeartbeatStop,
        InjectKind::EstimatesStop,
        InjectKind::NanEstimate,
        InjectKind::AbsurdEstimate,
        InjectKind::BusOff,
        InjectKind::BusRestart,
        InjectKind::ErrorFrames,
    ];

    pub fn name(self) -> &'static str {
        match self {
            InjectKind::AxisError => "axis-error",
            InjectKind::AxisIdle => "axis-idle",
            InjectKind::ForeignIdle => "foreign-idle",
            InjectKind::MotorLost => "motor-lost",
            InjectKind::HeartbeatStop => "heartbeat-stop",
            InjectKind::EstimatesStop => "estimates-stop",
            InjectKind::NanEstimate => "nan-estimate",
            InjectKind::AbsurdEstimate => "absurd-estimate",
            InjectKind::BusOff => "bus-off",
            InjectKind::BusRestart => "bus-restart",
            InjectKind::ErrorFrames => "error-frames",
        }
    }
}

impl fmt::Display for InjectKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// One fault at a simulated time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Injection {
    pub kind: InjectKind,
    /// Simulated time it starts at (s, ≥ 0).
    pub at_s: f64,
}

impl FromStr for Injection {
    type Err = String;

    /// `KIND@SECONDS`, e.g. `axis-error@1.5`.
    fn from_str(s: &str) -> Result<Self, String> {
        let names = || {
            InjectKind::ALL
                .iter()
                .map(|k| k.name())
                .collect::<Vec<_>>()
                .join(", ")
        };
        let (kind, at) = s
            .split_once('@')
            .ok_or_else(|| format!("{s:?}: expected KIND@SECONDS, KIND one of {}", names()))?;
        let kind = InjectKind::ALL
            .into_iter()
            .find(|k| k.name() == kind)
            .ok_or_else(|| format!("{kind:?}: not a fault kind; one of {}", names()))?;
        let at_s: f64 = at
            .parse()
            .map_err(|_| format!("{at:?}: the time must be a number of seconds"))?;
        if !(at_s.is_finite() && at_s >= 0.0) {
            return Err(format!("{at_s}: the time must be finite and >= 0 s"));
        }
        Ok(Injection { kind, at_s })
    }
}

/// The hip height the `absurd-estimate` fault reports (the figure).
pub const ABSURD_HEIGHT_M: f64 = -5e28;

/// The injected faults in effect (the one-shot kinds are pending until sent once).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Injected {
    pub heartbeat_stopped: bool,
    pub estimates_stopped: bool,
    pub nan_leg: bool,
    pub absurd_body: bool,
    pub error_frames: bool,
    /// One-shot error frames still to send.
    pub bus_off_pending: bool,
    pub restart_pending: bool,
    pub foreign_idle_pending: bool,
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report
mod tests {
    use super::*;

    #[test]
    fn injections_parse_and_bad_ones_name_what_is_wrong() {
        assert_eq!(
            "axis-error@1.5".parse::<Injection>(),
            Ok(Injection {
                kind: InjectKind::AxisError,
                at_s: 1.5
            })
        );
        for k in InjectKind::ALL {
            let i: Injection = format!("{k}@0").parse().unwrap();
            assert_eq!(i.kind, k);
        }
        let e = "axis-eror@1".parse::<Injection>().unwrap_err();
        assert!(e.contains("axis-error"), "{e}");
        assert!(
            "bus-off"
                .parse::<Injection>()
                .unwrap_err()
                .contains("KIND@SECONDS")
        );
        assert!(
            "bus-off@-1"
                .parse::<Injection>()
                .unwrap_err()
                .contains(">= 0")
        );
        assert!("bus-off@x".parse::<Injection>().is_err());
    }
}
