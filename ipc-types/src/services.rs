//! iceoryx2 service names of DESIGN.md's channels.

/// hopperd → planner, tools: one [`crate::StateSample`] per control cycle.
pub const STATE: &str = "hopper/state";
/// hopperd → planner, tools: [`crate::Event`]s (touchdown, lift-off, apex, fault).
pub const EVENTS: &str = "hopper/events";
/// The iceoryx2 event service that wakes processes waiting for [`EVENTS`].
pub const EVENTS_WAKE: &str = "hopper/events/wake";
/// planner → hopperd: one [`crate::Plan`] per stance.
pub const PLAN: &str = "hopper/plan";
/// tools → hopperd: [`crate::CommandRequest`] answered by [`crate::CommandResponse`].
pub const COMMAND: &str = "hopper/command";
/// hopperd → tools: [`crate::Stats`] every second.
pub const STATS: &str = "hopper/stats";

/// Every service, for tools that list or clean them.
pub const ALL: [&str; 6] = [STATE, EVENTS, EVENTS_WAKE, PLAN, COMMAND, STATS];
