//! The base apex schedule of the tracking and robustness studies (`config/study-apex.toml`).
//!
//! ```toml
//! initial_apex_m = 0.634      # world-frame hip height the run starts from (at rest, in flight)
//! apex_m = [0.65, 0.68, ...]  # desired apex h_des of hop 1, 2, ... (world frame, m)
//! ```

use crate::StudyError;
use serde::Deserialize;
use std::path::Path;

/// The schedule shipped with the project (config/study-apex.toml), used when no file is named.
pub const BUILT_IN: &str = include_str!("../../config/study-apex.toml");
/// How errors name [`BUILT_IN`].
const BUILT_IN_NAME: &str = "the built-in config/study-apex.toml";
/// More hops than any study needs: a bound so a bad file cannot ask for hours of simulation.
const MAX_HOPS: usize = 10_000;

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Schedule {
    pub initial_apex_m: f64,
    pub apex_m: Vec<f64>,
}

impl Schedule {
    /// Parse and check against the leg length and the terrain: every apex must clear the highest
    /// ground + L0, or the hopper could not fall onto it.
    pub fn parse(text: &str, source: &str, l0_m: f64, terrain_m: f64) -> Result<Self, StudyError> {
        let s: Schedule = toml::from_str(text)
            .map_err(|e| StudyError::Input(format!("schedule {source}: {e}")))?;
        let bad = |what: String| Err(StudyError::Input(format!("schedule {source}: {what}")));
        if s.apex_m.is_empty() || s.apex_m.len() > MAX_HOPS {
            return bad(format!(
                "apex_m needs 1..={MAX_HOPS} entries, has {}",
                s.apex_m.len()
            ));
        }
        let floor = l0_m + terrain_m;
        let all = std::iter::once(("initial_apex_m".to_string(), s.initial_apex_m)).chain(
            s.apex_m
                .iter()
                .enumerate()
                .map(|(i, &a)| (format!("apex_m[{i}]"), a)),
        );
        for (name, a) in all {
            if !(a.is_finite() && a > floor && a < 10.0) {
                return bad(format!(
                    "{name} = {a}: must be finite, above L0 + terrain amplitude = {floor} m and below 10 m"
                ));
            }
        }
        Ok(s)
    }

    /// `--schedule FILE`, else the built-in copy.
    pub fn load(path: Option<&Path>, l0_m: f64, terrain_m: f64) -> Result<Self, StudyError> {
        // Never a file of the current directory unless named: the built-in copy is
        // config/study-apex.toml as shipped.
        match path {
            Some(p) => {
                let text = std::fs::read_to_string(p)
                    .map_err(|e| StudyError::Input(format!("--schedule {}: {e}", p.display())))?;
                Self::parse(&text, &p.display().to_string(), l0_m, terrain_m)
            }
            None => Self::parse(BUILT_IN, BUILT_IN_NAME, l0_m, terrain_m),
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report
mod tests {
    use super::*;

    const L0: f64 = 0.534;

    #[test]
    fn built_in_schedule_parses_with_at_least_30_hops() {
        let s = Schedule::parse(BUILT_IN, "built-in", L0, 0.01).unwrap();
        assert!(s.apex_m.len() >= 30);
    }

    #[test]
    fn bad_schedules_name_what_is_wrong() {
        let cases = [
            ("initial_apex_m = 0.6\napex_m = []", "apex_m needs"),
            ("initial_apex_m = 0.6\napex_m = [0.54]", "apex_m[0]"),
            ("initial_apex_m = 0.3\napex_m = [0.6]", "initial_apex_m"),
            (
                "initial_apex_m = 0.6\napex_m = [0.6]\nextra = 1",
                "unknown field",
            ),
            ("initial_apex_m = 0.6", "apex_m"),
        ];
        for (text, needle) in cases {
            match Schedule::parse(text, "t", L0, 0.01) {
                Err(StudyError::Input(m)) => assert!(m.contains(needle), "{m}"),
                other => panic!("{text:?} gave {other:?}"),
            }
        }
    }
}
