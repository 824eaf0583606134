//! A recording decoded into payloads and ordered by cycle: the state samples, the events, the
//! plan each stance used and the cycle each stance touched down in. `replay` and `log plot`
//! read recordings through this.

use crate::diag::json;
use crate::diag::recording::{Recording, TOPIC_EVENTS, TOPIC_PLAN, TOPIC_STATE};
use ipc_types::{Event, EventKind, Phase, Plan, PlanValidity, StateSample};
use std::collections::BTreeMap;

#[derive(Debug, Default)]
pub struct Timeline {
    /// In cycle order, one per cycle (a repeated cycle number is refused).
    pub states: Vec<StateSample>,
    pub events: Vec<Event>,
    /// The first plan recorded for each stance id (hopperd takes the first one that arrives).
    pub plans: BTreeMap<u64, Box<Plan>>,
    /// The receding FF's re-solves: every later plan of a stance, by (stance id, from_cycle).
    pub replans: BTreeMap<(u64, u64), Box<Plan>>,
    /// The cycle each stance began in: its Touchdown event's, else its first stance sample's.
    pub touchdowns: BTreeMap<u64, u64>,
}

impl Timeline {
    pub fn from_recording(rec: &Recording) -> Result<Self, String> {
        let mut t = Timeline::default();
        for (i, m) in rec.topic(TOPIC_STATE).enumerate() {
            let s = json::state_from(&m.value).map_err(|e| format!("state message {i}: {e}"))?;
            t.states.push(s);
        }
        t.states.sort_by_key(|s| s.cycle);
        if let Some(w) = t.states.windows(2).find(|w| w[0].cycle == w[1].cycle) {
            return Err(format!(
                "cycle {} is recorded twice (two hopperd runs in one recording?)",
                w[0].cycle
            ));
        }
        for (i, m) in rec.topic(TOPIC_EVENTS).enumerate() {
            t.events
                .push(json::event_from(&m.value).map_err(|e| format!("event message {i}: {e}"))?);
        }
        t.events.sort_by_key(|e| e.cycle);
        for (i, m) in rec.topic(TOPIC_PLAN).enumerate() {
            let p = json::plan_from(&m.value).map_err(|e| format!("plan message {i}: {e}"))?;
            match t.plans.entry(p.stance_id) {
                std::collections::btree_map::Entry::Vacant(v) => {
                    v.insert(p);
                }
                std::collections::btree_map::Entry::Occupied(_) => {
                    t.replans.insert((p.stance_id, p.from_cycle), p);
                }
            }
        }
        for e in &t.events {
            if e.kind == EventKind::Touchdown.code() {
                t.touchdowns.entry(e.stance_id).or_insert(e.cycle);
            }
        }
        for s in &t.states {
            if s.phase == Phase::Stance.code() {
                t.touchdowns.entry(s.stance_id).or_insert(s.cycle);
            }
        }
        Ok(t)
    }

    /// The plan of stance `id` if it is usable (not `Invalid`).
    pub fn usable_plan(&self, id: u64) -> Option<&Plan> {
        self.plans
            .get(&id)
            .map(|p| &**p)
            .filter(|p| p.validity != PlanValidity::Invalid.code())
    }

    /// The plan hopperd followed in sample `s` (one flagged `PLAN_ACTIVE`) and the cycle its
    /// reference starts at: the receding re-solve the sample's `plan_from_cycle` names, else
    /// the stance's first plan from its touchdown (recordings before `plan_from_cycle` have 0
    /// there). None when the recording does not hold it.
    pub fn plan_in_force(&self, s: &StateSample) -> Option<(&Plan, u64)> {
        let td = *self.touchdowns.get(&s.stance_id)?;
        let from = s.plan_from_cycle;
        if from != 0 && from != td {
            let p = self.replans.get(&(s.stance_id, from))?;
            return (p.validity != PlanValidity::Invalid.code()).then_some((&**p, from));
        }
        Some((self.usable_plan(s.stance_id)?, td))
    }

    /// (stance id, t_s, achieved apex, desired apex) of each Apex event whose stance has a plan.
    pub fn apexes(&self) -> Vec<(u64, f64, f64, f64)> {
        self.events
            .iter()
            .filter(|e| e.kind == EventKind::Apex.code())
            .filter_map(|e| {
                let p = self.plans.get(&e.stance_id)?;
                Some((e.stance_id, e.t_s, e.value, p.h_des_m))
            })
            .collect()
    }
}
