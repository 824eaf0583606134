//! The ground a stance is planned on, with the foot's sink into a compliant floor learned from
//! the stances before (control::footing, docs/realism.md "The learned foot sink").
//!
//! From hopper/state: the first sample of a stance (its touchdown sample) gives the ground as
//! read, hip − L·cos θ; the stance's last sample gives the foot's height as it lifts off; the
//! first flight sample after it folds the pair into the estimate. A stance whose first sample
//! was not seen (joined in the middle, samples lost) or that ends in anything but flight (a
//! fault, a disarm) is not folded in.

use control::footing::{BadWeight, PadSink};
use ipc_types::{Phase, StateSample};

use crate::solve::StancePlanner;

/// The stance being followed.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Stance {
    stance_id: u64,
    touchdown_ground_m: f64,
    last_foot_m: f64,
}

/// Learns the sink from the stream of state samples; the ground for the next plan.
#[derive(Debug, Clone, PartialEq)]
pub struct Footing {
    sink: PadSink,
    stance: Option<Stance>,
    /// (cycle, phase) of the last sample seen.
    last: Option<(u64, Phase)>,
}

impl Footing {
    /// Each stance's measurement weighted by `weight` (in (0, 1]).
    pub fn new(weight: f64) -> Result<Footing, BadWeight> {
        Ok(Footing {
            sink: PadSink::new(weight)?,
            stance: None,
            last: None,
        })
    }

    /// The learned sink and its counts.
    pub fn sink(&self) -> &PadSink {
        &self.sink
    }

    /// The ground to plan the stance of touchdown sample `td` on.
    pub fn ground_m(&self, td: &StateSample) -> f64 {
        self.sink.ground_m(StancePlanner::ground_m(td))
    }

    /// A validated state sample (`phase` from its `validate`).
    pub fn on_state(&mut self, s: &StateSample, phase: Phase) {
        let after_flight =
            matches!(self.last, Some((c, p)) if c + 1 == s.cycle && p == Phase::Flight);
        self.last = Some((s.cycle, phase));
        let foot_m = StancePlanner::ground_m(s);
        match (phase, self.stance.as_mut()) {
            (Phase::Stance, Some(st)) if st.stance_id == s.stance_id => st.last_foot_m = foot_m,
            (Phase::Stance, _) => {
                self.stance = after_flight.then_some(Stance {
                    stance_id: s.stance_id,
                    touchdown_ground_m: foot_m,
                    last_foot_m: foot_m,
                });
            }
            (Phase::Flight, Some(st)) => {
                self.sink.on_liftoff(st.touchdown_ground_m, st.last_foot_m);
                self.stance = None;
            }
            _ => self.stance = None,
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn sample(cycle: u64, phase: Phase, stance_id: u64, foot_m: f64) -> StateSample {
        StateSample {
            cycle,
            phase: phase.code(),
            stance_id,
            l_m: 0.5,
            y_m: 0.5 + foot_m,
            ..StateSample::zeroed()
        }
    }

    fn feed(f: &mut Footing, cycle: u64, phase: Phase, id: u64, foot_m: f64) {
        f.on_state(&sample(cycle, phase, id, foot_m), phase);
    }

    /// One stance: touchdown read at `td_m`, the foot sinking and back up to `lo_m`.
    fn stance(f: &mut Footing, from: u64, id: u64, td_m: f64, lo_m: f64) {
        feed(f, from, Phase::Flight, id - 1, 0.0);
        feed(f, from + 1, Phase::Stance, id, td_m);
        feed(f, from + 2, Phase::Stance, id, td_m - 0.003);
        feed(f, from + 3, Phase::Stance, id, lo_m);
        feed(f, from + 4, Phase::Flight, id, 0.05);
    }

    #[test]
    fn each_stance_folds_its_lift_off_against_its_touchdown() {
        let mut f = Footing::new(1.0).unwrap();
        stance(&mut f, 10, 1, -0.004, -0.001);
        assert!((f.sink().sink_m() - 0.003).abs() < 1e-12);
        let td = sample(30, Phase::Stance, 2, -0.010);
        assert!((f.ground_m(&td) - (-0.007)).abs() < 1e-12);
        stance(&mut f, 40, 2, -0.002, -0.001);
        assert!((f.sink().sink_m() - 0.001).abs() < 1e-12);
        assert_eq!(f.sink().counts(), (2, 0));
    }

    #[test]
    fn a_stance_joined_late_or_ended_by_a_fault_is_not_folded_in() {
        let mut f = Footing::new(1.0).unwrap();
        // Joined in the middle: no flight sample before it.
        feed(&mut f, 5, Phase::Stance, 1, -0.004);
        feed(&mut f, 6, Phase::Stance, 1, -0.001);
        feed(&mut f, 7, Phase::Flight, 1, 0.0);
        // Ended by a fault.
        feed(&mut f, 20, Phase::Flight, 1, 0.0);
        feed(&mut f, 21, Phase::Stance, 2, -0.004);
        feed(&mut f, 22, Phase::Fault, 2, -0.001);
        feed(&mut f, 23, Phase::Flight, 2, 0.0);
        assert_eq!(f.sink().counts(), (0, 0));
        assert_eq!(f.sink().sink_m(), 0.0);
    }
}
