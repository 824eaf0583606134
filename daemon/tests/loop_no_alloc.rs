//! The RT thread's real loop body allocates nothing after warm-up: `Loop::realtime_cycle` on a
//! real shm bus (the test's drive thread answers every torque with scripted hopping estimates),
//! receiving the plans a planner thread publishes on hopper/plan for each touchdown, taking
//! commands from hopper/command, and handing state, events, responses and stats to the I/O
//! thread, which publishes them. A counting global allocator reads the RT thread's own count.
#![allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)

mod proc;

use can_driver::cansimple::Message;
use can_driver::{BusEvent, open_bus};
use clap::Parser;
use daemon::cycle::Cycle;
use daemon::service::drives::Drives;
use daemon::service::io_thread::{self, IoPorts};
use daemon::service::options::Options;
use daemon::service::outlet::{self, Shared};
use daemon::service::rt_loop::{Loop, LoopParts};
use daemon::service::setup;
use ipc_types::services;
use ipc_types::*;
use proc_rt::rt::clock::Periodic;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

#[global_allocator]
static ALLOC: alloc_count::CountingAllocator = alloc_count::CountingAllocator::new();

const WARM_UP: u64 = 1200;
const MEASURED: u64 = 4000;

/// Leg compression and hip height and its rate at torque command k: 400-cycle hops, stance in
/// 100..300 (the shape of tests/no_alloc.rs).
fn hop(k: u64) -> (f64, f64, f64) {
    let i = k % 400;
    if (100..300).contains(&i) {
        let c = 0.03 * ((i - 100) as f64 * std::f64::consts::PI / 200.0).sin();
        return (c, 0.534 - c, 0.0);
    }
    let dy = if i >= 300 {
        1.0 - (i - 300) as f64 * 0.02
    } else {
        -(i as f64) * 0.01
    };
    (0.0, 0.6, dy)
}

fn drive_thread(bus_name: String, stop: Arc<AtomicBool>) -> std::thread::JoinHandle<()> {
    std::thread::spawn(move || {
        let layout = can_driver::layout::CanLayout::embedded().unwrap();
        let mut bus = open_bus(&bus_name).unwrap();
        let (act, leg, body) = (layout.actuator, layout.leg_encoder, layout.body_encoder);
        let mut k = 0u64;
        let mut state = 1u8;
        while !stop.load(Ordering::Relaxed) {
            let Ok(Some(BusEvent::Frame(f))) = bus.recv_timeout(Duration::from_millis(20)) else {
                continue;
            };
            match can_driver::cansimple::decode(&f) {
                Ok((_, Message::SetInputTorque { .. })) => {}
                Ok((_, Message::SetAxisState { state: s })) => {
                    state = s as u8;
                    continue;
                }
                _ => continue,
            }
            k += 1;
            if k % 10 == 1 {
                let hb = Message::Heartbeat {
                    axis_error: 0,
                    axis_state: state,
                    procedure_result: 0,
                    trajectory_done: 0,
                };
                let _ = bus.send(&hb.encode(act.node_id).unwrap());
            }
            let (c, y, dy) = hop(k);
            let est = |u: can_driver::units::AxisUnits, x: f64, v: f64| Message::EncoderEstimates {
                pos_rev: u.rev_from_m(x) as f32,
                vel_rev_s: u.rev_per_s_from_m_per_s(v) as f32,
            };
            let frames = [
                est(act.units().unwrap(), 0.0, 0.0).encode(act.node_id),
                est(leg.units().unwrap(), c, 0.0).encode(leg.node_id),
                est(body.units().unwrap(), y, dy).encode(body.node_id),
            ];
            for f in frames {
                let _ = bus.send(&f.unwrap());
            }
        }
    })
}

/// Publishes a valid plan for every touchdown, and a SetApex command at the third.
fn planner_thread(prefix: String, stop: Arc<AtomicBool>) -> std::thread::JoinHandle<u64> {
    std::thread::spawn(move || {
        let ipc = proc::Ipcs::open(&prefix);
        let (events, plans, client) = (&ipc.events, &ipc.plans, &ipc.client);
        let mut pending = Vec::new();
        let mut sent = 0;
        while !stop.load(Ordering::Relaxed) {
            while let Some(e) = events.receive().unwrap() {
                if e.kind != EventKind::Touchdown.code() {
                    continue;
                }
                let mut plan = Plan::zeroed();
                plan.stance_id = e.stance_id;
                plan.validity = PlanValidity::Reached.code();
                plan.u_ff_a = 1.0;
                plan.h_des_m = 0.7;
                plan.dt_s = 0.001;
                plan.n_samples = 250;
                // Solved on the config's parameters, as hopper-planner without --identify.
                let m = control::HopperConfig::HOPPER_C.model;
                plan.gamma_n_per_a = m.gamma_n_per_a;
                plan.b1_n_s_per_m = m.b1_n_s_per_m;
                plan.f1_n = m.f1_n;
                plan.k_n_per_m = m.k_n_per_m;
                plans.send_copy(plan).unwrap();
                sent += 1;
                if e.stance_id == 3 {
                    pending.push(
                        client
                            .send_copy(CommandRequest::new(1, CommandKind::SetApex, 0.66))
                            .unwrap(),
                    );
                }
            }
            std::thread::sleep(Duration::from_micros(200));
        }
        sent
    })
}

#[test]
fn the_real_loop_body_allocates_nothing_after_warm_up() {
    let bus_name = format!("shm:{}", proc::unique("noalloc"));
    let prefix = proc::unique("noalloc");
    // The scripted hops jump, as no robot moves: without the observer, which would take them for
    // divergence (tests/no_alloc.rs runs the cycle with it).
    let opts = Options::parse_from(["hopperd", "--bus", &bus_name, "--arm", "--observer", "off"]);
    let mut s = setup::load(&opts).unwrap();
    // The drive thread is not real time: allow it a late answer without a stale-encoder fault.
    s.cfg.safety.stale_encoder_cycles = 100;
    // Nor the planner thread a late plan (CI machines are loaded): the allocation count is the
    // point here, not the 2 ms deadline.
    s.cfg.controller.plan_deadline_s = 0.05;
    let cycle = Cycle::new(&s.cfg, &s.model, &s.layout).unwrap();
    let node = services::node().unwrap();
    let plans = services::open_plan_in(&node, Some(&prefix))
        .unwrap()
        .subscriber_builder()
        .buffer_size(services::PLAN_QUEUE)
        .create()
        .unwrap();
    // hopperd's two nodes: the RT thread's receives, the I/O thread's sends (see service::run).
    let (rx, tx) = can_driver::shm::ShmBus::pair(bus_name.trim_start_matches("shm:")).unwrap();
    let io_ports = IoPorts::open(Some(Box::new(tx)), Some(&prefix)).unwrap();
    let shared = Shared::new();
    let (rt_side, io_side) = outlet::rings(&shared, true);
    let mut lp = Loop::new(LoopParts {
        cycle,
        drives: Drives::new(&s.layout, false).unwrap(),
        bus: Box::new(rx),
        plans,
        out: rt_side,
        period_s: s.cfg.rt.period_s,
        auto_arm: true,
        lockstep_timeout: Duration::from_secs(1),
        plan_timeout: Duration::from_millis(40),
    });
    let stop = Arc::new(AtomicBool::new(false));
    let drives = drive_thread(bus_name.clone(), stop.clone());
    let planner = planner_thread(prefix.clone(), stop.clone());
    let io = std::thread::spawn(move || io_thread::run(io_ports, io_side));
    let rt = std::thread::spawn(move || {
        let mut clock = Periodic::new(Duration::from_millis(1)).unwrap();
        for _ in 0..WARM_UP {
            let w = clock.wait().unwrap();
            lp.realtime_cycle(&w, &clock).unwrap();
        }
        let before = lp.cycle.counters();
        let a0 = ALLOC.thread_allocations();
        for _ in 0..MEASURED {
            let w = clock.wait().unwrap();
            lp.realtime_cycle(&w, &clock).unwrap();
        }
        let allocations = ALLOC.thread_allocations() - a0;
        let after = lp.cycle.counters();
        lp.shut_down(0.0);
        (allocations, before, after, lp.cycle.apex_target_m())
    });
    let (allocations, before, after, apex) = rt.join().unwrap();
    let io_report = io.join().unwrap();
    stop.store(true, Ordering::Relaxed);
    let sent = planner.join().unwrap();
    drives.join().unwrap();
    assert_eq!(
        allocations, 0,
        "allocations on the RT thread in {MEASURED} cycles"
    );
    // The measured window did real work: hops with plans applied, frames relayed, a command.
    let applied = after.plans_applied - before.plans_applied;
    assert!(
        applied >= 8,
        "only {applied} plans applied in the window (sent {sent})"
    );
    assert_eq!(after.faults, 0);
    assert_eq!(apex, 0.66, "the SetApex command went through");
    assert!(io_report.frames_sent >= WARM_UP + MEASURED, "{io_report:?}");
    drop(node);
}
