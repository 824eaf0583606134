//! What `hopper log record` and `hopper foxglove` both do with hopperd's channels: attach to
//! hopper/state, hopper/events, hopper/plan, hopper/stats and hopper/model (and optionally a CAN
//! bus), take
//! everything waiting, stamped with its receive time and validated ([`drain`]), and turn each
//! message into the JSON of the recordings ([`Item::encode`]), so a recording and the live view
//! carry the same topics, schemas ([`super::recording::channel_schema`]) and messages.

use crate::diag::ipc::{self, Ipc};
use crate::diag::json;
use crate::diag::recording::{
    TOPIC_CAN, TOPIC_EVENTS, TOPIC_MODEL, TOPIC_PLAN, TOPIC_STATE, TOPIC_STATS, ns_of_s,
};
use can_driver::{CanBus, CanFrame};
use iceoryx2::node::Node;
use iceoryx2::port::subscriber::Subscriber;
use ipc_types::services;
use ipc_types::{Event, ModelEstimate, Plan, StateSample, Stats};

/// The channel subscribers (and, for `log record --can`, the bus).
pub struct Ports {
    state: Subscriber<Ipc, StateSample, ()>,
    events: Subscriber<Ipc, Event, ()>,
    plan: Subscriber<Ipc, Plan, ()>,
    stats: Subscriber<Ipc, Stats, ()>,
    model: Subscriber<Ipc, ModelEstimate, ()>,
    pub bus: Option<Box<dyn CanBus>>,
}

impl Ports {
    /// Subscribes to the five channels with ipc-types' settings (safe overflow checked: hopperd
    /// never waits for us).
    pub fn attach(node: &Node<Ipc>, bus: Option<Box<dyn CanBus>>) -> Result<Self, String> {
        let rt = |e: services::ServiceError| e.to_string();
        Ok(Self {
            state: ipc::subscriber(&services::open_state(node).map_err(rt)?, services::STATE)?,
            events: ipc::subscriber(&services::open_events(node).map_err(rt)?, services::EVENTS)?,
            plan: ipc::subscriber(&services::open_plan(node).map_err(rt)?, services::PLAN)?,
            stats: ipc::subscriber(&services::open_stats(node).map_err(rt)?, services::STATS)?,
            model: ipc::subscriber(&services::open_model(node).map_err(rt)?, services::MODEL)?,
            bus,
        })
    }
}

/// One received message, stamped with its receive time (ns since the Unix epoch).
pub enum Item {
    State(StateSample, u64),
    Event(Event, u64),
    Plan(Box<Plan>, u64),
    Stats(Box<Stats>, u64),
    Model(ModelEstimate, u64),
    Can(CanFrame, f64, u64),
}

/// Where an encoded message goes and its two times (as in [`super::recording`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stamp {
    pub topic: &'static str,
    pub log_time_ns: u64,
    pub publish_time_ns: u64,
}

impl Item {
    /// The topic this message goes to.
    pub fn topic(&self) -> &'static str {
        match self {
            Item::State(..) => TOPIC_STATE,
            Item::Event(..) => TOPIC_EVENTS,
            Item::Plan(..) => TOPIC_PLAN,
            Item::Stats(..) => TOPIC_STATS,
            Item::Model(..) => TOPIC_MODEL,
            Item::Can(..) => TOPIC_CAN,
        }
    }

    /// Writes the message's JSON (the recordings' form) into `buf`, which is cleared first.
    pub fn encode(&self, buf: &mut Vec<u8>) -> Result<Stamp, String> {
        buf.clear();
        let json_err = |e: serde_json::Error| e.to_string();
        let (log_time_ns, publish_time_ns) = match self {
            Item::State(p, t) => {
                json::write_state(buf, p)?;
                (*t, ns_of_s(p.t_s))
            }
            Item::Event(p, t) => {
                serde_json::to_writer(&mut *buf, &json::event(p)).map_err(json_err)?;
                (*t, ns_of_s(p.t_s))
            }
            // A plan has no time of its own.
            Item::Plan(p, t) => {
                serde_json::to_writer(&mut *buf, &json::plan(p)).map_err(json_err)?;
                (*t, 0)
            }
            Item::Stats(p, t) => {
                serde_json::to_writer(&mut *buf, &json::stats(p)).map_err(json_err)?;
                (*t, ns_of_s(p.t_s))
            }
            Item::Model(p, t) => {
                serde_json::to_writer(&mut *buf, &json::model(p)).map_err(json_err)?;
                (*t, ns_of_s(p.t_s))
            }
            Item::Can(f, t_s, t) => {
                json::write_can_frame(buf, f, *t_s)?;
                (*t, ns_of_s(*t_s))
            }
        };
        Ok(Stamp {
            topic: self.topic(),
            log_time_ns,
            publish_time_ns,
        })
    }
}

/// What was received and lost so far.
#[derive(Debug, Default)]
pub struct Tally {
    last_cycle: Option<u64>,
    /// Gaps in the state samples' cycle numbers (samples lost because we fell behind).
    pub state_gaps: u64,
    /// State samples lost in those gaps.
    pub state_lost: u64,
    /// Samples whose payload failed its own checks (not passed on).
    pub rejected: u64,
}

fn rx_err(what: &str, e: impl std::fmt::Debug) -> String {
    format!("receiving from {what}: {e:?}")
}

/// Takes everything waiting on every port into `out`; gaps and refusals go to `tally`.
pub fn drain(ports: &mut Ports, out: &mut Vec<Item>, tally: &mut Tally) -> Result<(), String> {
    let now = ipc::wall_ns;
    while let Some(s) = ports.state.receive().map_err(|e| rx_err(TOPIC_STATE, e))? {
        let p = s.payload();
        if p.validate().is_err() {
            tally.rejected += 1;
            continue;
        }
        if let Some(last) = tally.last_cycle
            && p.cycle > last + 1
        {
            tally.state_gaps += 1;
            tally.state_lost += p.cycle - last - 1;
        }
        tally.last_cycle = Some(p.cycle);
        out.push(Item::State(*p, now()));
    }
    while let Some(s) = ports
        .events
        .receive()
        .map_err(|e| rx_err(TOPIC_EVENTS, e))?
    {
        match s.payload().validate() {
            Ok(_) => out.push(Item::Event(*s.payload(), now())),
            Err(_) => tally.rejected += 1,
        }
    }
    while let Some(s) = ports.plan.receive().map_err(|e| rx_err(TOPIC_PLAN, e))? {
        match s.payload().validate() {
            Ok(_) => out.push(Item::Plan(Box::new(*s.payload()), now())),
            Err(_) => tally.rejected += 1,
        }
    }
    while let Some(s) = ports.stats.receive().map_err(|e| rx_err(TOPIC_STATS, e))? {
        match s.payload().validate() {
            Ok(()) => out.push(Item::Stats(Box::new(*s.payload()), now())),
            Err(_) => tally.rejected += 1,
        }
    }
    while let Some(s) = ports.model.receive().map_err(|e| rx_err(TOPIC_MODEL, e))? {
        match s.payload().validate() {
            Ok(_) => out.push(Item::Model(*s.payload(), now())),
            Err(_) => tally.rejected += 1,
        }
    }
    if let Some(bus) = ports.bus.as_mut() {
        while let Some(ev) = bus.try_recv().map_err(|e| format!("the bus: {e}"))? {
            out.push(Item::Can(*ev.frame(), ipc::monotonic_s(), now()));
        }
    }
    Ok(())
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    /// The bytes are the recordings' JSON of the payload, the times those of an MCAP message.
    #[test]
    fn an_item_encodes_as_the_recordings_json() {
        let mut s = StateSample::zeroed();
        s.cycle = 42;
        s.t_s = 1.5;
        s.l_m = 0.1 + 0.2;
        let mut buf = b"left over".to_vec();
        let stamp = Item::State(s, 7).encode(&mut buf).unwrap();
        assert_eq!(
            stamp,
            Stamp {
                topic: TOPIC_STATE,
                log_time_ns: 7,
                publish_time_ns: 1_500_000_000
            }
        );
        let v: serde_json::Value = serde_json::from_slice(&buf).unwrap();
        assert_eq!(v, json::state(&s));
        assert_eq!(json::state_from(&v).unwrap(), s);
        let mut p = Plan::zeroed();
        p.n_samples = 2;
        let stamp = Item::Plan(Box::new(p), 9).encode(&mut buf).unwrap();
        assert_eq!((stamp.topic, stamp.publish_time_ns), (TOPIC_PLAN, 0));
        let v: serde_json::Value = serde_json::from_slice(&buf).unwrap();
        assert_eq!(v, json::plan(&p));
        let m = ipc_types::ModelEstimate {
            t_s: 2.0,
            f1_n: 1.39,
            f1_std_n: 0.1,
            ..ipc_types::ModelEstimate::zeroed()
        };
        let stamp = Item::Model(m, 11).encode(&mut buf).unwrap();
        assert_eq!(
            (stamp.topic, stamp.publish_time_ns),
            (TOPIC_MODEL, 2_000_000_000)
        );
        let v: serde_json::Value = serde_json::from_slice(&buf).unwrap();
        assert_eq!(v["f1_n"], 1.39);
        assert_eq!(v["f1_std_n"], 0.1);
        assert_eq!(v["reset_reason_name"], "none");
        assert_eq!(v["source_name"], "config");
    }
}
