//! The layout version every payload carries, and the check a reader makes.

#[cfg(feature = "iceoryx2")]
use iceoryx2::prelude::ZeroCopySend;
use thiserror::Error;

/// Bumped whenever any payload of this crate changes field order, type, meaning or size.
pub const LAYOUT_VERSION: u32 = 10;

code_enum!(
    /// Which payload a sample claims to be (a second guard next to iceoryx2's type name).
    PayloadKind, "payload kind" {
        State = 1,
        Event = 2,
        Plan = 3,
        CommandRequest = 4,
        CommandResponse = 5,
        Stats = 6,
        Model = 7,
    }
);

impl PayloadKind {
    pub fn name(self) -> &'static str {
        match self {
            Self::State => "state sample",
            Self::Event => "event",
            Self::Plan => "plan",
            Self::CommandRequest => "command request",
            Self::CommandResponse => "command response",
            Self::Stats => "stats",
            Self::Model => "model estimate",
        }
    }
}

/// The first field of every payload.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("hopper_ipc_Header")
)]
#[repr(C)]
pub struct Header {
    pub layout_version: u32,
    /// A [`PayloadKind`] code.
    pub kind: u32,
}

impl Header {
    /// The header this build writes for `kind`.
    pub const fn new(kind: PayloadKind) -> Self {
        Self {
            layout_version: LAYOUT_VERSION,
            kind: kind as u32,
        }
    }
}

/// A sample's header does not match this build: written with another `LAYOUT_VERSION`, or of another
/// payload kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Error)]
pub enum LayoutMismatch {
    #[error(
        "{payload} has ipc-types layout version {found}, this process speaks version {expected}: \
         rebuild and restart every hopper process from the same version"
    )]
    Version {
        payload: &'static str,
        found: u32,
        expected: u32,
    },
    #[error("expected a {expected} sample, got payload kind code {found}")]
    Kind { expected: &'static str, found: u32 },
}

/// Refuses a header from another layout version or of another payload than `expected`.
pub fn check_layout(header: &Header, expected: PayloadKind) -> Result<(), LayoutMismatch> {
    if header.layout_version != LAYOUT_VERSION {
        return Err(LayoutMismatch::Version {
            payload: expected.name(),
            found: header.layout_version,
            expected: LAYOUT_VERSION,
        });
    }
    if header.kind != expected.code() {
        return Err(LayoutMismatch::Kind {
            expected: expected.name(),
            found: header.kind,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_current_header_passes_and_another_version_is_refused_naming_both() {
        for &kind in PayloadKind::ALL {
            assert_eq!(check_layout(&Header::new(kind), kind), Ok(()));
        }
        let old = Header {
            layout_version: LAYOUT_VERSION + 1,
            kind: PayloadKind::Plan.code(),
        };
        let e = check_layout(&old, PayloadKind::Plan);
        assert_eq!(
            e,
            Err(LayoutMismatch::Version {
                payload: "plan",
                found: LAYOUT_VERSION + 1,
                expected: LAYOUT_VERSION
            })
        );
        let text = e.err().map(|e| e.to_string()).unwrap_or_default();
        assert!(
            text.contains(&format!("version {}", LAYOUT_VERSION + 1)),
            "{text}"
        );
        assert!(
            text.contains(&format!("version {LAYOUT_VERSION}")),
            "{text}"
        );
    }

    #[test]
    fn a_sample_of_another_kind_is_refused() {
        let e = check_layout(&Header::new(PayloadKind::Event), PayloadKind::State);
        assert_eq!(
            e,
            Err(LayoutMismatch::Kind {
                expected: "state sample",
                found: PayloadKind::Event.code()
            })
        );
    }
}
