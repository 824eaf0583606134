//! The hops of a run, from what hopperd and the planner publish: each stance's touchdown sample
//! (its target and ground) and currents from hopper/state, its plan from hopper/plan, and the
//! apex after it from the Apex event on hopper/events, joined by stance id. The records are
//! plant_sim's [`HopRecord`], so AE is the in-process study's own metric (docs/hopper-model.md §5).

use control::controller::ControllerKind;
use control::ff::Reach;
use ipc_types::{
    Event, EventKind, FaultReason, Phase, Plan, PlanValidity, StateSample, state_flags,
};
pub use plant_sim::closed_loop::{HopRecord, RunResult};
use std::collections::BTreeMap;

/// One hop and how it was controlled.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hop {
    pub stance_id: u64,
    pub record: HopRecord,
    /// A valid plan for this stance was published. (Whether hopperd ran it on its fallback
    /// current is `record.fallback`.)
    pub planned: bool,
    /// Release time of the apex cycle.
    pub apex_t_s: f64,
    /// The latest wake-up of hopperd's loop during the stance (real time; 0 in lock-step).
    pub max_wakeup_latency_s: f64,
}

/// A fault hopperd reported.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultNote {
    pub reason: FaultReason,
    pub cycle: u64,
    pub value: f64,
}

#[derive(Debug, Clone, Copy, Default)]
struct StanceNotes {
    target_m: f64,
    ground_m: f64,
    sum_u_a: f64,
    max_u_a: f64,
    samples: usize,
    saturated: usize,
    fallback: bool,
    max_wakeup_s: f64,
}

#[derive(Debug, Clone, Copy)]
struct PlanNote {
    h_des_m: f64,
    ground_m: f64,
    u_ff_a: f64,
    predicted_apex_m: f64,
    reach: Reach,
}

/// Stances, plans and apexes seen so far, joined into [`Hop`]s.
#[derive(Debug, Clone)]
pub struct HopBook {
    l0_m: f64,
    stances: BTreeMap<u64, StanceNotes>,
    plans: BTreeMap<u64, PlanNote>,
    hops: Vec<Hop>,
    faults: Vec<FaultNote>,
    last_apex_stance: Option<u64>,
    /// A landing after `Stop` began: its apexes are no hops of the schedule.
    landing: bool,
}

/// Stances older than this many behind the newest are forgotten (bounded memory).
const KEEP_STANCES: u64 = 64;

impl HopBook {
    /// `l0_m`: the rod length the clearance is measured from (the model's L0).
    pub fn new(l0_m: f64) -> Self {
        Self {
            l0_m,
            stances: BTreeMap::new(),
            plans: BTreeMap::new(),
            hops: Vec::new(),
            faults: Vec::new(),
            last_apex_stance: None,
            landing: false,
        }
    }

    pub fn hops(&self) -> &[Hop] {
        &self.hops
    }

    pub fn faults(&self) -> &[FaultNote] {
        &self.faults
    }

    /// A state sample (refused ones are ignored: the caller counts them).
    pub fn on_state(&mut self, s: &StateSample) {
        if s.validate() != Ok(Phase::Stance) || s.stance_id == 0 {
            return;
        }
        if !self.stances.contains_key(&s.stance_id) {
            self.forget_before(s.stance_id);
        }
        let n = self.stances.entry(s.stance_id).or_insert(StanceNotes {
            target_m: s.apex_target_m,
            ground_m: s.y_m - s.l_m,
            ..StanceNotes::default()
        });
        n.sum_u_a += s.u_a;
        n.max_u_a = n.max_u_a.max(s.u_a);
        n.samples += 1;
        n.saturated += usize::from(s.flags & state_flags::SATURATED != 0);
        n.fallback |= s.flags & state_flags::PLAN_FALLBACK != 0;
        n.max_wakeup_s = n.max_wakeup_s.max(s.wakeup_latency_s);
    }

    /// A plan (`Invalid` ones only say the planner failed: the stance then has no plan).
    pub fn on_plan(&mut self, p: &Plan) {
        let reach = match p.validate() {
            Ok(PlanValidity::Reached) => Reach::Reached,
            Ok(PlanValidity::TooHigh) => Reach::TooHigh {
                nearest_apex_m: p.predicted_apex_m,
            },
            Ok(PlanValidity::TooLow) => Reach::TooLow {
                nearest_apex_m: p.predicted_apex_m,
            },
            Ok(PlanValidity::Invalid) | Err(_) => return,
        };
        self.plans.insert(
            p.stance_id,
            PlanNote {
                h_des_m: p.h_des_m,
                ground_m: p.ground_m,
                u_ff_a: p.u_ff_a,
                predicted_apex_m: p.predicted_apex_m,
                reach,
            },
        );
    }

    /// An event: an Apex after a stance we saw closes a hop; faults are noted.
    pub fn on_event(&mut self, e: &Event) {
        match e.validate() {
            Ok((EventKind::Apex, _)) if !self.landing => self.on_apex(e),
            Ok((EventKind::Landing, _)) => self.landing = true,
            Ok((EventKind::Fault, Some(reason))) => self.faults.push(FaultNote {
                reason,
                cycle: e.cycle,
                value: e.value,
            }),
            _ => {}
        }
    }

    fn on_apex(&mut self, e: &Event) {
        if self.last_apex_stance == Some(e.stance_id) {
            return;
        }
        let Some(stance) = self.stances.get(&e.stance_id).copied() else {
            return;
        };
        self.last_apex_stance = Some(e.stance_id);
        let plan = self.plans.get(&e.stance_id).copied();
        let (desired_apex_m, ground_m) = match plan {
            Some(p) => (p.h_des_m, p.ground_m),
            None => (stance.target_m, stance.ground_m),
        };
        let record = HopRecord {
            desired_apex_m,
            achieved_apex_m: e.value,
            clearance_m: desired_apex_m - (ground_m + self.l0_m),
            ground_m,
            u_ff_a: plan.map_or(0.0, |p| p.u_ff_a),
            predicted_apex_m: plan.map_or(f64::NAN, |p| p.predicted_apex_m),
            reach: plan.map_or(Reach::Reached, |p| p.reach),
            mean_current_a: stance.sum_u_a / stance.samples.max(1) as f64,
            max_current_a: stance.max_u_a,
            saturated_samples: stance.saturated,
            stance_samples: stance.samples,
            fallback: stance.fallback,
            // The stack's samples do not carry the planar hop's angles per stance.
            planar: None,
        };
        self.hops.push(Hop {
            stance_id: e.stance_id,
            record,
            planned: plan.is_some(),
            apex_t_s: e.t_s,
            max_wakeup_latency_s: stance.max_wakeup_s,
        });
    }

    fn forget_before(&mut self, newest: u64) {
        let keep_from = newest.saturating_sub(KEEP_STANCES);
        self.stances = self.stances.split_off(&keep_from);
        self.plans = self.plans.split_off(&keep_from);
    }

    /// The first `n` hops (all, if fewer) as the in-process study's result, for its metrics.
    pub fn run_result(&self, kind: ControllerKind, n: usize) -> RunResult {
        run_result_of(kind, &self.hops[..n.min(self.hops.len())])
    }
}

/// `hops` of a `kind` run as the in-process study's result, for its metrics.
pub fn run_result_of(kind: ControllerKind, hops: &[Hop]) -> RunResult {
    RunResult {
        kind,
        hops: hops.iter().map(|h| h.record).collect(),
        stalled_at: None,
    }
}

/// AE of docs/hopper-model.md §5 over `hops`, in percent (plant_sim's [`RunResult::ae_pct`]).
pub fn ae_pct(hops: &[Hop]) -> f64 {
    run_result_of(ControllerKind::FfEfl, hops).ae_pct()
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    const L0: f64 = 0.534;

    fn stance(cycle: u64, id: u64, u_a: f64, target_m: f64) -> StateSample {
        StateSample {
            cycle,
            phase: Phase::Stance.code(),
            stance_id: id,
            y_m: 0.53 + 0.01,
            l_m: 0.53,
            u_a,
            apex_target_m: target_m,
            ..StateSample::zeroed()
        }
    }

    fn plan(id: u64, h_des_m: f64, ground_m: f64) -> Plan {
        let mut p = Plan {
            stance_id: id,
            h_des_m,
            ground_m,
            u_ff_a: 5.0,
            predicted_apex_m: h_des_m,
            dt_s: 0.001,
            n_samples: 1,
            validity: PlanValidity::Reached.code(),
            ..Plan::zeroed()
        };
        p.samples[0].l_m = L0;
        p
    }

    fn apex(id: u64, y_m: f64) -> Event {
        Event::new(EventKind::Apex, 1000 * id, id as f64, id, y_m)
    }

    #[test]
    fn a_plan_and_the_apex_of_its_stance_make_one_hop_with_the_studys_metric() {
        let mut b = HopBook::new(L0);
        b.on_state(&stance(10, 1, 4.0, 0.67));
        b.on_state(&stance(11, 1, 6.0, 0.67));
        b.on_plan(&plan(1, 0.674, 0.002));
        b.on_event(&apex(1, 0.684));
        b.on_event(&apex(1, 0.684)); // a repeat is not a second hop
        assert_eq!(b.hops().len(), 1);
        let h = b.hops()[0];
        assert!(h.planned && !h.record.fallback);
        assert_eq!(
            h.record.desired_apex_m, 0.674,
            "the plan's h_des, not the sample's"
        );
        assert!((h.record.clearance_m - (0.674 - 0.002 - L0)).abs() < 1e-12);
        assert_eq!(h.record.mean_current_a, 5.0);
        assert_eq!(h.record.max_current_a, 6.0);
        assert_eq!(h.record.stance_samples, 2);
        // AE: |0.684 − 0.674| / 0.138 = 7.246 %
        let want = 100.0 * 0.01 / (0.674 - 0.002 - L0);
        assert!((ae_pct(b.hops()) - want).abs() < 1e-9);
        assert!((b.run_result(ControllerKind::Ff, 30).ae_pct() - want).abs() < 1e-9);
    }

    #[test]
    fn a_stance_without_a_plan_counts_with_the_samples_target_and_ground() {
        let mut b = HopBook::new(L0);
        let mut s = stance(10, 2, 3.0, 0.65);
        s.flags = state_flags::PLAN_FALLBACK;
        b.on_state(&s);
        let mut invalid = plan(2, 0.7, 0.0);
        invalid.validity = PlanValidity::Invalid.code();
        b.on_plan(&invalid);
        b.on_event(&apex(2, 0.64));
        let h = b.hops()[0];
        assert!(!h.planned && h.record.fallback);
        assert_eq!(h.record.desired_apex_m, 0.65);
        assert!((h.record.ground_m - 0.01).abs() < 1e-12);
    }

    #[test]
    fn apexes_without_a_stance_seen_and_the_start_apex_make_no_hop() {
        let mut b = HopBook::new(L0);
        b.on_event(&apex(0, 0.634));
        b.on_event(&apex(5, 0.7));
        assert!(b.hops().is_empty());
        let mut f = Event::new(EventKind::Fault, 7, 0.0, 0, 0.2);
        f.reason = FaultReason::LaOutOfLimits.code();
        b.on_event(&f);
        assert_eq!(b.faults()[0].reason, FaultReason::LaOutOfLimits);
    }

    #[test]
    fn apexes_of_a_landing_after_stop_are_no_hops() {
        let mut b = HopBook::new(L0);
        b.on_state(&stance(10, 2, 3.0, 0.65));
        b.on_event(&apex(2, 0.64));
        b.on_event(&Event::new(EventKind::Landing, 20, 0.02, 3, 0.0));
        b.on_state(&stance(30, 3, 1.0, 0.65));
        b.on_event(&apex(3, 0.6));
        assert_eq!(b.hops().len(), 1);
    }

    #[test]
    fn old_stances_are_forgotten() {
        let mut b = HopBook::new(L0);
        for id in 1..=200 {
            b.on_state(&stance(id * 10, id, 1.0, 0.6));
        }
        assert!(b.stances.len() <= KEEP_STANCES as usize + 1);
        assert!(b.stances.contains_key(&200));
    }
}
