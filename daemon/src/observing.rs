//! The state observer in hopperd's cycle (`control::observer`, hopperd.toml's `[observer]`):
//! started at the first complete, finite estimate, updated once a cycle after the phase machine
//! (in the phase it has just decided on, with the current sent in the last cycle, as
//! `plant_sim::closed_loop` does), and its La, L, hip height and their rates put in place of the
//! drives' estimates for the controller and the state sample (so the planner plans from them).
//! The rod compression, which touchdown and lift-off are detected on, stays the reading.
//!
//! A reading the observer did not predict within `innovation_max_m`, or a non-finite state, is
//! divergence: the cycle makes it an `ObserverDiverged` fault while the drives are enabled; the
//! observer then starts again from the next reading, so what is published stays the robot's.

use crate::estimator::Estimate;
use control::efl::SmoothedModel;
use control::observer::{Fresh, MAX_PREDICTED_PERIODS, Observer, ObserverParams, Reading};
use stack_config::daemon::ObserverSection;

/// The observer of a cycle and what it needs to (re)start.
#[derive(Debug, Clone, Copy)]
pub struct CycleObserver {
    model: SmoothedModel,
    params: ObserverParams,
    period_s: f64,
    innovation_max_m: f64,
    /// `None` until the first complete estimate, and after a divergence or a reset.
    observer: Option<Observer>,
    /// The periods each update predicts over (kept across restarts: it is the cycle's clock).
    clock: SampleClock,
}

impl CycleObserver {
    /// The observer `section` configures on the believed `model`, sampled every `period_s`;
    /// `None` if it is disabled. The parameters are checked here, once (an error names them).
    pub fn new(
        section: &ObserverSection,
        model: SmoothedModel,
        period_s: f64,
    ) -> Result<Option<CycleObserver>, String> {
        if !section.enabled {
            return Ok(None);
        }
        let params = section.params();
        let probe = Reading {
            la_m: 0.0,
            l_m: model.params().l0_m,
            hip_y_m: 1.0,
        };
        Observer::new(model, params, period_s, &probe, false).map_err(|e| e.to_string())?;
        Ok(Some(CycleObserver {
            model,
            params,
            period_s,
            innovation_max_m: section.innovation_max_m,
            observer: None,
            clock: SampleClock::default(),
        }))
    }

    /// The observer predicts on `model` from now on (the parameters of the plan in effect).
    pub fn set_model(&mut self, model: SmoothedModel) {
        self.model = model;
        if let Some(o) = self.observer.as_mut() {
            o.set_model(model);
        }
    }

    /// Forget the state: the next [`CycleObserver::observe`] starts from its reading.
    pub fn restart(&mut self) {
        self.observer = None;
    }

    /// This cycle's estimate `x` as the observer sees it (`woke_s`: when the cycle woke and read
    /// it; `fresh`: which of its positions are new this cycle; `complete`: every node has
    /// reported; `stance`: the phase is stance; `last_u_a`: the current sent in the last cycle),
    /// and the residual if the observer diverged (it restarts at the next call). Before the
    /// observer has started, `x` as it is.
    pub fn observe(
        &mut self,
        x: &Estimate,
        woke_s: f64,
        fresh: Fresh,
        complete: bool,
        stance: bool,
        last_u_a: f64,
    ) -> (Estimate, Option<f64>) {
        let reading = Reading {
            la_m: x.la_m,
            l_m: x.l_m,
            hip_y_m: x.y_m,
        };
        let periods = self.clock.periods_to(woke_s, self.period_s);
        let Some(o) = self.observer.as_mut() else {
            self.start(&reading, complete, stance);
            return (*x, None);
        };
        let seen = o.update_after(&reading, fresh, periods, last_u_a, stance);
        if let Some(r) = o.diverged(self.innovation_max_m) {
            self.observer = None;
            return (*x, Some(r));
        }
        let observed = Estimate {
            la_m: seen.leg.la_m,
            l_m: seen.leg.l_m,
            dla_m_per_s: seen.leg.dla_m_per_s,
            dl_m_per_s: seen.leg.dl_m_per_s,
            y_m: seen.hip_y_m,
            dy_m_per_s: seen.hip_dy_m_per_s,
            ..*x
        };
        (observed, None)
    }

    /// The last update's residual, m (0 when not running; NaN once diverged on a NaN).
    pub fn residual_m(&self) -> f64 {
        self.observer.map_or(0.0, |o| o.residual_m())
    }

    /// The drives' current as the observer's prediction models it, once it runs.
    pub fn current_a(&self) -> Option<f64> {
        self.observer.map(|o| o.current_a())
    }

    /// Whether the observer is running (the state sample's `OBSERVED` flag).
    pub fn running(&self) -> bool {
        self.observer.is_some()
    }

    fn start(&mut self, reading: &Reading, complete: bool, stance: bool) {
        let finite = [reading.la_m, reading.l_m, reading.hip_y_m]
            .iter()
            .all(|v| v.is_finite());
        if complete && finite {
            self.observer =
                Observer::new(self.model, self.params, self.period_s, reading, stance).ok();
        }
    }
}

/// How many control periods the observer predicts over in each cycle: the reading is taken when
/// the cycle wakes (its release time plus the wake-up latency), so a late wake-up or skipped
/// releases (the machine stalled hopperd while the robot moved on) are several periods. Whole
/// periods, because the drives' estimates come at their own 1 kHz; the rounding's remainder is
/// carried to the next cycle, so that jitter neither gains nor loses time. Every cycle predicts
/// one period at least (its command acted for one), so after a late wake-up the prediction may
/// run ahead of the wake-up times, by one period at most.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SampleClock {
    /// The last cycle's wake-up time, s (None before the first).
    last_s: Option<f64>,
    /// Time not yet predicted over (negative: predicted ahead), s, in [−period, period/2].
    carry_s: f64,
}

impl SampleClock {
    /// The periods (in [1, MAX_PREDICTED_PERIODS]) from the last cycle's wake-up to this one's
    /// at `woke_s`; 1 for the first cycle and for a time that is not finite.
    pub fn periods_to(&mut self, woke_s: f64, period_s: f64) -> u32 {
        let Some(last_s) = self.last_s.replace(woke_s) else {
            return 1;
        };
        let due = (woke_s - last_s) / period_s + self.carry_s / period_s;
        if !due.is_finite() {
            self.carry_s = 0.0;
            return 1;
        }
        let max = f64::from(MAX_PREDICTED_PERIODS);
        let n = due.round().clamp(1.0, max);
        self.carry_s = if due > max {
            0.0 // beyond the bound the rest is given up (the residual then says it)
        } else {
            ((due - n) * period_s).max(-period_s)
        };
        n as u32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const P: f64 = 1e-3;

    #[test]
    fn on_time_cycles_are_one_period_each() {
        let mut c = SampleClock::default();
        let n: Vec<u32> = (0..5)
            .map(|k| c.periods_to(100.0 + k as f64 * P, P))
            .collect();
        assert_eq!(n, [1, 1, 1, 1, 1]);
    }

    #[test]
    fn a_stall_is_the_periods_it_lasted_and_jitter_adds_no_time() {
        let mut c = SampleClock::default();
        // Released every period; woke 0.6 ms late every other cycle, then 20.4 ms late once,
        // then the releases it missed skipped (the next wake is on time, 21 periods later).
        let woke = [0.0, 1.6, 2.0, 3.6, 4.0, 25.4, 26.0, 27.0];
        let n: Vec<u32> = woke.iter().map(|w| c.periods_to(50.0 + w * P, P)).collect();
        // 1.6 ms is 2 periods; the 0.4 ms predicted ahead then is taken back from the stall.
        assert_eq!(n, [1, 2, 1, 1, 1, 20, 1, 1]);
        let predicted: u32 = n[1..].iter().sum();
        assert_eq!(predicted, 27, "as many periods as the wake-ups span");
    }

    #[test]
    fn the_prediction_is_bounded_and_a_bad_time_is_one_period() {
        let mut c = SampleClock::default();
        c.periods_to(0.0, P);
        assert_eq!(c.periods_to(1.0, P), MAX_PREDICTED_PERIODS);
        assert_eq!(c.periods_to(1.001, P), 1, "the rest was given up");
        assert_eq!(c.periods_to(f64::NAN, P), 1);
        assert_eq!(c.periods_to(f64::NAN, P), 1);
    }
}
