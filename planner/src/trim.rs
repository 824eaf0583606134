//! The apex trim in hopper-planner (control::apex_trim, docs/realism.md "The apex trim"): the
//! systematic part of what the apexes miss by, learned hop by hop, and the apex each stance is
//! planned to so that it lands on hopperd's target.
//!
//! The apexes come from hopperd's `Apex` events on hopper/events (its phase machine's: the first
//! flight sample whose dy ≤ 0 after a stance), not from the state stream, whose samples the
//! planner may miss while it solves: so the trim learns the same from every lock-step run. A
//! hop is learned from when its stance was planned here and its apex event names that stance;
//! the first hop has no apex before it: it is planned to the target and starts from the height
//! its touchdown sample fell from. A sample in any phase but
//! flight or stance (a fault, a disarm) forgets the stance's aim, so a faulted hop teaches
//! nothing.

use control::apex_trim::{ApexTrim, HopTrim, TrimError, TrimParams, fallen_from_m};
use ipc_types::{Phase, StateSample};

/// The trim ([`HopTrim`], the in-process loop's too) fed from hopper/state and hopper/events.
#[derive(Debug, Clone, PartialEq)]
pub struct Trimming(HopTrim);

impl Trimming {
    /// A trim with `p`, on a leg of rest length `l0_m`.
    pub fn new(p: TrimParams, l0_m: f64) -> Result<Trimming, TrimError> {
        HopTrim::new(p, l0_m).map(Trimming)
    }

    pub fn trim(&self) -> &ApexTrim {
        self.0.trim()
    }

    /// The apex to plan the stance of touchdown sample `td` to, on `ground_m`, under gravity
    /// `g_m_per_s2`; the aim is kept for the apex that ends the hop. Before any apex: the
    /// target, the hop starting where `td` fell from.
    pub fn aim_m(&mut self, td: &StateSample, ground_m: f64, g_m_per_s2: f64) -> f64 {
        let fallen_from_m = fallen_from_m(td.y_m, td.dy_m_per_s, g_m_per_s2);
        self.0
            .aim_m(td.stance_id, td.apex_target_m, ground_m, fallen_from_m)
    }

    /// A validated state sample's phase: anything but hopping forgets the aim.
    pub fn on_phase(&mut self, phase: Phase) {
        if !matches!(phase, Phase::Flight | Phase::Stance) {
            self.0.forget_aim();
        }
    }

    /// hopperd's apex event after stance `stance_id`, at height `y_m` (validated, so finite):
    /// the trim learns from that stance's aim, and the next hop starts here.
    pub fn on_apex(&mut self, stance_id: u64, y_m: f64) {
        self.0.on_apex(stance_id, y_m);
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    const G: f64 = 9.81;

    /// A touchdown at 0.53 m, falling from 0.68 m.
    fn touchdown(stance_id: u64) -> StateSample {
        StateSample {
            phase: Phase::Stance.code(),
            stance_id,
            apex_target_m: 0.70,
            y_m: 0.53,
            dy_m_per_s: -(2.0 * G * 0.15_f64).sqrt(),
            ..StateSample::zeroed()
        }
    }

    #[test]
    fn each_apex_teaches_the_trim_and_moves_the_next_aim() {
        let mut t = Trimming::new(TrimParams::DEFAULT, 0.534).unwrap();
        // No apex yet: the first stance is aimed at the target, from the height its touchdown
        // fell from, and its apex teaches the trim.
        assert_eq!(t.aim_m(&touchdown(1), 0.0, G), 0.70);
        t.on_apex(1, 0.705);
        assert_eq!(t.trim().counts(), (1, 0));
        // 5 mm too high: the next stance aims lower.
        let aimed = t.aim_m(&touchdown(2), 0.0, G);
        assert!(aimed < 0.70, "{aimed}");
        t.on_apex(2, 0.703);
        assert_eq!(t.trim().counts(), (2, 0));
    }

    #[test]
    fn an_apex_of_another_stance_or_after_a_fault_teaches_nothing() {
        let mut t = Trimming::new(TrimParams::DEFAULT, 0.534).unwrap();
        t.on_apex(0, 0.674);
        t.aim_m(&touchdown(1), 0.0, G);
        t.on_apex(7, 0.70); // not the stance planned here
        assert_eq!(t.trim().counts(), (0, 0));
        t.aim_m(&touchdown(2), 0.0, G);
        t.on_phase(Phase::Fault);
        t.on_apex(2, 0.70);
        assert_eq!(t.trim().counts(), (0, 0));
        t.aim_m(&touchdown(3), 0.0, G);
        t.on_phase(Phase::Stance);
        t.on_apex(3, 0.70);
        assert_eq!(t.trim().counts(), (1, 0));
    }
}
