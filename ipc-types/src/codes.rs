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
    }
);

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
        /// The inputs are not ready: an encoder not yet heard, stale, or a drive reporting an error.
        NotReady = 4,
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
    }
}
