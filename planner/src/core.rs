//! The planner without its ports: state samples and events in, plans out, everything counted.
//! The binary feeds it what it receives and publishes what it returns; tests feed it scripts.

use crate::config::PlannerConfig;
use crate::footing::Footing;
use crate::online_model::{
    Belief, CURRENT_LEAD_S, ModelUpdate, OnlineModel, PLL_BANDWIDTH_RAD_PER_S,
};
use crate::solve::{PlanError, StancePlanner};
use crate::stats::{PlannerStats, since_release_ns};
use crate::tracker::TouchdownTracker;
use crate::trim::Trimming;
use control::controller::ControllerError;
use ipc_types::{
    BeliefSource, Event, EventKind, ModelEstimate, PayloadError, Plan, PlanValidity, StateSample,
    state_flags,
};
use std::time::Instant;

/// What one received sample led to.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// Nothing to publish.
    Nothing,
    /// A plan is ready in [`PlannerCore::plan`]; publish it, then call
    /// [`PlannerCore::published`]. `error` says why it is `Invalid`, if it is.
    Publish { error: Option<PlanError> },
}

/// Why the core could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CoreError {
    #[error("the believed model cannot be planned on: {0}")]
    Controller(#[from] ControllerError),
    #[error("online identification: {0}")]
    Identify(#[from] control::identify::IdentError),
    #[error(
        "online identification is the 1D robot's: the planar model config cannot be identified \
         (run hopper-planner with --identify off)"
    )]
    PlanarIdentify,
}

/// What the re-solves of a stance keep from its touchdown plan.
#[derive(Debug, Clone, Copy, PartialEq)]
struct PlannedStance {
    stance_id: u64,
    ground_m: f64,
    target_m: f64,
    aimed_m: f64,
}

/// Tracker, stance planner, the plan being published, and the counters.
pub struct PlannerCore {
    tracker: TouchdownTracker,
    planner: StancePlanner,
    /// The belief the plans are solved on, and the online estimate.
    model: OnlineModel,
    /// A hop ended or the estimate reset since [`PlannerCore::take_model`] was last called.
    model_due: Option<ModelUpdate>,
    plan: Box<Plan>,
    stats: PlannerStats,
    /// The touchdown sample the current plan was made from, and when it was received.
    planned_from: Option<(StateSample, u64)>,
    /// The learned foot sink the plans' ground is raised by, if it is learned.
    footing: Option<Footing>,
    /// The apex trim the plans are aimed with, if the misses are learned.
    trimming: Option<Trimming>,
    /// The stance planned last, the ground its plan stands on, and the target it was planned
    /// for and the apex aimed at to land there (the receding FF's re-solves keep them, as the
    /// in-process loop keeps its plan's); None until a valid plan.
    planned_stance: Option<PlannedStance>,
}

impl PlannerCore {
    /// Plans on the config's model, without identification.
    pub fn new(cfg: &PlannerConfig) -> Result<Self, CoreError> {
        let belief = Belief {
            params: cfg.model.model,
            source: BeliefSource::Config,
        };
        Self::with_belief(cfg, &belief, false)
    }

    /// Plans on `belief` (the config's model or a saved estimate); with `identify`, learns γ, b1
    /// and f1 online from hopper/state and plans each stance on the estimate at the last apex.
    pub fn with_belief(
        cfg: &PlannerConfig,
        belief: &Belief,
        identify: bool,
    ) -> Result<Self, CoreError> {
        Self::with_belief_and_lead(
            cfg,
            belief,
            identify,
            CURRENT_LEAD_S,
            PLL_BANDWIDTH_RAD_PER_S,
        )
    }

    /// [`PlannerCore::with_belief`] with the commands reaching the drives `current_lead_s` after
    /// their sample instead of [`CURRENT_LEAD_S`] (a robot's own bus latency and estimate age:
    /// hopper-planner's `--current-lead-ms`), the modelled current taken through an encoder PLL
    /// of `pll_bandwidth_rad_per_s` (hopper-planner's `--pll-bandwidth-rad-per-s`: the drives'
    /// `encoder.config.bandwidth`). The estimator regresses the positions as the drives read
    /// them (hopper/state's `la_read_m`, `l_read_m`), so hopperd's observer look-ahead does not
    /// enter the lead.
    pub fn with_belief_and_lead(
        cfg: &PlannerConfig,
        belief: &Belief,
        identify: bool,
        current_lead_s: f64,
        pll_bandwidth_rad_per_s: f64,
    ) -> Result<Self, CoreError> {
        if identify && cfg.model.planar.is_some() {
            return Err(CoreError::PlanarIdentify);
        }
        let observer = &cfg.daemon.observer;
        let model = OnlineModel::with_current_lead(
            &cfg.model.model,
            belief,
            identify,
            cfg.period_s,
            observer.current_bandwidth_rad_per_s,
            current_lead_s,
            pll_bandwidth_rad_per_s,
        )?;
        let planner = StancePlanner::new(cfg)?.with_params(model.believed())?;
        Ok(Self {
            tracker: TouchdownTracker::new(),
            planner,
            model,
            model_due: None,
            plan: Box::new(Plan::zeroed()),
            stats: PlannerStats::default(),
            planned_from: None,
            footing: None,
            trimming: None,
            planned_stance: None,
        })
    }

    /// Plans each stance on the ground raised by the foot's sink `footing` learns from the
    /// stances before (`None`: on the ground as the touchdown sample reads it).
    pub fn with_footing(mut self, footing: Option<Footing>) -> Self {
        self.stats.foot_sink_m = footing.as_ref().map(|f| f.sink().sink_m());
        self.footing = footing;
        self
    }

    /// Aims each stance with the apex trim `trimming` learns from the hops before (`None`: at
    /// the sample's target).
    pub fn with_trimming(mut self, trimming: Option<Trimming>) -> Self {
        self.trimming = trimming;
        self.note_trim();
        self
    }

    /// The current range the plans keep to.
    pub fn limits(&self) -> control::CurrentLimits {
        self.planner.limits()
    }

    pub fn stats(&self) -> &PlannerStats {
        &self.stats
    }

    /// The belief and the online estimate.
    pub fn model(&self) -> &OnlineModel {
        &self.model
    }

    /// What hopper/model should say now, if a hop ended or the estimate reset since the last
    /// call (and why), else None.
    pub fn take_model(&mut self) -> Option<(ModelUpdate, ModelEstimate)> {
        self.model_due.take().map(|u| (u, self.model.sample()))
    }

    /// The plan of the last [`Outcome::Publish`].
    pub fn plan(&self) -> &Plan {
        &self.plan
    }

    /// A received state sample, `now_ns` its CLOCK_MONOTONIC receive time. `newest`: it is the
    /// last one of a drain right after hopperd's wake-up notification, so its age is the
    /// publish → receive latency (a drain on the wait's timeout would measure the time since the
    /// last publish instead).
    pub fn on_state(
        &mut self,
        s: &StateSample,
        now_ns: u64,
        newest: bool,
    ) -> Result<Outcome, PayloadError> {
        let phase = s.validate().inspect_err(|_| {
            self.stats.rejected_samples += 1;
            self.model.on_refused();
        })?;
        self.stats.state_samples += 1;
        self.follow_model(s, phase);
        self.follow_footing(s, phase);
        if let Some(t) = self.trimming.as_mut() {
            t.on_phase(phase);
        }
        if newest && let Some(ns) = since_release_ns(now_ns, s.t_s) {
            self.stats.state_latency.record(ns);
        }
        let touchdown = self.tracker.on_state(s, phase);
        self.stats.hopperd_restarts = self.tracker.restarts();
        if touchdown.is_none() && s.flags & state_flags::REPLAN_DUE != 0 {
            return Ok(self.replan_from(s, phase, now_ns));
        }
        Ok(self.plan_from(touchdown, now_ns))
    }

    /// The receding FF's re-solve hopperd asked for with `s` (marked `REPLAN_DUE`): from its
    /// state, on the ground and towards the target of its stance's plan; `Invalid` if it cannot
    /// be made (hopperd keeps the plan in force), nothing for a stance not planned here.
    fn replan_from(&mut self, s: &StateSample, phase: ipc_types::Phase, now_ns: u64) -> Outcome {
        let planned = self.planned_stance.filter(|p| p.stance_id == s.stance_id);
        let (Some(p), ipc_types::Phase::Stance) = (planned, phase) else {
            self.stats.replans_unplanned += 1;
            return Outcome::Nothing;
        };
        // The touchdown plan's aim, unless hopperd's target changed since: then the new target,
        // as asked (the trim learned nothing about it).
        let aim_m = if s.apex_target_m == p.target_m {
            p.aimed_m
        } else {
            s.apex_target_m
        };
        let result = self.solve(s, p.ground_m, aim_m, now_ns);
        self.stats.replans += 1;
        match result {
            Ok(_) => Outcome::Publish { error: None },
            Err(e) => {
                self.stats.replan_failures += 1;
                Outcome::Publish { error: Some(e) }
            }
        }
    }

    /// The estimator reads `s`; at an apex whose estimate changed, the stance planner is rebuilt
    /// on it (between stances: a touchdown's plan never waits for a rebuild).
    fn follow_model(&mut self, s: &StateSample, phase: ipc_types::Phase) {
        let start = Instant::now();
        let update = self.model.on_state(s, phase);
        if self.model.identifying() {
            self.stats.identify.record(elapsed_ns(start));
        }
        match update {
            ModelUpdate::Nothing => return,
            ModelUpdate::Hop { rebuild: true } => self.rebuild(),
            ModelUpdate::Hop { rebuild: false } | ModelUpdate::Reset(_) => {}
        }
        if matches!(update, ModelUpdate::Reset(_)) {
            self.stats.model_resets += 1;
        }
        // A reset reported before the hop's publish is not lost by the hop's.
        if !matches!(self.model_due, Some(ModelUpdate::Reset(_))) {
            self.model_due = Some(update);
        }
    }

    fn follow_footing(&mut self, s: &StateSample, phase: ipc_types::Phase) {
        let Some(f) = self.footing.as_mut() else {
            return;
        };
        f.on_state(s, phase);
        let sink = f.sink();
        self.stats.foot_sink_m = Some(sink.sink_m());
        (self.stats.foot_sink_stances, self.stats.foot_sink_refused) = sink.counts();
    }

    fn note_trim(&mut self) {
        if let Some(t) = self.trimming.as_ref() {
            let trim = t.trim();
            self.stats.apex_trim = Some(trim.theta());
            (self.stats.apex_trim_hops, self.stats.apex_trim_refused) = trim.counts();
        }
    }

    fn rebuild(&mut self) {
        let start = Instant::now();
        match self.planner.with_params(self.model.believed()) {
            Ok(p) => {
                self.planner = p;
                self.stats.model_rebuilds += 1;
            }
            Err(_) => self.stats.model_rebuild_failures += 1,
        }
        self.stats.rebuild.record(elapsed_ns(start));
    }

    /// A received event.
    pub fn on_event(&mut self, e: &Event, now_ns: u64) -> Result<Outcome, PayloadError> {
        let (kind, _) = e
            .validate()
            .inspect_err(|_| self.stats.rejected_samples += 1)?;
        self.stats.events += 1;
        if kind == EventKind::Apex
            && let Some(t) = self.trimming.as_mut()
        {
            t.on_apex(e.stance_id, e.value);
            self.note_trim();
        }
        if kind != EventKind::Touchdown {
            return Ok(Outcome::Nothing);
        }
        let touchdown = self.tracker.on_touchdown(e.cycle, e.stance_id);
        Ok(self.plan_from(touchdown, now_ns))
    }

    fn plan_from(&mut self, touchdown: Option<StateSample>, now_ns: u64) -> Outcome {
        let Some(td) = touchdown else {
            return Outcome::Nothing;
        };
        let ground_m = self
            .footing
            .as_ref()
            .map_or_else(|| StancePlanner::ground_m(&td), |f| f.ground_m(&td));
        let aimed_m = match self.trimming.as_mut() {
            Some(t) => t.aim_m(&td, ground_m, self.planner.believed().g_m_per_s2),
            None => td.apex_target_m,
        };
        let result = self.solve(&td, ground_m, aimed_m, now_ns);
        self.planned_stance = result.is_ok().then_some(PlannedStance {
            stance_id: td.stance_id,
            ground_m,
            target_m: td.apex_target_m,
            aimed_m,
        });
        match result {
            Ok(PlanValidity::Reached) => Outcome::Publish { error: None },
            Ok(_) => {
                self.stats.unreachable_plans += 1;
                Outcome::Publish { error: None }
            }
            Err(e) => {
                self.stats.invalid_plans += 1;
                Outcome::Publish { error: Some(e) }
            }
        }
    }

    /// Plans from `s` (received at `now_ns`) on `ground_m`, aimed at `aim_m`, into the plan to
    /// publish, timed.
    fn solve(
        &mut self,
        s: &StateSample,
        ground_m: f64,
        aim_m: f64,
        now_ns: u64,
    ) -> Result<PlanValidity, PlanError> {
        let start = Instant::now();
        let result = self.planner.plan_on(s, ground_m, aim_m, &mut self.plan);
        self.stats.solve.record(elapsed_ns(start));
        self.planned_from = Some((*s, now_ns));
        result
    }

    /// The plan of the last [`Outcome::Publish`] went out at `now_ns`.
    pub fn published(&mut self, now_ns: u64) {
        self.stats.plans += 1;
        if let Some((td, received_ns)) = self.planned_from.take() {
            self.stats
                .turnaround
                .record(now_ns.saturating_sub(received_ns));
            if let Some(ns) = since_release_ns(now_ns, td.t_s) {
                self.stats.plan_latency.record(ns);
            }
        }
    }
}

fn elapsed_ns(start: Instant) -> u64 {
    start.elapsed().as_nanos().min(u128::from(u64::MAX)) as u64
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use control::HopperConfig;
    use ipc_types::{Header, LAYOUT_VERSION, LayoutMismatch, PayloadKind, Phase};

    fn core() -> PlannerCore {
        PlannerCore::new(&PlannerConfig::load(None).unwrap()).unwrap()
    }

    fn flight(cycle: u64) -> StateSample {
        StateSample {
            cycle,
            t_s: cycle as f64 * 1e-3,
            phase: Phase::Flight.code(),
            y_m: 0.6,
            l_m: HopperConfig::HOPPER_C.model.l0_m,
            apex_target_m: 0.674,
            ..StateSample::zeroed()
        }
    }

    fn touchdown(cycle: u64, stance_id: u64) -> StateSample {
        let l0 = HopperConfig::HOPPER_C.model.l0_m;
        StateSample {
            phase: Phase::Stance.code(),
            stance_id,
            l_m: l0 - 0.002,
            y_m: l0 - 0.002 + 0.003,
            dl_m_per_s: -1.2,
            dy_m_per_s: -1.2,
            ..flight(cycle)
        }
    }

    #[test]
    fn a_touchdown_gives_one_plan_for_its_stance_to_the_samples_target() {
        let mut c = core();
        assert_eq!(c.on_state(&flight(99), 0, true), Ok(Outcome::Nothing));
        let out = c.on_state(&touchdown(100, 7), 0, true).unwrap();
        assert_eq!(out, Outcome::Publish { error: None });
        assert_eq!(c.plan().stance_id, 7);
        assert_eq!(c.plan().h_des_m, 0.674);
        assert!((c.plan().ground_m - 0.003).abs() < 1e-12);
        c.published(1000);
        let ev = Event::new(EventKind::Touchdown, 100, 0.1, 7, 0.0);
        assert_eq!(c.on_event(&ev, 0), Ok(Outcome::Nothing), "already planned");
        assert_eq!(c.stats().plans, 1);
        assert_eq!(c.stats().turnaround.count(), 1);
        assert_eq!(c.stats().solve.count(), 1);
        // Lock-step times (0.1 s since "boot") give no real-time latency.
        assert_eq!(c.stats().plan_latency.count(), 0);
    }

    #[test]
    fn with_the_learned_sink_the_next_stance_is_planned_on_the_raised_ground() {
        let footing = Footing::new(1.0).unwrap();
        let mut c = core().with_footing(Some(footing));
        c.on_state(&flight(99), 0, true).unwrap();
        c.on_state(&touchdown(100, 1), 0, true).unwrap();
        assert!(
            (c.plan().ground_m - 0.003).abs() < 1e-12,
            "nothing learned yet"
        );
        c.published(0);
        // By lift-off the foot is 2 mm above the touchdown's reading: the pad had given 2 mm.
        let mut last = touchdown(101, 1);
        last.y_m += 0.002;
        c.on_state(&last, 0, true).unwrap();
        c.on_state(&flight(102), 0, true).unwrap();
        assert_eq!(c.stats().foot_sink_stances, 1);
        assert!((c.stats().foot_sink_m.unwrap() - 0.002).abs() < 1e-12);
        c.on_state(&flight(199), 0, true).unwrap();
        c.on_state(&touchdown(200, 2), 0, true).unwrap();
        assert!(
            (c.plan().ground_m - 0.005).abs() < 1e-12,
            "{}",
            c.plan().ground_m
        );
        let mm = c.stats().to_json()["foot_sink_mm"].as_f64().unwrap();
        assert!((mm - 2.0).abs() < 1e-9, "{mm}");
    }

    /// One hop through `c` from `flight(cycle)`: a stance `stance_id` planned at its touchdown,
    /// and hopperd's apex event at `apex_m` (the trim learns from the events).
    fn hop_to(c: &mut PlannerCore, cycle: u64, stance_id: u64, apex_m: f64) {
        c.on_state(&flight(cycle), 0, true).unwrap();
        c.on_state(&touchdown(cycle + 1, stance_id), 0, true)
            .unwrap();
        c.published(0);
        apex_event(c, cycle + 4, stance_id, apex_m);
    }

    /// hopperd's apex event after stance `stance_id`, at `y_m`.
    fn apex_event(c: &mut PlannerCore, cycle: u64, stance_id: u64, y_m: f64) {
        let e = Event::new(EventKind::Apex, cycle, cycle as f64 * 1e-3, stance_id, y_m);
        assert_eq!(c.on_event(&e, 0), Ok(Outcome::Nothing));
    }

    #[test]
    fn with_the_apex_trim_an_overshoot_aims_the_next_stance_lower_at_the_same_target() {
        let l0 = HopperConfig::HOPPER_C.model.l0_m;
        let trimming = Trimming::new(control::apex_trim::TrimParams::DEFAULT, l0).unwrap();
        let mut c = core().with_trimming(Some(trimming));
        let mut plain = core();
        // From the start's apex, both hops overshoot the 0.674 m target by 6 mm.
        apex_event(&mut c, 5, 0, 0.674);
        apex_event(&mut plain, 5, 0, 0.674);
        hop_to(&mut c, 10, 1, 0.680);
        hop_to(&mut plain, 10, 1, 0.680);
        assert_eq!(c.stats().apex_trim_hops, 1);
        for p in [&mut c, &mut plain] {
            p.on_state(&flight(19), 0, true).unwrap();
            p.on_state(&touchdown(20, 2), 0, true).unwrap();
        }
        let (trimmed, untrimmed) = (*c.plan(), *plain.plan());
        assert_eq!(trimmed.h_des_m, 0.674, "the target, not the aim");
        assert_eq!(untrimmed.h_des_m, 0.674);
        assert!(
            trimmed.predicted_apex_m < untrimmed.predicted_apex_m - 0.002
                && trimmed.u_ff_a < untrimmed.u_ff_a,
            "aimed {} against {}",
            trimmed.predicted_apex_m,
            untrimmed.predicted_apex_m
        );
        // A re-solve in that stance keeps the target as its h_des too.
        c.published(0);
        c.on_state(&marked(120, 2), 0, true).unwrap();
        let s = marked(120, 2);
        let again = *c.plan();
        assert_eq!(again.from_cycle, s.cycle);
        assert_eq!(again.h_des_m, 0.674);
        let json = c.stats().to_json();
        assert_eq!(json["apex_trim_hops"], 1);
        assert!(json["apex_trim_bias_mm"].as_f64().unwrap() > 0.0);
        assert!(json["apex_trim_speed_sqrt_m"].as_f64().is_some());
    }

    #[test]
    fn the_estimators_current_lead_is_the_one_given() {
        let cfg = PlannerConfig::load(None).unwrap();
        let belief = Belief {
            params: cfg.model.model,
            source: BeliefSource::Config,
        };
        // Whatever hopperd.toml's observer look-ahead: the estimator reads the positions as the
        // drives read them, before the observer.
        let default = PlannerCore::with_belief(&cfg, &belief, true).unwrap();
        let lead = default.model().current_lead_s().unwrap();
        assert!((lead - CURRENT_LEAD_S).abs() < 1e-15, "{lead}");
        let own = PlannerCore::with_belief_and_lead(&cfg, &belief, true, 0.0008, 1000.0).unwrap();
        let lead = own.model().current_lead_s().unwrap();
        assert!((lead - 0.0008).abs() < 1e-15, "{lead}");
        let off = PlannerCore::with_belief_and_lead(&cfg, &belief, false, 0.0008, 1000.0).unwrap();
        assert_eq!(off.model().current_lead_s(), None);
        // The modelled current's command reaches the loop within the period it is sent in.
        let e = PlannerCore::with_belief_and_lead(&cfg, &belief, true, 0.0011, 1000.0);
        assert!(e.is_err_and(|e| e.to_string().contains("position_age_s")));
    }

    /// A stance sample hopperd marked for the receding FF, `dt` cycles after `touchdown(100, id)`.
    fn marked(dt: u64, stance_id: u64) -> StateSample {
        let mut s = touchdown(100 + dt, stance_id);
        s.flags |= state_flags::REPLAN_DUE;
        s.l_m -= 0.01;
        s.y_m -= 0.01;
        s.dl_m_per_s = -0.3;
        s.dy_m_per_s = -0.3;
        s
    }

    #[test]
    fn a_marked_sample_is_re_solved_from_its_state_on_the_stances_ground() {
        let mut c = core();
        c.on_state(&flight(99), 0, true).unwrap();
        c.on_state(&touchdown(100, 7), 0, true).unwrap();
        let first = *c.plan();
        c.published(0);
        // Unmarked stance samples are not planned again.
        assert_eq!(
            c.on_state(&touchdown(101, 7), 0, true),
            Ok(Outcome::Nothing)
        );
        let s = marked(20, 7);
        assert_eq!(
            c.on_state(&s, 0, true),
            Ok(Outcome::Publish { error: None })
        );
        let p = c.plan();
        assert_eq!((p.stance_id, p.from_cycle), (7, 120));
        assert_eq!(p.ground_m, first.ground_m, "the touchdown plan's ground");
        assert_eq!(p.h_des_m, first.h_des_m);
        // From the marked sample's state: its table starts there.
        assert!((p.samples[0].l_m - s.l_m).abs() < 1e-12);
        assert_ne!(p.u_ff_a, first.u_ff_a);
        assert_eq!((c.stats().replans, c.stats().replan_failures), (1, 0));
    }

    #[test]
    fn a_re_solve_that_fails_is_an_invalid_plan_for_its_cycle_and_an_unplanned_stance_none() {
        let mut c = core();
        c.on_state(&flight(99), 0, true).unwrap();
        c.on_state(&touchdown(100, 7), 0, true).unwrap();
        c.published(0);
        let mut s = marked(20, 7);
        s.apex_target_m = 0.1; // below the leg: no plan
        let out = c.on_state(&s, 0, true).unwrap();
        assert!(
            matches!(out, Outcome::Publish { error: Some(_) }),
            "{out:?}"
        );
        let p = c.plan();
        assert_eq!(p.validity, PlanValidity::Invalid.code());
        assert_eq!((p.stance_id, p.from_cycle), (7, 120));
        assert_eq!(c.stats().replan_failures, 1);
        // A marked sample of a stance this planner has no plan for (it started mid-stance).
        c.on_state(&flight(199), 0, true).unwrap();
        let mut td = touchdown(200, 8);
        td.apex_target_m = 0.1;
        c.on_state(&td, 0, true).unwrap();
        let mut s = marked(120, 8);
        s.apex_target_m = 0.674;
        assert_eq!(c.on_state(&s, 0, true), Ok(Outcome::Nothing));
        assert_eq!(c.stats().replans_unplanned, 1);
    }

    #[test]
    fn another_layout_is_refused_with_both_versions_named_and_counted() {
        let mut c = core();
        let mut s = flight(1);
        s.header = Header {
            layout_version: LAYOUT_VERSION + 1,
            kind: PayloadKind::State.code(),
        };
        let e = c.on_state(&s, 0, true).unwrap_err();
        assert_eq!(
            e,
            PayloadError::Layout(LayoutMismatch::Version {
                payload: "state sample",
                found: LAYOUT_VERSION + 1,
                expected: LAYOUT_VERSION
            })
        );
        let mut ev = Event::new(EventKind::Touchdown, 1, 0.0, 1, 0.0);
        ev.header.layout_version = 1;
        assert!(c.on_event(&ev, 0).is_err());
        assert_eq!(c.stats().rejected_samples, 2);
        assert_eq!(c.stats().state_samples, 0);
    }

    #[test]
    fn an_unplannable_touchdown_publishes_an_invalid_plan_and_counts_it() {
        let mut c = core();
        c.on_state(&flight(9), 0, true).unwrap();
        let mut td = touchdown(10, 2);
        td.apex_target_m = 0.1;
        let out = c.on_state(&td, 0, true).unwrap();
        assert!(
            matches!(out, Outcome::Publish { error: Some(_) }),
            "{out:?}"
        );
        assert_eq!(c.plan().validity, PlanValidity::Invalid.code());
        assert_eq!(c.plan().stance_id, 2);
        assert_eq!(c.stats().invalid_plans, 1);
    }

    #[test]
    fn real_time_samples_measure_latency_from_their_release() {
        let mut c = core();
        let now_ns = 10_000_000_000u64;
        let mut s = flight(5);
        s.t_s = 9.999_95;
        c.on_state(&s, now_ns, true).unwrap();
        let mut old = flight(4);
        old.t_s = 9.9;
        c.on_state(&old, now_ns, false).unwrap();
        assert_eq!(
            c.stats().state_latency.count(),
            1,
            "only the newest of a drain"
        );
        let got = c.stats().state_latency.max_ns().unwrap();
        assert!((49_000..51_000).contains(&got), "{got}");
    }
}
