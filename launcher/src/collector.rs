//! The launcher's own iceoryx2 ports: it listens to hopper/state, hopper/events, hopper/plan and
//! hopper/stats like any tool (in the namespace of this process's `HOPPER_IPC_PREFIX`, which the
//! children inherit) and feeds a [`HopBook`].

use crate::hops::HopBook;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use ipc_types::services::{self, Ipc, ServiceError};
use ipc_types::{Event, Plan, StateSample, Stats};

/// A receive on one of the channels failed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("receiving on {channel}: {detail}")]
pub struct ReceiveError {
    pub channel: &'static str,
    pub detail: String,
}

/// Ports drop before their node (field order).
pub struct Collector {
    book: HopBook,
    stats: Option<Box<Stats>>,
    last_state: Option<StateSample>,
    /// The first sample of the first stance, where the hops' forward travel is counted from.
    first_stance_state: Option<StateSample>,
    state_samples: u64,
    /// Cycles missing between consecutive state samples (samples this collector lost).
    lost_state_samples: u64,
    rejected: u64,
    state: Subscriber<Ipc, StateSample, ()>,
    events: Subscriber<Ipc, Event, ()>,
    plans: Subscriber<Ipc, Plan, ()>,
    stats_sub: Subscriber<Ipc, Stats, ()>,
    state_service:
        iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, StateSample, ()>,
    _node: Node<Ipc>,
}

fn sub_err(service: &str, e: &dyn std::fmt::Debug) -> ServiceError {
    ServiceError {
        service: services::name(service),
        op: "creating a subscriber",
        detail: format!("{e:?}"),
    }
}

impl Collector {
    /// Opens the four channels in this process's `HOPPER_IPC_PREFIX` namespace; `l0_m` is the
    /// model's rod length (for the clearance).
    pub fn open(l0_m: f64) -> Result<Self, ServiceError> {
        Self::open_in(l0_m, services::env_prefix().as_deref())
    }

    /// [`Collector::open`] in the namespace `prefix`.
    pub fn open_in(l0_m: f64, prefix: Option<&str>) -> Result<Self, ServiceError> {
        let node = services::node()?;
        let state_service = services::open_state_in(&node, prefix)?;
        let state = state_service
            .subscriber_builder()
            .buffer_size(services::STATE_QUEUE)
            .create()
            .map_err(|e| sub_err(services::STATE, &e))?;
        let events = services::open_events_in(&node, prefix)?
            .subscriber_builder()
            .buffer_size(services::EVENTS_QUEUE)
            .create()
            .map_err(|e| sub_err(services::EVENTS, &e))?;
        let plans = services::open_plan_in(&node, prefix)?
            .subscriber_builder()
            .buffer_size(services::PLAN_QUEUE)
            .create()
            .map_err(|e| sub_err(services::PLAN, &e))?;
        let stats_sub = services::open_stats_in(&node, prefix)?
            .subscriber_builder()
            .buffer_size(services::STATS_QUEUE)
            .create()
            .map_err(|e| sub_err(services::STATS, &e))?;
        Ok(Self {
            book: HopBook::new(l0_m),
            stats: None,
            last_state: None,
            first_stance_state: None,
            state_samples: 0,
            lost_state_samples: 0,
            rejected: 0,
            state,
            events,
            plans,
            stats_sub,
            state_service,
            _node: node,
        })
    }

    /// Processes publishing on hopper/state in this namespace: a hopperd (dead ones were
    /// cleaned up when this collector's node was made).
    pub fn state_publishers(&self) -> usize {
        self.state_service.dynamic_config().number_of_publishers()
    }

    pub fn book(&self) -> &HopBook {
        &self.book
    }

    /// The newest hopper/stats sample.
    pub fn stats(&self) -> Option<&Stats> {
        self.stats.as_deref()
    }

    pub fn last_state(&self) -> Option<&StateSample> {
        self.last_state.as_ref()
    }

    /// The hip's mean forward speed from the first touchdown to the newest sample (the planar
    /// robot's boom x; 0 for the 1D robot), or None before there is a time span.
    pub fn forward_speed_m_per_s(&self) -> Option<f64> {
        let (first, last) = (self.first_stance_state?, self.last_state?);
        let dt_s = last.t_s - first.t_s;
        (dt_s > 0.0).then(|| (last.x_m - first.x_m) / dt_s)
    }

    pub fn state_samples(&self) -> u64 {
        self.state_samples
    }

    /// State samples lost: cycles missing between consecutive samples received.
    pub fn lost_state_samples(&self) -> u64 {
        self.lost_state_samples
    }

    /// Samples refused by `validate` (another layout, a bad code).
    pub fn rejected(&self) -> u64 {
        self.rejected
    }

    /// Takes everything queued on the four channels.
    pub fn poll(&mut self) -> Result<(), ReceiveError> {
        let err = |channel: &'static str| {
            move |e: iceoryx2::port::ReceiveError| ReceiveError {
                channel,
                detail: format!("{e:?}"),
            }
        };
        while let Some(p) = self.plans.receive().map_err(err(services::PLAN))? {
            self.book.on_plan(&p);
        }
        while let Some(s) = self.state.receive().map_err(err(services::STATE))? {
            let s = *s;
            if s.validate().is_err() {
                self.rejected += 1;
                continue;
            }
            self.state_samples += 1;
            if let Some(last) = &self.last_state {
                self.lost_state_samples += s.cycle.saturating_sub(last.cycle + 1);
            }
            self.book.on_state(&s);
            if s.stance_id >= 1 && self.first_stance_state.is_none() {
                self.first_stance_state = Some(s);
            }
            self.last_state = Some(s);
        }
        while let Some(p) = self.plans.receive().map_err(err(services::PLAN))? {
            self.book.on_plan(&p);
        }
        while let Some(e) = self.events.receive().map_err(err(services::EVENTS))? {
            self.book.on_event(&e);
        }
        while let Some(s) = self.stats_sub.receive().map_err(err(services::STATS))? {
            if s.validate().is_ok() {
                self.stats = Some(Box::new(*s));
            } else {
                self.rejected += 1;
            }
        }
        Ok(())
    }
}
