//! The payloads of hopper's iceoryx2 channels and the names of their services.
//!
//! Every payload is `#[repr(C)]`, `Copy`, holds no pointer and derives iceoryx2's `ZeroCopySend`
//! with an explicit, stable `type_name` (iceoryx2 compares the type name, size and alignment when a
//! port opens a service). Every payload starts with a [`Header`] carrying [`LAYOUT_VERSION`] and
//! the payload's [`PayloadKind`]: a reader calls [`check_layout`] (or the payload's `validate`,
//! which calls it first) on every sample, so a process built from another version of this crate is
//! refused with a message naming both versions, also where the size happens to match.
//!
//! Without the default feature `iceoryx2` the crate is the plain payload types and their checks
//! (no `services`, no `ZeroCopySend`): what `control` builds on to fill and read a plan.
//!
//! Enumerations travel as `u32` codes (an out-of-range code from another process must be a typed
//! error, not undefined behaviour), converted by the `from_code`/`code` pairs in [`codes`].
//!
//! With the feature `serde`, every payload derives Serialize and Deserialize: its fields under
//! their own names, codes as numbers, no header or padding (see `serde_fields` for the two arrays).

// Its code_enum! macro also makes layout's PayloadKind.
#[macro_use]
pub mod codes;
pub mod layout;
pub mod payloads;
#[cfg(feature = "serde")]
mod serde_fields;
#[cfg(feature = "iceoryx2")]
pub mod services;

pub use codes::{
    BeliefSource, CommandKind, CommandStatus, EventKind, FaultReason, ModelResetReason, NodeCode,
    Phase, PlanValidity,
};
pub use layout::{Header, LAYOUT_VERSION, LayoutMismatch, PayloadKind, check_layout};
pub use payloads::{
    CommandRequest, CommandResponse, Event, LATENCY_BIN_S, LATENCY_BINS, ModelEstimate,
    PLAN_SAMPLES, PayloadError, Plan, RefSample, StateSample, Stats, state_flags,
};
