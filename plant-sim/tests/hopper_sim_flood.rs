//! Bad input on the bus must never take hopper-sim down: random frames (random ids, DLCs, bytes,
//! NaNs, extended, remote and error frames) flood the bus while it runs in real time and a
//! controller commands it. It must stay up, keep sending its estimates every 1 ms, and its
//! rejection counters must account for every garbage frame.
#![allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report

#[path = "hopper_sim_support.rs"]
mod support;

use std::collections::BTreeMap;
use std::thread;
use std::time::{Duration, Instant};

use can_driver::cansimple::{DecodeError, Message, cmd, decode};
use can_driver::layout::CanLayout;
use can_driver::{CanBus, CanFrame, open_bus};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use support::*;

const DURATION_S: f64 = 4.0;
/// The controller and the flood stop this long before hopper-sim's end, so that everything
/// they sent is received (or counted lost) before it exits.
const QUIET_TAIL_S: f64 = 0.5;
/// The controller pumps 6 A in stance and none in flight (the paper's FF order of magnitude),
/// which keeps Hopper C hopping at a steady ~0.75 m apex instead of dying out on the ground.
const STANCE_CURRENT_A: f64 = 6.0;
/// Garbage frames per burst, one burst per millisecond: about a saturated 1 Mbit/s bus.
const BURST: usize = 8;

/// The reason hopper-sim must give for a garbage frame (the names of its JSON counters), or
/// None for a frame it would act on or one the client would mistake for hopper-sim's own.
fn expected_reason(f: &CanFrame) -> Option<&'static str> {
    let reason = match decode(f) {
        Err(DecodeError::ErrorFrame) => "error_frames",
        Err(DecodeError::ExtendedId(_)) => "extended_ids",
        Err(DecodeError::RemoteRequest { .. }) => "remote_requests",
        Err(DecodeError::UnknownCommand { .. }) => "unknown_commands",
        Err(DecodeError::WrongLength { .. }) => "wrong_lengths",
        Err(DecodeError::NonFinite { .. }) => "non_finite",
        Err(DecodeError::UnknownNode(_)) => "unknown_nodes",
        Ok((node, _)) if ![ACTUATOR, LEG, BODY].contains(&node) => "unknown_nodes",
        // What the nodes themselves send: the client counts these, so the flood avoids them.
        Ok((
            _,
            Message::Heartbeat { .. }
            | Message::EncoderEstimates { .. }
            | Message::Iq { .. }
            | Message::Error { .. },
        )) => return None,
        // A drive answers Get_Error; the answer is not what the client counts, but avoid it.
        Ok((_, Message::ClearErrors { .. } | Message::GetError)) => return None,
        Ok((ACTUATOR, Message::SetInputTorque { .. })) => return None,
        Ok((ACTUATOR, Message::SetAxisState { state })) if state == 1 || state == 8 => return None,
        Ok((ACTUATOR, Message::SetAxisState { .. })) => "unsupported_state",
        Ok(_) => "not_an_axis",
    };
    Some(reason)
}

fn random_bytes(rng: &mut ChaCha8Rng, len: usize) -> Vec<u8> {
    (0..len).map(|_| rng.random()).collect()
}

/// A float that is not finite, in one of its many bit patterns.
fn non_finite(rng: &mut ChaCha8Rng) -> f32 {
    match rng.random_range(0..4) {
        0 => f32::NAN,
        1 => f32::INFINITY,
        2 => f32::NEG_INFINITY,
        _ => f32::from_bits(0x7F80_0001 | (rng.random::<u32>() & 0x807F_FFFF)),
    }
}

fn garbage(rng: &mut ChaCha8Rng) -> CanFrame {
    let dlc = rng.random_range(0..=8);
    let node: u32 = rng.random_range(0..=5);
    match rng.random_range(0..7) {
        0 => CanFrame::new(rng.random_range(0..=0x7FF), &random_bytes(rng, dlc)).unwrap(),
        1 => CanFrame::new(node << 5 | rng.random_range(0..32), &random_bytes(rng, dlc)).unwrap(),
        2 => {
            let (a, b) = (non_finite(rng).to_le_bytes(), non_finite(rng).to_le_bytes());
            let id = node << 5 | u32::from(cmd::SET_INPUT_TORQUE);
            let payload: Vec<u8> = a
                .iter()
                .chain(b.iter())
                .copied()
                .take(if dlc < 6 { 4 } else { 8 })
                .collect();
            CanFrame::new(id, &payload).unwrap()
        }
        3 => {
            let known = [
                cmd::SET_AXIS_STATE,
                cmd::SET_INPUT_TORQUE,
                cmd::CLEAR_ERRORS,
            ];
            let c = known[rng.random_range(0..known.len())];
            CanFrame::new(node << 5 | u32::from(c), &random_bytes(rng, dlc)).unwrap()
        }
        4 => CanFrame::new_extended(rng.random_range(0..=0x1FFF_FFFF), &random_bytes(rng, dlc))
            .unwrap(),
        5 => CanFrame::new_remote(rng.random_range(0..=0x7FF), false, dlc).unwrap(),
        _ => CanFrame::new_error(rng.random_range(0..0x200), &random_bytes(rng, 8)).unwrap(),
    }
}

/// What the flood sent, by the reason hopper-sim must give.
struct FloodReport {
    sent: u64,
    send_errors: u64,
    by_reason: BTreeMap<&'static str, u64>,
}

fn flood(mut bus: Box<dyn CanBus>, until: Instant, seed: u64) -> FloodReport {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut report = FloodReport {
        sent: 0,
        send_errors: 0,
        by_reason: BTreeMap::new(),
    };
    while Instant::now() < until {
        let mut burst = 0;
        while burst < BURST {
            let f = garbage(&mut rng);
            let Some(reason) = expected_reason(&f) else {
                continue;
            };
            burst += 1;
            match bus.send(&f) {
                Ok(()) => {
                    report.sent += 1;
                    *report.by_reason.entry(reason).or_default() += 1;
                }
                Err(_) => report.send_errors += 1,
            }
        }
        thread::sleep(Duration::from_millis(1));
    }
    report
}

/// The controller's side: commands every millisecond, arrival times of every estimate.
struct ClientReport {
    commands_sent: u64,
    /// Arrival times of each node's estimates, seconds from the client's start.
    estimates_s: [Vec<f64>; 4],
    lost_frames: u64,
}

fn control_and_listen(
    client: &mut Client,
    layout: &CanLayout,
    command_until: Instant,
    listen_until: Instant,
) -> ClientReport {
    let leg = layout.leg_encoder.units().unwrap();
    let stance_torque_nm = layout
        .actuator
        .units()
        .unwrap()
        .torque_nm_from_current_a(STANCE_CURRENT_A) as f32;
    let mut in_stance = false;
    let start = Instant::now();
    let mut report = ClientReport {
        commands_sent: 1,
        estimates_s: Default::default(),
        lost_frames: 0,
    };
    client.arm();
    let mut next_command = Instant::now();
    while Instant::now() < listen_until {
        let now = Instant::now();
        if now < command_until && now >= next_command {
            let torque_nm = if in_stance { stance_torque_nm } else { 0.0 };
            client.send(ACTUATOR, Message::SetInputTorque { torque_nm });
            report.commands_sent += 1;
            next_command += Duration::from_millis(1);
        }
        if let Some((node, Message::EncoderEstimates { pos_rev, .. })) =
            client.next(Duration::from_micros(500))
            && (ACTUATOR..=BODY).contains(&node)
        {
            report.estimates_s[usize::from(node)].push(start.elapsed().as_secs_f64());
            if node == LEG {
                // Rod compression L0 − L > 0: the foot is on the ground.
                in_stance = leg.m_from_rev(f64::from(pos_rev)) > 1e-6;
            }
        }
    }
    report.lost_frames = client.bus.stats().lost_frames;
    report
}

/// Gaps between consecutive arrivals, in ms: (p50, p99, max).
fn gap_percentiles_ms(t_s: &[f64]) -> (f64, f64, f64) {
    let mut gaps: Vec<f64> = t_s.windows(2).map(|w| (w[1] - w[0]) * 1e3).collect();
    gaps.sort_by(f64::total_cmp);
    let at = |q: f64| gaps[((gaps.len() - 1) as f64 * q).round() as usize];
    (at(0.5), at(0.99), at(1.0))
}

#[test]
fn a_flood_of_random_frames_neither_stops_hopper_sim_nor_breaks_its_rhythm() {
    // A watchdog longer than the quiet tail: the run ends armed, nothing is refused for it.
    let duration = DURATION_S.to_string();
    let mut s = Session::start("flood", 2.0, &["--realtime", "--duration-s", &duration]);
    let flooder = open_bus(&s.bus).unwrap();
    s.client
        .wait_for("first estimate", Duration::from_secs(20), |n, m| {
            n == BODY && matches!(m, Message::EncoderEstimates { .. })
        });
    let t0 = Instant::now();
    let quiet_from = t0 + Duration::from_secs_f64(DURATION_S - QUIET_TAIL_S);
    let flood_thread = thread::spawn(move || flood(flooder, quiet_from, 0xF100D));
    let listen_until = t0 + Duration::from_secs_f64(DURATION_S + 1.0);
    let layout = s.layout.clone();
    let heard = control_and_listen(&mut s.client, &layout, quiet_from, listen_until);
    let flooded = flood_thread.join().unwrap();
    let (code, stats, err) = s.finish(false);
    eprintln!("{err}");

    // It stayed up and ran its whole duration.
    assert_eq!(code, Some(0), "{err}");
    let ticks = u64_at(&stats, &["ticks"]);
    let expected_ticks = (DURATION_S * 1e3).round() as u64;
    assert_eq!(ticks, expected_ticks);

    // Every frame the others sent was acted on, rejected for a reason, or counted lost.
    let applied = u64_at(&stats, &["applied"]);
    let lost = u64_at(&stats, &["bus_lost_frames"]);
    let rejected: u64 = stats["rejected"]
        .as_object()
        .unwrap()
        .values()
        .map(|v| v.as_u64().unwrap())
        .sum();
    assert_eq!(u64_at(&stats, &["rx_frames"]), applied + rejected);
    assert_eq!(
        applied + rejected + lost,
        heard.commands_sent + flooded.sent,
        "{stats}"
    );
    for (reason, &n) in &flooded.by_reason {
        let got = u64_at(&stats, &["rejected", reason]);
        assert!(
            got <= n && got + lost >= n,
            "{reason}: sent {n}, rejected {got}, lost {lost}"
        );
    }
    assert_eq!(u64_at(&stats, &["rejected", "not_in_closed_loop"]), 0);
    assert_eq!(u64_at(&stats, &["watchdog_trips"]), 0);
    assert!(applied + lost >= heard.commands_sent);

    // The 1 ms rhythm, on counts: every node's estimates arrived at ~1 kHz over the run.
    let body = &heard.estimates_s[usize::from(BODY)];
    for node in [ACTUATOR, LEG, BODY] {
        let n = heard.estimates_s[usize::from(node)].len() as u64;
        assert!(
            n * 10 >= ticks * 9,
            "node {node}: {n} estimates of {ticks} ticks (client lost {})",
            heard.lost_frames
        );
        assert!(
            n <= ticks,
            "node {node}: {n} estimates, more than {ticks} ticks"
        );
    }
    let span_s = body[body.len() - 1] - body[0];
    let rate_hz = (body.len() - 1) as f64 / span_s;
    let (p50, p99, max) = gap_percentiles_ms(body);
    eprintln!(
        "flood: sent {} garbage frames ({:.0}/s, {} send errors), by reason {:?}; hopper-sim rejected {rejected}, \
         applied {applied}, lost {lost}, overruns {}, resyncs {}; estimates {} in {span_s:.3} s = {rate_hz:.1}/s, \
         gaps p50 {p50:.3} ms p99 {p99:.3} ms max {max:.1} ms; client lost {}",
        flooded.sent,
        flooded.sent as f64 / (DURATION_S - QUIET_TAIL_S),
        flooded.send_errors,
        flooded.by_reason,
        u64_at(&stats, &["deadline_overruns"]),
        u64_at(&stats, &["deadline_resyncs"]),
        body.len(),
        heard.lost_frames,
    );
    assert!(
        flooded.sent as f64 >= (DURATION_S - QUIET_TAIL_S) * 1000.0,
        "the flood was too thin to test anything"
    );
    assert!(
        (900.0..=1100.0).contains(&rate_hz),
        "estimate rate {rate_hz:.1}/s"
    );
}
