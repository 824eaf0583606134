//! Payload checks: layout version, codes and finiteness give typed errors.
#![allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)

use ipc_types::codes::UnknownCode;
use ipc_types::*;

#[test]
fn a_sample_from_another_layout_version_is_refused_by_every_validate() {
    let other = LAYOUT_VERSION + 3;
    let version_error = |e: PayloadError| match e {
        PayloadError::Layout(LayoutMismatch::Version {
            found, expected, ..
        }) => (found, expected),
        other => panic!("expected a version error, got {other:?}"),
    };
    // Each payload with the other version in its header: (found, expected) from its validate().
    macro_rules! refused {
        ($payload:expr) => {{
            let mut p = $payload;
            p.header.layout_version = other;
            version_error(p.validate().map(|_| ()).unwrap_err())
        }};
    }
    let refusals = [
        refused!(StateSample::zeroed()),
        refused!(Event::new(EventKind::Apex, 1, 0.1, 1, 0.8)),
        refused!(Plan::zeroed()),
        refused!(CommandRequest::new(1, CommandKind::Arm, 0.0)),
        refused!(CommandResponse::new(
            1,
            CommandStatus::Accepted,
            Phase::Idle,
            None
        )),
        refused!(Stats::zeroed()),
    ];
    for r in refusals {
        assert_eq!(r, (other, LAYOUT_VERSION));
    }
}

#[test]
fn state_samples_refuse_unknown_phases_flags_and_nan() {
    let mut s = StateSample::zeroed();
    s.phase = Phase::Stance.code();
    assert_eq!(s.validate(), Ok(Phase::Stance));
    s.phase = 17;
    assert_eq!(
        s.validate(),
        Err(PayloadError::UnknownCode(UnknownCode {
            what: "phase",
            code: 17
        }))
    );
    s.phase = Phase::Flight.code();
    s.flags = state_flags::ALL + 1;
    assert!(matches!(
        s.validate(),
        Err(PayloadError::OutOfRange { field: "flags", .. })
    ));
    s.flags = state_flags::SATURATED;
    s.dl_m_per_s = f64::NAN;
    assert!(matches!(
        s.validate(),
        Err(PayloadError::NonFinite {
            field: "dl_m_per_s",
            ..
        })
    ));
}

#[test]
fn events_need_a_reason_exactly_when_they_are_faults() {
    let mut e = Event::new(EventKind::Fault, 3, 0.003, 0, 0.2);
    assert!(
        matches!(e.validate(), Err(PayloadError::UnknownCode(_))),
        "fault without reason"
    );
    e.reason = FaultReason::LaOutOfLimits.code();
    assert_eq!(
        e.validate(),
        Ok((EventKind::Fault, Some(FaultReason::LaOutOfLimits)))
    );
    let mut td = Event::new(EventKind::Touchdown, 3, 0.003, 1, 0.0);
    td.reason = FaultReason::Stopped.code();
    assert!(matches!(
        td.validate(),
        Err(PayloadError::OutOfRange {
            field: "reason",
            ..
        })
    ));
    td.reason = 0;
    td.node = 99;
    assert!(matches!(
        td.validate(),
        Err(PayloadError::UnknownCode(UnknownCode { what: "node", .. }))
    ));
    td.node = 0;
    td.value = f64::INFINITY;
    assert!(matches!(
        td.validate(),
        Err(PayloadError::NonFinite { field: "value", .. })
    ));
}

fn usable_plan() -> Plan {
    let mut p = Plan::zeroed();
    p.validity = PlanValidity::Reached.code();
    p.dt_s = 0.001;
    p.n_samples = 3;
    p.u_ff_a = 5.0;
    p
}

#[test]
fn plans_check_sizes_period_and_every_used_sample() {
    assert_eq!(usable_plan().validate(), Ok(PlanValidity::Reached));
    assert_eq!(
        Plan::zeroed().validate(),
        Ok(PlanValidity::Invalid),
        "an invalid plan needs no table"
    );
    let mut p = usable_plan();
    p.n_samples = 0;
    assert!(matches!(
        p.validate(),
        Err(PayloadError::OutOfRange {
            field: "n_samples",
            ..
        })
    ));
    p.n_samples = PLAN_SAMPLES as u32 + 1;
    assert!(matches!(
        p.validate(),
        Err(PayloadError::OutOfRange {
            field: "n_samples",
            ..
        })
    ));
    let mut p = usable_plan();
    p.dt_s = 0.0;
    assert!(matches!(
        p.validate(),
        Err(PayloadError::OutOfRange { field: "dt_s", .. })
    ));
    let mut p = usable_plan();
    p.samples[2].ddl_m_per_s2 = f64::NAN;
    assert!(matches!(
        p.validate(),
        Err(PayloadError::NonFinite {
            field: "samples.ddl_m_per_s2",
            ..
        })
    ));
    p.samples[2].ddl_m_per_s2 = 0.0;
    p.samples[3].ddl_m_per_s2 = f64::NAN; // beyond n_samples: unused, not checked
    assert!(p.validate().is_ok());
    p.validity = 9;
    assert!(matches!(p.validate(), Err(PayloadError::UnknownCode(_))));
    let mut p = usable_plan();
    p.f1_n = f64::NAN;
    assert!(matches!(
        p.validate(),
        Err(PayloadError::NonFinite { field: "f1_n", .. })
    ));
}

#[test]
fn model_estimates_check_codes_finiteness_and_deviations() {
    let m = ModelEstimate {
        gamma_n_per_a: 46.0,
        gamma_std_n_per_a: 0.1,
        reset_reason: ModelResetReason::OutOfBounds.code(),
        reset_param: 2,
        reset_value: 17.0,
        source: BeliefSource::SavedFile.code(),
        identifying: 1,
        ..ModelEstimate::zeroed()
    };
    assert_eq!(
        m.validate(),
        Ok((Some(ModelResetReason::OutOfBounds), BeliefSource::SavedFile))
    );
    assert_eq!(
        ModelEstimate::zeroed().validate(),
        Ok((None, BeliefSource::Config))
    );
    let bad = |f: fn(&mut ModelEstimate)| {
        let mut b = m;
        f(&mut b);
        b.validate()
    };
    assert!(matches!(
        bad(|b| b.f1_std_n = -1.0),
        Err(PayloadError::OutOfRange {
            field: "f1_std_n",
            ..
        })
    ));
    assert!(matches!(
        bad(|b| b.b1_n_s_per_m = f64::INFINITY),
        Err(PayloadError::NonFinite {
            field: "b1_n_s_per_m",
            ..
        })
    ));
    assert!(matches!(
        bad(|b| b.reset_reason = 7),
        Err(PayloadError::UnknownCode(_))
    ));
    assert!(matches!(
        bad(|b| b.source = 0),
        Err(PayloadError::UnknownCode(_))
    ));
    assert!(matches!(
        bad(|b| b.identifying = 2),
        Err(PayloadError::OutOfRange {
            field: "identifying",
            ..
        })
    ));
    // 3 is k (layout 7); 4 names no parameter.
    assert!(bad(|b| b.reset_param = 3).is_ok());
    assert!(matches!(
        bad(|b| b.reset_param = 4),
        Err(PayloadError::OutOfRange {
            field: "reset_param",
            ..
        })
    ));
    let mut other = m;
    other.header.layout_version += 1;
    assert!(matches!(other.validate(), Err(PayloadError::Layout(_))));
}

#[test]
fn commands_and_responses_check_their_codes() {
    assert_eq!(
        CommandRequest::new(7, CommandKind::SetApex, 0.8).validate(),
        Ok(CommandKind::SetApex)
    );
    let mut c = CommandRequest::new(7, CommandKind::SetApex, f64::NAN);
    assert!(matches!(
        c.validate(),
        Err(PayloadError::NonFinite {
            field: "apex_m",
            ..
        })
    ));
    c.apex_m = 0.8;
    c.kind = 0;
    assert!(matches!(c.validate(), Err(PayloadError::UnknownCode(_))));
    let r = CommandResponse::new(
        7,
        CommandStatus::WrongPhase,
        Phase::Fault,
        Some(FaultReason::StaleEncoder),
    );
    assert_eq!(
        r.validate(),
        Ok((
            CommandStatus::WrongPhase,
            Phase::Fault,
            Some(FaultReason::StaleEncoder)
        ))
    );
    let mut r = r;
    r.fault_reason = 1000;
    assert!(r.validate().is_err());
}

#[test]
fn the_latency_histogram_bins_by_microsecond_with_overflow() {
    let mut s = Stats::zeroed();
    s.record_latency(0.0);
    s.record_latency(2.5e-6);
    s.record_latency(999.5e-6);
    s.record_latency(1e-3);
    s.record_latency(-1e-6);
    assert_eq!(s.latency_bins[0], 2);
    assert_eq!(s.latency_bins[2], 1);
    assert_eq!(s.latency_bins[LATENCY_BINS - 1], 1);
    assert_eq!(s.latency_overflow, 1);
    assert_eq!(s.latency_max_s, 1e-3);
    assert!(s.validate().is_ok());
}
