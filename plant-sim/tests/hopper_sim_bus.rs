//! hopper-sim over a shm bus, as the controller sees it: lock-step cadence and the plant behind
//! the estimates, heartbeats, the drive watchdog in real time.
#![allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report

#[path = "hopper_sim_support.rs"]
mod support;

use std::time::{Duration, Instant};

use can_driver::cansimple::{AXIS_ERROR_WATCHDOG_TIMER_EXPIRED, Message, axis_state};
use control::ModelParams;
use plant_sim::{Plant, Terrain};
use support::*;

const WAIT: Duration = Duration::from_secs(20);

/// Lock-step: every torque command yields exactly one estimate from each of the three nodes,
/// and the estimates, through the layout's units, are the state of a plant fed the same
/// currents (torque / kt) from the same start.
#[test]
fn lockstep_answers_each_command_with_one_estimate_set_of_the_plants_state() {
    let mut s = Session::start(
        "lockstep",
        0.5,
        &[
            "--lockstep",
            "--seed",
            "5",
            "--terrain-amplitude-m",
            "0.01",
            "--start-apex-m",
            "0.6",
        ],
    );
    // Silent controller: lock-step still sends heartbeats on the wall clock, so we know it is up.
    s.arm_after("first heartbeat", |n, m| {
        n == ACTUATOR && matches!(m, Message::Heartbeat { .. })
    });
    let (layout, client) = (s.layout.clone(), &mut s.client);

    let kt = layout.actuator.torque_constant_nm_per_a;
    let units = [
        layout.actuator.units().unwrap(),
        layout.leg_encoder.units().unwrap(),
        layout.body_encoder.units().unwrap(),
    ];
    let terrain = Terrain::new(5, 0.01).unwrap();
    let mut reference = Plant::new(ModelParams::HOPPER_C, terrain, 0.6).unwrap();
    let l0_m = ModelParams::HOPPER_C.l0_m;
    let commands = 700;
    let mut heartbeats = [0u32; 4];
    let mut armed_beats = 0;
    let mut stance_seen = false;
    for i in 0..commands {
        let torque_nm = if i % 200 < 100 { 0.0f32 } else { 0.5 };
        client.send(ACTUATOR, Message::SetInputTorque { torque_nm });
        reference.advance(f64::from(torque_nm) / kt, 0.001);
        let s = reference.state();
        stance_seen |= s.l_m < l0_m;
        let expected_m = [
            (s.la_m, s.dla_m_per_s),
            (l0_m - s.l_m, -s.dl_m_per_s),
            (s.hip_y_m, s.hip_dy_m_per_s),
        ];
        let mut got = [0u32; 4];
        while got[1..].iter().sum::<u32>() < 3 {
            let Some((node, msg)) = client.next(WAIT) else {
                panic!("command {i}: only {got:?} estimates");
            };
            match msg {
                Message::EncoderEstimates { pos_rev, vel_rev_s } => {
                    let k = usize::from(node - 1);
                    got[usize::from(node)] += 1;
                    let (x_m, v) = expected_m[k];
                    let u = units[k];
                    // f32 on the wire: both sides agree to 1e-6 of a revolution's scale.
                    let tol_rev = 1e-6 * (u.rev_from_m(x_m).abs() + 1.0);
                    assert!(
                        (f64::from(pos_rev) - u.rev_from_m(x_m)).abs() <= tol_rev,
                        "node {node} pos at {i}"
                    );
                    let tol_v = 1e-6 * (u.rev_per_s_from_m_per_s(v).abs() + 1.0);
                    assert!((f64::from(vel_rev_s) - u.rev_per_s_from_m_per_s(v)).abs() <= tol_v);
                }
                Message::Heartbeat {
                    axis_error,
                    axis_state,
                    ..
                } => {
                    heartbeats[usize::from(node)] += 1;
                    if node == ACTUATOR && u32::from(axis_state) == axis_state::CLOSED_LOOP_CONTROL
                    {
                        assert_eq!(axis_error, 0);
                        armed_beats += 1;
                    }
                }
                _ => {}
            }
        }
        assert_eq!(got, [0, 1, 1, 1], "command {i}: one estimate per node");
    }
    assert!(
        stance_seen,
        "the run must include a stance so every encoder moves"
    );
    // A node's heartbeat of tick 100·k follows that tick's estimates, so it is read while waiting
    // for tick 100·k + 1: the loop sees those of ticks 100 … 600, armed and without error.
    let sim_beats = ((commands - 1) / 100) as u32;
    assert!(
        heartbeats[1..].iter().all(|&n| n >= sim_beats),
        "heartbeats {heartbeats:?}"
    );
    assert!(armed_beats >= sim_beats);

    // No command, no estimate: only wall-clock heartbeats while the controller is silent.
    let quiet = Instant::now();
    while quiet.elapsed() < Duration::from_millis(300) {
        if let Some((_, m)) = client.next(Duration::from_millis(50)) {
            assert!(
                !matches!(m, Message::EncoderEstimates { .. }),
                "estimate without a command"
            );
        }
    }
    let (code, stats, err) = s.finish(true);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(u64_at(&stats, &["ticks"]), commands);
    assert_eq!(u64_at(&stats, &["applied"]), commands + 1, "{stats}");
    assert_eq!(u64_at(&stats, &["rejected", "not_in_closed_loop"]), 0);
}

/// Real time: a controller that stops commanding trips the watchdog: zero torque (Iq), the
/// watchdog bit in the heartbeat, idle; Clear_Errors and closed loop re-arm it.
#[test]
fn realtime_watchdog_fires_when_commands_stop_and_clears_on_request() {
    // Long enough that a loaded test machine's scheduling gaps do not trip it while commanding.
    let watchdog_s = 0.3;
    let mut s = Session::start("watchdog", watchdog_s, &["--realtime"]);
    s.arm_after("first estimate", |n, m| {
        n == BODY && matches!(m, Message::EncoderEstimates { .. })
    });
    let client = &mut s.client;
    // Command for a while; the heartbeat shows closed loop without error.
    let start = Instant::now();
    let mut armed_seen = false;
    let mut last_iq_setpoint = f32::NAN;
    while start.elapsed() < Duration::from_millis(400) {
        client.send(ACTUATOR, Message::SetInputTorque { torque_nm: 0.3 });
        // Listen until the next command is due (a time limit: frames arrive every millisecond).
        let next_command = Instant::now() + Duration::from_millis(1);
        while let Some(left) = next_command.checked_duration_since(Instant::now()) {
            let Some((n, m)) = client.next(left) else {
                break;
            };
            match m {
                Message::Heartbeat {
                    axis_error: 0,
                    axis_state: 8,
                    ..
                } if n == ACTUATOR => armed_seen = true,
                Message::Iq { setpoint_a, .. } => last_iq_setpoint = setpoint_a,
                _ => {}
            }
        }
    }
    assert!(armed_seen, "no closed-loop heartbeat while commanding");
    assert!(
        last_iq_setpoint > 0.0,
        "Iq setpoint {last_iq_setpoint} while commanding 0.3 N·m"
    );
    // Silence: the next heartbeats carry the watchdog error and idle; Iq falls to zero.
    client.wait_for("watchdog heartbeat", WAIT, |n, m| {
        n == ACTUATOR
            && matches!(m, Message::Heartbeat { axis_error, axis_state, .. }
                if axis_error & AXIS_ERROR_WATCHDOG_TIMER_EXPIRED != 0 && u32::from(*axis_state) == axis_state::IDLE)
    });
    client.wait_for("zero Iq", WAIT, |_, m| matches!(m, Message::Iq { setpoint_a, measured_a } if *setpoint_a == 0.0 && *measured_a == 0.0));
    // Closed loop is refused while the error is latched; Clear_Errors first.
    client.arm();
    client.send(ACTUATOR, Message::ClearErrors { identify: 0 });
    client.arm();
    client.wait_for("re-armed heartbeat", WAIT, |n, m| {
        n == ACTUATOR
            && matches!(
                m,
                Message::Heartbeat {
                    axis_error: 0,
                    axis_state: 8,
                    ..
                }
            )
    });
    let (code, stats, err) = s.finish(true);
    assert_eq!(code, Some(0), "{err}");
    assert!(
        err.contains("watchdog trips"),
        "no stats line on stderr: {err}"
    );
    assert!(u64_at(&stats, &["watchdog_trips"]) >= 1, "{stats}");
    assert_eq!(u64_at(&stats, &["rejected", "error_latched"]), 1, "{stats}");
}

/// Bad input exits 2 with a message naming what is wrong.
#[test]
fn bad_input_exits_2_naming_the_problem() {
    let cases: [(&[&str], &str); 4] = [
        (&["--bus", "tcp:x"], "--bus"),
        (
            &["--can-config", "/nonexistent/can.toml"],
            "/nonexistent/can.toml",
        ),
        (&["--start-apex-m", "0.1"], "start_apex_m"),
        (&["--duration-s=-1"], "--duration-s"),
    ];
    for (args, needle) in cases {
        let (code, err) = exit_of(args);
        assert_eq!(code, Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

/// Lock-step: simulated time stands still while the controller is silent, so the watchdog
/// runs on the wall clock there: a silent controller still finds the drive tripped and idle.
#[test]
fn lockstep_watchdog_trips_on_wall_clock_silence() {
    let mut s = Session::start("lockstep-wd", 0.2, &["--lockstep"]);
    s.arm_after("first heartbeat", |n, m| {
        n == ACTUATOR && matches!(m, Message::Heartbeat { .. })
    });
    let client = &mut s.client;
    for _ in 0..20 {
        client.send(ACTUATOR, Message::SetInputTorque { torque_nm: 0.3 });
        client.wait_for("estimate", WAIT, |n, m| {
            n == BODY && matches!(m, Message::EncoderEstimates { .. })
        });
    }
    client.wait_for("watchdog heartbeat", WAIT, |n, m| {
        n == ACTUATOR
            && matches!(m, Message::Heartbeat { axis_error, axis_state, .. }
                if axis_error & AXIS_ERROR_WATCHDOG_TIMER_EXPIRED != 0
                    && u32::from(*axis_state) == axis_state::IDLE)
    });
    let (code, stats, err) = s.finish(true);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(
        u64_at(&stats, &["ticks"]),
        20,
        "silence must not advance the plant"
    );
    assert_eq!(u64_at(&stats, &["watchdog_trips"]), 1, "{stats}");
}

/// A model config with a mistake exits 2 and names the file.
#[test]
fn a_bad_model_config_exits_2_naming_the_file() {
    let path =
        std::env::temp_dir().join(format!("hopper-sim-badmodel-{}.toml", std::process::id()));
    std::fs::write(&path, "[model]\nl0_m = \"long\"\n").unwrap();
    let (code, err) = exit_of(&["--config", path.to_str().unwrap()]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains(path.to_str().unwrap()), "{err}");
    let _ = std::fs::remove_file(path);
}
