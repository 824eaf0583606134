//! SocketCAN over a real kernel CAN stack on `vcan0`: the `CanBus` conformance suite
//! (tests/conformance, the cases shm_bus.rs runs on `shm:`) on vcan0, the kernel's error filters
//! through the socketcan crate, and hopper-sim on vcan0 against this test as the controller.
//!
//! These tests need the interface `vcan0` (modules can, can-raw, can-dev, vcan). `tests/vcan/run-vm.sh`
//! runs them inside a qemu guest with `HOPPER_REQUIRE_VCAN=1`, where a missing vcan0 is a failure; on a
//! machine without vcan0 and without that variable they print `SKIPPED: no vcan0 ...` and return, so a
//! plain `cargo test` stays green on kernels without CAN support. See tests/vcan/README.md.
#![cfg(target_os = "linux")]
// Tests may unwrap (the common standard); a failed unwrap is a failed test with its reason.
#![allow(clippy::unwrap_used)]

#[macro_use]
mod conformance;

use std::io::{ErrorKind, Write};
use std::time::Duration;

use conformance::{CAN_ERR_CRTL, CAN_ERR_CRTL_RX_WARNING, Transport};
use socketcan::{CanErrorFrame, CanFrame, CanSocket, EmbeddedFrame, Socket, SocketOptions};

const IFACE: &str = "vcan0";
/// Long enough for a frame to cross vcan0 even in a slow emulated guest.
const RX_TIMEOUT: Duration = Duration::from_secs(2);
/// How long we wait to conclude that a frame is *not* delivered.
const ABSENCE_WAIT: Duration = Duration::from_millis(200);

/// True when the environment demands vcan0 (inside the VM harness, or a CI with vcan).
fn vcan_required() -> bool {
    std::env::var("HOPPER_REQUIRE_VCAN").is_ok_and(|v| v == "1")
}

/// All tests share vcan0 (and hopper-sim floods it): under `cargo test` they run one at a time.
static VCAN0: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    // A test that failed while holding the lock poisons it; the next test still gets vcan0.
    VCAN0
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// Opens a raw socket on vcan0; `None` (with a visible message) when there is no vcan0 and it is not
/// required. Panics when HOPPER_REQUIRE_VCAN=1 and vcan0 cannot be opened.
fn open_or_skip(test: &str) -> Option<CanSocket> {
    match CanSocket::open(IFACE) {
        Ok(sock) => Some(sock),
        Err(e) if vcan_required() => {
            panic!("HOPPER_REQUIRE_VCAN=1 but {IFACE} cannot be opened: {e}")
        }
        Err(e) => {
            // Straight to stderr, past libtest's output capture, so the skip is seen in a passing run.
            // One write, so lines of tests running in parallel do not interleave.
            let msg = format!(
                "SKIPPED: no {IFACE} here ({e}); {test} runs under tests/vcan/run-vm.sh or with vcan loaded\n"
            );
            let _ = std::io::stderr().write_all(msg.as_bytes());
            None
        }
    }
}

/// A second socket once the first one proved vcan0 exists: failing here is a real error.
fn open_second() -> CanSocket {
    CanSocket::open(IFACE).unwrap()
}

fn read(sock: &CanSocket) -> CanFrame {
    sock.read_frame_timeout(RX_TIMEOUT).unwrap()
}

/// Asserts that nothing arrives on `sock` within ABSENCE_WAIT.
fn assert_nothing_arrives(sock: &CanSocket, why: &str) {
    match sock.read_frame_timeout(ABSENCE_WAIT) {
        Err(e) if e.kind() == ErrorKind::TimedOut => {}
        Err(e) => panic!("{why}: unexpected error {e}"),
        Ok(frame) => panic!("{why}: got {frame:?}"),
    }
}

#[test]
fn raw_error_filter_is_set_and_read_back() {
    let _serial = serial();
    let Some(sock) = open_or_skip("raw_error_filter_is_set_and_read_back") else {
        return;
    };
    assert_eq!(
        sock.error_filter().unwrap(),
        0,
        "a new socket reports no errors"
    );
    sock.set_error_filter_accept_all().unwrap();
    assert_eq!(sock.error_filter().unwrap(), socketcan::id::ERR_MASK_ALL);
    sock.set_error_filter(CAN_ERR_CRTL).unwrap();
    assert_eq!(sock.error_filter().unwrap(), CAN_ERR_CRTL);
}

#[test]
fn raw_error_frame_reaches_only_sockets_whose_error_filter_matches() {
    let _serial = serial();
    let Some(writer) = open_or_skip("raw_error_frame_reaches_only_matching_sockets") else {
        return;
    };
    let listener = open_second();
    listener.set_error_filter(CAN_ERR_CRTL).unwrap();
    let deaf = open_second(); // default error mask 0: must not see error frames

    // vcan never generates bus errors itself; an error frame written to it is looped back like a data
    // frame and delivered through the receivers' error filters, as a controller's would be.
    let err = CanErrorFrame::new_error(CAN_ERR_CRTL, &[0, CAN_ERR_CRTL_RX_WARNING]).unwrap();
    writer.write_frame(&err).unwrap();

    match read(&listener) {
        CanFrame::Error(got) => {
            assert_eq!(got.error_bits(), CAN_ERR_CRTL);
            assert_eq!(got.data()[1], CAN_ERR_CRTL_RX_WARNING);
        }
        other => panic!("expected an error frame, got {other:?}"),
    }
    assert_nothing_arrives(&deaf, "a socket with error mask 0 received an error frame");
}

// ---- the conformance suite on vcan0 ---------------------------------------------------------------

/// vcan0, one case at a time (the guard is the vcan0 lock), skipped where there is no vcan0.
struct Vcan0;

impl Transport for Vcan0 {
    type Guard = std::sync::MutexGuard<'static, ()>;
    fn bus(test: &str) -> Option<(Self::Guard, String)> {
        let guard = serial();
        open_or_skip(test)?;
        Some((guard, IFACE.to_string()))
    }
}

conformance_tests!(Vcan0);

// ---- hopper-sim (plant-sim's drive emulator) on vcan0 against this test as the controller ---------
//
// In the emulated guest hopper-sim runs several times slower than real time (it counts the overruns),
// so these tests wait for the simulator's progress (heartbeats) rather than for wall-clock time, and
// check the rhythm by counting: one estimate per node and tick, one heartbeat per heartbeat period.

mod sim {
    use super::{open_or_skip, vcan_required};
    use can_driver::cansimple::{Decoded, Decoder, Message, axis_state};
    use can_driver::layout::CanLayout;
    use can_driver::{BusEvent, CanBus, CanFrame, open_bus};
    use proc_rt::child::ChildProcess;
    use std::io::Write;
    use std::path::PathBuf;
    use std::time::{Duration, Instant};

    /// ODrive `AXIS_ERROR_WATCHDOG_TIMER_EXPIRED`.
    const WATCHDOG_ERROR: u32 = 0x800;
    /// hopper-sim may start slowly in an emulated guest (a debug build, one CPU).
    const FIRST_FRAME_TIMEOUT: Duration = Duration::from_secs(20);
    /// Upper bound on any wait for the simulator's progress: only a hung simulator reaches it.
    const PROGRESS_TIMEOUT: Duration = Duration::from_secs(40);
    /// hopper-sim's own limit of simulated time, so it can never outlive a broken test.
    const SIM_SAFETY_DURATION_S: &str = "60";

    /// hopper-sim: `$HOPPER_SIM_BIN` (the VM harness sets it), else next to this test's build dir
    /// (`target/<profile>/hopper-sim`, there after `cargo build -p plant-sim --bin hopper-sim`).
    fn sim_bin() -> Option<PathBuf> {
        if let Some(p) = std::env::var_os("HOPPER_SIM_BIN") {
            return Some(PathBuf::from(p)).filter(|p| p.is_file());
        }
        let exe = std::env::current_exe().ok()?;
        let bin = exe.parent()?.parent()?.join("hopper-sim");
        bin.is_file().then_some(bin)
    }

    /// Stops hopper-sim with SIGTERM (a clean exit is required) and returns its `--stats-json`
    /// line; its stderr is printed.
    fn finish(sim: ChildProcess) -> String {
        let out = sim.stop(PROGRESS_TIMEOUT);
        eprint!("{}", out.stderr_tail);
        assert_eq!(
            out.code(),
            Some(0),
            "hopper-sim exited with {:?}",
            out.status
        );
        out.stdout
    }

    /// Everything a sim test needs: vcan0 to itself, the layout, the test's node on vcan0, a
    /// running hopper-sim (a `ChildProcess`: it dies with the test process even when that is
    /// killed, so it cannot keep flooding vcan0 for the next test).
    struct Rig {
        layout: CanLayout,
        bus: Box<dyn CanBus>,
        decoder: Decoder,
        sim: ChildProcess,
        /// Last, so it is released after hopper-sim is gone.
        _serial: std::sync::MutexGuard<'static, ()>,
    }

    fn rig(test: &str) -> Option<Rig> {
        let serial = super::serial();
        open_or_skip(test)?;
        let Some(bin) = sim_bin() else {
            assert!(
                !vcan_required(),
                "HOPPER_REQUIRE_VCAN=1 but hopper-sim was not found"
            );
            let msg =
                format!("SKIPPED: no hopper-sim binary (set HOPPER_SIM_BIN); {test} needs it\n");
            let _ = std::io::stderr().write_all(msg.as_bytes());
            return None;
        };
        let layout = CanLayout::embedded().unwrap();
        let decoder = Decoder::new(layout.node_map().unwrap());
        // Open the test's node first so no frame of the run is missed.
        let bus = open_bus("vcan0").unwrap();
        let args = [
            "--bus",
            "vcan0",
            "--realtime",
            "--stats-json",
            "--duration-s",
            SIM_SAFETY_DURATION_S,
        ]
        .map(String::from);
        let sim = ChildProcess::spawn("hopper-sim", &bin, &args, &[]).unwrap();
        let mut rig = Rig {
            layout,
            bus,
            decoder,
            sim,
            _serial: serial,
        };
        assert!(
            rig.next(FIRST_FRAME_TIMEOUT).is_some(),
            "hopper-sim sent nothing"
        );
        Some(rig)
    }

    impl Rig {
        /// The next decoded message from hopper-sim within `timeout` (every frame it sends must decode).
        fn next(&mut self, timeout: Duration) -> Option<(Instant, Decoded)> {
            match self.bus.recv_timeout(timeout).unwrap()? {
                BusEvent::Frame(f) => Some((Instant::now(), self.decoder.decode(&f).unwrap())),
                other => panic!("unexpected bus event {other:?}"),
            }
        }

        /// Everything hopper-sim sends during `wall`.
        fn collect(&mut self, wall: Duration) -> Vec<(Instant, Decoded)> {
            let end = Instant::now() + wall;
            let mut out = Vec::new();
            while let Some(left) = end.checked_duration_since(Instant::now()) {
                out.extend(self.next(left));
            }
            out
        }

        /// Messages until the actuator has sent `beats` heartbeats, calling `each_ms` about every
        /// millisecond (the controller's cycle) with the test's bus.
        fn until_heartbeats(
            &mut self,
            beats: usize,
            mut each_ms: impl FnMut(&mut dyn CanBus),
        ) -> Vec<(Instant, Decoded)> {
            let act = self.layout.actuator.node_id;
            let (start, mut out, mut seen) = (Instant::now(), Vec::new(), 0);
            while seen < beats {
                assert!(
                    start.elapsed() < PROGRESS_TIMEOUT,
                    "only {seen} heartbeats in {PROGRESS_TIMEOUT:?}"
                );
                each_ms(self.bus.as_mut());
                let got = self.collect(Duration::from_millis(1));
                seen += got.iter().filter(|(_, d)| is_heartbeat(d, act)).count();
                out.extend(got);
            }
            out
        }

        fn command(&self, msg: Message) -> CanFrame {
            msg.encode(self.layout.actuator.node_id).unwrap()
        }

        fn ticks_per_heartbeat(&self) -> usize {
            let t = self.layout.timing;
            (t.heartbeat_period_s / t.encoder_period_s).round() as usize
        }
    }

    fn is_estimate(d: &Decoded, node: u8) -> bool {
        d.node_id == node && matches!(d.message, Message::EncoderEstimates { .. })
    }

    fn is_heartbeat(d: &Decoded, node: u8) -> bool {
        d.node_id == node && matches!(d.message, Message::Heartbeat { .. })
    }

    /// Per node: the number of its encoder estimates between each two of its consecutive heartbeats.
    fn estimates_between_heartbeats(frames: &[(Instant, Decoded)], node: u8) -> Vec<usize> {
        let beats: Vec<usize> = (0..frames.len())
            .filter(|&i| is_heartbeat(&frames[i].1, node))
            .collect();
        beats
            .windows(2)
            .map(|w| {
                frames[w[0]..w[1]]
                    .iter()
                    .filter(|(_, d)| is_estimate(d, node))
                    .count()
            })
            .collect()
    }

    /// Mean wall-clock period of a node's estimates in ms (printed: an emulated guest cannot keep time).
    fn mean_estimate_period_ms(frames: &[(Instant, Decoded)], node: u8) -> f64 {
        let times: Vec<Instant> = frames
            .iter()
            .filter(|(_, d)| is_estimate(d, node))
            .map(|(t, _)| *t)
            .collect();
        let span_s = times.last().unwrap().duration_since(times[0]).as_secs_f64();
        1e3 * span_s / (times.len() - 1) as f64
    }

    /// A `"key":<integer>` field of hopper-sim's stats JSON (keys are unique in it).
    fn stat(json: &str, key: &str) -> u64 {
        let pat = format!("\"{key}\":");
        let at = json
            .find(&pat)
            .unwrap_or_else(|| panic!("no {key} in {json}"))
            + pat.len();
        let digits: String = json[at..]
            .chars()
            .take_while(char::is_ascii_digit)
            .collect();
        digits
            .parse()
            .unwrap_or_else(|_| panic!("{key} is not an integer in {json}"))
    }

    #[test]
    fn sim_sends_estimates_every_tick_and_a_heartbeat_every_heartbeat_period() {
        let Some(mut rig) = rig("sim_sends_estimates_and_heartbeats") else {
            return;
        };
        let frames = rig.until_heartbeats(5, |_| {});
        let per_beat = rig.ticks_per_heartbeat();
        let l = &rig.layout;
        for node in [
            l.actuator.node_id,
            l.leg_encoder.node_id,
            l.body_encoder.node_id,
        ] {
            let counts = estimates_between_heartbeats(&frames, node);
            assert!(
                counts.len() >= 3,
                "node {node}: heartbeat intervals {counts:?}"
            );
            assert!(
                counts.iter().all(|&c| c == per_beat),
                "node {node}: estimates between heartbeats {counts:?}, expected {per_beat} each"
            );
        }
        let period_ms = mean_estimate_period_ms(&frames, l.actuator.node_id);
        println!("actuator estimates: mean wall-clock period {period_ms:.3} ms");
        let stats = finish(rig.sim);
        println!("hopper-sim: {stats}");
        assert_eq!(stat(&stats, "tx_errors"), 0, "{stats}");
        assert_eq!(rig.decoder.stats().rejected(), 0);
    }

    #[test]
    fn sim_takes_torque_commands_and_its_watchdog_idles_the_drive_when_they_stop() {
        let Some(mut rig) = rig("sim_torque_and_watchdog") else {
            return;
        };
        let node = rig.layout.actuator.node_id;
        let kt = rig.layout.actuator.torque_constant_nm_per_a;
        let torque_nm = 0.25_f32;
        let arm = rig.command(Message::SetAxisState {
            state: axis_state::CLOSED_LOOP_CONTROL,
        });
        let torque = rig.command(Message::SetInputTorque { torque_nm });
        rig.bus.send(&arm).unwrap();
        // Command every millisecond, like the controller's loop, for three heartbeat periods.
        let commanded = rig.until_heartbeats(3, |bus| bus.send(&torque).unwrap());
        let mut iq_setpoints = Vec::new();
        let mut armed_beats = 0;
        for (_, d) in &commanded {
            match d.message {
                Message::Iq { setpoint_a, .. } if d.node_id == node => {
                    iq_setpoints.push(setpoint_a)
                }
                Message::Heartbeat {
                    axis_error,
                    axis_state,
                    ..
                } if d.node_id == node => {
                    assert_eq!(axis_error, 0, "an error while commanded");
                    armed_beats +=
                        usize::from(u32::from(axis_state) == axis_state::CLOSED_LOOP_CONTROL);
                }
                _ => {}
            }
        }
        assert!(
            armed_beats >= 2,
            "{armed_beats} closed-loop heartbeats of 3 while commanding"
        );
        let last = *iq_setpoints.last().expect("no Get_Iq while commanding");
        let expected_a = f64::from(torque_nm) / kt;
        assert!(
            (f64::from(last) - expected_a).abs() < 1e-4,
            "Iq setpoint {last} A, expected {expected_a} A"
        );

        // Silence: an actuator heartbeat must report the watchdog error and the idle state, and the
        // next Get_Iq a zero setpoint, within the heartbeats that cover the watchdog time and two.
        let t = rig.layout.timing;
        let beats = (t.watchdog_s / t.heartbeat_period_s).ceil() as usize + 2;
        let after = rig.until_heartbeats(beats, |_| {});
        let trip = after
            .iter()
            .position(|(_, d)| {
                matches!(d.message, Message::Heartbeat { axis_error, .. } if axis_error & WATCHDOG_ERROR != 0)
                    && d.node_id == node
            })
            .expect("no heartbeat with the watchdog error within the watchdog time of silence");
        let Message::Heartbeat { axis_state, .. } = after[trip].1.message else {
            unreachable!()
        };
        assert_eq!(u32::from(axis_state), axis_state::IDLE);
        let iq_after = after[trip..].iter().find_map(|(_, d)| match d.message {
            Message::Iq { setpoint_a, .. } if d.node_id == node => Some(setpoint_a),
            _ => None,
        });
        assert_eq!(iq_after, Some(0.0), "torque after the watchdog tripped");
        let stats = finish(rig.sim);
        assert_eq!(stat(&stats, "watchdog_trips"), 1, "{stats}");
        assert_eq!(stat(&stats, "not_in_closed_loop"), 0, "{stats}");
    }

    /// Frames hopper-sim must reject, each for one reason, drawn with a fixed-seed xorshift.
    fn bad_frame(rng: &mut u64, layout: &CanLayout) -> CanFrame {
        *rng ^= *rng << 13;
        *rng ^= *rng >> 7;
        *rng ^= *rng << 17;
        let r = *rng;
        let bytes = r.to_le_bytes();
        let id = |n: u8, cmd: u8| u32::from(n) << 5 | u32::from(cmd);
        let act = layout.actuator.node_id;
        match r % 7 {
            // A node id that is not in the layout (10..=62), any command and length.
            0 => CanFrame::new(
                id(10 + (bytes[1] % 53), bytes[2] & 0x1F),
                &bytes[..usize::from(bytes[3] % 9)],
            )
            .unwrap(),
            1 => CanFrame::new_extended((r >> 8) as u32 & 0x1FFF_FFFF, &bytes[..4]).unwrap(),
            // Set_Input_Torque with a short payload, or with NaN/infinity.
            2 => CanFrame::new(id(act, 0x00E), &bytes[..usize::from(bytes[1] % 4)]).unwrap(),
            3 => {
                let bad = [f32::NAN, f32::INFINITY, f32::NEG_INFINITY][usize::from(bytes[1] % 3)];
                CanFrame::new(id(act, 0x00E), &bad.to_le_bytes()).unwrap()
            }
            4 => CanFrame::new_remote(id(act, 0x009), false, 8).unwrap(),
            // An error frame (controller problems), as a failing controller would report.
            5 => CanFrame::new_error(super::CAN_ERR_CRTL, &[0, bytes[1]]).unwrap(),
            // A torque command to an encoder, which has no motor.
            _ => CanFrame::new(
                id(layout.leg_encoder.node_id, 0x00E),
                &1.0_f32.to_le_bytes(),
            )
            .unwrap(),
        }
    }

    #[test]
    fn sim_keeps_its_rhythm_and_counts_every_frame_of_a_flood_of_bad_frames() {
        let Some(mut rig) = rig("sim_flood_of_bad_frames") else {
            return;
        };
        let (mut rng, mut sent) = (0x9E37_79B9_7F4A_7C15_u64, 0u64);
        let layout = rig.layout.clone();
        // Four bad frames per millisecond (more than the drives' own traffic) for four heartbeats.
        let frames = rig.until_heartbeats(4, |bus| {
            for _ in 0..4 {
                bus.send(&bad_frame(&mut rng, &layout)).unwrap();
                sent += 1;
            }
        });
        let per_beat = rig.ticks_per_heartbeat();
        let counts = estimates_between_heartbeats(&frames, rig.layout.actuator.node_id);
        assert!(
            counts.len() >= 2,
            "heartbeat intervals during the flood: {counts:?}"
        );
        assert!(
            counts.iter().all(|&c| c == per_beat),
            "estimates between heartbeats {counts:?}"
        );
        let period_ms = mean_estimate_period_ms(&frames, rig.layout.actuator.node_id);
        // Let it drain what is queued before it is stopped.
        rig.collect(Duration::from_millis(300));
        let stats = finish(rig.sim);
        println!(
            "flood: {sent} bad frames sent, estimates every {period_ms:.3} ms; hopper-sim: {stats}"
        );
        assert_eq!(stat(&stats, "applied"), 0, "{stats}");
        assert_eq!(
            stat(&stats, "rx_frames"),
            sent,
            "every flood frame received once: {stats}"
        );
        let reasons = [
            "error_frames",
            "extended_ids",
            "remote_requests",
            "unknown_commands",
            "wrong_lengths",
            "non_finite",
            "unknown_nodes",
            "not_an_axis",
        ];
        let rejected: u64 = reasons.iter().map(|k| stat(&stats, k)).sum();
        assert_eq!(
            rejected, sent,
            "every flood frame rejected for one reason: {stats}"
        );
    }
}
