//! The planner's belief of the actuator and the leg spring (γ, b1, f1, k) and, with `--identify on`, its online
//! estimate from the hopper/state samples (control::identify), reported on hopper/model.
//!
//! The estimator reads every validated sample of a hopping robot (flight and stance): the
//! carriage and leg positions as hopperd publishes them, and the current. hopper/state carries
//! the current *commanded* (hopperd reads the drive's Get_Iq only every 10 ms), so the current in
//! the actuator is modelled from it as hopperd's observer does: a first-order current loop of
//! `[observer] current_bandwidth_rad_per_s`, which each command reaches [`CURRENT_LEAD_S`] after
//! the sample that sent it, on the positions' clock; the estimator regresses each period's exact
//! mean of that current (control::identify::MeanCurrent). Samples that are not consecutive
//! (lost, a hopperd restart, the robot not hopping) end the estimator's segment: its rates are
//! never taken across a gap.
//!
//! The estimate is adopted at each apex (dy turning from > 0 to ≤ 0 in flight after a stance,
//! as hopperd's phase machine reports it), like the in-process loop
//! (`plant_sim::closed_loop::run_apex_schedule_identifying`): the next touchdown is planned on
//! it. A reset of the estimator (an estimate far out of its bounds, a covariance no longer
//! positive definite) returns it to the config's values and is reported at once.

use control::ModelParams;
use control::identify::{
    DriveTiming, Estimate, Estimator, EstimatorParams, IdentError, IdentSample, MeanCurrent,
    ResetReason,
};
use ipc_types::{BeliefSource, ModelEstimate, ModelResetReason, Phase, StateSample, state_flags};

/// How long after the sample that sends it a command reaches the drive's current loop, on the
/// positions' clock, s (the modelled current's `DriveTiming::lead_s`). A command reaches the
/// loop after the bus's latency, and the positions are the drives' estimates, older than the
/// frame that carries them; the current modelled from the commands knows neither. 0.75 ms is
/// config/realism/robot.toml's command latency (0.5 ms, and 0.125 ms: its 0.25 ms jitter's
/// mean) and estimate age (0.125 ms), the timing the in-process study's estimator models too:
/// in process on hopper/state's inputs (FF, from f1 1.75 N, b1 30 N·s/m) f1 and b1 are then
/// within 4.5 % of the truth at hop 10, where without it b1 is 7.3 N·s/m (truth 3.33) and f1
/// at its bound 0 (docs/realism.md, "Online identification"). A robot's own is its bus
/// latency plus its drives' estimate age.
pub const CURRENT_LEAD_S: f64 = 0.00075;

/// The bandwidth of the drives' encoder PLL the positions come through, rad/s: ODrive's
/// default `encoder.config.bandwidth`, config/realism/robot.toml's. The modelled current is
/// taken through the same PLL (control::identify::DriveTiming), so that the current and the
/// positions regressed beside it have both been through it (docs/model.md §4).
pub const PLL_BANDWIDTH_RAD_PER_S: f64 = control::identify::ODRIVE_PLL_BANDWIDTH_RAD_PER_S;

/// Where the planner's starting belief comes from, and what it is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Belief {
    /// The model config with γ, b1, f1, k as believed at the start.
    pub params: ModelParams,
    pub source: BeliefSource,
}

/// What a state sample changed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ModelUpdate {
    Nothing,
    /// A hop ended (an apex); `rebuild`: the belief changed, the next plan is solved on it.
    Hop {
        rebuild: bool,
    },
    /// The estimator went back to the config's values, for this reason.
    Reset(ResetReason),
}

/// The belief, the estimator (when identifying) and the hop tracking.
pub struct OnlineModel {
    estimator: Option<Estimator>,
    current: MeanCurrent,
    /// The belief plans are solved with now.
    believed: ModelParams,
    source: BeliefSource,
    /// (cycle, dy) of the last validated sample.
    last: Option<(u64, f64)>,
    stance_since_apex: bool,
    hops: u64,
    /// Samples refused by `validate` (NaN, another layout, …): skipped before the estimator.
    refused: u64,
    /// The estimate's (windows, resets) the belief was last built on, and resets reported.
    adopted: (u64, u64),
    reported_resets: u64,
    /// A reset not reported yet (it came with an apex sample, which reports the hop).
    pending_reset: Option<ResetReason>,
    last_t_s: f64,
    last_cycle: u64,
}

impl OnlineModel {
    /// Plans on `belief`; with `identify`, the estimator starts there and resets to `config`'s
    /// values. `dt_s`: hopperd's period; `current_bandwidth_rad_per_s`: its drives' current loop.
    /// The modelled current is taken [`CURRENT_LEAD_S`] back (hopperd's bus and estimates),
    /// through an encoder PLL of [`PLL_BANDWIDTH_RAD_PER_S`].
    pub fn new(
        config: &ModelParams,
        belief: &Belief,
        identify: bool,
        dt_s: f64,
        current_bandwidth_rad_per_s: f64,
    ) -> Result<Self, IdentError> {
        let lead_s = CURRENT_LEAD_S;
        Self::with_current_lead(
            config,
            belief,
            identify,
            dt_s,
            current_bandwidth_rad_per_s,
            lead_s,
            PLL_BANDWIDTH_RAD_PER_S,
        )
    }

    /// [`OnlineModel::new`] with the modelled current taken `current_lead_s` back (0: samples
    /// whose positions are as new as the current commanded before them, as a synthetic stream)
    /// and through an encoder PLL of `pll_bandwidth_rad_per_s` (infinite: positions not read
    /// through one, as a synthetic stream's).
    pub fn with_current_lead(
        config: &ModelParams,
        belief: &Belief,
        identify: bool,
        dt_s: f64,
        current_bandwidth_rad_per_s: f64,
        current_lead_s: f64,
        pll_bandwidth_rad_per_s: f64,
    ) -> Result<Self, IdentError> {
        let estimator = identify
            .then(|| {
                Estimator::new(config, EstimatorParams::DEFAULT, dt_s)?.starting_at(&belief.params)
            })
            .transpose()?;
        let timing = DriveTiming::published(
            current_bandwidth_rad_per_s,
            current_lead_s,
            pll_bandwidth_rad_per_s,
        );
        Ok(Self {
            estimator,
            current: MeanCurrent::new(timing, dt_s)?,
            believed: belief.params,
            source: belief.source,
            last: None,
            stance_since_apex: false,
            hops: 0,
            refused: 0,
            adopted: (0, 0),
            reported_resets: 0,
            pending_reset: None,
            last_t_s: 0.0,
            last_cycle: 0,
        })
    }

    /// How far back the estimator takes the modelled current, s (None: not identifying).
    pub fn current_lead_s(&self) -> Option<f64> {
        self.estimator
            .as_ref()
            .map(|_| self.current.timing().lead_s())
    }

    /// The parameters the next plan is solved with.
    pub fn believed(&self) -> &ModelParams {
        &self.believed
    }

    pub fn identifying(&self) -> bool {
        self.estimator.is_some()
    }

    pub fn hops(&self) -> u64 {
        self.hops
    }

    /// The estimator's estimate, when identifying.
    pub fn estimate(&self) -> Option<&Estimate> {
        self.estimator.as_ref().map(Estimator::estimate)
    }

    /// A sample `validate` refused: skipped and counted, and the next one starts after a gap.
    pub fn on_refused(&mut self) {
        self.refused += 1;
        self.last = None;
    }

    /// A validated sample (`phase` from its `validate`).
    pub fn on_state(&mut self, s: &StateSample, phase: Phase) -> ModelUpdate {
        let consecutive = matches!(self.last, Some((c, _)) if c + 1 == s.cycle);
        let rising = matches!(self.last, Some((_, dy)) if dy > 0.0);
        self.last = Some((s.cycle, s.dy_m_per_s));
        self.last_t_s = s.t_s;
        self.last_cycle = s.cycle;
        self.identify(s, phase, consecutive);
        self.note_reset();
        match phase {
            Phase::Stance => self.stance_since_apex = true,
            Phase::Flight if self.stance_since_apex && rising && s.dy_m_per_s <= 0.0 => {
                self.stance_since_apex = false;
                self.hops += 1;
                return ModelUpdate::Hop {
                    rebuild: self.adopt(),
                };
            }
            _ => {}
        }
        // A reset at an apex sample is reported with the next sample: the hop comes first.
        match self.pending_reset.take() {
            Some(reason) => ModelUpdate::Reset(reason),
            None => ModelUpdate::Nothing,
        }
    }

    /// The estimator reads the sample (hopping only; anything else is a gap).
    fn identify(&mut self, s: &StateSample, phase: Phase, consecutive: bool) {
        let Some(e) = self.estimator.as_mut() else {
            return;
        };
        let hopping = matches!(phase, Phase::Flight | Phase::Stance);
        if !(consecutive && hopping) {
            e.gap();
            self.current.restart(s.u_a, s.u_a);
            return;
        }
        // The last cycle's command as hopperd finally sent it: in lock-step a plan awaited in
        // that cycle replaced it after its sample went out (each receding re-solve's cycle).
        self.current.resent(s.u_prev_a);
        // The drive's measured current where hopperd had one this cycle: it places the
        // arrival of the command before (docs/model.md §4).
        let iq_a = (s.flags & state_flags::IQ_MEASURED != 0).then_some(s.iq_a);
        let mean_a = self.current.next(s.u_a, iq_a);
        // The positions as read, not the observer's: those are predicted ahead on the belief
        // this estimator is to correct (with hopperd's 0.5 ms look-ahead FF+EFL's estimate
        // from them put its stack 1.8 pp above the in-process study's).
        e.update(&IdentSample {
            la_m: s.la_read_m,
            l_m: s.l_read_m,
            current_a: mean_a,
            mean_current_a: Some(mean_a),
        });
    }

    /// A reset of the estimator since the last sample is kept to be reported.
    fn note_reset(&mut self) {
        let Some(est) = self.estimate().copied() else {
            return;
        };
        if est.resets != self.reported_resets {
            self.reported_resets = est.resets;
            self.pending_reset = est.last_reset.or(self.pending_reset);
        }
    }

    /// The belief follows the estimate when it changed since it was last adopted.
    fn adopt(&mut self) -> bool {
        let Some(est) = self.estimate().copied() else {
            return false;
        };
        if (est.windows, est.resets) == self.adopted {
            return false;
        }
        self.adopted = (est.windows, est.resets);
        self.believed = est.apply_to(&self.believed);
        true
    }

    /// The hopper/model sample of the belief and the estimate now.
    pub fn sample(&self) -> ModelEstimate {
        let b = &self.believed;
        let mut m = ModelEstimate {
            t_s: self.last_t_s,
            cycle: self.last_cycle,
            hops: self.hops,
            gamma_n_per_a: b.gamma_n_per_a,
            b1_n_s_per_m: b.b1_n_s_per_m,
            f1_n: b.f1_n,
            k_n_per_m: b.k_n_per_m,
            samples_skipped: self.refused,
            source: self.source.code(),
            ..ModelEstimate::zeroed()
        };
        let Some(e) = self.estimate() else {
            return m;
        };
        m.identifying = 1;
        m.gamma_n_per_a = e.gamma_n_per_a;
        m.b1_n_s_per_m = e.b1_n_s_per_m;
        m.f1_n = e.f1_n;
        m.k_n_per_m = e.k_n_per_m;
        [
            m.gamma_std_n_per_a,
            m.b1_std_n_s_per_m,
            m.f1_std_n,
            m.k_std_n_per_m,
        ] = e.std;
        m.samples_used = e.samples_used;
        m.samples_skipped += e.samples_skipped;
        m.windows = e.windows;
        // hopper/model's dropped windows are those not folded in: unexcited or refused.
        m.windows_dropped = e.windows_dropped + e.windows_refused;
        m.resets = e.resets;
        (m.reset_reason, m.reset_param, m.reset_value) = match e.last_reset {
            None => (ModelResetReason::None.code(), 0, 0.0),
            Some(ResetReason::Covariance) => (ModelResetReason::Covariance.code(), 0, 0.0),
            Some(ResetReason::OutOfBounds { param, value }) => (
                ModelResetReason::OutOfBounds.code(),
                param as u32,
                if value.is_finite() { value } else { 0.0 },
            ),
        };
        m
    }
}
