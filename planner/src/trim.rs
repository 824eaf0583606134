//! The apex trim in hopper-planner (control::apex_trim, docs/realism.md "The apex trim"): the
//! systematic part of what the apexes miss by, learned from hopper/state hop by hop, and the
//! apex each stance is planned to so that it lands on hopperd's target.
//!
//! From hopper/state: an apex is the last rising flight sample after a stance (the next one's
//! dy ≤ 0), its height that sample's y, as the in-process loop takes the last sample before the
//! plant's apex; before the first one the hop starts from the first flight sample's height (a
//! run starts at rest at an apex). A stance is learned from only when its plan was made here and
//! the samples ran on without a gap to its apex, so a joined-late or faulted hop teaches
//! nothing.

use control::apex_trim::{Aim, ApexTrim, TrimError, TrimParams};
use ipc_types::{Phase, StateSample};

/// The trim and what it follows in the stream.
#[derive(Debug, Clone, PartialEq)]
pub struct Trimming {
    trim: ApexTrim,
    /// The believed leg rest length L0 (the clearance regressor's offset).
    l0_m: f64,
    /// The apex the hop in progress started from, once one is known.
    previous_apex_m: Option<f64>,
    /// The stance planned last and what it was aimed at.
    aim: Option<(u64, Aim)>,
    /// (cycle, dy, y) of the last sample.
    last: Option<(u64, f64, f64)>,
    /// A stance has been seen since the last apex.
    stance_since_apex: bool,
}

impl Trimming {
    /// A trim with `p`, on a leg of rest length `l0_m`.
    pub fn new(p: TrimParams, l0_m: f64) -> Result<Trimming, TrimError> {
        Ok(Trimming {
            trim: ApexTrim::new(p)?,
            l0_m,
            previous_apex_m: None,
            aim: None,
            last: None,
            stance_since_apex: false,
        })
    }

    pub fn trim(&self) -> &ApexTrim {
        &self.trim
    }

    /// The apex to plan the stance of touchdown sample `td` to, on `ground_m`; the aim is kept
    /// for the apex that ends the hop. Without a known previous apex: the target.
    pub fn aim_m(&mut self, td: &StateSample, ground_m: f64) -> f64 {
        let Some(previous_apex_m) = self.previous_apex_m else {
            self.aim = None;
            return td.apex_target_m;
        };
        let ground_plus_l0_m = ground_m + self.l0_m;
        let aimed_m = self
            .trim
            .aim_m(td.apex_target_m, previous_apex_m, ground_plus_l0_m);
        self.aim = Some((
            td.stance_id,
            Aim {
                aimed_m,
                previous_apex_m,
                ground_plus_l0_m,
            },
        ));
        aimed_m
    }

    /// The aim of stance `stance_id`, if it was planned here (the receding re-solves keep it).
    pub fn aimed_m(&self, stance_id: u64) -> Option<f64> {
        self.aim
            .filter(|(id, _)| *id == stance_id)
            .map(|(_, a)| a.aimed_m)
    }

    /// A validated state sample (`phase` from its `validate`).
    pub fn on_state(&mut self, s: &StateSample, phase: Phase) {
        let last = self.last.replace((s.cycle, s.dy_m_per_s, s.y_m));
        let consecutive = matches!(last, Some((c, _, _)) if c + 1 == s.cycle);
        if !consecutive {
            // A gap: the hop in progress teaches nothing.
            self.aim = None;
        }
        // Before the first apex: the first flight sample's height (a run starts at rest at an
        // apex; the samples before it, disarmed or arming, do not say where the hip is).
        if self.previous_apex_m.is_none() && phase == Phase::Flight && s.y_m.is_finite() {
            self.previous_apex_m = Some(s.y_m);
        }
        match (phase, last) {
            (Phase::Stance, _) => self.stance_since_apex = true,
            (Phase::Flight, Some((_, dy, y)))
                if self.stance_since_apex && consecutive && dy > 0.0 && s.dy_m_per_s <= 0.0 =>
            {
                self.stance_since_apex = false;
                if let Some((_, aim)) = self.aim.take() {
                    self.trim.on_apex(&aim, y);
                }
                self.previous_apex_m = Some(y);
            }
            (Phase::Flight, _) => {}
            _ => {
                self.aim = None;
                self.stance_since_apex = false;
            }
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn sample(cycle: u64, phase: Phase, y_m: f64, dy_m_per_s: f64) -> StateSample {
        StateSample {
            cycle,
            phase: phase.code(),
            stance_id: 1,
            y_m,
            dy_m_per_s,
            apex_target_m: 0.70,
            ..StateSample::zeroed()
        }
    }

    /// A hop from `from` apex: falling flight, a stance, rising flight to `apex_m`, one falling
    /// sample. Planned (aimed) at the stance's first sample. Returns the next cycle.
    fn hop(t: &mut Trimming, cycle: u64, from_m: f64, apex_m: f64) -> (u64, f64) {
        let mut c = cycle;
        t.on_state(&sample(c, Phase::Flight, from_m, -0.5), Phase::Flight);
        c += 1;
        let td = sample(c, Phase::Stance, 0.55, -1.0);
        t.on_state(&td, Phase::Stance);
        let aimed = t.aim_m(&td, 0.0);
        c += 1;
        t.on_state(&sample(c, Phase::Flight, apex_m - 0.01, 0.4), Phase::Flight);
        c += 1;
        t.on_state(&sample(c, Phase::Flight, apex_m, 0.001), Phase::Flight);
        c += 1;
        t.on_state(
            &sample(c, Phase::Flight, apex_m - 1e-6, -0.009),
            Phase::Flight,
        );
        (c + 1, aimed)
    }

    #[test]
    fn each_apex_teaches_the_trim_and_moves_the_next_aim() {
        let mut t = Trimming::new(TrimParams::DEFAULT, 0.534).unwrap();
        // The first sample gives the hop's start; its stance is aimed at the target.
        let (c, aimed) = hop(&mut t, 10, 0.674, 0.705);
        assert_eq!(aimed, 0.70);
        assert_eq!(t.trim().counts(), (1, 0));
        // 5 mm too high: the next stance aims lower.
        let (_, aimed) = hop(&mut t, c, 0.705, 0.705);
        assert!(aimed < 0.70, "{aimed}");
        assert_eq!(t.trim().counts(), (2, 0));
    }

    #[test]
    fn a_gap_in_the_hop_teaches_nothing() {
        let mut t = Trimming::new(TrimParams::DEFAULT, 0.534).unwrap();
        t.on_state(&sample(1, Phase::Flight, 0.674, -0.1), Phase::Flight);
        let td = sample(2, Phase::Stance, 0.55, -1.0);
        t.on_state(&td, Phase::Stance);
        t.aim_m(&td, 0.0);
        // Samples 3–9 lost.
        t.on_state(&sample(10, Phase::Flight, 0.70, 0.01), Phase::Flight);
        t.on_state(&sample(11, Phase::Flight, 0.70, -0.01), Phase::Flight);
        assert_eq!(t.trim().counts(), (0, 0));
        assert_eq!(t.aimed_m(1), None);
    }

    #[test]
    fn a_faulted_hop_teaches_nothing() {
        let mut t = Trimming::new(TrimParams::DEFAULT, 0.534).unwrap();
        t.on_state(&sample(1, Phase::Flight, 0.674, -0.1), Phase::Flight);
        let td = sample(2, Phase::Stance, 0.55, -1.0);
        t.on_state(&td, Phase::Stance);
        t.aim_m(&td, 0.0);
        assert_eq!(t.aimed_m(1), Some(0.70));
        t.on_state(&sample(3, Phase::Fault, 0.56, 0.0), Phase::Fault);
        t.on_state(&sample(4, Phase::Flight, 0.70, 0.01), Phase::Flight);
        t.on_state(&sample(5, Phase::Flight, 0.70, -0.01), Phase::Flight);
        assert_eq!(t.trim().counts(), (0, 0));
    }
}
