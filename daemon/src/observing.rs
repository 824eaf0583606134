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
use control::observer::{Fresh, Observer, ObserverParams, Reading};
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
    /// Where the observer's state stands on the drives' clock (the estimate frames counted,
    /// [`crate::estimator::Estimator::estimate_ticks`]); set when it starts.
    at_tick: u64,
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
        let params = section.params(period_s).map_err(|e| e.to_string())?;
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
            at_tick: 0,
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

    /// This cycle's estimate `x` as the observer sees it (`ticks`: the drives' clock, see
    /// [`crate::estimator::Estimator::estimate_ticks`]; `fresh`: which of its positions are new
    /// this cycle; `complete`: every node has
    /// reported; `stance`: the phase is stance; `last_u_a`: the current sent in the last cycle),
    /// and the residual if the observer diverged (it restarts at the next call). Before the
    /// observer has started, `x` as it is.
    pub fn observe(
        &mut self,
        x: &Estimate,
        ticks: u64,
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
        let Some(o) = self.observer.as_mut() else {
            self.start(&reading, complete, stance);
            self.at_tick = ticks;
            return (*x, None);
        };
        let periods = periods_to(&mut self.at_tick, ticks);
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

/// Prediction may run this many periods ahead of the drives' newest estimate.
pub const MAX_LEAD_PERIODS: u64 = 1;

/// The periods to predict over to reach the drives' clock `ticks` from `at_tick` (advanced by
/// them): the estimates the drives sent since (several after hopperd ran late and took their
/// backlog: the robot moved on meanwhile). When none came, one period all the same, up to
/// [`MAX_LEAD_PERIODS`] ahead of the newest estimate: a drive's estimate a little later than
/// hopperd's cycle (the two 1 kHz clocks drift against each other) must not stop the estimate
/// for a cycle and make it jump the next; beyond that the observer waits for the data (the
/// robot's side silent: a simulator stalled with the machine, whose time stood still).
pub fn periods_to(at_tick: &mut u64, ticks: u64) -> u32 {
    let periods = if ticks > *at_tick {
        ticks - *at_tick
    } else if *at_tick - ticks < MAX_LEAD_PERIODS {
        1
    } else {
        0
    };
    *at_tick += periods;
    u32::try_from(periods).unwrap_or(u32::MAX)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The periods of each cycle from `at`, the drives' clock growing by `sent[k]` in cycle k.
    fn periods(sent: &[u64]) -> Vec<u32> {
        let (mut at, mut ticks) = (0, 0);
        sent.iter()
            .map(|n| {
                ticks += n;
                periods_to(&mut at, ticks)
            })
            .collect()
    }

    #[test]
    fn one_estimate_a_cycle_is_one_period() {
        assert_eq!(periods(&[1, 1, 1, 1]), [1, 1, 1, 1]);
    }

    #[test]
    fn an_estimate_a_cycle_late_moves_the_estimate_on_evenly() {
        // 0 then 2 (the drive's frame just missed the cycle): 1, 1, not 0, 2.
        assert_eq!(periods(&[1, 0, 2, 0, 2, 1]), [1, 1, 1, 1, 1, 1]);
    }

    #[test]
    fn a_backlog_is_predicted_over_and_a_silence_waited_for() {
        assert_eq!(periods(&[1, 21, 1]), [1, 21, 1]);
        // Silent for 4 cycles, then the 4 owed and the current one.
        assert_eq!(periods(&[1, 0, 0, 0, 0, 5, 1]), [1, 1, 0, 0, 0, 4, 1]);
    }
}
