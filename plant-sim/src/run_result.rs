//! What a closed-loop run leaves: one record per hop and the run's apex metrics (AE and SSE of
//! docs/hopper-model.md §5), for either robot.

use control::controller::ControllerKind;
use control::ff::Reach;

/// One hop: the stance on ground i and the apex after it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HopRecord {
    pub desired_apex_m: f64,
    pub achieved_apex_m: f64,
    /// h_des − (ground + L0): the normaliser of AE and SSE.
    pub clearance_m: f64,
    /// Ground under this hop's stance.
    pub ground_m: f64,
    pub u_ff_a: f64,
    /// The believed model's apex for the plan.
    pub predicted_apex_m: f64,
    pub reach: Reach,
    /// Commanded current over the stance samples.
    pub mean_current_a: f64,
    pub max_current_a: f64,
    /// Samples whose command was clamped to the limits.
    pub saturated_samples: usize,
    pub stance_samples: usize,
    /// The stance ran on hopperd's fallback (the last plan's u_FF): in the in-process loop because
    /// it could not be planned from the measured state (only with a realism profile; see
    /// [`crate::closed_loop::run_apex_schedule`]), on the stack because hopperd flagged it.
    pub fallback: bool,
    /// What the planar robot's hop adds; `None` for the 1D robot.
    pub planar: Option<PlanarHop>,
}

/// The planar robot's part of a hop.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlanarHop {
    /// The apex the 1D planner aimed at (h_des, or the corrected target).
    pub planned_target_m: f64,
    /// Leg angle and its rate at the first stance sample (what the controller planned from).
    pub touchdown_theta_rad: f64,
    pub touchdown_dtheta_rad_per_s: f64,
    /// Leg angle and rate at lift-off (the last stance sample).
    pub takeoff_theta_rad: f64,
    pub takeoff_dtheta_rad_per_s: f64,
    /// Mean forward hip speed over the hop (from the previous apex to this one).
    pub mean_forward_speed_m_per_s: f64,
    /// L̇ just before lift-off: planned (the 1D plan) and in the plant.
    pub planned_liftoff_dl_m_per_s: f64,
    pub liftoff_dl_m_per_s: f64,
}

impl HopRecord {
    /// (h − h_des)/clearance.
    pub fn relative_error(&self) -> f64 {
        (self.achieved_apex_m - self.desired_apex_m) / self.clearance_m
    }
}

/// The hops of a run and its metrics.
#[derive(Debug, Clone, PartialEq)]
pub struct RunResult {
    pub kind: ControllerKind,
    pub hops: Vec<HopRecord>,
    /// Set if the hopper stopped hopping (no lift-off, the planar leg fell, or the plant no
    /// longer advanced) at this hop: that hop and every later one are recorded with the hip at
    /// ground + L0 as the achieved apex and no current.
    pub stalled_at: Option<usize>,
}

impl RunResult {
    /// Stances that ran on the fallback (a plan could not be made from the measured state).
    pub fn fallbacks(&self) -> usize {
        self.hops.iter().filter(|h| h.fallback).count()
    }

    /// AE of docs/hopper-model.md §5: mean |h − h_des|/clearance, in percent.
    pub fn ae_pct(&self) -> f64 {
        if self.hops.is_empty() {
            return 0.0;
        }
        let sum: f64 = self.hops.iter().map(|h| h.relative_error().abs()).sum();
        100.0 * sum / self.hops.len() as f64
    }

    /// SSE of docs/hopper-model.md §5: Σ ((h − h_des)/clearance)².
    pub fn sse(&self) -> f64 {
        self.hops.iter().map(|h| h.relative_error().powi(2)).sum()
    }

    /// Mean of the signed relative errors, in percent: the steady offset of Fig. 13.
    pub fn mean_error_pct(&self) -> f64 {
        let n = self.hops.len().max(1) as f64;
        100.0 * self.hops.iter().map(HopRecord::relative_error).sum::<f64>() / n
    }

    /// Mean of the per-hop mean stance currents.
    pub fn mean_current_a(&self) -> f64 {
        if self.hops.is_empty() {
            return 0.0;
        }
        self.hops.iter().map(|h| h.mean_current_a).sum::<f64>() / self.hops.len() as f64
    }

    pub fn max_current_a(&self) -> f64 {
        self.hops
            .iter()
            .map(|h| h.max_current_a)
            .fold(0.0, f64::max)
    }

    /// Mean forward hip speed over the run (0 for the 1D robot).
    pub fn mean_forward_speed_m_per_s(&self) -> f64 {
        let n = self.hops.len().max(1) as f64;
        let speed = |h: &HopRecord| h.planar.map_or(0.0, |p| p.mean_forward_speed_m_per_s);
        self.hops.iter().map(speed).sum::<f64>() / n
    }
}
