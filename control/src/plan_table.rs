//! The stance reference as it travels on hopper/plan (a table sampled at the control period),
//! and the control laws of [`crate::controller`] evaluated on it: the planner fills the table,
//! hopperd's cycle and `hopper replay` command on it. Pure and allocation-free.
//!
//! [`fill_plan`] turns the planner's [`FfPlan`] into the table; [`command_on_table`] is
//! `Controller::command` with the reference read from the table instead of the analytic solution:
//! at the sample instants it gives the same current (a test checks it to 1e-9 A), between them the
//! reference is interpolated linearly (the loop only asks at whole cycles, i.e. at samples, when
//! the plan's period is the loop's).

use crate::controller::{Controller, CurrentCommand, PlanReference};
use crate::efl::{Efl, LegReference};
use crate::ff::{FfPlan, Reach};
use crate::identify::PARAM_NAMES;
use crate::params::ModelParams;
use crate::stance::StanceState;
use ipc_types::{PLAN_SAMPLES, Plan, PlanValidity, RefSample};

/// The planned stance does not fit the table at this period.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("the planned stance lasts {stance_s} s: more than {PLAN_SAMPLES} samples of {dt_s} s")]
pub struct StanceTooLong {
    pub stance_s: f64,
    pub dt_s: f64,
}

/// Samples that cover a stance of `stance_s` at `dt_s`, both ends included.
pub fn samples_for(stance_s: f64, dt_s: f64) -> usize {
    (stance_s / dt_s).ceil() as usize + 1
}

/// Writes `ff` for stance `stance_id` into `out`, sampled every `dt_s` from the planning state,
/// with the actuator parameters it was solved on (`believed`: hopperd's EFL follows it on them).
pub fn fill_plan(
    ff: &FfPlan,
    believed: &ModelParams,
    stance_id: u64,
    dt_s: f64,
    out: &mut Plan,
) -> Result<(), StanceTooLong> {
    let stance_s = ff.stance_time_s();
    let n = samples_for(stance_s, dt_s);
    if n > PLAN_SAMPLES {
        return Err(StanceTooLong { stance_s, dt_s });
    }
    out.stance_id = stance_id;
    out.u_ff_a = ff.u_ff_a;
    out.predicted_apex_m = ff.predicted_apex_m;
    out.h_des_m = ff.h_des_m;
    out.ground_m = ff.ground_m;
    out.dt_s = dt_s;
    out.n_samples = n as u32;
    out.gamma_n_per_a = believed.gamma_n_per_a;
    out.b1_n_s_per_m = believed.b1_n_s_per_m;
    out.f1_n = believed.f1_n;
    out.k_n_per_m = believed.k_n_per_m;
    out.validity = match ff.reach {
        Reach::Reached => PlanValidity::Reached,
        Reach::TooHigh { .. } => PlanValidity::TooHigh,
        Reach::TooLow { .. } => PlanValidity::TooLow,
    }
    .code();
    for (i, s) in out.samples[..n].iter_mut().enumerate() {
        let t_s = i as f64 * dt_s;
        let x = ff.reference_state_at(t_s);
        let d = ff.reference_at(t_s).derivatives;
        *s = RefSample {
            la_m: x.la_m,
            l_m: x.l_m,
            dla_m_per_s: x.dla_m_per_s,
            dl_m_per_s: x.dl_m_per_s,
            ddl_m_per_s2: d[2],
            dddl_m_per_s3: d[3],
            ddddl_m_per_s4: d[4],
        };
    }
    Ok(())
}

/// The reference at `t_s` after the planning state: linear between samples, held at the ends.
/// `plan` must have been validated (n_samples ≥ 1, dt_s > 0).
pub fn sample_at(plan: &Plan, t_s: f64) -> RefSample {
    let n = (plan.n_samples as usize).clamp(1, PLAN_SAMPLES);
    let pos = (t_s / plan.dt_s).max(0.0);
    let i = (pos.floor() as usize).min(n - 1);
    if i + 1 >= n {
        return plan.samples[n - 1];
    }
    let w = pos - i as f64;
    let (a, b) = (plan.samples[i], plan.samples[i + 1]);
    let lerp = |p: f64, q: f64| p + w * (q - p);
    RefSample {
        la_m: lerp(a.la_m, b.la_m),
        l_m: lerp(a.l_m, b.l_m),
        dla_m_per_s: lerp(a.dla_m_per_s, b.dla_m_per_s),
        dl_m_per_s: lerp(a.dl_m_per_s, b.dl_m_per_s),
        ddl_m_per_s2: lerp(a.ddl_m_per_s2, b.ddl_m_per_s2),
        dddl_m_per_s3: lerp(a.dddl_m_per_s3, b.dddl_m_per_s3),
        ddddl_m_per_s4: lerp(a.ddddl_m_per_s4, b.ddddl_m_per_s4),
    }
}

/// The actuator parameters of `plan` out of its physical bounds (control::identify's), or not
/// finite: hopperd refuses such a plan.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("plan: {name} = {value} is not a finite value in [{min}, {max}]")]
pub struct PlanParamsOutOfBounds {
    pub name: &'static str,
    pub value: f64,
    pub min: f64,
    pub max: f64,
}

/// `config` with γ, b1, f1 and k replaced by those `plan` was solved with, each checked to be
/// finite and within [`crate::identify::EstimatorParams::DEFAULT`]'s physical bounds (k's
/// around `config`'s k).
pub fn plan_believed(
    plan: &Plan,
    config: &ModelParams,
) -> Result<ModelParams, PlanParamsOutOfBounds> {
    let values = [
        plan.gamma_n_per_a,
        plan.b1_n_s_per_m,
        plan.f1_n,
        plan.k_n_per_m,
    ];
    let bounds = crate::identify::EstimatorParams::DEFAULT.bounds_for(config);
    for ((name, value), [min, max]) in PARAM_NAMES.into_iter().zip(values).zip(bounds) {
        if !(value.is_finite() && (min..=max).contains(&value)) {
            return Err(PlanParamsOutOfBounds {
                name,
                value,
                min,
                max,
            });
        }
    }
    Ok(crate::identify::with_theta(config, values))
}

/// `c`'s EFL on the parameters `plan` was solved with (checked by [`plan_believed`]): the law
/// hopperd follows the plan's stance with, and `hopper replay` recomputes it with.
/// Allocation-free.
pub fn plan_efl(c: &Controller, plan: &Plan) -> Result<Efl, PlanParamsOutOfBounds> {
    let believed = plan_believed(plan, c.planner().params())?;
    // Within the bounds every parameter the EFL checks is positive or non-negative.
    c.efl()
        .with_params(&believed)
        .map_err(|_| PlanParamsOutOfBounds {
            name: "gamma_n_per_a",
            value: plan.gamma_n_per_a,
            min: 0.0,
            max: f64::INFINITY,
        })
}

/// `Controller::command` on the table's reference at `t_s` (linear between samples, the last
/// sample held after the end), with the controller's own EFL: the same laws and saturation
/// ([`crate::controller`], the one place they are written). Allocation-free.
pub fn command_on_table(c: &Controller, plan: &Plan, t_s: f64, x: &StanceState) -> CurrentCommand {
    command_on_table_with(c, c.efl(), plan, t_s, x, f64::NAN)
}

/// [`command_on_table`] with the EFL `efl` (hopperd's, rebuilt on the parameters the plan came
/// with) in place of the controller's, and the actuator's current `i_a`, which the fifth-order
/// EFL reads (not finite: the fourth-order law). Allocation-free.
pub fn command_on_table_with(
    c: &Controller,
    efl: &Efl,
    plan: &Plan,
    t_s: f64,
    x: &StanceState,
    i_a: f64,
) -> CurrentCommand {
    if !t_s.is_finite() {
        return c.invalid_state_command();
    }
    let r = sample_at(plan, t_s);
    let reference = PlanReference {
        u_ff_a: plan.u_ff_a,
        state: StanceState {
            la_m: r.la_m,
            l_m: r.l_m,
            dla_m_per_s: r.dla_m_per_s,
            dl_m_per_s: r.dl_m_per_s,
        },
        leg: LegReference {
            derivatives: [
                r.l_m,
                r.dl_m_per_s,
                r.ddl_m_per_s2,
                r.dddl_m_per_s3,
                r.ddddl_m_per_s4,
            ],
        },
        current_a: c.planned_current_a(plan.u_ff_a, t_s),
    };
    c.command_on_with(efl, &reference, x, i_a)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)
mod tests {
    use super::*;
    use crate::HopperConfig;
    use crate::controller::ControllerKind;

    const DT_S: f64 = 0.001;

    fn controller(kind: ControllerKind) -> Controller {
        let c = HopperConfig::HOPPER_C;
        Controller::new(kind, &c.model, c.limits, &c.efl, false).unwrap()
    }

    /// Touchdown after falling from `apex_m` onto ground 0 (carriage at home, leg at L0).
    fn touchdown(apex_m: f64) -> StanceState {
        let m = HopperConfig::HOPPER_C.model;
        StanceState {
            la_m: 0.0,
            l_m: m.l0_m,
            dla_m_per_s: 0.0,
            dl_m_per_s: -(2.0 * m.g_m_per_s2 * (apex_m - m.l0_m)).sqrt(),
        }
    }

    fn planned(c: &Controller, from_m: f64, to_m: f64) -> (FfPlan, Box<Plan>) {
        let ff = c.on_touchdown(&touchdown(from_m), 0.0, to_m).unwrap();
        let mut table = Box::new(Plan::zeroed());
        fill_plan(&ff, c.planner().params(), 7, DT_S, &mut table).unwrap();
        (ff, table)
    }

    #[test]
    fn the_table_reproduces_the_controllers_current_at_every_sample() {
        for kind in ControllerKind::ALL {
            let c = controller(kind);
            let (ff, table) = planned(&c, 0.634, 0.714);
            assert_eq!(table.validate(), Ok(PlanValidity::Reached));
            assert_eq!(table.stance_id, 7);
            for i in 0..table.n_samples as usize {
                let t = i as f64 * DT_S;
                // Off the plan, so the EFL terms are not zero.
                let mut x = ff.reference_state_at(t);
                x.l_m -= 0.002;
                x.dla_m_per_s += 0.05;
                let want = c.command(&ff, t, &x);
                let got = command_on_table(&c, &table, t, &x);
                assert!(
                    (got.u_a - want.u_a).abs() < 1e-9,
                    "{kind:?} t={t}: {got:?} vs {want:?}"
                );
                assert!((got.u_efl_a - want.u_efl_a).abs() < 1e-9, "{kind:?} t={t}");
                assert_eq!(got.u_ff_a, want.u_ff_a);
                assert_eq!(got.saturated, want.saturated);
            }
        }
    }

    #[test]
    fn the_schedules_stances_fit_the_table() {
        // The study schedule spans apexes 0.576–0.784 m; the extreme transitions must fit.
        let c = controller(ControllerKind::FfEfl);
        for (from, to) in [
            (0.576, 0.614),
            (0.784, 0.739),
            (0.754, 0.784),
            (0.634, 0.576),
        ] {
            let ff = c.on_touchdown(&touchdown(from), 0.0, to).unwrap();
            let n = samples_for(ff.stance_time_s(), DT_S);
            assert!(n <= PLAN_SAMPLES, "{from}→{to}: {n} samples");
        }
    }

    #[test]
    fn between_samples_the_reference_is_linear_and_held_past_the_end() {
        let mut p = Plan::zeroed();
        p.dt_s = 0.002;
        p.n_samples = 3;
        for (i, s) in p.samples[..3].iter_mut().enumerate() {
            s.l_m = i as f64;
            s.ddddl_m_per_s4 = 10.0 * i as f64;
        }
        assert_eq!(sample_at(&p, 0.003).l_m, 1.5);
        assert_eq!(sample_at(&p, 0.001).ddddl_m_per_s4, 5.0);
        assert_eq!(sample_at(&p, 1.0).l_m, 2.0);
        assert_eq!(sample_at(&p, -1.0).l_m, 0.0);
    }

    #[test]
    fn a_stance_longer_than_the_table_is_refused() {
        let c = controller(ControllerKind::Ff);
        let ff = c.on_touchdown(&touchdown(0.634), 0.0, 0.714).unwrap();
        let mut p = Box::new(Plan::zeroed());
        let dt = ff.stance_time_s() / (PLAN_SAMPLES as f64 + 10.0);
        assert!(fill_plan(&ff, c.planner().params(), 1, dt, &mut p).is_err());
    }

    #[test]
    fn a_non_finite_state_commands_u_min() {
        let c = controller(ControllerKind::FfEfl);
        let (_, table) = planned(&c, 0.634, 0.714);
        let x = StanceState {
            la_m: f64::NAN,
            l_m: 0.5,
            dla_m_per_s: 0.0,
            dl_m_per_s: 0.0,
        };
        let u = command_on_table(&c, &table, 0.0, &x);
        assert!(u.invalid_state);
        assert_eq!(u.u_a, HopperConfig::HOPPER_C.limits.u_min_a);
    }

    #[test]
    fn a_plan_carries_its_parameters_and_is_followed_on_them() {
        let c = controller(ControllerKind::FfEfl);
        let (_, mut table) = planned(&c, 0.634, 0.674);
        let p = c.planner().params();
        assert_eq!(
            [
                table.gamma_n_per_a,
                table.b1_n_s_per_m,
                table.f1_n,
                table.k_n_per_m
            ],
            crate::identify::theta_of(p)
        );
        assert_eq!(plan_believed(&table, p), Ok(*p));
        assert_eq!(plan_efl(&c, &table).unwrap(), *c.efl());
        // Off the plan, an EFL believing other friction commands another current.
        let believed = ModelParams {
            f1_n: p.f1_n + 1.0,
            ..*p
        };
        let efl = c.efl().with_params(&believed).unwrap();
        let mut x = table_state(&table, 20);
        x.dla_m_per_s += 0.05;
        let own = command_on_table(&c, &table, 0.02, &x);
        let other = command_on_table_with(&c, &efl, &table, 0.02, &x, f64::NAN);
        assert!((own.u_a - other.u_a).abs() > 1e-6, "{own:?} vs {other:?}");
        assert_eq!(
            command_on_table_with(&c, c.efl(), &table, 0.02, &x, f64::NAN),
            own
        );
        // Parameters out of bounds or NaN are refused, naming the parameter.
        table.f1_n = f64::NAN;
        assert_eq!(plan_believed(&table, p).unwrap_err().name, "f1_n");
        table.f1_n = p.f1_n;
        table.gamma_n_per_a = 1e4;
        assert_eq!(plan_believed(&table, p).unwrap_err().name, "gamma_n_per_a");
        table.gamma_n_per_a = p.gamma_n_per_a;
        // k within ±20 % of the config's; beyond, refused.
        table.k_n_per_m = 1.1 * p.k_n_per_m;
        assert_eq!(
            plan_believed(&table, p).unwrap().k_n_per_m,
            1.1 * p.k_n_per_m
        );
        table.k_n_per_m = 1.3 * p.k_n_per_m;
        assert_eq!(plan_believed(&table, p).unwrap_err().name, "k_n_per_m");
    }

    /// The table's planned state at sample `i`.
    fn table_state(plan: &Plan, i: usize) -> StanceState {
        let s = plan.samples[i];
        StanceState {
            la_m: s.la_m,
            l_m: s.l_m,
            dla_m_per_s: s.dla_m_per_s,
            dl_m_per_s: s.dl_m_per_s,
        }
    }
}
