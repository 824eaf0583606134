//! The energy offset of a 2D stance, eqs. (18)–(20), and the FF target it corrects, eq. (21).
//!
//! The 1D planner plans the leg: a lift-off velocity L̇_TO whose 1D apex is the target. A leg
//! that takes off inclined turns part of it into forward motion: the hip's vertical take-off
//! velocity is (eq. 18)
//! `ẏ_TO = (1 − ρ) L̇_TO cos θ_TO − θ̇_TO L0 sin θ_TO`,
//! and the energy offset is `E_θ = ½ m_s ẏ_TO² − m_s g (h_des − y_g − L0)`. At touchdown the
//! take-off state is estimated: (1 − ρ) L̇_TO = √(2 g (h_des − y_g − L0)) (eq. 19, the EFL holds
//! the plan's L̇_TO), θ_TO ≈ −θ_TD and θ̇_TO ≈ θ̇_TD (eq. 20).
//!
//! Eq. (21) adds Ẽ_θ to the energy target of the FF cost. Here E_θ < 0 when the leg is inclined
//! (the vertical motion gets less than the 1D plan), and the stance must make up for it: the
//! target rises by −Ẽ_θ, i.e. the 1D planner aims at `h_des − Ẽ_θ/(m_s g)`, which is the
//! equivalent of (21) in the apex form the planner solves (`crate::ff`). docs/model-2d.md §7
//! says why the sign is read this way and how the ground height enters.

use super::params::PlanarParams;

/// The take-off estimates of eqs. (19)–(20) from the touchdown state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TakeoffEstimate {
    /// (1 − ρ) L̇_TO of eq. (19).
    pub leg_speed_m_per_s: f64,
    pub theta_rad: f64,
    pub dtheta_rad_per_s: f64,
    /// ẏ_TO of eq. (18).
    pub dy_m_per_s: f64,
}

/// What the paper's estimates (19)–(21) start from: the desired apex over the stance's ground and
/// the leg's angle and rate at touchdown.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aim {
    pub h_des_m: f64,
    pub ground_m: f64,
    pub theta_td_rad: f64,
    pub dtheta_td_rad_per_s: f64,
}

/// Eqs. (19)–(20) and the ẏ_TO of (18), for the desired apex `aim.h_des_m` over `aim.ground_m`.
pub fn takeoff_estimate(p: &PlanarParams, aim: &Aim) -> TakeoffEstimate {
    let m = &p.model;
    let clearance = (aim.h_des_m - aim.ground_m - m.l0_m).max(0.0);
    let v = (2.0 * m.g_m_per_s2 * clearance).sqrt();
    let theta = -aim.theta_td_rad;
    let w = aim.dtheta_td_rad_per_s;
    TakeoffEstimate {
        leg_speed_m_per_s: v,
        theta_rad: theta,
        dtheta_rad_per_s: w,
        dy_m_per_s: v * theta.cos() - w * m.l0_m * theta.sin(),
    }
}

/// Ẽ_θ of eq. (18) with the estimates (19)–(20), in joules (negative for an inclined leg).
pub fn energy_offset_j(p: &PlanarParams, aim: &Aim) -> f64 {
    let m = &p.model;
    let est = takeoff_estimate(p, aim);
    let clearance = (aim.h_des_m - aim.ground_m - m.l0_m).max(0.0);
    0.5 * m.ms_kg * est.dy_m_per_s * est.dy_m_per_s - m.ms_kg * m.g_m_per_s2 * clearance
}

/// The apex the 1D planner aims at so that the 2D apex is `aim.h_des_m`: eq. (21) in apex form.
pub fn corrected_target_m(p: &PlanarParams, aim: &Aim) -> f64 {
    let m = &p.model;
    let e = energy_offset_j(p, aim);
    aim.h_des_m - e / (m.ms_kg * m.g_m_per_s2)
}

/// Step of the take-off prediction's RK4 on the leg angle (the pendulum is ≈ 4 rad/s).
const PREDICT_STEP_S: f64 = 5e-4;

/// θ and θ̇ at the planned lift-off: the passive stance equation of θ
/// (`dynamics::stance_theta_accel`, τ = 0) integrated from the touchdown state along the planned
/// L(t), L̇(t) (the EFL holds the leg on the plan). A sharper estimate than eq. (20).
pub fn takeoff_on_plan(
    p: &PlanarParams,
    plan: &crate::stance::StanceSolution,
    td: &super::StanceState2d,
) -> (f64, f64) {
    let end = plan.stance_time_s();
    let steps = (end / PREDICT_STEP_S).ceil().max(1.0) as usize;
    let h = end / steps as f64;
    let accel = |t: f64, th: f64, w: f64| {
        let leg = plan.state_at(t);
        let s = super::StanceState2d {
            la_m: leg.la_m,
            l_m: leg.l_m,
            theta_rad: th,
            dla_m_per_s: leg.dla_m_per_s,
            dl_m_per_s: leg.dl_m_per_s,
            dtheta_rad_per_s: w,
        };
        super::dynamics::stance_theta_accel(p, &s, 0.0)
    };
    let (mut th, mut w) = (td.theta_rad, td.dtheta_rad_per_s);
    for i in 0..steps {
        let t = i as f64 * h;
        let (k1t, k1w) = (w, accel(t, th, w));
        let (k2t, k2w) = (
            w + 0.5 * h * k1w,
            accel(t + 0.5 * h, th + 0.5 * h * k1t, w + 0.5 * h * k1w),
        );
        let (k3t, k3w) = (
            w + 0.5 * h * k2w,
            accel(t + 0.5 * h, th + 0.5 * h * k2t, w + 0.5 * h * k2w),
        );
        let (k4t, k4w) = (w + h * k3w, accel(t + h, th + h * k3t, w + h * k3w));
        th += h / 6.0 * (k1t + 2.0 * k2t + 2.0 * k3t + k4t);
        w += h / 6.0 * (k1w + 2.0 * k2w + 2.0 * k3w + k4w);
    }
    (th, w)
}

/// The 2D apex a plan leads to: the planned lift-off with the take-off angle of
/// [`takeoff_on_plan`], the lift-off map (`dynamics::liftoff`), then the ballistic flight of the
/// centre of mass, the hip back above it at the touchdown angle (the leg-angle law brings the
/// leg back near it by the apex).
pub fn predicted_apex_m(
    p: &PlanarParams,
    plan: &crate::stance::StanceSolution,
    td: &super::StanceState2d,
    ground_m: f64,
) -> f64 {
    let (th, w) = takeoff_on_plan(p, plan, td);
    let lo = plan.liftoff();
    let s = super::StanceState2d {
        la_m: lo.la_m,
        l_m: p.model.l0_m,
        theta_rad: th,
        dla_m_per_s: lo.dla_m_per_s,
        dl_m_per_s: lo.dl_m_per_s,
        dtheta_rad_per_s: w,
    };
    let f = super::dynamics::liftoff(p, &s, 0.0, ground_m).flight;
    let md_over_m = p.leg_mass_kg() * p.leg.com_from_hip_m / p.total_mass_kg();
    let y_com = f.y_m - md_over_m * f.theta_rad.cos();
    let dy_com = f.dy_m_per_s + md_over_m * f.theta_rad.sin() * f.dtheta_rad_per_s;
    let apex_com = y_com + dy_com.max(0.0).powi(2) / (2.0 * p.model.g_m_per_s2);
    apex_com + md_over_m * td.theta_rad.cos()
}
