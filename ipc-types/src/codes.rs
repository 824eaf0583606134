//! The enumerations carried as `u32` codes, with checked conversions both ways.

/// A code that names no variant of the enumeration `what`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("{what} code {code} is not defined (layout version {version})", version = crate::LAYOUT_VERSION)]
pub struct UnknownCode {
    pub what: &'static str,
    pub code: u32,
}

macro_rules! code_enum {
    ($(#[$doc:meta])* $name:ident, $what:literal { $($(#[$vdoc:meta])* $variant:ident = $code:literal),+ $(,)? }) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        #[repr(u32)]
        pub enum $name {
            $($(#[$vdoc])* $variant = $code),+
        }

        impl $name {
            /// Every variant, in code order.
            pub const ALL: &'static [$name] = &[$($name::$variant),+];

            pub const fn code(self) -> u32 {
                self as u32
            }

            pub fn from_code(code: u32) -> Result<Self, $crate::codes::UnknownCode> {
                match code {
                    $($code => Ok($name::$variant),)+
                    _ => Err($crate::codes::UnknownCode { what: $what, code }),
                }
            }
        }
    };
}

code_enum!(
    /// hopperd's phase.
    Phase, "phase" {
        /// Drives idle, zero current; waiting to be armed.
        Idle = 0,
        /// Drives in closed loop, zero current; waiting for the leg to leave the ground.
        Armed = 1,
        Flight = 2,
        Stance = 3,
        /// Safe state (zero current, drives idle), latched until reset.
        Fault = 4,
    }
);

code_enum!(
    /// What an [`crate::Event`] reports.
    EventKind, "event kind" {
        Touchdown = 1,
        LiftOff = 2,
        Apex = 3,
        Fault = 4,
        /// `Stop` began a controlled landing (value 0); it ends in a Fault
        /// event, `Stopped` once at rest (value: its duration, s) or `LandingTimeout`.
        Landing = 5,
    }
);

code_enum!(
    /// Why hopperd went to its safe state.
    FaultReason, "fault reason" {
        /// No encoder estimate from a node for the configured number of cycles.
        StaleEncoder = 1,
        /// A drive's heartbeat reported an axis error (the code is the event's value).
        AxisError = 2,
        /// A NaN or infinity in the estimate or the computed current.
        NonFinite = 3,
        /// The carriage position left its soft limits.
        LaOutOfLimits = 4,
        /// A plan's current or reference is out of range.
        PlanOutOfRange = 5,
        /// A plan for another stance than the current one.
        PlanWrongStance = 6,
        /// The operator sent stop.
        Stopped = 7,
        /// A drive's heartbeat is older than the limit (value: its age in cycles, −1 never heard).
        StaleHeartbeat = 8,
        /// Armed, a drive's heartbeat reports an axis state other than closed loop (value: it).
        AxisNotClosedLoop = 9,
        /// A drive's Get_Error answer has active error bits (value: them).
        DriveError = 10,
        /// The measured current (Get_Iq) stayed far from the command (value: measured − commanded).
        CurrentMismatch = 11,
        /// The drives did not confirm closed loop in time after arming (value: the axis state).
        ArmTimeout = 12,
        /// The CAN controller went bus-off.
        BusOff = 13,
        /// Error frames came faster than the limit (value: the count in the window).
        BusErrors = 14,
        /// A torque or axis-state command for one of our drives that this hopperd did not send
        /// (another controller on the bus; value: the node id).
        ForeignCommand = 15,
        /// Too many stances in a row ran on the fallback (no plan in time; value: the count).
        FallbackLimit = 16,
        /// A node's estimates were implausible (NaN, out of range, too fast) too many times in a
        /// row (value: the last one, 0 for a NaN).
        ImplausibleEstimate = 17,
        /// `Arm` on a real bus without a calibration file (`hopper calibrate` takes one); only
        /// an answer's reason, never a latched fault.
        NotCalibrated = 18,
        /// A landing after `Stop` did not come to rest within safety.landing_timeout_s: stopped
        /// at once (value: the timeout, s).
        LandingTimeout = 19,
        /// The state observer lost the robot: a reading it did not predict within
        /// `observer.innovation_max_m`, or a non-finite state (value: the residual, m).
        ObserverDiverged = 20,
    }
);

impl FaultReason {
    /// What the fault means for an operator, in a few words.
    pub fn describe(self) -> &'static str {
        match self {
            FaultReason::StaleEncoder => "a node's encoder estimates stopped coming",
            FaultReason::AxisError => "a node's heartbeat reported an axis error",
            FaultReason::NonFinite => "a NaN or infinity in the state or the current",
            FaultReason::LaOutOfLimits => "the carriage left its soft limits",
            FaultReason::PlanOutOfRange => "a plan's current or reference was out of range",
            FaultReason::PlanWrongStance => "a plan came for another stance",
            FaultReason::Stopped => "the operator sent stop",
            FaultReason::StaleHeartbeat => "a drive's heartbeat stopped coming",
            FaultReason::AxisNotClosedLoop => "a drive left closed loop (another node idled it?)",
            FaultReason::DriveError => "a drive reported an error in Get_Error",
            FaultReason::CurrentMismatch => "the measured current stayed far from the command",
            FaultReason::ArmTimeout => "the drives did not confirm closed loop after arming",
            FaultReason::BusOff => "the CAN bus went off",
            FaultReason::BusErrors => "too many CAN error frames",
            FaultReason::ForeignCommand => {
                "another node commands our drives (a second controller on the bus?)"
            }
            FaultReason::FallbackLimit => {
                "too many hops in a row without a plan (is hopper-planner running?)"
            }
            FaultReason::ImplausibleEstimate => "a node's estimates were implausible",
            FaultReason::LandingTimeout => {
                "the landing after stop did not come to rest in time: stopped at once"
            }
            FaultReason::NotCalibrated => {
                "no calibration file: hopperd arms a real bus only calibrated (hopper calibrate)"
            }
            FaultReason::ObserverDiverged => {
                "the state observer lost the robot (a reading far from its prediction)"
            }
        }
    }
}

code_enum!(
    /// The bus node an event or a fault is about.
    NodeCode, "node" {
        None = 0,
        Actuator = 1,
        LegEncoder = 2,
        BodyEncoder = 3,
        LegAngle = 4,
        BoomEncoder = 5,
    }
);

code_enum!(
    /// What a [`crate::CommandRequest`] asks for.
    CommandKind, "command" {
        /// Idle → armed.
        Arm = 1,
        /// Armed, flight or stance → idle.
        Disarm = 2,
        /// Any phase → zero current, drives idle, latched like a fault.
        Stop = 3,
        /// Fault → idle: clears the latched fault.
        Reset = 4,
        /// Set the desired apex height (world frame) for the following stances.
        SetApex = 5,
    }
);

code_enum!(
    /// The answer to a command.
    CommandStatus, "command status" {
        Accepted = 0,
        /// Not allowed in the current phase (the response carries the phase).
        WrongPhase = 1,
        /// An argument is out of range or not finite.
        BadArgument = 2,
        /// The request itself is malformed (layout version, unknown command code).
        Malformed = 3,
        /// The inputs are not ready: an encoder not yet heard, stale, a drive's heartbeat not
        /// heard or reporting an error, the bus off (the response's fault says why).
        NotReady = 4,
        /// A `--schedule` is running: it sets every target, so `SetApex` is refused.
        ScheduleRunning = 5,
    }
);

code_enum!(
    /// Whether a [`crate::Plan`] may be used.
    PlanValidity, "plan validity" {
        /// The planner could not plan: hopperd falls back.
        Invalid = 0,
        /// The model apex meets the target.
        Reached = 1,
        /// The target is above every reachable apex; the plan gives the highest.
        TooHigh = 2,
        /// The target is below every reachable apex; the plan gives the lowest.
        TooLow = 3,
    }
);

code_enum!(
    /// Why hopper-planner's estimator last went back to the config's parameters
    /// ([`crate::ModelEstimate::reset_reason`]).
    ModelResetReason, "model reset reason" {
        /// No reset since the planner started.
        None = 0,
        /// An unprojected estimate (the parameter `reset_param` names, at `reset_value`) left
        /// its physical bounds by more than the estimator's reset margin.
        OutOfBounds = 1,
        /// The covariance was no longer finite and positive definite.
        Covariance = 2,
    }
);

code_enum!(
    /// Where hopper-planner's starting belief of γ, b1 and f1 came from.
    BeliefSource, "belief source" {
        /// The model config (no saved file, or the file was refused).
        Config = 1,
        /// The saved `identified.toml` of the state directory.
        SavedFile = 2,
    }
);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_round_trip_and_unknown_codes_are_typed_errors() {
        for p in Phase::ALL {
            assert_eq!(Phase::from_code(p.code()), Ok(*p));
        }
        for r in FaultReason::ALL {
            assert_eq!(FaultReason::from_code(r.code()), Ok(*r));
        }
        for c in CommandKind::ALL {
            assert_eq!(CommandKind::from_code(c.code()), Ok(*c));
        }
        let e = Phase::from_code(5);
        assert_eq!(
            e,
            Err(UnknownCode {
                what: "phase",
                code: 5
            })
        );
        assert!(FaultReason::from_code(0).is_err(), "0 is no reason");
        assert!(EventKind::from_code(u32::MAX).is_err());
        for r in ModelResetReason::ALL {
            assert_eq!(ModelResetReason::from_code(r.code()), Ok(*r));
        }
        assert!(ModelResetReason::from_code(3).is_err());
        assert!(BeliefSource::from_code(0).is_err(), "0 is no source");
    }
}
