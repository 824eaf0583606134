//! Where the floor is under a compliant foot: the ground a stance is planned on.
//!
//! The FF predicts the apex as ground + the leg at lift-off + the ballistic rise, with the
//! ground read as hip − L at the sample where touchdown is detected. On a rigid floor that is
//! the floor. On a rubber foot pad it is not: by the time the rod is compressed past the
//! touchdown threshold the foot has sunk into the pad (≈ 3–4 mm on `robot.toml`), and it comes
//! back up to the pad's surface before lift-off, so a plan on the detected ground aims the apex
//! too high by the sink. The controllers' model has no pad, so the sink is *learned*: at each
//! lift-off the hip − L read as the rod leaves its compression (the pad unloaded, the foot at
//! its surface) against the touchdown's reading of the same stance is one measurement of the
//! sink, and the estimate is their running mean (exponentially weighted). The next touchdown's
//! ground is its reading raised by the estimate.
//!
//! Measurements outside ±[`MAX_SINK_M`] (a misdetected stance, a step in the terrain under a
//! sliding foot) or not finite are refused and counted; the estimate is bounded to the same
//! range. Pure and allocation-free: one `f64` of state.

/// The largest sink believed, m: a foot pad that gives more than this is not a foot pad.
pub const MAX_SINK_M: f64 = 0.02;

/// Whether the sink is learned when nothing says (`choice` `None`): only where the apex trim
/// is off. The trim ([`crate::apex_trim`]) learns what every apex misses by, the pad's share
/// of it included, from the outcome itself; a sink learned beside it moves the ground the
/// trim's regressors are taken from at every stance, and the two chase each other. Measured on
/// `robot.toml` (docs/realism.md "The apex trim"): with the trim, the sink off makes FF+EFL
/// 0.369 → 0.257 % on the nominal robot and 0.614/1.69/2.27 → 0.450/1.48/2.18 %
/// (median/p95/worst) over the 200 Monte Carlo robots. Without the trim (the planar robot,
/// `--no-trim-apex`) the sink is what takes the pad out, and stays on.
pub fn sink_learned(choice: Option<bool>, trim_on: bool) -> bool {
    choice.unwrap_or(!trim_on)
}

/// The learned sink of the foot into its pad at touchdown detection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PadSink {
    /// Weight of each new measurement (0 < w ≤ 1; 1: the last stance's sink).
    weight: f64,
    sink_m: f64,
    /// Measurements folded in, and refused.
    seen: u64,
    refused: u64,
}

/// A weight outside (0, 1].
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("footing: the sink estimate's weight must be in (0, 1], got {0}")]
pub struct BadWeight(pub f64);

impl PadSink {
    /// The default weight: half the new stance, half the history (converges within ≈ 5 hops
    /// and averages the hop-to-hop scatter of the impact).
    pub const DEFAULT_WEIGHT: f64 = 0.5;

    /// No sink believed yet (a rigid floor until a stance says otherwise).
    pub fn new(weight: f64) -> Result<PadSink, BadWeight> {
        if !(weight > 0.0 && weight <= 1.0) || weight.is_nan() {
            return Err(BadWeight(weight));
        }
        Ok(PadSink {
            weight,
            sink_m: 0.0,
            seen: 0,
            refused: 0,
        })
    }

    /// The ground to plan on from the ground read at touchdown detection (world frame).
    pub fn ground_m(&self, detected_ground_m: f64) -> f64 {
        detected_ground_m + self.sink_m
    }

    /// The sink believed, m (≥ 0 on a pad; 0 before the first stance).
    pub fn sink_m(&self) -> f64 {
        self.sink_m
    }

    /// (stances folded in, stances refused).
    pub fn counts(&self) -> (u64, u64) {
        (self.seen, self.refused)
    }

    /// One stance's measurement: the ground read at its touchdown detection and at its lift-off.
    /// Returns whether it was taken.
    pub fn on_liftoff(&mut self, touchdown_ground_m: f64, liftoff_ground_m: f64) -> bool {
        let sink_m = liftoff_ground_m - touchdown_ground_m;
        // A NaN fails the range check too.
        if !(-MAX_SINK_M..=MAX_SINK_M).contains(&sink_m) {
            self.refused += 1;
            return false;
        }
        self.sink_m += self.weight * (sink_m - self.sink_m);
        self.seen += 1;
        true
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report
mod tests {
    use super::*;

    #[test]
    fn the_sink_is_learned_by_default_only_without_the_trim() {
        assert!(!sink_learned(None, true));
        assert!(sink_learned(None, false));
        for trim in [true, false] {
            assert!(sink_learned(Some(true), trim));
            assert!(!sink_learned(Some(false), trim));
        }
    }

    #[test]
    fn a_rigid_floor_keeps_the_detected_ground() {
        let mut s = PadSink::new(PadSink::DEFAULT_WEIGHT).unwrap();
        assert_eq!(s.ground_m(-0.0123), -0.0123);
        assert!(s.on_liftoff(-0.0123, -0.0123));
        assert_eq!(s.ground_m(0.004), 0.004);
    }

    #[test]
    fn a_steady_sink_is_learned_geometrically() {
        let mut s = PadSink::new(0.5).unwrap();
        for k in 1..=6 {
            assert!(s.on_liftoff(-0.010, -0.006));
            let expected = 0.004 * (1.0 - 0.5f64.powi(k));
            assert!(
                (s.sink_m() - expected).abs() < 1e-15,
                "stance {k}: {}",
                s.sink_m()
            );
        }
        assert!((s.ground_m(-0.020) - (-0.020 + s.sink_m())).abs() < 1e-18);
        assert_eq!(s.counts(), (6, 0));
    }

    #[test]
    fn outliers_and_nans_are_refused_and_counted() {
        let mut s = PadSink::new(1.0).unwrap();
        assert!(s.on_liftoff(0.0, 0.003));
        assert!(!s.on_liftoff(0.0, 0.05));
        assert!(!s.on_liftoff(f64::NAN, 0.0));
        assert!(!s.on_liftoff(0.0, f64::INFINITY));
        assert_eq!(s.sink_m(), 0.003);
        assert_eq!(s.counts(), (1, 3));
    }

    #[test]
    fn a_weight_outside_its_range_is_an_error() {
        for w in [0.0, -0.1, 1.5, f64::NAN] {
            assert!(PadSink::new(w).is_err(), "{w}");
        }
    }
}
