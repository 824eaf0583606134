//! The whole stack as child processes: start, watch the hops, stop.
//!
//! Start order: the launcher's own ports (so it sees hopperd's first samples), hopper-planner
//! (waited for until its ports are open, so that it hears the first touchdown), then in lock-step
//! hopper-sim (waited for until it is on the bus; its plant only moves on commands) and hopperd;
//! in real time hopperd first (waited for until its first state sample arrives) and then
//! hopper-sim, whose plant starts falling at once: hopperd, already running, arms on the first
//! estimates (`--arm`) and so sees the first touchdown. On a real bus (asked of the kernel,
//! [`crate::arming`]) there is no simulator, hopperd keeps its real-time checks, and it gets
//! `--arm` only on a person's intent. Stop order: hopperd first (it sends zero current and
//! idles the drives), then the planner, then the simulator; each gets SIGTERM, then SIGKILL after
//! [`STOP_GRACE`].
//!
//! The children inherit this process's environment, so they share its `HOPPER_IPC_PREFIX`
//! namespace, unless [`StackSpec::ipc_prefix`] gives the stack one of its own (then several
//! stacks can run in one process, as the fault campaign's tests do); give the bus a name of its
//! own (`shm:<unique>`) for runs side by side.

use crate::arming::{Arming, BusKindError, HopperdRights, Refusal};
use crate::binaries::Binaries;
use crate::collector::{Collector, ReceiveError};
use crate::hops::{Hop, RunResult, ae_pct, run_result_of};
use control::controller::ControllerKind;
use ipc_types::Stats;
use ipc_types::services::ServiceError;
use proc_rt::child::{ChildError, ChildOutput, ChildProcess};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// How long a child has after SIGTERM before SIGKILL.
pub const STOP_GRACE: Duration = Duration::from_secs(3);
/// How long a child may take to say it is ready.
pub const START_TIMEOUT: Duration = Duration::from_secs(20);
/// What hopper-sim and hopper-planner print on stderr once their ports are open.
const SIM_READY: &str = "actuator node";
const PLANNER_READY: &str = "planning on";

/// hopper-sim paced by the wall clock, or one period per command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Timing {
    Lockstep,
    Realtime,
}

/// What to start.
#[derive(Debug, Clone, PartialEq)]
pub struct StackSpec {
    /// `shm:<name>`, `vcan0`, `can0`.
    pub bus: String,
    pub timing: Timing,
    /// hopperd's controller (default: its config's).
    pub controller: Option<ControllerKind>,
    /// hopperd.toml for hopperd and the planner; the simulator's plant uses its
    /// `files.model_config`. Default: the embedded configs.
    pub config: Option<PathBuf>,
    /// Apex schedule for hopperd (`--schedule`, the format of config/study-apex.toml).
    pub schedule: Option<PathBuf>,
    /// Terrain seed of the simulator (default: its model config's).
    pub seed: Option<u64>,
    /// The simulator's starting apex (default: its own).
    pub start_apex_m: Option<f64>,
    /// Start standing at rest on the foot (`hopper-sim --from-rest`, `hopperd
    /// --launch-from-rest`: armed and still, hopperd begins a launch stance); overrides
    /// `start_apex_m`.
    pub from_rest: bool,
    /// The simulator's realism profile (`--realism`: a file, `robot` or `ideal`; `None`: hopper-sim's
    /// default, `robot`).
    pub realism: Option<PathBuf>,
    /// hopperd's state observer on or off (`--observer`; `None`: its config's
    /// `observer.enabled`).
    pub observer: Option<bool>,
    /// hopperd's EFL order (`--efl-order`; `None`: its config's `controller.efl_order`).
    pub efl_order: Option<control::efl::EflOrder>,
    /// hopper-planner's learned foot sink on or off (`--learn-sink`; `None`: its default, auto:
    /// learned where its apex trim is off).
    pub learn_sink: Option<bool>,
    /// hopper-planner's apex trim on or off (`--trim-apex`; `None`: its default, on).
    pub trim_apex: Option<bool>,
    /// hopperd's FF horizon (`--ff-horizon`; `None`: its config's `controller.ff_horizon`).
    pub ff_horizon: Option<control::receding::FfHorizon>,
    /// Start hopper-sim (never on real hardware).
    pub start_sim: bool,
    pub start_planner: bool,
    /// How hopperd is armed: [`Arming::Auto`] (it arms itself once every node is heard) on
    /// simulated buses; on a real bus only [`Arming::Off`] or a person's [`Arming::Operator`]
    /// (see [`crate::arming`]).
    pub arming: Arming,
    /// hopperd's `--allow-non-rt` (run without SCHED_FIFO/mlockall when the rights are missing):
    /// for simulations on machines without the rights; refused on a real bus.
    pub allow_non_rt: bool,
    /// Extra arguments for hopperd.
    pub hopperd_args: Vec<String>,
    /// SCHED_FIFO priorities for hopper-sim and hopper-planner (`--rt-priority`), for real-time
    /// runs on a loaded machine; see [`rt_priorities_allowed`].
    pub sim_rt_priority: Option<i32>,
    pub planner_rt_priority: Option<i32>,
    /// The stack's IPC namespace (`HOPPER_IPC_PREFIX` of the children and the launcher's own
    /// ports); None: this process's.
    pub ipc_prefix: Option<String>,
    /// Extra arguments for hopper-sim (e.g. `--inject KIND@SECONDS`).
    pub sim_args: Vec<String>,
    /// Extra arguments for hopper-planner (e.g. `--identify on --state-dir DIR`); a restarted
    /// planner gets them too.
    pub planner_args: Vec<String>,
}

/// The priorities a real-time run gives the simulator and the planner: below hopperd's loop
/// (config/hopperd.toml: 80) and its I/O thread (79), so they never delay the loop.
pub const SIM_RT_PRIORITY: i32 = 70;
pub const PLANNER_RT_PRIORITY: i32 = 60;

/// Whether this process may use SCHED_FIFO at `priority` (CAP_SYS_NICE, or RLIMIT_RTPRIO high
/// enough); the children inherit the right.
pub fn rt_priorities_allowed(priority: i32) -> bool {
    u8::try_from(priority).is_ok_and(proc_rt::rt::setup::may_use_fifo)
}

impl StackSpec {
    /// The defaults on `bus`: lock-step, everything started, embedded configs; the planner at
    /// [`PLANNER_RT_PRIORITY`] when this process may (in lock-step hopperd waits for the plan in
    /// the touchdown cycle, and the simulated drive trips after 50 ms without a command: a
    /// planner at normal priority on a loaded machine can take that long to be scheduled).
    pub fn new(bus: &str) -> Self {
        let planner_rt_priority =
            rt_priorities_allowed(PLANNER_RT_PRIORITY).then_some(PLANNER_RT_PRIORITY);
        Self {
            bus: bus.to_string(),
            timing: Timing::Lockstep,
            controller: None,
            config: None,
            schedule: None,
            seed: None,
            start_apex_m: None,
            from_rest: false,
            realism: None,
            observer: None,
            efl_order: None,
            learn_sink: None,
            trim_apex: None,
            ff_horizon: None,
            start_sim: true,
            start_planner: true,
            arming: Arming::Auto,
            allow_non_rt: true,
            hopperd_args: Vec::new(),
            sim_rt_priority: None,
            planner_rt_priority,
            ipc_prefix: None,
            sim_args: Vec::new(),
            planner_args: Vec::new(),
        }
    }

    /// A real-time spec: the simulator and planner at [`SIM_RT_PRIORITY`] and
    /// [`PLANNER_RT_PRIORITY`] when this process may, else at normal priority.
    pub fn realtime(bus: &str) -> Self {
        let allowed = rt_priorities_allowed(SIM_RT_PRIORITY.max(PLANNER_RT_PRIORITY));
        Self {
            timing: Timing::Realtime,
            sim_rt_priority: allowed.then_some(SIM_RT_PRIORITY),
            planner_rt_priority: allowed.then_some(PLANNER_RT_PRIORITY),
            ..Self::new(bus)
        }
    }
}

/// Why the stack could not run.
#[derive(Debug, thiserror::Error)]
pub enum LaunchError {
    #[error("{0}")]
    Config(String),
    #[error(transparent)]
    BusKind(#[from] BusKindError),
    #[error(transparent)]
    Refused(#[from] Refusal),
    #[error(
        "a hopperd already publishes on {service} in this IPC namespace (HOPPER_IPC_PREFIX = {prefix:?}): \
         stop it, or start this stack under another HOPPER_IPC_PREFIX"
    )]
    Busy { service: String, prefix: String },
    #[error(transparent)]
    Service(#[from] ServiceError),
    #[error(transparent)]
    Receive(#[from] ReceiveError),
    #[error(transparent)]
    Child(#[from] ChildError),
    #[error("{name} exited ({status}) while the stack was running; its stderr:\n{stderr}")]
    Exited {
        name: String,
        status: String,
        /// Its exit code (2: it refused its input, a config error).
        code: Option<i32>,
        stderr: String,
    },
    #[error(
        "hopperd reported a fault: {reason:?}, {} (value {value}) in cycle {cycle}: zero current, \
         drives idle",
        reason.describe()
    )]
    Fault {
        reason: ipc_types::FaultReason,
        cycle: u64,
        value: f64,
    },
    #[error("{got} of {want} hops within {timeout:?}")]
    Timeout {
        got: usize,
        want: usize,
        timeout: Duration,
    },
}

impl LaunchError {
    /// A config or argument the stack refused (the launcher's own reading, or a child that
    /// exited with code 2): bad input, not a failure while running.
    pub fn is_input(&self) -> bool {
        match self {
            LaunchError::Config(_) => true,
            LaunchError::Exited { code, .. } => *code == Some(2),
            LaunchError::Child(e) => e.is_input(),
            _ => false,
        }
    }
}

/// Where a run stands, for a progress line.
#[derive(Debug, Clone, Copy)]
pub struct Progress<'a> {
    pub hops: &'a [Hop],
    pub want: usize,
    pub stats: Option<&'a Stats>,
    pub elapsed: Duration,
}

/// The running stack.
pub struct Stack {
    bins: Binaries,
    spec: StackSpec,
    collector: Collector,
    kind: ControllerKind,
    rights: HopperdRights,
    sim: Option<ChildProcess>,
    planner: Option<ChildProcess>,
    hopperd: Option<ChildProcess>,
    /// Outputs of planners killed or stopped during the run (restarts).
    old_planners: Vec<ChildOutput>,
    /// hopperd's warnings (its stderr), for the launcher's own output.
    warnings: Warnings,
    /// Outputs of hopper-sim or hopperd killed during the run ([`Stack::kill_child`]).
    killed: Vec<ChildOutput>,
    started: Instant,
}

/// The warnings in a child's stderr: a line with `warning:` and the indented lines after it
/// (hopperd's "running without real-time setup" lists each missing right on its own line).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Warnings {
    lines: Vec<String>,
    taken: usize,
    in_warning: bool,
}

impl Warnings {
    pub fn feed(&mut self, line: &str) {
        let continued = self.in_warning && line.starts_with(char::is_whitespace);
        self.in_warning = continued || line.contains("warning:");
        if self.in_warning {
            self.lines.push(line.to_string());
        }
    }

    /// The warning lines not handed out before.
    pub fn take_new(&mut self) -> &[String] {
        let from = self.taken;
        self.taken = self.lines.len();
        &self.lines[from..]
    }

    pub fn all(&self) -> &[String] {
        &self.lines
    }
}

/// What a finished run left.
#[derive(Debug, Clone)]
pub struct StackReport {
    pub hops: Vec<Hop>,
    pub kind: ControllerKind,
    /// The newest hopper/stats sample seen.
    pub stats: Option<Box<Stats>>,
    pub hopperd: Option<ChildOutput>,
    pub planner: Option<ChildOutput>,
    pub old_planners: Vec<ChildOutput>,
    pub sim: Option<ChildOutput>,
    /// hopper-sim or hopperd killed during the run.
    pub killed: Vec<ChildOutput>,
    pub elapsed: Duration,
}

impl StackReport {
    /// AE over the first `n` hops (docs/hopper-model.md §5).
    pub fn ae_pct(&self, n: usize) -> f64 {
        ae_pct(&self.hops[..n.min(self.hops.len())])
    }

    /// Every hop as the in-process study's result, for its metrics.
    pub fn run_result(&self) -> RunResult {
        run_result_of(self.kind, &self.hops)
    }

    /// hopperd's `--stats-json` line.
    pub fn hopperd_stats(&self) -> Option<serde_json::Value> {
        self.hopperd.as_ref().and_then(ChildOutput::stats_json)
    }

    pub fn planner_stats(&self) -> Option<serde_json::Value> {
        self.planner.as_ref().and_then(ChildOutput::stats_json)
    }

    pub fn sim_stats(&self) -> Option<serde_json::Value> {
        self.sim.as_ref().and_then(ChildOutput::stats_json)
    }
}

/// What the stack's configs say: L0, the model and CAN files the simulator shares with hopperd
/// (None: the embedded ones), the controller.
struct Configs {
    l0_m: f64,
    model: Option<PathBuf>,
    can: Option<PathBuf>,
    kind: ControllerKind,
}

/// The daemon config and the files it names (all optional: embedded defaults), read by the
/// stack's one loader.
fn configs(spec: &StackSpec) -> Result<Configs, LaunchError> {
    // 1D or planar (config/hopper-2d.toml): hopper-sim and hopperd tell them apart themselves.
    let s = stack_config::load(spec.config.as_deref())
        .map_err(|e| LaunchError::Config(e.to_string()))?;
    Ok(Configs {
        l0_m: s.model.model.l0_m,
        model: s.paths.as_ref().map(|p| p.model.clone()),
        can: s.paths.as_ref().map(|p| p.can.clone()),
        kind: spec.controller.unwrap_or(s.daemon.controller.kind),
    })
}

fn arg(v: &str) -> String {
    v.to_string()
}

impl Stack {
    /// Starts the stack of `spec` from `bins` (see the module docs).
    /// A real bus (asked of the kernel) gets no simulator, no `--allow-non-rt` and no `--arm`
    /// without a person's intent ([`crate::arming::decide`]): refused before anything starts.
    pub fn start(spec: &StackSpec, bins: &Binaries) -> Result<Self, LaunchError> {
        let bus_kind = crate::arming::kernel_bus_kind(&spec.bus)?;
        let rights = crate::arming::decide(
            &spec.bus,
            &bus_kind,
            spec.start_sim,
            spec.allow_non_rt,
            spec.arming,
        )?;
        let cfg = configs(spec)?;
        let prefix = spec
            .ipc_prefix
            .clone()
            .or_else(ipc_types::services::env_prefix);
        let collector = Collector::open_in(cfg.l0_m, prefix.as_deref())?;
        if collector.state_publishers() > 0 {
            return Err(LaunchError::Busy {
                service: ipc_types::services::name(ipc_types::services::STATE),
                prefix: prefix.unwrap_or_default(),
            });
        }
        let mut stack = Stack {
            bins: bins.clone(),
            spec: spec.clone(),
            collector,
            kind: cfg.kind,
            rights,
            sim: None,
            planner: None,
            hopperd: None,
            old_planners: Vec::new(),
            warnings: Warnings::default(),
            killed: Vec::new(),
            started: Instant::now(),
        };
        if spec.start_planner {
            stack.planner = Some(stack.spawn_planner()?);
        }
        match spec.timing {
            // The simulator waits for hopperd's commands: it may go first.
            Timing::Lockstep => {
                if spec.start_sim {
                    stack.sim = Some(stack.spawn_sim(&cfg)?);
                }
                stack.hopperd = Some(stack.spawn_hopperd()?);
            }
            // The plant falls from its start apex at once: hopperd must be running (and arm on
            // the first estimates) before it, or it would miss the first touchdown.
            Timing::Realtime => {
                stack.hopperd = Some(stack.spawn_hopperd()?);
                stack.wait_for_first_state()?;
                if spec.start_sim {
                    stack.sim = Some(stack.spawn_sim(&cfg)?);
                }
            }
        }
        stack.started = Instant::now();
        Ok(stack)
    }

    /// Until hopperd's first state sample arrives (its loop runs and publishes).
    fn wait_for_first_state(&mut self) -> Result<(), LaunchError> {
        let end = Instant::now() + START_TIMEOUT;
        while self.collector.state_samples() == 0 {
            self.poll()?;
            if Instant::now() >= end {
                return Err(LaunchError::Child(ChildError::Wait {
                    exit_code: self
                        .hopperd
                        .as_mut()
                        .and_then(|h| h.exited())
                        .and_then(|s| s.code()),
                    name: "hopperd".into(),
                    what: format!(
                        "published no state sample within {START_TIMEOUT:?}; its stderr:\n{}",
                        self.hopperd
                            .as_ref()
                            .map(ChildProcess::stderr_tail)
                            .unwrap_or_default()
                    ),
                }));
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        Ok(())
    }

    /// hopper-sim on the plant and CAN layout hopperd's config names (the plant's true
    /// parameters are the ones the controller believes).
    fn spawn_sim(&self, cfg: &Configs) -> Result<ChildProcess, LaunchError> {
        let s = &self.spec;
        let mut args = vec![arg("--bus"), s.bus.clone(), arg("--stats-json")];
        args.push(arg(match s.timing {
            Timing::Lockstep => "--lockstep",
            Timing::Realtime => "--realtime",
        }));
        if let Some(seed) = s.seed {
            args.extend([arg("--seed"), seed.to_string()]);
        }
        match s.start_apex_m {
            _ if s.from_rest => args.push(arg("--from-rest")),
            Some(h) => args.extend([arg("--start-apex-m"), h.to_string()]),
            None => {}
        }
        if let Some(r) = &s.realism {
            args.extend([arg("--realism"), r.display().to_string()]);
        }
        if let Some(m) = &cfg.model {
            args.extend([arg("--config"), m.display().to_string()]);
        }
        if let Some(c) = &cfg.can {
            args.extend([arg("--can-config"), c.display().to_string()]);
        }
        if let Some(p) = s.sim_rt_priority {
            args.extend([arg("--rt-priority"), p.to_string()]);
        }
        args.extend(s.sim_args.iter().cloned());
        let mut sim = ChildProcess::spawn("hopper-sim", &self.bins.sim, &args, &self.env())?;
        sim.wait_for_stderr(SIM_READY, START_TIMEOUT)?;
        Ok(sim)
    }

    fn spawn_planner(&self) -> Result<ChildProcess, LaunchError> {
        let mut args = vec![arg("--stats-json")];
        if let Some(c) = &self.spec.config {
            args.extend([arg("--config"), c.display().to_string()]);
        }
        if let Some(p) = self.spec.planner_rt_priority {
            args.extend([arg("--rt-priority"), p.to_string()]);
        }
        if let Some(on) = self.spec.learn_sink {
            args.extend([arg("--learn-sink"), arg(if on { "on" } else { "off" })]);
        }
        if let Some(on) = self.spec.trim_apex {
            args.extend([arg("--trim-apex"), arg(if on { "on" } else { "off" })]);
        }
        args.extend(self.spec.planner_args.iter().cloned());
        let mut planner =
            ChildProcess::spawn("hopper-planner", &self.bins.planner, &args, &self.env())?;
        planner.wait_for_stderr(PLANNER_READY, START_TIMEOUT)?;
        Ok(planner)
    }

    fn spawn_hopperd(&self) -> Result<ChildProcess, LaunchError> {
        let s = &self.spec;
        let mut args = vec![
            arg("--bus"),
            s.bus.clone(),
            arg("--stats-json"),
            arg("--controller"),
            arg(self.kind.name()),
        ];
        if self.rights.arm {
            args.push(arg("--arm"));
        }
        if self.rights.allow_non_rt {
            args.push(arg("--allow-non-rt"));
        }
        if s.timing == Timing::Lockstep {
            args.push(arg("--lockstep"));
        }
        if s.from_rest {
            args.push(arg("--launch-from-rest"));
        }
        if let Some(on) = s.observer {
            args.extend([arg("--observer"), arg(if on { "on" } else { "off" })]);
        }
        if let Some(h) = s.ff_horizon {
            args.extend([arg("--ff-horizon"), arg(h.name())]);
        }
        if let Some(order) = s.efl_order {
            args.extend([arg("--efl-order"), order.number().to_string()]);
        }
        if let Some(c) = &s.config {
            args.extend([arg("--config"), c.display().to_string()]);
        }
        if let Some(f) = &s.schedule {
            args.extend([arg("--schedule"), f.display().to_string()]);
        }
        args.extend(s.hopperd_args.iter().cloned());
        Ok(ChildProcess::spawn(
            "hopperd",
            &self.bins.hopperd,
            &args,
            &self.env(),
        )?)
    }

    /// The children's environment beyond this process's: the stack's own IPC namespace.
    fn env(&self) -> Vec<(String, String)> {
        self.spec
            .ipc_prefix
            .iter()
            .map(|p| (ipc_types::services::PREFIX_ENV.to_string(), p.clone()))
            .collect()
    }

    /// The children's process ids (hopper-sim, hopper-planner, hopperd), those running.
    pub fn pids(&self) -> [Option<u32>; 3] {
        [&self.sim, &self.planner, &self.hopperd].map(|c| c.as_ref().map(ChildProcess::pid))
    }

    /// Sends `sig` to hopper-sim, hopper-planner or hopperd (by name).
    pub fn signal(&self, child: &str, sig: i32) -> bool {
        let c = match child {
            "hopper-sim" => &self.sim,
            "hopper-planner" => &self.planner,
            "hopperd" => &self.hopperd,
            _ => &None,
        };
        c.as_ref().map(|c| c.signal(sig)).is_some()
    }

    /// SIGKILLs a child by name (a crash); its output is kept in the report.
    pub fn kill_child(&mut self, child: &str) -> bool {
        let out = match child {
            "hopper-sim" => self.sim.take(),
            "hopperd" => self.hopperd.take(),
            "hopper-planner" => return self.kill_planner().is_some(),
            _ => None,
        }
        .map(ChildProcess::kill);
        match (child, out) {
            ("hopper-sim", Some(o)) => self.killed.push(o),
            ("hopperd", Some(o)) => self.killed.push(o),
            _ => return false,
        }
        true
    }

    pub fn kind(&self) -> ControllerKind {
        self.kind
    }

    pub fn hops(&self) -> &[Hop] {
        self.collector.book().hops()
    }

    /// The newest hopper/stats sample.
    pub fn stats(&self) -> Option<&Stats> {
        self.collector.stats()
    }

    pub fn collector(&self) -> &Collector {
        &self.collector
    }

    /// hopperd's warnings (e.g. running without real-time setup) not handed out before: a run
    /// shows them in its own output instead of leaving them in hopperd's stderr.
    pub fn new_warnings(&mut self) -> Vec<String> {
        self.read_warnings();
        self.warnings.take_new().to_vec()
    }

    fn read_warnings(&mut self) {
        if let Some(h) = &mut self.hopperd {
            for line in h.new_stderr_lines() {
                self.warnings.feed(&line);
            }
        }
    }

    /// Takes what arrived; fails if a child has exited or hopperd reported a fault.
    pub fn poll(&mut self) -> Result<(), LaunchError> {
        self.read_warnings();
        self.collector.poll()?;
        if let Some(f) = self.collector.book().faults().first() {
            return Err(LaunchError::Fault {
                reason: f.reason,
                cycle: f.cycle,
                value: f.value,
            });
        }
        for child in [&mut self.sim, &mut self.planner, &mut self.hopperd]
            .into_iter()
            .flatten()
        {
            if let Some(status) = child.exited() {
                return Err(LaunchError::Exited {
                    name: child.name().to_string(),
                    status: status.to_string(),
                    code: status.code(),
                    stderr: child.stderr_tail(),
                });
            }
        }
        Ok(())
    }

    /// Polls until `n` hops are recorded, calling `progress` about every `every`.
    pub fn wait_for_hops(
        &mut self,
        n: usize,
        timeout: Duration,
        every: Duration,
        progress: &mut dyn FnMut(&Progress<'_>),
    ) -> Result<(), LaunchError> {
        let end = Instant::now() + timeout;
        let mut next_report = Instant::now() + every;
        loop {
            self.poll()?;
            let got = self.hops().len();
            if Instant::now() >= next_report || got >= n {
                next_report += every;
                progress(&Progress {
                    hops: self.hops(),
                    want: n,
                    stats: self.stats(),
                    elapsed: self.started.elapsed(),
                });
            }
            if got >= n {
                return Ok(());
            }
            if Instant::now() >= end {
                return Err(LaunchError::Timeout {
                    got,
                    want: n,
                    timeout,
                });
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    /// Polls for `d` (hops keep being recorded).
    pub fn run_for(&mut self, d: Duration) -> Result<(), LaunchError> {
        let end = Instant::now() + d;
        while Instant::now() < end {
            self.poll()?;
            std::thread::sleep(Duration::from_millis(1));
        }
        Ok(())
    }

    /// SIGKILLs the planner (a crash); its output is kept for the report.
    pub fn kill_planner(&mut self) -> Option<&ChildOutput> {
        let out = self.planner.take()?.kill();
        self.old_planners.push(out);
        self.old_planners.last()
    }

    /// Starts a new planner (after [`Stack::kill_planner`]).
    pub fn restart_planner(&mut self) -> Result<(), LaunchError> {
        if let Some(p) = self.planner.take() {
            self.old_planners.push(p.stop(STOP_GRACE));
        }
        self.planner = Some(self.spawn_planner()?);
        Ok(())
    }

    /// Stops every child (hopperd first) and returns what the run left.
    pub fn stop(mut self) -> StackReport {
        let hopperd = self.hopperd.take().map(|c| c.stop(STOP_GRACE));
        // What hopperd published last (its final stats) is still queued for us.
        let _ = self.collector.poll();
        let planner = self.planner.take().map(|c| c.stop(STOP_GRACE));
        let sim = self.sim.take().map(|c| c.stop(STOP_GRACE));
        StackReport {
            hops: self.collector.book().hops().to_vec(),
            kind: self.kind,
            stats: self.collector.stats().map(|s| Box::new(*s)),
            hopperd,
            planner,
            old_planners: std::mem::take(&mut self.old_planners),
            sim,
            killed: std::mem::take(&mut self.killed),
            elapsed: self.started.elapsed(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_warning_and_its_indented_lines_are_collected_once() {
        let mut w = Warnings::default();
        for line in [
            "hopperd: lock-step on shm:x, controller ffefl, no RT setup",
            "hopperd: warning: running without real-time setup (--allow-non-rt); missing:",
            "missing RT rights (euid 65534, not root):",
            "  - SCHED_FIFO priority 80 needs CAP_SYS_NICE",
            "  - mlockall needs CAP_IPC_LOCK",
            "hopperd: 100 cycles",
        ] {
            w.feed(line);
        }
        assert_eq!(
            w.take_new().len(),
            1,
            "the unindented line after it ends it"
        );
        let mut w = Warnings::default();
        w.feed("hopperd: warning: x; missing:");
        w.feed("  - a");
        w.feed("  - b");
        assert_eq!(
            w.take_new(),
            ["hopperd: warning: x; missing:", "  - a", "  - b"]
        );
        assert!(w.take_new().is_empty(), "handed out once");
        w.feed("hopperd: FAULT StaleEncoder");
        assert!(w.take_new().is_empty());
        assert_eq!(w.all().len(), 3);
    }
}
