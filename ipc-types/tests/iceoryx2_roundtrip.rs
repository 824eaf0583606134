//! Every payload through a real iceoryx2 publish–subscribe service, in one process.
#![allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)

use iceoryx2::prelude::*;
use ipc_types::*;
use std::fmt::Debug;

fn round_trip<T: Copy + Debug + PartialEq + ZeroCopySend + 'static>(what: &str, value: T) -> T {
    let node = NodeBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .unwrap();
    // A name no other test run shares.
    let name = format!("hopper-test/{}/{what}", std::process::id());
    let service = node
        .service_builder(&ServiceName::new(&name).unwrap())
        .publish_subscribe::<T>()
        .open_or_create()
        .unwrap();
    let publisher = service.publisher_builder().create().unwrap();
    let subscriber = service.subscriber_builder().create().unwrap();
    publisher
        .loan_uninit()
        .unwrap()
        .write_payload(value)
        .send()
        .unwrap();
    let got = *subscriber.receive().unwrap().unwrap();
    assert!(
        subscriber.receive().unwrap().is_none(),
        "one sample sent, one received"
    );
    got
}

#[test]
fn every_payload_survives_shared_memory_bit_for_bit_and_validates() {
    let mut s = StateSample::zeroed();
    s.cycle = 123_456;
    s.phase = Phase::Stance.code();
    s.flags = state_flags::PLAN_ACTIVE | state_flags::ESTIMATE_VALID;
    s.la_m = 0.031;
    s.u_a = 7.25;
    let got = round_trip("state", s);
    assert_eq!(got, s);
    assert_eq!(got.validate(), Ok(Phase::Stance));

    let mut e = Event::new(EventKind::Fault, 9, 0.009, 4, 0.123);
    e.reason = FaultReason::LaOutOfLimits.code();
    e.node = NodeCode::Actuator.code();
    let got = round_trip("events", e);
    assert_eq!(got, e);
    assert_eq!(
        got.validate(),
        Ok((EventKind::Fault, Some(FaultReason::LaOutOfLimits)))
    );

    let mut p = Plan::zeroed();
    p.stance_id = 4;
    p.validity = PlanValidity::Reached.code();
    p.dt_s = 0.001;
    p.n_samples = PLAN_SAMPLES as u32;
    for (i, r) in p.samples.iter_mut().enumerate() {
        r.l_m = 0.534 - i as f64 * 1e-5;
        r.ddddl_m_per_s4 = i as f64;
    }
    let got = round_trip("plan", p);
    assert_eq!(got, p);
    assert_eq!(
        got.samples[PLAN_SAMPLES - 1].ddddl_m_per_s4,
        (PLAN_SAMPLES - 1) as f64
    );
    assert_eq!(got.validate(), Ok(PlanValidity::Reached));

    let c = CommandRequest::new(42, CommandKind::SetApex, 0.85);
    assert_eq!(
        round_trip("command", c).validate(),
        Ok(CommandKind::SetApex)
    );
    let r = CommandResponse::new(42, CommandStatus::Accepted, Phase::Armed, None);
    assert_eq!(round_trip("response", r), r);

    let mut st = Stats::zeroed();
    st.record_latency(12.3e-6);
    st.cycles = 1000;
    let got = round_trip("stats", st);
    assert_eq!(got, st);
    assert_eq!(got.latency_bins[12], 1);
}

#[test]
fn a_sample_written_with_another_version_is_refused_after_transport() {
    let mut s = StateSample::zeroed();
    s.header.layout_version = LAYOUT_VERSION + 1;
    let got = round_trip("old-state", s);
    // The error whose message names both versions (its text is layout.rs's test).
    assert_eq!(
        got.validate(),
        Err(PayloadError::Layout(LayoutMismatch::Version {
            payload: "state sample",
            found: LAYOUT_VERSION + 1,
            expected: LAYOUT_VERSION,
        }))
    );
}
