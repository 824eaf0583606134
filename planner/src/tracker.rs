//! Which state sample a stance is planned from.
//!
//! hopperd's plan time 0 is its touchdown cycle (daemon::cycle), so the planner must plan from the
//! state sample published in that cycle: the first sample of the stance. It is recognised either
//! by the Touchdown event naming its cycle and stance id, or by seeing the flight sample of the
//! cycle before it and then the stance sample (the event may come before or after the sample, or
//! be lost). Each touchdown is planned once. A cycle counter going backwards means hopperd
//! restarted: what was known of the old run is forgotten, so the new run's stance 1 is planned.

use ipc_types::{Phase, StateSample};

/// Recent state samples kept to match a Touchdown event that arrives after its sample.
pub const RECENT_SAMPLES: usize = 64;

/// Finds the touchdown samples in a stream of state samples and events.
#[derive(Debug, Clone)]
pub struct TouchdownTracker {
    recent: [Option<StateSample>; RECENT_SAMPLES],
    /// (cycle, phase) of the newest sample seen.
    last: Option<(u64, Phase)>,
    /// A Touchdown event (cycle, stance id) whose sample has not been seen yet.
    pending: Option<(u64, u64)>,
    /// (cycle, stance id) of the last touchdown handed out for planning.
    planned: Option<(u64, u64)>,
    restarts: u64,
}

impl Default for TouchdownTracker {
    fn default() -> Self {
        Self::new()
    }
}

impl TouchdownTracker {
    pub const fn new() -> Self {
        Self {
            recent: [None; RECENT_SAMPLES],
            last: None,
            pending: None,
            planned: None,
            restarts: 0,
        }
    }

    /// Times the cycle counter went backwards (hopperd restarted).
    pub fn restarts(&self) -> u64 {
        self.restarts
    }

    /// A validated state sample (`phase` from its `validate`); the touchdown sample to plan
    /// from, if this is one not planned yet.
    pub fn on_state(&mut self, s: &StateSample, phase: Phase) -> Option<StateSample> {
        if let Some((last_cycle, _)) = self.last
            && s.cycle < last_cycle
        {
            self.forget_run();
        }
        let after_flight =
            matches!(self.last, Some((c, p)) if c + 1 == s.cycle && p != Phase::Stance);
        self.last = Some((s.cycle, phase));
        self.recent[slot(s.cycle)] = Some(*s);
        if phase != Phase::Stance {
            return None;
        }
        let announced = self.pending == Some((s.cycle, s.stance_id));
        if announced || after_flight {
            return self.hand_out(s);
        }
        None
    }

    /// A Touchdown event for `stance_id` in `cycle`; its sample, if already seen and not planned.
    pub fn on_touchdown(&mut self, cycle: u64, stance_id: u64) -> Option<StateSample> {
        if let Some((last_cycle, _)) = self.last
            && cycle + RECENT_SAMPLES as u64 <= last_cycle
        {
            // Too old to matter (or from before a restart we have not seen a sample of yet).
            return None;
        }
        match self.recent[slot(cycle)] {
            Some(s) if s.cycle == cycle && s.stance_id == stance_id => {
                if s.phase != Phase::Stance.code() {
                    return None;
                }
                self.hand_out(&s)
            }
            _ => {
                self.pending = Some((cycle, stance_id));
                None
            }
        }
    }

    fn hand_out(&mut self, s: &StateSample) -> Option<StateSample> {
        let key = (s.cycle, s.stance_id);
        if self.planned == Some(key) {
            return None;
        }
        self.planned = Some(key);
        if self.pending == Some(key) {
            self.pending = None;
        }
        Some(*s)
    }

    fn forget_run(&mut self) {
        self.recent = [None; RECENT_SAMPLES];
        self.last = None;
        self.pending = None;
        self.planned = None;
        self.restarts += 1;
    }
}

fn slot(cycle: u64) -> usize {
    (cycle % RECENT_SAMPLES as u64) as usize
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(cycle: u64, phase: Phase, stance_id: u64) -> StateSample {
        StateSample {
            cycle,
            phase: phase.code(),
            stance_id,
            ..StateSample::zeroed()
        }
    }

    fn feed(t: &mut TouchdownTracker, cycle: u64, phase: Phase, id: u64) -> Option<u64> {
        t.on_state(&sample(cycle, phase, id), phase)
            .map(|s| s.cycle)
    }

    #[test]
    fn the_first_stance_sample_after_flight_is_planned_once() {
        let mut t = TouchdownTracker::new();
        assert_eq!(feed(&mut t, 10, Phase::Flight, 0), None);
        assert_eq!(feed(&mut t, 11, Phase::Stance, 1), Some(11));
        assert_eq!(feed(&mut t, 12, Phase::Stance, 1), None);
        // The event arriving after the sample does not plan it again.
        assert_eq!(t.on_touchdown(11, 1), None);
        assert_eq!(feed(&mut t, 13, Phase::Flight, 1), None);
        assert_eq!(feed(&mut t, 14, Phase::Stance, 2), Some(14));
    }

    #[test]
    fn a_stance_joined_in_the_middle_is_not_planned() {
        let mut t = TouchdownTracker::new();
        assert_eq!(feed(&mut t, 50, Phase::Stance, 3), None);
        assert_eq!(feed(&mut t, 51, Phase::Stance, 3), None);
        // Nor when samples were lost across the touchdown (a gap of cycles).
        assert_eq!(feed(&mut t, 60, Phase::Flight, 3), None);
        assert_eq!(feed(&mut t, 62, Phase::Stance, 4), None);
    }

    #[test]
    fn an_event_identifies_the_touchdown_sample_before_or_after_it_arrives() {
        // Event first, across a gap that hides the transition.
        let mut t = TouchdownTracker::new();
        assert_eq!(feed(&mut t, 60, Phase::Flight, 3), None);
        assert_eq!(t.on_touchdown(62, 4), None);
        assert_eq!(feed(&mut t, 62, Phase::Stance, 4), Some(62));
        // Sample first (not recognisable by itself), then the event.
        let mut t = TouchdownTracker::new();
        assert_eq!(feed(&mut t, 62, Phase::Stance, 4), None);
        assert_eq!(t.on_touchdown(62, 4).map(|s| s.cycle), Some(62));
        assert_eq!(t.on_touchdown(62, 4), None, "planned once");
    }

    #[test]
    fn an_event_for_a_sample_that_is_not_in_stance_or_too_old_plans_nothing() {
        let mut t = TouchdownTracker::new();
        assert_eq!(feed(&mut t, 5, Phase::Flight, 0), None);
        assert_eq!(t.on_touchdown(5, 0), None);
        for c in 6..200 {
            feed(&mut t, c, Phase::Flight, 0);
        }
        assert_eq!(t.on_touchdown(100, 0), None);
    }

    #[test]
    fn a_hopperd_restart_is_noticed_and_its_first_stance_planned() {
        let mut t = TouchdownTracker::new();
        feed(&mut t, 1000, Phase::Flight, 0);
        assert_eq!(feed(&mut t, 1001, Phase::Stance, 1), Some(1001));
        // hopperd restarts: cycles from 0, stance ids from 1 again.
        assert_eq!(feed(&mut t, 3, Phase::Flight, 0), None);
        assert_eq!(t.restarts(), 1);
        assert_eq!(feed(&mut t, 4, Phase::Stance, 1), Some(4));
    }
}
