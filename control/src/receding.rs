//! The receding-horizon FF's schedule: when, during a stance, the FF is solved again from the
//! observed state (docs/realism.md, "The receding FF"). One schedule, in control cycles, for the
//! in-process closed loop (`plant_sim::closed_loop`) and for hopperd, which marks the state
//! samples hopper-planner re-solves from; so the two re-solve in the same cycles and a
//! lock-step stack run matches the study.

use crate::controller::ControllerKind;

/// The first re-solve this long after touchdown: once the foot has settled on its pad.
pub const DEFAULT_AFTER_S: f64 = 0.020;
/// A re-solve every this long after the first.
pub const DEFAULT_EVERY_S: f64 = 0.005;
/// No re-solve once the plan in force leaves this little stance: near lift-off a new plan
/// cannot change the apex much, and a solve from a state near its end is the least certain.
pub const DEFAULT_UNTIL_REMAINING_S: f64 = 0.020;

/// How the FF plans a stance: the one type for the command lines (`--ff`), hopperd.toml
/// (`controller.ff_horizon`) and the code. Names: `auto`, `one-shot`, `receding`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum FfHorizon {
    /// Receding for the FF alone, one-shot under the EFL (which corrects within the stance
    /// itself; docs/realism.md has the measurements).
    Auto,
    /// The paper's FF: solved once, at touchdown.
    OneShot,
    /// Re-solved during the stance from the observed state.
    Receding,
}

impl FfHorizon {
    /// Whether `kind` re-solves its FF during the stance. The EFL alone never does: the
    /// paper's law has no L⁗_ref term, so a reference re-based every few ms leaves it tracking
    /// a jounce it never feeds forward (the hopper climbs without bound).
    pub fn recedes_for(self, kind: ControllerKind) -> bool {
        match (self, kind) {
            (_, ControllerKind::Efl) | (FfHorizon::OneShot, _) => false,
            (FfHorizon::Receding, _) => true,
            (FfHorizon::Auto, k) => k == ControllerKind::Ff,
        }
    }

    pub const ALL: [FfHorizon; 3] = [FfHorizon::Auto, FfHorizon::OneShot, FfHorizon::Receding];

    /// The name on the command lines and in files.
    pub fn name(self) -> &'static str {
        match self {
            FfHorizon::Auto => "auto",
            FfHorizon::OneShot => "one-shot",
            FfHorizon::Receding => "receding",
        }
    }
}

impl std::str::FromStr for FfHorizon {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|h| h.name() == s)
            .ok_or_else(|| format!("must be auto, one-shot or receding, got {s:?}"))
    }
}

/// The schedule in seconds, as the configs and command lines give it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Receding {
    pub after_s: f64,
    pub every_s: f64,
    pub until_remaining_s: f64,
}

impl Default for Receding {
    fn default() -> Self {
        Self {
            after_s: DEFAULT_AFTER_S,
            every_s: DEFAULT_EVERY_S,
            until_remaining_s: DEFAULT_UNTIL_REMAINING_S,
        }
    }
}

impl Receding {
    /// The schedule in cycles of `period_s`, each duration rounded to the nearest cycle (a
    /// re-solve every 0 cycles is every cycle).
    pub fn in_cycles(&self, period_s: f64) -> RecedingCycles {
        let cycles = |d_s: f64| (d_s / period_s).round().max(0.0) as u64;
        RecedingCycles {
            after: cycles(self.after_s),
            every: cycles(self.every_s).max(1),
            until_remaining: cycles(self.until_remaining_s),
        }
    }
}

/// [`Receding`] in control cycles.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RecedingCycles {
    pub after: u64,
    pub every: u64,
    pub until_remaining: u64,
}

impl RecedingCycles {
    /// Whether a re-solve is due in the cycle `since_touchdown` cycles after the stance's
    /// touchdown, the plan in force made `plan_age` cycles ago and spanning `plan_cycles`
    /// (its table's last sample: `n_samples − 1` of hopper/plan, ⌈stance time / period⌉).
    /// "Leaves more than `until_remaining`" in whole cycles is the same test as in seconds,
    /// ⌈T/dt⌉ − a > u ⇔ T/dt − a > u for whole a and u, so the table and the analytic plan
    /// agree.
    pub fn due(&self, since_touchdown: u64, plan_age: u64, plan_cycles: u64) -> bool {
        let Some(since_first) = since_touchdown.checked_sub(self.after) else {
            return false;
        };
        let remaining = plan_cycles.saturating_sub(plan_age);
        since_first % self.every == 0 && remaining > self.until_remaining
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_schedule_resolves_from_20_ms_every_5_ms_until_20_ms_are_left() {
        let s = Receding::default().in_cycles(1e-3);
        assert_eq!(
            s,
            RecedingCycles {
                after: 20,
                every: 5,
                until_remaining: 20
            }
        );
        // A one-shot plan of 60 cycles: due at 20, 25, ... while it leaves more than 20.
        let due: Vec<u64> = (0..70).filter(|&k| s.due(k, k, 60)).collect();
        assert_eq!(due, vec![20, 25, 30, 35]);
        // After a re-solve at 30 the plan in force is 30 cycles old at 60.
        assert!(s.due(40, 10, 60));
        assert!(!s.due(41, 11, 60), "between re-solves");
        assert!(!s.due(19, 19, 60), "before the first");
    }

    #[test]
    fn the_remaining_test_in_cycles_is_the_test_in_seconds() {
        let s = Receding::default().in_cycles(1e-3);
        // Not at whole cycles, where the two differ by rounding only.
        for stance_us in [54_200u64, 55_400, 55_999, 57_001] {
            let stance_s = stance_us as f64 * 1e-6;
            let plan_cycles = (stance_s / 1e-3).ceil() as u64;
            for age in 0..60u64 {
                let in_s = stance_s - age as f64 * 1e-3 > DEFAULT_UNTIL_REMAINING_S;
                let in_cycles = s.due(20 + 5 * age, age, plan_cycles);
                assert_eq!(in_cycles, in_s, "stance {stance_s} s, age {age}");
            }
        }
    }

    #[test]
    fn a_zero_period_between_resolves_is_every_cycle() {
        let s = Receding {
            after_s: 0.0,
            every_s: 0.0,
            until_remaining_s: 0.0,
        }
        .in_cycles(1e-3);
        assert!((0..10).all(|k| s.due(k, 0, 10)));
        assert!(!s.due(10, 10, 10), "nothing left of the plan");
    }

    #[test]
    fn the_efl_alone_never_recedes_and_auto_recedes_for_the_ff_alone() {
        use ControllerKind::*;
        let auto: Vec<bool> = [Ff, Efl, FfEfl]
            .map(|k| FfHorizon::Auto.recedes_for(k))
            .into();
        assert_eq!(auto, vec![true, false, false]);
        assert!(FfHorizon::Receding.recedes_for(FfEfl));
        assert!(!FfHorizon::Receding.recedes_for(Efl));
        assert!(!FfHorizon::OneShot.recedes_for(Ff));
        for h in FfHorizon::ALL {
            assert_eq!(h.name().parse(), Ok(h));
        }
        assert!("rolling".parse::<FfHorizon>().is_err());
    }
}
