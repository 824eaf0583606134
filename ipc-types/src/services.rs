//! iceoryx2 service names of docs/design.md's channels, the service type, and the one place where
//! every service's settings are chosen.
//!
//! Every process opens the channels with the `open_*` functions below, so that the settings
//! (queue sizes, port counts, history) match: iceoryx2 refuses to open a service whose existing
//! settings are smaller than the ones asked for.
//!
//! **Service type.** [`Ipc`] = `ipc_threadsafe::Service` everywhere (as can-driver's shm bus):
//! ports can be moved between threads, and every port is used by one thread only, so its
//! internal mutex is never contended.
//!
//! **Name prefix.** When the environment variable [`PREFIX_ENV`] (`HOPPER_IPC_PREFIX`) is set to
//! a non-empty value `p`, every service name becomes `p/<name>` (e.g. `t42/hopper/state`), so
//! that several hopper systems (parallel tests) share a machine without meeting. Every hopper
//! process applies the same rule through [`name`].

use crate::{CommandRequest, CommandResponse, Event, ModelEstimate, Plan, StateSample, Stats};
use iceoryx2::port::event_id::EventId;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::event::PortFactory as EventFactory;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;
use iceoryx2::service::port_factory::request_response::PortFactory as ReqRespFactory;
use std::fmt::Debug;
use thiserror::Error;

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

/// planner → tools: one [`crate::ModelEstimate`] after every hop (and at a reset).
pub const MODEL: &str = "hopper/model";

/// Every service, for tools that list or clean them.
pub const ALL: [&str; 7] = [STATE, EVENTS, EVENTS_WAKE, PLAN, COMMAND, STATS, MODEL];

/// The iceoryx2 service type of every hopper channel.
pub type Ipc = ipc_threadsafe::Service;

/// Environment variable holding the service-name prefix (see the module docs).
pub const PREFIX_ENV: &str = "HOPPER_IPC_PREFIX";

/// Most processes on one hopper system's services (hopperd, planner, tools, a restarted planner
/// whose dead predecessor is not cleaned yet).
pub const MAX_NODES: usize = 16;
/// Subscribers per pub-sub service (planner, `hopper tap`, `hopper log`, tests, …).
pub const MAX_SUBSCRIBERS: usize = 8;
/// Publishers per pub-sub service: the owner, plus one for a restarted owner while the dead
/// one's port is not reclaimed yet (and `hopper replay`).
pub const MAX_PUBLISHERS: usize = 3;
/// hopper/state: samples a subscriber's queue holds (1 s at 1 kHz); a slow reader loses the
/// oldest (safe overflow), hopperd never blocks.
pub const STATE_QUEUE: usize = 1024;
/// hopper/events: events a subscriber's queue holds (a hop makes 3).
pub const EVENTS_QUEUE: usize = 256;
/// hopper/plan: plans hopperd's queue holds (one per stance is sent).
pub const PLAN_QUEUE: usize = 4;
/// hopper/stats: one per second; a late subscriber gets the last one (history 1).
pub const STATS_QUEUE: usize = 4;
/// hopper/model: one per hop; a late subscriber (`hopper tap`) gets the last one (history 1).
pub const MODEL_QUEUE: usize = 16;
/// hopper/command: requests queued at hopperd, per client, and clients at once.
pub const COMMAND_QUEUE: usize = 8;
pub const MAX_CLIENTS: usize = 8;
/// Event id hopperd notifies on [`EVENTS_WAKE`] after publishing an event.
pub const EVENT_PUBLISHED: EventId = EventId::new(1);

/// Why a channel could not be opened.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[error("iceoryx2 service {service:?}: {op} failed: {detail}")]
pub struct ServiceError {
    pub service: String,
    pub op: &'static str,
    pub detail: String,
}

fn err(service: &str, op: &'static str, e: &dyn Debug) -> ServiceError {
    ServiceError {
        service: service.to_string(),
        op,
        detail: format!("{e:?}"),
    }
}

/// `base` with the prefix of [`PREFIX_ENV`] applied (unchanged when unset or empty).
pub fn name(base: &str) -> String {
    prefixed(std::env::var(PREFIX_ENV).ok().as_deref(), base)
}

/// `base` under `prefix` (None or empty: unchanged). Slashes around the prefix are trimmed.
pub fn prefixed(prefix: Option<&str>, base: &str) -> String {
    match prefix.map(|p| p.trim_matches('/')) {
        Some(p) if !p.is_empty() => format!("{p}/{base}"),
        _ => base.to_string(),
    }
}

/// The prefix of [`PREFIX_ENV`], if set.
pub fn env_prefix() -> Option<String> {
    std::env::var(PREFIX_ENV).ok()
}

fn service_name(prefix: Option<&str>, base: &str) -> Result<(String, ServiceName), ServiceError> {
    let full = prefixed(prefix, base);
    let sn = ServiceName::new(&full).map_err(|e| err(&full, "naming the service", &e))?;
    Ok((full, sn))
}

/// A node for hopper's channels. iceoryx2's own signal handling is off: every hopper process
/// handles SIGINT/SIGTERM itself. Dead nodes (killed processes) are cleaned up on creation.
pub fn node() -> Result<Node<Ipc>, ServiceError> {
    let node = NodeBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Ipc>()
        .map_err(|e| err("(node)", "creating the iceoryx2 node", &e))?;
    node.try_cleanup_dead_nodes();
    Ok(node)
}

fn pub_sub<T>(
    node: &Node<Ipc>,
    prefix: Option<&str>,
    base: &str,
    queue: usize,
    history: usize,
) -> Result<PubSubFactory<Ipc, T, ()>, ServiceError>
where
    T: Debug + ZeroCopySend + 'static,
{
    let (full, sn) = service_name(prefix, base)?;
    node.service_builder(&sn)
        .publish_subscribe::<T>()
        .max_publishers(MAX_PUBLISHERS)
        .max_subscribers(MAX_SUBSCRIBERS)
        .max_nodes(MAX_NODES)
        .subscriber_max_buffer_size(queue)
        .history_size(history)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| err(&full, "opening", &e))
}

/// The `open_*` functions use the prefix of [`PREFIX_ENV`]; the `open_*_in` ones take it
/// explicitly (tests that run several systems in one process).
pub fn open_state(node: &Node<Ipc>) -> Result<PubSubFactory<Ipc, StateSample, ()>, ServiceError> {
    open_state_in(node, env_prefix().as_deref())
}

pub fn open_events(node: &Node<Ipc>) -> Result<PubSubFactory<Ipc, Event, ()>, ServiceError> {
    open_events_in(node, env_prefix().as_deref())
}

pub fn open_plan(node: &Node<Ipc>) -> Result<PubSubFactory<Ipc, Plan, ()>, ServiceError> {
    open_plan_in(node, env_prefix().as_deref())
}

pub fn open_stats(node: &Node<Ipc>) -> Result<PubSubFactory<Ipc, Stats, ()>, ServiceError> {
    open_stats_in(node, env_prefix().as_deref())
}

pub fn open_model(node: &Node<Ipc>) -> Result<PubSubFactory<Ipc, ModelEstimate, ()>, ServiceError> {
    open_model_in(node, env_prefix().as_deref())
}

pub fn open_events_wake(node: &Node<Ipc>) -> Result<EventFactory<Ipc>, ServiceError> {
    open_events_wake_in(node, env_prefix().as_deref())
}

pub fn open_command(node: &Node<Ipc>) -> Result<CommandFactory, ServiceError> {
    open_command_in(node, env_prefix().as_deref())
}

pub fn open_state_in(
    node: &Node<Ipc>,
    prefix: Option<&str>,
) -> Result<PubSubFactory<Ipc, StateSample, ()>, ServiceError> {
    pub_sub(node, prefix, STATE, STATE_QUEUE, 0)
}

pub fn open_events_in(
    node: &Node<Ipc>,
    prefix: Option<&str>,
) -> Result<PubSubFactory<Ipc, Event, ()>, ServiceError> {
    pub_sub(node, prefix, EVENTS, EVENTS_QUEUE, 0)
}

pub fn open_plan_in(
    node: &Node<Ipc>,
    prefix: Option<&str>,
) -> Result<PubSubFactory<Ipc, Plan, ()>, ServiceError> {
    pub_sub(node, prefix, PLAN, PLAN_QUEUE, 0)
}

pub fn open_stats_in(
    node: &Node<Ipc>,
    prefix: Option<&str>,
) -> Result<PubSubFactory<Ipc, Stats, ()>, ServiceError> {
    pub_sub(node, prefix, STATS, STATS_QUEUE, 1)
}

pub fn open_model_in(
    node: &Node<Ipc>,
    prefix: Option<&str>,
) -> Result<PubSubFactory<Ipc, ModelEstimate, ()>, ServiceError> {
    pub_sub(node, prefix, MODEL, MODEL_QUEUE, 1)
}

pub fn open_events_wake_in(
    node: &Node<Ipc>,
    prefix: Option<&str>,
) -> Result<EventFactory<Ipc>, ServiceError> {
    let (full, sn) = service_name(prefix, EVENTS_WAKE)?;
    node.service_builder(&sn)
        .event()
        .max_notifiers(MAX_PUBLISHERS)
        .max_listeners(MAX_SUBSCRIBERS)
        .max_nodes(MAX_NODES)
        .open_or_create()
        .map_err(|e| err(&full, "opening", &e))
}

/// The request-response type of hopper/command.
pub type CommandFactory = ReqRespFactory<Ipc, CommandRequest, (), CommandResponse, ()>;

pub fn open_command_in(
    node: &Node<Ipc>,
    prefix: Option<&str>,
) -> Result<CommandFactory, ServiceError> {
    let (full, sn) = service_name(prefix, COMMAND)?;
    node.service_builder(&sn)
        .request_response::<CommandRequest, CommandResponse>()
        .max_servers(MAX_PUBLISHERS)
        .max_clients(MAX_CLIENTS)
        .max_nodes(MAX_NODES)
        .max_active_requests_per_client(COMMAND_QUEUE)
        .max_response_buffer_size(2)
        .open_or_create()
        .map_err(|e| err(&full, "opening", &e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_prefix_goes_in_front_and_an_empty_one_changes_nothing() {
        assert_eq!(prefixed(None, STATE), "hopper/state");
        assert_eq!(prefixed(Some(""), STATE), "hopper/state");
        assert_eq!(prefixed(Some("t42"), STATE), "t42/hopper/state");
        assert_eq!(prefixed(Some("/a/b/"), PLAN), "a/b/hopper/plan");
    }
}
