//! Attaching to hopper's channels from a diagnostic tool.
//!
//! Services are opened with ipc-types' `open_*` helpers (the one place their settings are chosen,
//! and where the `HOPPER_IPC_PREFIX` name prefix is applied), so a tool started before the stack
//! simply creates them with the same settings. A subscriber takes the largest queue the service
//! allows, and [`subscriber`] refuses a service without safe overflow: on such a service a slow
//! reader could make the publisher block, and a diagnostic tool must never disturb hopperd.

use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::PortFactory as _;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;
use std::fmt::Debug;

pub use ipc_types::services::Ipc;

/// An iceoryx2 node for a tool (ipc-types' settings; signals are left to the tool, see
/// [`install_stop_handler`]); iceoryx2's own warnings are hidden unless `IOX2_LOG_LEVEL` asks.
pub fn node() -> Result<Node<Ipc>, String> {
    can_driver::shm::quiet_iceoryx2_logs();
    ipc_types::services::node().map_err(|e| e.to_string())
}

/// A subscriber with the largest queue the service allows, on a service with safe overflow only.
pub fn subscriber<P: Debug + ZeroCopySend + 'static>(
    service: &PortFactory<Ipc, P, ()>,
    name: &str,
) -> Result<Subscriber<Ipc, P, ()>, String> {
    let cfg = service.static_config();
    if !cfg.has_safe_overflow() {
        return Err(format!(
            "{name} has no safe overflow: a slow reader could block its publisher, so the tools \
             do not attach to it"
        ));
    }
    service
        .subscriber_builder()
        .buffer_size(cfg.subscriber_max_buffer_size())
        .create()
        .map_err(|e| format!("subscribing to {name}: {e:?}"))
}

/// SIGINT and SIGTERM set a flag that `stop_requested` reads (the tools stop cleanly on it):
/// the handler every hopper process uses, proc_rt::signals.
pub use proc_rt::signals::{install as install_stop_handler, stop_requested};

/// Seconds on CLOCK_MONOTONIC (the clock hopperd stamps its samples with).
pub fn monotonic_s() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: a valid pointer to a timespec; CLOCK_MONOTONIC exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

/// Nanoseconds since the Unix epoch (MCAP log times).
pub fn wall_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}
