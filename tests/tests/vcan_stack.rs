//! The stack over SocketCAN: hopper-sim + hopper-planner + hopperd on vcan0, lock-step, the first
//! hops of the study schedule. It must hop: every stance planned, each apex within 5 mm of its
//! target, and (lock-step is deterministic on any bus) the AE within 0.1 pp of the in-process
//! study's over the same hops.
//!
//! Needs vcan0 (tests/vcan/run-vm.sh runs it in a qemu guest with `HOPPER_REQUIRE_VCAN=1` and
//! `HOPPER_BIN_DIR`); without vcan0 it prints `SKIPPED: ...` and passes, unless
//! `HOPPER_REQUIRE_VCAN=1`. The guest's CPU is emulated, several times slower than real time: so
//! only a few hops, and the relaxed config (drive watchdog [`VCAN_WATCHDOG_S`]) so that the
//! emulation's pace cannot trip the simulated drive.
#![allow(clippy::unwrap_used)]

mod common;

use control::controller::ControllerKind;
use launcher::StackSpec;
use std::time::Duration;

const IFACE: &str = "vcan0";
/// The simulated drive's watchdog in the guest, wall time: lock-step stands still while a process
/// waits, and under qemu's software CPU a debug hopperd waiting for the first plan was seen to
/// leave the drive silent longer than 0.5 s (AxisError 0x800 at the first touchdown).
const VCAN_WATCHDOG_S: f64 = 2.0;
/// Hops made in the VM (each takes a few seconds of emulated time).
const VCAN_HOPS: usize = 6;

fn vcan_or_skip() -> bool {
    let present = std::path::Path::new("/sys/class/net").join(IFACE).exists();
    let required = std::env::var("HOPPER_REQUIRE_VCAN").is_ok_and(|v| v == "1");
    match (present, required) {
        (true, _) => true,
        (false, true) => panic!("HOPPER_REQUIRE_VCAN=1 but there is no {IFACE}"),
        (false, false) => {
            eprintln!(
                "SKIPPED: no {IFACE} here; the stack over vcan0 runs under tests/vcan/run-vm.sh"
            );
            false
        }
    }
}

#[test]
fn lockstep_stack_hops_over_vcan0() {
    if !vcan_or_skip() {
        return;
    }
    common::namespace("vcan");
    let bins = common::binaries();
    let kind = ControllerKind::FfEfl;
    let mut spec = common::study_spec(StackSpec::new(IFACE), kind);
    spec.config = Some(common::tolerant_config("vcan", 5, VCAN_WATCHDOG_S));
    let (report, wall) =
        common::try_run_stack_n("vcan0", &spec, &bins, VCAN_HOPS, Duration::from_secs(200))
            .unwrap_or_else(|e| panic!("{e}"));
    let reference = common::in_process(kind, VCAN_HOPS);
    common::print_hops(&report, &reference);
    let multi = report.ae_pct(VCAN_HOPS);
    let single = reference.ae_pct();
    eprintln!("vcan0: {VCAN_HOPS} hops in {wall:.1?}, AE {multi:.6} % (in-process {single:.6} %)");
    for h in &report.hops[..VCAN_HOPS] {
        assert!(
            h.planned && !h.record.fallback,
            "stance {} without its plan",
            h.stance_id
        );
        let err_m = (h.record.achieved_apex_m - h.record.desired_apex_m).abs();
        assert!(
            err_m < 0.005,
            "stance {}: apex off by {err_m} m",
            h.stance_id
        );
    }
    common::assert_ae_within("vcan0", multi, single, 0.1);
    let hopperd = report.hopperd_stats().unwrap();
    assert_eq!(hopperd["faults"], 0, "{hopperd}");
}

/// Issue 15, finding 2, on SocketCAN: a bus-off error frame on vcan0 (CAN_ERR_BUSOFF, as a CAN
/// controller reports it; vcan has no controller, so the test writes it) is a fault of the
/// hopping stack: the launcher sees the fault event, the current is zero from then on.
#[test]
fn a_bus_off_on_vcan0_faults_the_hopping_stack() {
    if !vcan_or_skip() {
        return;
    }
    common::namespace("vcan-busoff");
    let bins = common::binaries();
    let mut spec = common::study_spec(StackSpec::new(IFACE), ControllerKind::FfEfl);
    spec.config = Some(common::tolerant_config("vcan-busoff", 5, VCAN_WATCHDOG_S));
    let mut stack = launcher::Stack::start(&spec, &bins).unwrap();
    stack
        .wait_for_hops(
            2,
            Duration::from_secs(200),
            Duration::from_secs(10),
            &mut |p| eprintln!("vcan0 bus-off: {} / {} hops", p.hops.len(), p.want),
        )
        .unwrap_or_else(|e| panic!("{e}"));
    let mut controller = can_driver::open_bus(IFACE).unwrap();
    let bus_off = can_driver::CanFrame::new_error(0x040, &[0; 8]).unwrap();
    controller.send(&bus_off).unwrap();
    let end = std::time::Instant::now() + Duration::from_secs(60);
    let fault = loop {
        match stack.poll() {
            Err(launcher::stack::LaunchError::Fault { reason, cycle, .. }) => {
                break (reason, cycle);
            }
            Err(e) => panic!("{e}"),
            Ok(()) => {}
        }
        assert!(
            std::time::Instant::now() < end,
            "no fault within 60 s of the bus-off"
        );
        std::thread::sleep(Duration::from_millis(5));
    };
    assert_eq!(fault.0, ipc_types::FaultReason::BusOff);
    // The fault cycle's own sample (or a later one): on the guest's emulated CPU it can take a
    // while to arrive, and in lock-step no cycle follows it unless hopper-sim answers again.
    let deadline = std::time::Instant::now() + Duration::from_secs(10);
    let last = loop {
        let _ = stack.run_for(Duration::from_millis(100));
        let s = stack.collector().last_state().unwrap();
        if s.cycle >= fault.1 || std::time::Instant::now() > deadline {
            break s;
        }
    };
    assert!(
        last.cycle >= fault.1,
        "no sample of the fault's cycle {} within 10 s (the last is of cycle {})",
        fault.1,
        last.cycle
    );
    assert_eq!(last.u_a, 0.0);
    assert_eq!(last.phase, ipc_types::Phase::Fault.code());
    let report = stack.stop();
    let hopperd = report.hopperd_stats().unwrap();
    assert_eq!(hopperd["faults"], 1, "{hopperd}");
    eprintln!("vcan0 bus-off: fault {fault:?}, hopperd {hopperd}");
}

/// The arming rule on a real kernel (the VM's): vcan0 is virtual, rcan0 (a vxcan set up by
/// tests/vcan/guest-init.sh, named like neither) is a CAN interface of another kind and so a real bus: the launcher
/// refuses hopper-sim there, then `--allow-non-rt`, then arming without a person, before it
/// starts any process.
#[test]
fn a_non_vcan_interface_gets_no_simulator_and_no_arming() {
    if !vcan_or_skip() {
        return;
    }
    use launcher::arming::{Arming, BusKind, Refusal, kernel_bus_kind};
    use launcher::stack::LaunchError;
    assert_eq!(kernel_bus_kind(IFACE).unwrap(), BusKind::Virtual);
    let real = "rcan0";
    if !std::path::Path::new("/sys/class/net").join(real).exists() {
        eprintln!("SKIPPED: no {real} here (tests/vcan/guest-init.sh makes one)");
        return;
    }
    let BusKind::Real { why } = kernel_bus_kind(real).unwrap() else {
        panic!("{real} taken for a virtual bus");
    };
    assert!(why.contains("\"vxcan\""), "{why}");
    common::namespace("arming");
    let bins = common::binaries();
    let refused = |spec: &StackSpec| match launcher::Stack::start(spec, &bins) {
        Err(LaunchError::Refused(r)) => r,
        Err(e) => panic!("refused for another reason: {e}"),
        Ok(_) => panic!("a stack started on {real} with {spec:?}"),
    };
    let mut spec = StackSpec::realtime(real);
    assert!(matches!(refused(&spec), Refusal::SimulatorOnRealBus { .. }));
    spec.start_sim = false;
    assert!(matches!(refused(&spec), Refusal::NonRtOnRealBus { .. }));
    spec.allow_non_rt = false;
    assert_eq!(spec.arming, Arming::Auto);
    assert!(matches!(refused(&spec), Refusal::NoArmIntent { .. }));
}
