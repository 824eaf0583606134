//! The whole stack as child processes: start, watch the hops, stop.
//!
//! Start order: the launcher's own ports (so it sees hopperd's first samples), hopper-sim (the
//! bus and the plant; waited for until it says it is on the bus), hopper-planner (waited for
//! until its ports are open, so that it hears the first touchdown), then hopperd, which arms as
//! soon as it hears every node (`--arm`). Stop order: hopperd first (it sends zero current and
//! idles the drives), then the planner, then the simulator; each gets SIGTERM, then SIGKILL after
//! [`STOP_GRACE`].
//!
//! The children inherit this process's environment, so they share its `HOPPER_IPC_PREFIX`
//! namespace; give the bus a name of its own (`shm:<unique>`) for runs side by side.

use crate::binaries::Binaries;
use crate::child::{ChildError, ChildOutput, StackChild};
use crate::collector::{Collector, ReceiveError};
use crate::hops::{Hop, ae_pct};
use control::controller::ControllerKind;
use daemon::config::DaemonConfig;
use ipc_types::Stats;
use ipc_types::services::ServiceError;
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
    /// Start hopper-sim (never on real hardware).
    pub start_sim: bool,
    pub start_planner: bool,
    /// Extra arguments for hopperd (e.g. `--allow-non-rt` is always given; add more here).
    pub hopperd_args: Vec<String>,
}

impl StackSpec {
    /// The defaults on `bus`: lock-step, everything started, embedded configs.
    pub fn new(bus: &str) -> Self {
        Self {
            bus: bus.to_string(),
            timing: Timing::Lockstep,
            controller: None,
            config: None,
            schedule: None,
            seed: None,
            start_apex_m: None,
            start_sim: true,
            start_planner: true,
            hopperd_args: Vec::new(),
        }
    }
}

/// Why the stack could not run.
#[derive(Debug, thiserror::Error)]
pub enum LaunchError {
    #[error("{0}")]
    Config(String),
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
        stderr: String,
    },
    #[error("hopperd reported a fault: {reason:?} (value {value}) in cycle {cycle}")]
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
    sim: Option<StackChild>,
    planner: Option<StackChild>,
    hopperd: Option<StackChild>,
    /// Outputs of planners killed or stopped during the run (restarts).
    old_planners: Vec<ChildOutput>,
    started: Instant,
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
    pub elapsed: Duration,
}

impl StackReport {
    /// AE over the first `n` hops (MODEL.md §5).
    pub fn ae_pct(&self, n: usize) -> f64 {
        ae_pct(&self.hops[..n.min(self.hops.len())])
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

/// The daemon config and the model file it names (both optional: embedded defaults).
fn configs(spec: &StackSpec) -> Result<(f64, Option<PathBuf>, ControllerKind), LaunchError> {
    let Some(path) = &spec.config else {
        let d = DaemonConfig::from_toml_str(daemon::config::DEFAULT_HOPPERD_TOML, "embedded")
            .map_err(|e| LaunchError::Config(e.to_string()))?;
        let kind = spec.controller.unwrap_or(d.controller_kind());
        return Ok((control::HopperConfig::HOPPER_C.model.l0_m, None, kind));
    };
    let d = DaemonConfig::load(path).map_err(|e| LaunchError::Config(e.to_string()))?;
    let model_path = d.resolve(path, &d.files.model_config);
    let text = std::fs::read_to_string(&model_path)
        .map_err(|e| LaunchError::Config(format!("{}: cannot read: {e}", model_path.display())))?;
    let model = control::config::parse_config(&text, &model_path.display().to_string())
        .map_err(|e| LaunchError::Config(e.to_string()))?;
    let kind = spec.controller.unwrap_or(d.controller_kind());
    Ok((model.model.l0_m, Some(model_path), kind))
}

fn arg(v: &str) -> String {
    v.to_string()
}

impl Stack {
    /// Starts the stack of `spec` from `bins` (see the module docs).
    pub fn start(spec: &StackSpec, bins: &Binaries) -> Result<Self, LaunchError> {
        let (l0_m, model_path, kind) = configs(spec)?;
        let collector = Collector::open(l0_m)?;
        let mut stack = Stack {
            bins: bins.clone(),
            spec: spec.clone(),
            collector,
            kind,
            sim: None,
            planner: None,
            hopperd: None,
            old_planners: Vec::new(),
            started: Instant::now(),
        };
        if spec.start_sim {
            stack.sim = Some(stack.spawn_sim(model_path)?);
        }
        if spec.start_planner {
            stack.planner = Some(stack.spawn_planner()?);
        }
        stack.hopperd = Some(stack.spawn_hopperd()?);
        stack.started = Instant::now();
        Ok(stack)
    }

    fn spawn_sim(&self, model_path: Option<PathBuf>) -> Result<StackChild, LaunchError> {
        let s = &self.spec;
        let mut args = vec![arg("--bus"), s.bus.clone(), arg("--stats-json")];
        args.push(arg(match s.timing {
            Timing::Lockstep => "--lockstep",
            Timing::Realtime => "--realtime",
        }));
        if let Some(seed) = s.seed {
            args.extend([arg("--seed"), seed.to_string()]);
        }
        if let Some(h) = s.start_apex_m {
            args.extend([arg("--start-apex-m"), h.to_string()]);
        }
        if let Some(m) = model_path {
            args.extend([arg("--config"), m.display().to_string()]);
        }
        let mut sim = StackChild::spawn("hopper-sim", &self.bins.sim, &args, &[])?;
        sim.wait_for_stderr(SIM_READY, START_TIMEOUT)?;
        Ok(sim)
    }

    fn spawn_planner(&self) -> Result<StackChild, LaunchError> {
        let mut args = vec![arg("--stats-json")];
        if let Some(c) = &self.spec.config {
            args.extend([arg("--config"), c.display().to_string()]);
        }
        let mut planner = StackChild::spawn("hopper-planner", &self.bins.planner, &args, &[])?;
        planner.wait_for_stderr(PLANNER_READY, START_TIMEOUT)?;
        Ok(planner)
    }

    fn spawn_hopperd(&self) -> Result<StackChild, LaunchError> {
        let s = &self.spec;
        let mut args = vec![
            arg("--bus"),
            s.bus.clone(),
            arg("--arm"),
            arg("--allow-non-rt"),
            arg("--stats-json"),
            arg("--controller"),
            arg(self.kind.name()),
        ];
        if s.timing == Timing::Lockstep {
            args.push(arg("--lockstep"));
        }
        if let Some(c) = &s.config {
            args.extend([arg("--config"), c.display().to_string()]);
        }
        if let Some(f) = &s.schedule {
            args.extend([arg("--schedule"), f.display().to_string()]);
        }
        args.extend(s.hopperd_args.iter().cloned());
        Ok(StackChild::spawn(
            "hopperd",
            &self.bins.hopperd,
            &args,
            &[],
        )?)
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

    /// Takes what arrived; fails if a child has exited or hopperd reported a fault.
    pub fn poll(&mut self) -> Result<(), LaunchError> {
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
            elapsed: self.started.elapsed(),
        }
    }
}
