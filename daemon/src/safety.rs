//! The checks that send the loop to its safe state, and the latch that reports a reason once.
//!
//! Checked every active cycle (armed, flight, stance): a stale encoder, a heartbeat axis error,
//! a non-finite estimate or current, La outside its soft limits. Checked on every plan received in
//! stance: its layout and values (`Plan::validate`), u_FF within the current limits, the reference
//! La within the soft limits, and its stance id.

use crate::estimator::{Estimate, Estimator, node_code};
use crate::phase::Fault;
use ipc_types::{FaultReason, NodeCode, Plan, PlanValidity};

/// The limits the checks use (from the daemon config, validated there).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafetyLimits {
    pub stale_encoder_cycles: u32,
    pub la_min_m: f64,
    pub la_max_m: f64,
    pub u_min_a: f64,
    pub u_max_a: f64,
    /// Estimates rejected in a row (implausible) that make a fault.
    pub rejected_estimates_max: u32,
}

fn fault(reason: FaultReason, node: NodeCode, value: f64) -> Fault {
    Fault {
        reason,
        node,
        value,
    }
}

/// The checks, and the fault latched until reset.
#[derive(Debug, Clone)]
pub struct Safety {
    limits: SafetyLimits,
    latched: Option<Fault>,
}

impl Safety {
    pub fn new(limits: SafetyLimits) -> Self {
        Self {
            limits,
            latched: None,
        }
    }

    pub fn limits(&self) -> SafetyLimits {
        self.limits
    }

    /// The first broken input rule, if any (in the order: stale, axis error, implausible
    /// estimates, NaN, La limits).
    pub fn check_inputs(&self, est: &Estimator, x: &Estimate) -> Option<Fault> {
        if let Some((role, age)) = est.stale(self.limits.stale_encoder_cycles) {
            return Some(fault(
                FaultReason::StaleEncoder,
                node_code(role),
                f64::from(age),
            ));
        }
        if let Some((role, code)) = est.axis_error() {
            return Some(fault(
                FaultReason::AxisError,
                node_code(role),
                f64::from(code),
            ));
        }
        if let Some((role, value)) = est.implausible(self.limits.rejected_estimates_max) {
            return Some(fault(
                FaultReason::ImplausibleEstimate,
                node_code(role),
                value,
            ));
        }
        let values = [
            (NodeCode::Actuator, x.la_m),
            (NodeCode::Actuator, x.dla_m_per_s),
            (NodeCode::LegEncoder, x.l_m),
            (NodeCode::LegEncoder, x.dl_m_per_s),
            (NodeCode::BodyEncoder, x.y_m),
            (NodeCode::BodyEncoder, x.dy_m_per_s),
            (NodeCode::LegAngle, x.theta_rad),
            (NodeCode::LegAngle, x.dtheta_rad_per_s),
            (NodeCode::BoomEncoder, x.x_m),
            (NodeCode::BoomEncoder, x.dx_m_per_s),
        ];
        if let Some(&(node, v)) = values.iter().find(|(_, v)| !v.is_finite()) {
            return Some(fault(FaultReason::NonFinite, node, v));
        }
        if !(self.limits.la_min_m..=self.limits.la_max_m).contains(&x.la_m) {
            return Some(fault(
                FaultReason::LaOutOfLimits,
                NodeCode::Actuator,
                x.la_m,
            ));
        }
        None
    }

    /// A computed current that is not finite.
    pub fn check_current(&self, u_a: f64) -> Option<Fault> {
        (!u_a.is_finite()).then(|| fault(FaultReason::NonFinite, NodeCode::Actuator, u_a))
    }

    /// A plan received during stance `stance_id`: its validity if it may be used (an `Invalid` plan
    /// is no fault, it sends the stance to the fallback), or the fault it causes.
    pub fn check_plan(&self, plan: &Plan, stance_id: u64) -> Result<PlanValidity, Fault> {
        let out_of_range = |value: f64| fault(FaultReason::PlanOutOfRange, NodeCode::None, value);
        let validity = plan.validate().map_err(|_| out_of_range(plan.u_ff_a))?;
        if plan.stance_id != stance_id {
            return Err(fault(
                FaultReason::PlanWrongStance,
                NodeCode::None,
                plan.stance_id as f64,
            ));
        }
        if validity == PlanValidity::Invalid {
            return Ok(validity);
        }
        let l = &self.limits;
        if !(l.u_min_a..=l.u_max_a).contains(&plan.u_ff_a) {
            return Err(out_of_range(plan.u_ff_a));
        }
        let n = plan.n_samples as usize;
        if let Some(s) = plan.samples[..n]
            .iter()
            .find(|s| !(l.la_min_m..=l.la_max_m).contains(&s.la_m))
        {
            return Err(out_of_range(s.la_m));
        }
        Ok(validity)
    }

    /// Latches `f` if nothing is latched yet; returns it only then (a reason is reported once).
    pub fn report(&mut self, f: Fault) -> Option<Fault> {
        if self.latched.is_some() {
            return None;
        }
        self.latched = Some(f);
        Some(f)
    }

    pub fn latched(&self) -> Option<Fault> {
        self.latched
    }

    pub fn reset(&mut self) {
        self.latched = None;
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)
mod tests {
    use super::*;
    use can_driver::cansimple::Message;
    use can_driver::layout::CanLayout;

    const LIMITS: SafetyLimits = SafetyLimits {
        stale_encoder_cycles: 3,
        la_min_m: -0.005,
        la_max_m: 0.105,
        u_min_a: 0.0,
        u_max_a: 20.0,
        rejected_estimates_max: 3,
    };

    fn heard_estimator() -> (CanLayout, Estimator) {
        let l = CanLayout::embedded().unwrap();
        let mut e = Estimator::new(&l, 0.534).unwrap();
        feed(
            &l,
            &mut e,
            &[
                l.actuator.node_id,
                l.leg_encoder.node_id,
                l.body_encoder.node_id,
            ],
        );
        (l, e)
    }

    fn feed(_l: &CanLayout, e: &mut Estimator, nodes: &[u8]) {
        for &n in nodes {
            let f = Message::EncoderEstimates {
                pos_rev: 0.0,
                vel_rev_s: 0.0,
            }
            .encode(n)
            .unwrap();
            e.on_frame(&f).unwrap();
        }
    }

    fn reason(f: Option<Fault>) -> Option<(FaultReason, NodeCode)> {
        f.map(|f| (f.reason, f.node))
    }

    #[test]
    fn good_inputs_pass() {
        let (_, e) = heard_estimator();
        let x = Estimate {
            la_m: 0.05,
            ..e.estimate()
        };
        assert_eq!(Safety::new(LIMITS).check_inputs(&e, &x), None);
    }

    #[test]
    fn a_silent_encoder_is_stale_after_the_configured_cycles() {
        let (l, mut e) = heard_estimator();
        let s = Safety::new(LIMITS);
        for _ in 0..LIMITS.stale_encoder_cycles {
            assert_eq!(s.check_inputs(&e, &e.estimate()), None);
            e.end_cycle();
            feed(&l, &mut e, &[l.actuator.node_id, l.leg_encoder.node_id]);
        }
        let f = s.check_inputs(&e, &e.estimate());
        assert_eq!(
            reason(f),
            Some((FaultReason::StaleEncoder, NodeCode::BodyEncoder))
        );
        assert_eq!(f.unwrap().value, f64::from(LIMITS.stale_encoder_cycles));
    }

    #[test]
    fn a_heartbeat_axis_error_is_a_fault_carrying_the_code() {
        let (l, mut e) = heard_estimator();
        let hb = Message::Heartbeat {
            axis_error: 0x40,
            axis_state: 8,
            procedure_result: 0,
            trajectory_done: 0,
        };
        e.on_frame(&hb.encode(l.leg_encoder.node_id).unwrap())
            .unwrap();
        let f = Safety::new(LIMITS).check_inputs(&e, &e.estimate());
        assert_eq!(
            reason(f),
            Some((FaultReason::AxisError, NodeCode::LegEncoder))
        );
        assert_eq!(f.unwrap().value, 64.0);
    }

    #[test]
    fn non_finite_state_and_current_and_la_outside_the_soft_limits_are_faults() {
        let (_, e) = heard_estimator();
        let s = Safety::new(LIMITS);
        let x = Estimate {
            dy_m_per_s: f64::NAN,
            ..e.estimate()
        };
        assert_eq!(
            reason(s.check_inputs(&e, &x)),
            Some((FaultReason::NonFinite, NodeCode::BodyEncoder))
        );
        assert_eq!(
            reason(s.check_current(f64::INFINITY)),
            Some((FaultReason::NonFinite, NodeCode::Actuator))
        );
        assert_eq!(s.check_current(3.0), None);
        for la in [LIMITS.la_min_m - 1e-6, LIMITS.la_max_m + 1e-6] {
            let x = Estimate {
                la_m: la,
                ..e.estimate()
            };
            let f = s.check_inputs(&e, &x);
            assert_eq!(
                reason(f),
                Some((FaultReason::LaOutOfLimits, NodeCode::Actuator))
            );
            assert_eq!(f.unwrap().value, la);
        }
        for la in [LIMITS.la_min_m, LIMITS.la_max_m] {
            assert_eq!(
                s.check_inputs(
                    &e,
                    &Estimate {
                        la_m: la,
                        ..e.estimate()
                    }
                ),
                None,
                "limits inclusive"
            );
        }
    }

    fn plan(stance_id: u64, u_ff_a: f64) -> Plan {
        let mut p = Plan::zeroed();
        p.stance_id = stance_id;
        p.u_ff_a = u_ff_a;
        p.validity = PlanValidity::Reached.code();
        p.dt_s = 0.001;
        p.n_samples = 4;
        p
    }

    #[test]
    fn plans_out_of_range_or_for_another_stance_are_faults() {
        let s = Safety::new(LIMITS);
        assert_eq!(s.check_plan(&plan(2, 5.0), 2), Ok(PlanValidity::Reached));
        let r = |p: &Plan| s.check_plan(p, 2).map_err(|f| f.reason);
        assert_eq!(r(&plan(3, 5.0)), Err(FaultReason::PlanWrongStance));
        assert_eq!(r(&plan(2, 20.5)), Err(FaultReason::PlanOutOfRange));
        assert_eq!(r(&plan(2, -0.1)), Err(FaultReason::PlanOutOfRange));
        let mut p = plan(2, 5.0);
        p.samples[3].la_m = 0.2;
        assert_eq!(r(&p), Err(FaultReason::PlanOutOfRange));
        let mut p = plan(2, 5.0);
        p.samples[1].l_m = f64::NAN;
        assert_eq!(r(&p), Err(FaultReason::PlanOutOfRange));
        let mut p = plan(2, 5.0);
        p.header.layout_version += 1;
        assert_eq!(r(&p), Err(FaultReason::PlanOutOfRange));
        let mut p = plan(2, 99.0);
        p.validity = PlanValidity::Invalid.code();
        assert_eq!(
            s.check_plan(&p, 2),
            Ok(PlanValidity::Invalid),
            "an invalid plan means fallback"
        );
    }

    #[test]
    fn the_first_reason_is_reported_once_and_latched_until_reset() {
        let mut s = Safety::new(LIMITS);
        let a = fault(FaultReason::StaleEncoder, NodeCode::LegEncoder, 3.0);
        let b = fault(FaultReason::NonFinite, NodeCode::Actuator, f64::NAN);
        assert_eq!(s.report(a), Some(a));
        assert_eq!(s.report(b), None);
        assert_eq!(s.report(a), None);
        assert_eq!(s.latched(), Some(a));
        s.reset();
        assert_eq!(s.latched(), None);
        assert!(s.report(b).is_some());
    }
}
