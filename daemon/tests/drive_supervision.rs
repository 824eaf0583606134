//! hopperd as a process watching its drives and its bus (issue 15, findings 1 and 2), with the
//! test as the drives over `shm:` in lock-step: a restarted hopperd does not arm before a
//! heartbeat and never asks a drive latched in error into closed loop; a foreign Set_Axis_State
//! IDLE, a drive that idles by itself, a silent heartbeat, a bus-off and a burst of error frames
//! are faults that zero the current; after a bus-off, arming needs the bus back and a reset.
#![allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)

mod proc;

use can_driver::cansimple::{Message, axis_state};
use ipc_types::*;
use proc::*;
use std::time::Duration;

const T: Duration = Duration::from_secs(20);

fn start(name: &str) -> (Ipcs, Drives, proc_rt::child::ChildProcess, String) {
    let (bus, prefix) = (unique(name), unique(name));
    let ipc = Ipcs::open(&prefix);
    let drives = Drives::open(&bus);
    let args = [
        "--bus",
        &format!("shm:{bus}"),
        "--lockstep",
        "--arm",
        "--allow-non-rt",
    ]
    .map(String::from);
    let d = hopperd(
        &prefix,
        &args.iter().map(String::as_str).collect::<Vec<_>>(),
    );
    (ipc, drives, d, bus)
}

/// Serves the drives until hopperd flies (asked of hopperd: an Arm is answered with its phase).
fn until_flight(ipc: &Ipcs, drives: &mut Drives) {
    for _ in 0..50 {
        drives.serve_torques(T, 10);
        if ipc.command(drives, CommandKind::Arm).phase == Phase::Flight.code() {
            return;
        }
    }
    panic!("hopperd never flew");
}

fn closed_loop_requests(d: &Drives) -> usize {
    d.seen
        .iter()
        .filter(|m| {
            **m == Message::SetAxisState {
                state: axis_state::CLOSED_LOOP_CONTROL,
            }
        })
        .count()
}

/// After the last `Set_Axis_State IDLE`, every torque sent is zero.
fn no_torque_after_idle(d: &Drives) -> bool {
    let Some(i) = d
        .seen
        .iter()
        .rposition(|m| *m == Message::SetAxisState { state: 1 })
    else {
        return false;
    };
    d.seen[i..].iter().all(|m| match m {
        Message::SetInputTorque { torque_nm } => *torque_nm == 0.0,
        _ => true,
    })
}

/// Torque commands hopperd sent from `seen[from]` until it set the actuator idle: the cycles
/// from the injection to zero current (its last torque before the idle frame is zero).
fn cycles_to_idle(d: &Drives, from: usize) -> usize {
    let idle = d.seen[from..]
        .iter()
        .position(|m| *m == Message::SetAxisState { state: 1 })
        .expect("the actuator was set idle");
    d.seen[from..from + idle]
        .iter()
        .filter(|m| matches!(m, Message::SetInputTorque { .. }))
        .count()
}

fn stop(d: proc_rt::child::ChildProcess, drives: &mut Drives) {
    signal(&d, libc::SIGTERM);
    drives.serve_until(Duration::from_secs(2), |_| false);
    assert_eq!(finish(d, T).0, Some(0));
}

/// Finding 1: "a restarted hopperd armed in cycle 0, before any heartbeat, and sent CLOSED_LOOP
/// to a drive latched in error 0x800".
#[test]
fn a_restarted_hopperd_waits_for_a_heartbeat_and_never_closes_the_loop_on_a_drive_in_error() {
    let (ipc, mut drives, d, _) = start("restart");
    // No heartbeat yet: 50 cycles, and no closed-loop request.
    drives.heartbeats = false;
    assert!(drives.serve_until(T, |d| d.torques >= 50));
    assert_eq!(closed_loop_requests(&drives), 0, "armed before a heartbeat");
    // The drive's heartbeat reports the watchdog error the dead hopperd left.
    drives.heartbeats = true;
    drives.axis_error = can_driver::cansimple::AXIS_ERROR_WATCHDOG_TIMER_EXPIRED;
    let n = drives.torques;
    assert!(drives.serve_until(T, |d| d.torques >= n + 100));
    assert_eq!(
        closed_loop_requests(&drives),
        0,
        "CLOSED_LOOP sent to a drive in error"
    );
    let r = ipc.command(&mut drives, CommandKind::Arm);
    assert_eq!(
        r.validate().unwrap(),
        (
            CommandStatus::NotReady,
            Phase::Idle,
            Some(FaultReason::AxisError)
        )
    );
    // The operator's reset clears the drive (Clear_Errors), then --arm arms.
    let r = ipc.command(&mut drives, CommandKind::Reset);
    assert_eq!(r.status, CommandStatus::Accepted.code());
    drives.serve_torques(T, 3);
    assert!(drives.saw_clear_errors());
    assert_eq!(drives.axis_error, 0, "Clear_Errors cleared the drive");
    assert!(
        drives.serve_until(T, |d| closed_loop_requests(d) > 0),
        "never armed after the reset"
    );
    // Flight begins once the heartbeat has confirmed closed loop (asked of hopperd itself: an
    // Arm in flight is answered WrongPhase with the phase).
    drives.serve_torques(T, 30);
    let r = ipc.command(&mut drives, CommandKind::Arm);
    assert_eq!(
        r.validate().unwrap(),
        (CommandStatus::WrongPhase, Phase::Flight, None)
    );
    stop(d, &mut drives);
}

/// Finding 1: "a foreign Set_Axis_State IDLE (frame 027#01000000 on the bus) idled the actuator
/// ... hopperd went on cycling flight/stance commanding up to 20 A for 3 s with no fault".
#[test]
fn a_foreign_set_axis_state_idle_is_a_fault_in_the_next_cycle() {
    let (ipc, mut drives, d, bus) = start("foreign");
    until_flight(&ipc, &mut drives);
    // Another node on the bus sends 027#01000000.
    let mut other = can_driver::open_bus(&format!("shm:{bus}")).unwrap();
    let frame = can_driver::CanFrame::new(0x027, &[1, 0, 0, 0]).unwrap();
    let at = drives.seen.len();
    other.send(&frame).unwrap();
    drives.axis_state = 1; // the drive obeyed it
    let events = events_until_fault(&ipc, &mut drives, T);
    assert_eq!(
        fault_reasons(&events),
        vec![(FaultReason::ForeignCommand, NodeCode::Actuator)]
    );
    drives.serve_torques(T, 20);
    // Detected in the next cycle's drain; its torque is already the zero before idle.
    let cycles = cycles_to_idle(&drives, at);
    assert!(cycles <= 2, "{cycles} cycles");
    assert!(no_torque_after_idle(&drives));
    // The latched fault says why; arming needs a reset.
    let r = ipc.command(&mut drives, CommandKind::Arm);
    assert_eq!(
        r.validate().unwrap(),
        (
            CommandStatus::WrongPhase,
            Phase::Fault,
            Some(FaultReason::ForeignCommand)
        )
    );
    stop(d, &mut drives);
}

/// A drive that leaves closed loop by itself (no frame on the bus says so, its heartbeat does),
/// and one whose heartbeat stops: each a fault within a heartbeat period of being seen.
#[test]
fn a_drive_that_idles_by_itself_or_falls_silent_is_a_fault() {
    for case in ["idle", "silent"] {
        let (ipc, mut drives, d, _) = start(case);
        until_flight(&ipc, &mut drives);
        let want = if case == "idle" {
            drives.axis_state = 1;
            FaultReason::AxisNotClosedLoop
        } else {
            drives.heartbeats = false;
            FaultReason::StaleHeartbeat
        };
        let at = drives.seen.len();
        let events = events_until_fault(&ipc, &mut drives, T);
        assert_eq!(
            fault_reasons(&events),
            vec![(want, NodeCode::Actuator)],
            "{case}"
        );
        drives.serve_torques(T, 10);
        // The test's drive beats every cycle, after its estimates (which lock-step waits for):
        // the idle state reaches hopperd one or two cycles later; silence is a fault after 3
        // heartbeat periods of 10 cycles.
        let limit = if case == "idle" { 3 } else { 33 };
        let cycles = cycles_to_idle(&drives, at);
        assert!(cycles <= limit, "{case}: {cycles} cycles");
        assert!(no_torque_after_idle(&drives), "{case}");
        stop(d, &mut drives);
    }
}

/// Finding 2: "bus-off and error frames change nothing; there is no recovery path". On the shm
/// bus the bus-off is an injected error frame (CAN_ERR_BUSOFF), as a SocketCAN controller
/// reports it: a fault in that cycle, nothing non-zero sent after it, and running again needs
/// the bus back (CAN_ERR_RESTARTED), `reset` and `arm`.
#[test]
fn a_bus_off_is_a_fault_and_running_again_needs_the_bus_back_a_reset_and_an_arm() {
    let (ipc, mut drives, d, bus) = start("busoff");
    until_flight(&ipc, &mut drives);
    let mut controller = can_driver::open_bus(&format!("shm:{bus}")).unwrap();
    let error_frame = |class: u32| can_driver::CanFrame::new_error(class, &[0; 8]).unwrap();
    let at = drives.seen.len();
    controller.send(&error_frame(0x040)).unwrap(); // CAN_ERR_BUSOFF
    let events = events_until_fault(&ipc, &mut drives, T);
    assert_eq!(
        fault_reasons(&events),
        vec![(FaultReason::BusOff, NodeCode::None)]
    );
    drives.serve_torques(T, 20);
    let cycles = cycles_to_idle(&drives, at);
    assert!(cycles <= 2, "{cycles} cycles");
    assert!(no_torque_after_idle(&drives));
    // The bus is still off: reset is accepted, arming is not.
    let r = ipc.command(&mut drives, CommandKind::Reset);
    assert_eq!(r.status, CommandStatus::Accepted.code());
    let r = ipc.command(&mut drives, CommandKind::Arm);
    assert_eq!(
        r.validate().unwrap(),
        (
            CommandStatus::NotReady,
            Phase::Idle,
            Some(FaultReason::BusOff)
        )
    );
    let armings = closed_loop_requests(&drives);
    controller.send(&error_frame(0x100)).unwrap(); // CAN_ERR_RESTARTED
    drives.serve_torques(T, 20);
    assert_eq!(
        closed_loop_requests(&drives),
        armings,
        "--arm does not re-arm by itself after a fault"
    );
    let r = ipc.command(&mut drives, CommandKind::Arm);
    assert_eq!(r.status, CommandStatus::Accepted.code());
    stop(d, &mut drives);
}

/// Finding 2: error frames were counted and ignored. More than `safety.error_frame_rate_max_hz`
/// (100/s: 10 in a 0.1 s window) are a fault.
#[test]
fn a_burst_of_error_frames_is_a_fault() {
    let (ipc, mut drives, d, bus) = start("errburst");
    until_flight(&ipc, &mut drives);
    let mut noisy = can_driver::open_bus(&format!("shm:{bus}")).unwrap();
    // CAN_ERR_PROT, a form error: a protocol violation on the wire.
    let prot = can_driver::CanFrame::new_error(0x008, &[0, 0, 0x02, 0, 0, 0, 0, 0]).unwrap();
    for _ in 0..10 {
        noisy.send(&prot).unwrap();
    }
    drives.serve_torques(T, 5);
    assert!(
        fault_reasons(&ipc.drain_events()).is_empty(),
        "10 in a window are tolerated"
    );
    for _ in 0..15 {
        noisy.send(&prot).unwrap();
    }
    let events = events_until_fault(&ipc, &mut drives, T);
    let f: Vec<_> = events
        .iter()
        .filter(|e| e.kind == EventKind::Fault.code())
        .collect();
    assert_eq!(f.len(), 1);
    assert_eq!(f[0].reason, FaultReason::BusErrors.code());
    assert!(f[0].value > 10.0, "{}", f[0].value);
    stop(d, &mut drives);
}
