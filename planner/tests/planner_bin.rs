//! The hopper-planner binary against a fake hopperd in this process (its state samples, events
//! and wake-ups under a private HOPPER_IPC_PREFIX): it plans a touchdown to the sample's target,
//! refuses another layout naming both versions, plans again after hopperd restarts, and a
//! planner restarted after SIGKILL plans again; with `--identify on --state-dir` it refuses a
//! corrupt saved estimate saying so, starts from a valid one (its plans carry it) and saves the
//! estimate on a clean stop.
#![allow(clippy::unwrap_used)]

use control::HopperConfig;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use ipc_types::services::{self, Ipc};
use ipc_types::{Event, EventKind, LAYOUT_VERSION, Phase, Plan, PlanValidity, StateSample};
use proc_rt::child::{ChildOutput, ChildProcess};
use std::time::{Duration, Instant};

/// hopperd as far as the planner can tell.
struct FakeHopperd {
    state: Publisher<Ipc, StateSample, ()>,
    events: Publisher<Ipc, Event, ()>,
    wake: Notifier<Ipc>,
    _node: Node<Ipc>,
}

impl FakeHopperd {
    fn open() -> Self {
        let node = services::node().unwrap();
        let state = services::open_state(&node)
            .unwrap()
            .publisher_builder()
            .create()
            .unwrap();
        let events = services::open_events(&node)
            .unwrap()
            .publisher_builder()
            .create()
            .unwrap();
        let wake = services::open_events_wake(&node)
            .unwrap()
            .notifier_builder()
            .create()
            .unwrap();
        Self {
            state,
            events,
            wake,
            _node: node,
        }
    }

    /// A flight sample in `cycle`, then the touchdown sample of `stance_id` and its event.
    fn touchdown(&self, cycle: u64, stance_id: u64, target_m: f64) {
        let l0 = HopperConfig::HOPPER_C.model.l0_m;
        let flight = StateSample {
            cycle,
            t_s: cycle as f64 * 1e-3,
            phase: Phase::Flight.code(),
            stance_id: stance_id - 1,
            l_m: l0,
            y_m: l0 + 0.01,
            dy_m_per_s: -1.4,
            dl_m_per_s: 0.0,
            apex_target_m: target_m,
            ..StateSample::zeroed()
        };
        let td = StateSample {
            cycle: cycle + 1,
            t_s: (cycle + 1) as f64 * 1e-3,
            phase: Phase::Stance.code(),
            stance_id,
            l_m: l0 - 0.002,
            y_m: l0 - 0.002 + 0.004,
            dl_m_per_s: -1.4,
            dy_m_per_s: -1.4,
            ..flight
        };
        self.state.send_copy(flight).unwrap();
        self.state.send_copy(td).unwrap();
        self.events
            .send_copy(Event::new(
                EventKind::Touchdown,
                cycle + 1,
                td.t_s,
                stance_id,
                0.0,
            ))
            .unwrap();
        self.wake
            .notify_with_custom_event_id(services::EVENT_PUBLISHED)
            .unwrap();
    }
}

fn plan_subscriber(node: &Node<Ipc>) -> Subscriber<Ipc, Plan, ()> {
    services::open_plan(node)
        .unwrap()
        .subscriber_builder()
        .buffer_size(services::PLAN_QUEUE)
        .create()
        .unwrap()
}

fn spawn_planner(prefix: &str, extra: &[&str]) -> ChildProcess {
    let mut args = vec!["--stats-json".to_string()];
    args.extend(extra.iter().map(|a| a.to_string()));
    ChildProcess::spawn(
        "hopper-planner",
        env!("CARGO_BIN_EXE_hopper-planner").as_ref(),
        &args,
        &[(services::PREFIX_ENV.to_string(), prefix.to_string())],
    )
    .unwrap()
}

/// A state directory of this test's own holding `text` as its identified.toml.
fn state_dir(name: &str, text: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("planner-bin-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("identified.toml"), text).unwrap();
    dir
}

/// A saved estimate with the friction f1 = 1.75 N (γ and b1 the config's).
fn saved_estimate() -> String {
    let m = HopperConfig::HOPPER_C.model;
    format!(
        "format_version = 1\nsaved_unix_s = 0.0\ngamma_n_per_a = {}\nb1_n_s_per_m = {}\n\
         f1_n = 1.75\ngamma_std_n_per_a = 0.0\nb1_std_n_s_per_m = 0.0\nf1_std_n = 0.0\n\
         windows = 0\n",
        m.gamma_n_per_a, m.b1_n_s_per_m
    )
}

/// Touchdowns of stances `first..` (a new one every 50 ms, the planner may still be starting)
/// until a plan for one of them arrives; returns it.
fn plan_for_next_touchdown(
    hopperd: &FakeHopperd,
    plans: &Subscriber<Ipc, Plan, ()>,
    cycle: &mut u64,
    first: u64,
    target_m: f64,
) -> Plan {
    let start = Instant::now();
    let mut id = first;
    while start.elapsed() < Duration::from_secs(20) {
        hopperd.touchdown(*cycle, id, target_m);
        *cycle += 10;
        id += 1;
        let until = Instant::now() + Duration::from_millis(50);
        while Instant::now() < until {
            if let Some(p) = plans.receive().unwrap()
                && p.stance_id >= first
            {
                return *p;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }
    panic!("no plan for stances {first}..{id} within 20 s");
}

/// SIGTERM, and its exit (killed after 20 s): the code, stdout and stderr.
fn stop(child: ChildProcess) -> (i32, String, String) {
    let ChildOutput {
        status,
        stdout,
        stderr_tail,
        ..
    } = child.stop(Duration::from_secs(20));
    (
        status.and_then(|s| s.code()).unwrap_or(-1),
        stdout,
        stderr_tail,
    )
}

#[test]
fn the_planner_binary_plans_refuses_other_layouts_and_survives_restarts() {
    set_log_level(LogLevel::Error);
    let prefix = format!("planner-bin-test-{}", std::process::id());
    // SAFETY: set before any other thread of this test binary (it has this one test) reads it.
    unsafe { std::env::set_var(services::PREFIX_ENV, &prefix) };
    let node = services::node().unwrap();
    let plans = plan_subscriber(&node);
    let hopperd = FakeHopperd::open();
    let mut cycle = 100;

    // 1. A touchdown is planned for its stance towards the sample's target.
    let planner = spawn_planner(&prefix, &[]);
    let p = plan_for_next_touchdown(&hopperd, &plans, &mut cycle, 1, 0.674);
    assert_eq!(p.validate(), Ok(PlanValidity::Reached));
    assert_eq!(p.h_des_m, 0.674);
    assert!((p.ground_m - 0.004).abs() < 1e-12, "{}", p.ground_m);
    assert!((p.predicted_apex_m - 0.674).abs() < 1e-5);
    assert_eq!(p.dt_s, 0.001);

    // 2. A sample from another layout is refused (and the planner keeps planning).
    let mut alien = StateSample::zeroed();
    alien.header.layout_version = LAYOUT_VERSION + 1;
    hopperd.state.send_copy(alien).unwrap();
    let p = plan_for_next_touchdown(&hopperd, &plans, &mut cycle, 1000, 0.70);
    assert!(p.stance_id >= 1000);
    assert_eq!(p.h_des_m, 0.70);

    // 3. hopperd restarts: a new node and ports, cycles and stance ids from the start.
    drop(hopperd);
    let hopperd = FakeHopperd::open();
    let mut cycle = 0;
    let p = plan_for_next_touchdown(&hopperd, &plans, &mut cycle, 1, 0.66);
    assert_eq!(p.h_des_m, 0.66);

    // 4. SIGKILL: the planner's ports are left behind; a new one cleans them up and plans. It
    //    identifies, from a state directory whose saved estimate is corrupt: refused, saying
    //    why, and the config's values are planned on.
    planner.kill();
    let corrupt = state_dir("corrupt", "format_version = 1\nf1_n = \"a lot\"\n");
    let corrupt_arg = corrupt.to_str().unwrap();
    let planner = spawn_planner(&prefix, &["--identify", "on", "--state-dir", corrupt_arg]);
    let p = plan_for_next_touchdown(&hopperd, &plans, &mut cycle, 5000, 0.68);
    assert_eq!(p.h_des_m, 0.68);
    assert_eq!(p.f1_n, HopperConfig::HOPPER_C.model.f1_n, "the config's");
    assert!(p.from_cycle > 0);

    let (code, out, err) = stop(planner);
    assert_eq!(code, 0, "stderr: {err}");
    assert!(
        err.contains("refusing the saved estimate") && err.contains("identified.toml"),
        "stderr: {err}"
    );
    assert!(err.contains("identification on"), "stderr: {err}");
    let line = out.lines().last().unwrap();
    eprintln!("{line}");
    let v: serde_json::Value = serde_json::from_str(line).unwrap();
    assert!(v["plans"].as_u64().unwrap() >= 1, "{line}");
    assert_eq!(v["invalid_plans"], 0, "{line}");
    assert!(v["solve_p50_us"].as_f64().unwrap() > 0.0, "{line}");

    // The first planner saw the alien sample: its stderr is gone with it, so check the message
    // with a planner that sees one now. It starts from a valid saved estimate: its plans carry
    // that friction, and it saves the estimate again when stopped.
    let saved = state_dir("saved", &saved_estimate());
    let saved_arg = saved.to_str().unwrap();
    let mut planner = spawn_planner(&prefix, &["--identify", "on", "--state-dir", saved_arg]);
    let start = Instant::now();
    let p = plan_for_next_touchdown(&hopperd, &plans, &mut cycle, 9000, 0.67);
    assert_eq!(p.f1_n, 1.75, "the saved estimate");
    hopperd.state.send_copy(alien).unwrap();
    std::thread::sleep(Duration::from_millis(100));
    assert!(planner.exited().is_none(), "the planner must keep running");
    let (code, out, err) = stop(planner);
    assert_eq!(code, 0);
    assert!(
        err.contains(&format!("layout version {}", LAYOUT_VERSION + 1))
            && err.contains(&format!("version {LAYOUT_VERSION}")),
        "stderr: {err}"
    );
    let v: serde_json::Value = serde_json::from_str(out.lines().last().unwrap()).unwrap();
    assert_eq!(v["rejected_samples"], 1, "{out}");
    assert!(start.elapsed() < Duration::from_secs(30));
    assert!(
        err.contains("starting from the saved estimate"),
        "stderr: {err}"
    );
    let text = std::fs::read_to_string(saved.join("identified.toml")).unwrap();
    let again = control::identified::Identified::parse(
        &text,
        "identified.toml",
        &control::identify::EstimatorParams::DEFAULT.bounds_for(&HopperConfig::HOPPER_C.model),
    )
    .unwrap();
    assert!(again.saved_unix_s > 0.0, "saved at the stop: {text}");
    assert_eq!(again.f1_n, 1.75, "nothing learned from a few touchdowns");
    for d in [corrupt, saved] {
        std::fs::remove_dir_all(d).unwrap();
    }
}
