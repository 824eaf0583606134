//! What the multi-process tests share: their IPC namespace, the executables, the study's setup
//! and the in-process reference run.
//!
//! **Executables.** Each test calls [`binaries`], which runs
//! `cargo build -p plant-sim -p daemon -p planner --bins` (the test's own profile and target
//! directory, through the `cargo` that runs the tests) and takes the result. Under
//! `cargo test --workspace` they are already built and the call only checks they are up to date
//! (≈ 1 s); under `cargo test -p stack-tests` it builds them, so a test never runs stale or
//! missing binaries. `HOPPER_BIN_DIR` skips the build and uses the executables there (the vcan
//! VM does this: it has no cargo).
#![allow(dead_code, clippy::unwrap_used)]

use control::HopperConfig;
use control::controller::{Controller, ControllerKind};
use launcher::{Binaries, Stack, StackReport, StackSpec};
use plant_sim::Terrain;
use plant_sim::closed_loop::{LoopSettings, Replan, RunResult, run_apex_schedule};
use std::path::PathBuf;
use std::sync::Once;
use std::time::{Duration, Instant};

pub mod identify;
pub mod planar;

/// Hops of the study schedule every test compares (the 30).
pub const HOPS: usize = 30;

/// One HOPPER_IPC_PREFIX per test process, set before any thread is started by the test, so the
/// children (which inherit it) and this process's collector meet only each other. Each test file
/// holds one test, so each process runs one stack.
pub fn namespace(test: &str) -> String {
    static SET: Once = Once::new();
    let prefix = format!("stack-{test}-{}", std::process::id());
    SET.call_once(|| {
        launcher::quiet_ipc_logs();
        // SAFETY: called first thing in the test (its file's only one), before any thread of
        // ours reads the environment.
        unsafe { std::env::set_var(ipc_types::services::PREFIX_ENV, &prefix) };
    });
    prefix
}

/// A shm bus of this test's own.
pub fn bus(test: &str) -> String {
    format!("shm:stack-{test}-{}", std::process::id())
}

/// The executables (see the module docs).
pub fn binaries() -> Binaries {
    if std::env::var_os(launcher::binaries::BIN_DIR_ENV).is_some() {
        return Binaries::find().unwrap();
    }
    // The test binary's profile: debug unless this test build is optimised.
    let release = !cfg!(debug_assertions);
    Binaries::build(release).unwrap()
}

/// config/study-apex.toml, compiled in (the tests also run in the vcan VM, without the repository).
pub const STUDY_SCHEDULE: &str = include_str!("../../../config/study-apex.toml");

/// The study schedule: (initial apex, targets).
pub fn study_schedule() -> (f64, Vec<f64>) {
    let t: toml::Table = toml::from_str(STUDY_SCHEDULE).unwrap();
    let initial = t["initial_apex_m"].as_float().unwrap();
    let apex = t["apex_m"].as_array().unwrap();
    (
        initial,
        apex.iter().map(|v| v.as_float().unwrap()).collect(),
    )
}

/// The study schedule as a file for hopperd's `--schedule`, in a directory of this test's own.
pub fn study_schedule_file(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("{test}-{}-schedule", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("study-apex.toml");
    // Written aside and renamed over: the tests of one binary share this file, and a hopperd
    // started by one of them read it empty while another's write had truncated it (`missing
    // field apex_m`, the fault campaign under load). A rename is atomic: a reader sees a whole
    // file.
    static WRITES: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let n = WRITES.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let aside = dir.join(format!("study-apex.toml.{n}"));
    std::fs::write(&aside, STUDY_SCHEDULE).unwrap();
    std::fs::rename(&aside, &path).unwrap();
    path
}

/// `hopper study apex --controller <kind>` in process (its setup: Hopper C believed and true,
/// seed sim.seed, terrain ±sim.terrain_amplitude_m, start at the schedule's initial apex), over
/// the first `n` hops.
pub fn in_process(kind: ControllerKind, n: usize) -> RunResult {
    in_process_on(kind, n, plant_sim::realism::Realism::IDEAL)
}

/// [`in_process`] on the robot `realism` describes, detecting touchdown as `hopper study apex
/// --realism` does (as hopperd does, on a realistic robot).
pub fn in_process_on(
    kind: ControllerKind,
    n: usize,
    realism: plant_sim::realism::Realism,
) -> RunResult {
    in_process_replanning(kind, n, realism, Replan::Off)
}

/// [`in_process_on`] with the FF re-solved during the stance as `replan` says.
pub fn in_process_replanning(
    kind: ControllerKind,
    n: usize,
    realism: plant_sim::realism::Realism,
    replan: Replan,
) -> RunResult {
    let cfg = HopperConfig::HOPPER_C;
    let (initial_apex_m, apex_m) = study_schedule();
    let controller = Controller::new(kind, &cfg.model, cfg.limits, &cfg.efl, false)
        .and_then(|c| c.with_current_loop(&cfg.efl, &current_loop_for(&realism)))
        .unwrap();
    let observer = studies::closed_loop::observer_for(
        &realism,
        cfg.sim.control_period_s,
        Some(studies::closed_loop::ObserverGains::SHIPPED),
    )
    .unwrap();
    let settings = LoopSettings {
        replan,
        ..study_settings(&cfg, initial_apex_m, realism, observer)
    };
    run_apex_schedule(&cfg, &controller, &apex_m[..n], &settings).unwrap()
}

/// The current-loop measures the study (and hopperd.toml) has by default on `realism`.
pub fn current_loop_for(
    realism: &plant_sim::realism::Realism,
) -> control::current_loop::CurrentLoopUse {
    control::current_loop::CurrentLoopUse {
        omega_c_rad_per_s: studies::closed_loop::believed_current_bandwidth_rad_per_s(realism),
        ff: control::current_loop::DEFAULT_FF_CURRENT_LOOP,
        efl_order: control::current_loop::DEFAULT_EFL_ORDER,
    }
}

/// The study's loop from the apex `start_apex_m` on `cfg`'s seeded terrain and the robot
/// `realism` describes, touchdown detected as hopperd does on it, with `observer`.
pub fn study_settings(
    cfg: &HopperConfig,
    start_apex_m: f64,
    realism: plant_sim::realism::Realism,
    observer: Option<control::observer::ObserverParams>,
) -> LoopSettings {
    LoopSettings {
        control_period_s: cfg.sim.control_period_s,
        start_apex_m,
        terrain: Terrain::new(cfg.sim.seed, cfg.sim.terrain_amplitude_m).unwrap(),
        realism,
        detection: studies::closed_loop::detection(&realism),
        observer,
        // The one-shot FF (hopperd's `auto` under the EFL), aimed with the apex trim the
        // planner learns on a realistic robot, and the foot sink as its default has it beside
        // the trim.
        replan: Replan::Off,
        sink_weight: studies::closed_loop::sink_weight_for(
            &realism,
            control::footing::sink_learned(None, true),
        ),
        apex_trim: studies::closed_loop::apex_trim_for(&realism, true),
    }
}

/// launcher::config's relaxed config (staleness `stale_cycles`, drive watchdog `watchdog_s`) in
/// a directory of this test's own.
pub fn tolerant_config(test: &str, stale_cycles: u32, watchdog_s: f64) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("{test}-{}-config", std::process::id()));
    launcher::config::write_relaxed_config(&dir, stale_cycles, watchdog_s).unwrap()
}

/// `spec` set to the study: its schedule for hopperd, seed and start apex for hopper-sim.
pub fn study_spec(mut spec: StackSpec, kind: ControllerKind) -> StackSpec {
    spec.controller = Some(kind);
    // The paper's idealised robot, which the in-process reference runs on (hopper-sim's default
    // is the robot profile; a test that wants it says so).
    spec.realism = Some("ideal".into());
    // ... whose readings are its state: no observer, and touchdown seen on the floor itself:
    // no foot sink to learn, as in the in-process study.
    spec.observer = Some(false);
    spec.learn_sink = Some(false);
    spec.trim_apex = Some(false);
    // ... and the paper's one-shot FF (`--ff auto` is that on the idealised robot).
    spec.ff_horizon = Some(control::receding::FfHorizon::OneShot);
    // ... and whose drives have no current loop: the paper's fourth-order EFL, as the
    // in-process study's controller, which believes no lag there.
    spec.efl_order = Some(control::efl::EflOrder::Four);
    spec.schedule = Some(study_schedule_file("study"));
    spec.seed = Some(HopperConfig::HOPPER_C.sim.seed);
    spec.start_apex_m = Some(study_schedule().0);
    spec
}

/// config/realism/robot.toml (the file, as hopper-sim reads it).
pub const ROBOT_PROFILE: &str =
    concat!(env!("CARGO_MANIFEST_DIR"), "/../config/realism/robot.toml");

/// The study on hopper-sim's robot.toml in lock-step for `test`: [`study_spec`] on a bus of its
/// own, the relaxed config, hopperd's own observer setting (on, as the in-process study has it
/// on this profile); and the profile's nominal robot for the in-process reference, with its lost
/// estimate frames resent as hopper-sim sends them.
pub fn robot_profile_spec(
    test: &str,
    kind: ControllerKind,
) -> (StackSpec, plant_sim::realism::Realism) {
    let mut spec = study_spec(StackSpec::new(&bus(test)), kind);
    spec.config = Some(tolerant_config(test, 5, 0.5));
    spec.realism = Some(ROBOT_PROFILE.into());
    spec.observer = None;
    spec.learn_sink = None;
    spec.trim_apex = None;
    spec.ff_horizon = None;
    spec.efl_order = None;
    // hopper-sim sends a lost estimate frame again with the last estimate (hopperd's lock-step
    // waits for every node's), which hopperd takes as new: the reference does the same.
    let realism = plant_sim::realism::Realism {
        lost_estimates_resent: true,
        ..plant_sim::realism::Profile::load(std::path::Path::new(ROBOT_PROFILE))
            .unwrap()
            .nominal()
    };
    (spec, realism)
}

/// Starts `spec`, waits for [`HOPS`] hops (at most `timeout`), stops. Returns the report and
/// the wall time, or what went wrong with every child's stderr.
pub fn try_run_stack(
    label: &str,
    spec: &StackSpec,
    bins: &Binaries,
    timeout: Duration,
) -> Result<(StackReport, Duration), String> {
    try_run_stack_n(label, spec, bins, HOPS, timeout)
}

/// [`try_run_stack`] for `hops` hops.
pub fn try_run_stack_n(
    label: &str,
    spec: &StackSpec,
    bins: &Binaries,
    hops: usize,
    timeout: Duration,
) -> Result<(StackReport, Duration), String> {
    let t = Instant::now();
    let mut stack = Stack::start(spec, bins).map_err(|e| format!("{label}: {e}"))?;
    let waited = stack.wait_for_hops(hops, timeout, Duration::from_secs(5), &mut |p| {
        eprintln!(
            "{label}: {} / {} hops after {:.1?}",
            p.hops.len(),
            p.want,
            p.elapsed
        )
    });
    let report = stack.stop();
    match waited {
        Ok(()) => Ok((report, t.elapsed())),
        Err(e) => Err(format!("{label}: {e}\n{}", stderr_of(&report))),
    }
}

/// [`try_run_stack`] that panics on failure.
pub fn run_stack(
    label: &str,
    spec: &StackSpec,
    bins: &Binaries,
    timeout: Duration,
) -> (StackReport, Duration) {
    try_run_stack(label, spec, bins, timeout).unwrap_or_else(|e| panic!("{e}"))
}

/// The stack's AE is the in-process study's within `pp` percentage points.
pub fn assert_ae_within(label: &str, stack_pct: f64, in_process_pct: f64, pp: f64) {
    assert!(
        (stack_pct - in_process_pct).abs() <= pp,
        "{label}: AE {stack_pct} % on the stack vs {in_process_pct} % in process (limit {pp} pp)"
    );
}

/// hopperd's `--stats-json` line of a lock-step run, checked to have kept every deadline and run
/// every stance on its plan (0 deadline misses, 0 plan fallbacks); the caller checks the rest.
pub fn clean_hopperd_stats(report: &StackReport, label: &str) -> serde_json::Value {
    let hopperd = report.hopperd_stats().expect("hopperd's --stats-json line");
    assert_eq!(hopperd["deadline_misses"], 0, "{label}: {hopperd}");
    assert_eq!(hopperd["plan_fallbacks"], 0, "{label}: {hopperd}");
    hopperd
}

pub fn stderr_of(r: &StackReport) -> String {
    let mut out = String::new();
    for c in [&r.hopperd, &r.planner, &r.sim]
        .into_iter()
        .flatten()
        .chain(&r.old_planners)
    {
        out += &format!("--- {} stderr:\n{}", c.name, c.stderr_tail);
    }
    out
}

/// Each hop next to the in-process one.
pub fn print_hops(report: &StackReport, reference: &RunResult) {
    for (i, (h, r)) in report.hops.iter().zip(&reference.hops).enumerate() {
        eprintln!(
            "hop {i:2}: stance {:2} desired {:.4} / {:.4}  achieved {:.6} / {:.6}  ground {:+.5} / {:+.5}  u_ff {:.3} / {:.3}  max wake-up {:.2} ms{}{}",
            h.stance_id,
            h.record.desired_apex_m,
            r.desired_apex_m,
            h.record.achieved_apex_m,
            r.achieved_apex_m,
            h.record.ground_m,
            r.ground_m,
            h.record.u_ff_a,
            r.u_ff_a,
            1e3 * h.max_wakeup_latency_s,
            if h.planned { "" } else { "  (no plan)" },
            if h.record.fallback {
                "  (fallback)"
            } else {
                ""
            },
        );
    }
    eprintln!("hopperd: {:?}", report.hopperd_stats());
    eprintln!("planner: {:?}", report.planner_stats());
}
