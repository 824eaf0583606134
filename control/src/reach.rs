//! What apex can follow a given one: the reachability map of the paper's Fig. 3, from the
//! analytic stance model (`hopper study reach` draws it; hopperd bounds `SetApex` with it).
//!
//! For a current apex the hopper falls, touches down with the carriage at home, holds a constant
//! current through stance and flies to the next apex. Two bounds:
//!
//! - **lower**: u = 0 (the hardware does not remove energy actively);
//! - **upper**: the *full-travel current* u_top, the smallest current whose stance brings the
//!   carriage to its travel stop L_a,max (found by bisection on max L_a, which grows with u), or
//!   u_max if even u_max does not reach the stop. Above u_top the carriage would slam into the
//!   stop; the paper likewise stops a little short of bottoming out.
//!
//! The next apex is not monotone in u (docs/hopper-model.md §4): at small currents it dips below
//! the u = 0 apex. So the reachable next apexes from a given apex are [the dip, the upper bound].

use crate::flight::{FlightError, touchdown_from_apex};
use crate::params::ModelParams;
use crate::stance::{StanceError, StanceModel};

/// Currents scanned between 0 and u_top to find the dip of the non-monotone apex map.
const DIP_SCAN_POINTS: usize = 41;
/// Bisection steps for u_top: 20 A / 2⁴⁰ ≈ 2e-11 A.
const BISECTION_STEPS: usize = 40;

/// Why a point of the map could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ReachError {
    #[error("stance model: {0}")]
    Stance(#[from] StanceError),
    #[error("flight: {0}")]
    Flight(#[from] FlightError),
}

/// One column of the map: what can follow a given apex (world frame, ground at 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReachPoint {
    /// Current apex.
    pub apex_m: f64,
    /// Next apex with u = 0.
    pub next_u0_m: f64,
    /// The full-travel current.
    pub u_top_a: f64,
    /// Next apex with u = u_top.
    pub next_top_m: f64,
    /// Lowest next apex over currents in [0, u_top].
    pub next_min_m: f64,
}

/// The analytic model with the current range it may use.
pub struct ReachModel {
    model: StanceModel,
    params: ModelParams,
    u_max_a: f64,
}

impl ReachModel {
    pub fn new(params: &ModelParams, u_max_a: f64) -> Result<Self, StanceError> {
        Ok(ReachModel {
            model: StanceModel::new(params)?,
            params: *params,
            u_max_a,
        })
    }

    /// (next apex, max L_a) after falling from `apex_m` onto `ground_m` with current `u_a`.
    pub fn hop(&self, apex_m: f64, ground_m: f64, u_a: f64) -> Result<(f64, f64), ReachError> {
        let td = touchdown_from_apex(&self.params, apex_m, ground_m)?;
        let sol = self.model.solve(&td, u_a)?;
        Ok((sol.next_apex_m(ground_m), sol.la_max_m()))
    }

    /// The smallest current that brings the carriage to its travel stop, or u_max.
    pub fn full_travel_current(&self, apex_m: f64, ground_m: f64) -> Result<f64, ReachError> {
        let reaches = |u: f64| -> Result<bool, ReachError> {
            Ok(self.hop(apex_m, ground_m, u)?.1 >= self.params.la_max_m - 1e-12)
        };
        if !reaches(self.u_max_a)? {
            return Ok(self.u_max_a);
        }
        let (mut lo, mut hi) = (0.0, self.u_max_a);
        for _ in 0..BISECTION_STEPS {
            let mid = 0.5 * (lo + hi);
            if reaches(mid)? {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        Ok(lo)
    }

    /// One column of the map at `apex_m` over ground 0.
    pub fn point(&self, apex_m: f64) -> Result<ReachPoint, ReachError> {
        let (next_u0_m, _) = self.hop(apex_m, 0.0, 0.0)?;
        let u_top_a = self.full_travel_current(apex_m, 0.0)?;
        let (next_top_m, _) = self.hop(apex_m, 0.0, u_top_a)?;
        let mut next_min_m = next_u0_m.min(next_top_m);
        for i in 1..DIP_SCAN_POINTS - 1 {
            let u = u_top_a * i as f64 / (DIP_SCAN_POINTS - 1) as f64;
            next_min_m = next_min_m.min(self.hop(apex_m, 0.0, u)?.0);
        }
        Ok(ReachPoint {
            apex_m,
            next_u0_m,
            u_top_a,
            next_top_m,
            next_min_m,
        })
    }
}

/// The map over apex clearances (above ground 0).
pub fn reach_map(
    params: &ModelParams,
    u_max_a: f64,
    clearances_m: &[f64],
) -> Result<Vec<ReachPoint>, ReachError> {
    let m = ReachModel::new(params, u_max_a)?;
    clearances_m
        .iter()
        .map(|c| m.point(params.l0_m + c))
        .collect()
}

/// The map on an even grid of clearances, for looking up the band of next apexes from any
/// apex without solving a stance (hopperd answers `SetApex` with it, in its RT cycle): built
/// once, read without allocating.
#[derive(Debug, Clone, PartialEq)]
pub struct ReachBands {
    l0_m: f64,
    clearance_min_m: f64,
    step_m: f64,
    /// (lowest, highest) next clearance at each grid clearance.
    bands: Vec<(f64, f64)>,
}

impl ReachBands {
    /// Clearances from 5 mm to 40 cm in 1 cm steps (Hopper C's study schedule spans 4–25 cm).
    pub const CLEARANCE_RANGE_M: (f64, f64) = (0.005, 0.405);
    pub const STEP_M: f64 = 0.01;

    /// The bands of `params` with currents up to `u_max_a`.
    pub fn new(params: &ModelParams, u_max_a: f64) -> Result<Self, ReachError> {
        let (lo, hi) = Self::CLEARANCE_RANGE_M;
        let n = ((hi - lo) / Self::STEP_M).round() as usize + 1;
        let clearances: Vec<f64> = (0..n).map(|i| lo + Self::STEP_M * i as f64).collect();
        let l0 = params.l0_m;
        let bands = reach_map(params, u_max_a, &clearances)?
            .iter()
            .map(|p| (p.next_min_m - l0, p.next_top_m - l0))
            .collect();
        Ok(Self {
            l0_m: l0,
            clearance_min_m: lo,
            step_m: Self::STEP_M,
            bands,
        })
    }

    /// The band [lowest, highest] of apexes (world frame) the hop after an apex at `apex_m`
    /// over ground `ground_m` can reach, interpolated on the grid (held at its ends). None for a
    /// non-finite input.
    pub fn band(&self, apex_m: f64, ground_m: f64) -> Option<(f64, f64)> {
        if !(apex_m.is_finite() && ground_m.is_finite()) || self.bands.is_empty() {
            return None;
        }
        let last = self.bands.len() - 1;
        let x = ((apex_m - ground_m - self.l0_m - self.clearance_min_m) / self.step_m)
            .clamp(0.0, last as f64);
        let i = (x.floor() as usize).min(last.saturating_sub(1));
        let f = x - i as f64;
        let (a, b) = (self.bands[i], self.bands[(i + 1).min(last)]);
        let lerp = |p: f64, q: f64| p + f * (q - p);
        let base = ground_m + self.l0_m;
        Some((base + lerp(a.0, b.0), base + lerp(a.1, b.1)))
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)
mod tests {
    use super::*;
    use crate::params::HopperConfig;

    #[test]
    fn the_bands_are_the_maps_points_on_the_grid_and_move_with_the_ground() {
        let c = HopperConfig::HOPPER_C;
        let b = ReachBands::new(&c.model, c.limits.u_max_a).unwrap();
        let m = ReachModel::new(&c.model, c.limits.u_max_a).unwrap();
        let l0 = c.model.l0_m;
        let p = m.point(l0 + 0.105).unwrap();
        let (lo, hi) = b.band(l0 + 0.105, 0.0).unwrap();
        assert!((lo - p.next_min_m).abs() < 1e-9 && (hi - p.next_top_m).abs() < 1e-9);
        assert!(
            lo < l0 + 0.105 && l0 + 0.105 < hi,
            "an apex can be held: {lo} {hi}"
        );
        // The same apex above ground 1 cm higher is a lower clearance, shifted up 1 cm.
        let (lo_g, _) = b.band(l0 + 0.115, 0.01).unwrap();
        assert!((lo_g - (lo + 0.01)).abs() < 1e-9);
        // 5 m and 0.3 m (below L0) are outside every band; NaN has none.
        let (lo, hi) = b.band(0.65, 0.0).unwrap();
        assert!(!(lo..=hi).contains(&5.0) && !(lo..=hi).contains(&0.3));
        assert_eq!(b.band(f64::NAN, 0.0), None);
        // Held at the grid's ends.
        assert_eq!(b.band(l0 + 2.0, 0.0), b.band(l0 + 0.405, 0.0));
    }
}
