//! hopper-planner: plans every stance hopperd reports and publishes the plan.
//!
//! It subscribes to hopper/state and hopper/events and waits on hopper/events/wake (hopperd
//! notifies it after each event; a short timeout also drains the state queue between events).
//! For each touchdown (see planner::tracker) it solves the FF towards the touchdown sample's
//! `apex_target_m` and publishes the plan on hopper/plan. Every sample is validated; one from
//! another ipc-types layout is refused with a message naming both versions.
//!
//! It keeps no connection state: hopperd may stop and start again (its new run is recognised by
//! the cycle counter going back), and a restarted planner (after SIGKILL) cleans up the dead
//! one's ports when it creates its node and plans again from the next touchdown.
//!
//! Under systemd (`NOTIFY_SOCKET`) it sends READY=1 once its ports are open and WATCHDOG=1 while
//! its loop goes round (proc_rt::watchdog, as hopperd).
//!
//! With `--identify on` it also learns the actuator's γ, b1 and f1 from hopper/state
//! (planner::online_model), plans every stance on the estimate at the last apex and publishes the
//! estimate on hopper/model after every hop (and at once when the estimator resets, saying why on
//! stderr). It starts from the state directory's `identified.toml` (`--state-dir`, else
//! `$STATE_DIRECTORY`) when that is valid, the config's values otherwise (stderr says which and
//! why), and saves the estimate there every `--save-every-hops` hops and on a clean stop.
//!
//! Exit codes: 0 after SIGINT/SIGTERM, 2 bad input (arguments, config), 1 a failure while running.

use clap::Parser;
use control::apex_trim::TrimParams;
use control::footing::{PadSink, sink_learned};
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;
use ipc_types::services::{self, Ipc};
use ipc_types::{Event, ModelEstimate, PayloadError, Plan, StateSample};
use planner::config::PlannerConfig;
use planner::core::{Outcome, PlannerCore};
use planner::footing::Footing;
use planner::online_model::{CURRENT_LEAD_S, ModelUpdate, PLL_BANDWIDTH_RAD_PER_S};
use planner::persist;
use planner::trim::Trimming;
use proc_rt::args::HelperArgs;
use proc_rt::exit::{Failure, exit_code};
use proc_rt::signals;
use proc_rt::watchdog::{self, Heartbeat};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::time::Duration;

/// Longest sleep between two drains of the queues when no event comes: short, so that the state
/// queue never holds more than a few samples when a touchdown comes.
const WAIT: Duration = Duration::from_millis(5);

#[derive(Debug, Parser)]
#[command(
    name = "hopper-planner",
    about = "Plans each stance's feed-forward current and reference for hopperd (hopper/plan)"
)]
struct Args {
    /// hopperd's config (period, model config); default: the embedded config/hopperd.toml.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Learn the actuator's γ, b1 and f1 online from hopper/state and plan on the estimate
    /// (published on hopper/model); off: plan on the starting belief throughout.
    #[arg(long, value_enum, default_value_t = OnOff::Off, value_name = "on|off")]
    identify: OnOff,
    /// The state directory: the starting belief is its identified.toml when valid (else the
    /// config's values), and the estimate is saved there [default: $STATE_DIRECTORY, else none:
    /// nothing is read or saved].
    #[arg(long, value_name = "DIR")]
    state_dir: Option<PathBuf>,
    /// With --identify on and a state directory: save the estimate every this many hops (and on
    /// a clean stop); 0: only on a clean stop.
    #[arg(long, value_name = "N", default_value_t = 10)]
    save_every_hops: u64,
    /// With --identify on: how long after the sample that sends it a command reaches the drive's
    /// current loop, on the positions' clock, ms — the robot's bus latency plus its drives'
    /// estimate age, so that the current it models from the commands and the positions it
    /// regresses are of one time (0.75: config/realism/robot.toml's 0.5 ms command latency,
    /// 0.125 ms of jitter on average and 0.125 ms estimate age). In [0, 1]: at most one control
    /// period, since the model takes each command to arrive within the period after it is sent
    /// (a longer period in the config allows more, and the start says so when it does not).
    #[arg(long, value_name = "MS", default_value_t = CURRENT_LEAD_S * 1e3, value_parser = parse_lead_ms)]
    current_lead_ms: f64,
    /// With --identify on: the bandwidth of the drives' encoder PLL, rad/s (ODrive's
    /// `encoder.config.bandwidth`; 1000 is its default and config/realism/robot.toml's). The
    /// positions on hopper/state come through it, so the current modelled from the commands is
    /// taken through the same PLL before it is regressed beside them (docs/model.md §4).
    /// Finite and > 0.
    #[arg(long, value_name = "RAD_PER_S", default_value_t = PLL_BANDWIDTH_RAD_PER_S, value_parser = parse_pll_bandwidth)]
    pll_bandwidth_rad_per_s: f64,
    /// Learn the foot's sink into a compliant floor (a rubber foot pad) from each stance and plan
    /// the next on the ground raised by it; off: plan on the ground the touchdown sample reads;
    /// auto: learned only where the apex trim is off (the planar robot, `--trim-apex off`),
    /// since the trim learns the pad's share of each miss itself and the two fight (measured:
    /// docs/realism.md "The apex trim").
    #[arg(long, value_enum, default_value_t = AutoOnOff::Auto, value_name = "auto|on|off")]
    learn_sink: AutoOnOff,
    /// Learn what the apexes miss by (the systematic part: a bias, and parts proportional to the
    /// apex change asked of the stance, to the hop's clearance and to the speed change asked of
    /// it) and aim each stance so that it lands on hopperd's target; off: plan each stance to
    /// the target. With `--identify on` it learns the miss of the model as it is at each hop,
    /// over a shorter memory (≈ 7 hops against 20) that follows the estimate as that settles
    /// (measured: docs/realism.md, "Identification with the trim" and "The speed change").
    /// The planar robot has no trim: it is off there whatever this says.
    #[arg(long, value_enum, default_value_t = OnOff::On, value_name = "on|off")]
    trim_apex: OnOff,
    #[command(flatten)]
    helper: HelperArgs,
}

/// `--current-lead-ms`: finite, in [0, 1] ms (the estimator checks it against the config's
/// control period too).
fn parse_lead_ms(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && (0.0..=1.0).contains(&v) => Ok(v),
        Ok(v) => Err(format!("the current lead must be in [0, 1] ms, got {v}")),
        Err(_) => Err(format!(
            "the current lead must be a number of ms, got {s:?}"
        )),
    }
}

/// `--pll-bandwidth-rad-per-s`: finite and > 0 (the estimator checks that its drives' rate
/// runs it stably too).
fn parse_pll_bandwidth(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        Ok(v) => Err(format!(
            "the PLL bandwidth (pll-bandwidth-rad-per-s) must be finite and > 0 rad/s, got {v}"
        )),
        Err(_) => Err(format!(
            "the PLL bandwidth (pll-bandwidth-rad-per-s) must be a number of rad/s, got {s:?}"
        )),
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum OnOff {
    On,
    Off,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum AutoOnOff {
    Auto,
    On,
    Off,
}

impl AutoOnOff {
    /// `None` for auto.
    fn choice(self) -> Option<bool> {
        match self {
            AutoOnOff::Auto => None,
            AutoOnOff::On => Some(true),
            AutoOnOff::Off => Some(false),
        }
    }
}

fn main() -> ExitCode {
    let args: Args = proc_rt::args::parse_allowing_negative_numbers();
    set_log_level_from_env_or(LogLevel::Error);
    exit_code("hopper-planner", run(&args))
}

/// The planner's iceoryx2 ports (fields drop in order: ports before their node).
struct Ports {
    state: iceoryx2::port::subscriber::Subscriber<Ipc, StateSample, ()>,
    events: iceoryx2::port::subscriber::Subscriber<Ipc, Event, ()>,
    wake: iceoryx2::port::listener::Listener<Ipc>,
    plan: iceoryx2::port::publisher::Publisher<Ipc, Plan, ()>,
    model: iceoryx2::port::publisher::Publisher<Ipc, ModelEstimate, ()>,
    _node: Node<Ipc>,
}

/// A subscriber keeping `queue` samples of the service `factory` opened.
fn subscriber<T: std::fmt::Debug + ZeroCopySend>(
    factory: Result<PubSubFactory<Ipc, T, ()>, services::ServiceError>,
    queue: usize,
    what: &str,
) -> Result<iceoryx2::port::subscriber::Subscriber<Ipc, T, ()>, Failure> {
    factory
        .map_err(Failure::runtime)?
        .subscriber_builder()
        .buffer_size(queue)
        .create()
        .map_err(Failure::runtime_debug(what))
}

fn open_ports() -> Result<Ports, Failure> {
    let node = services::node().map_err(Failure::runtime)?;
    let state = subscriber(
        services::open_state(&node),
        services::STATE_QUEUE,
        "hopper/state subscriber",
    )?;
    let events = subscriber(
        services::open_events(&node),
        services::EVENTS_QUEUE,
        "hopper/events subscriber",
    )?;
    let wake = services::open_events_wake(&node)
        .map_err(Failure::runtime)?
        .listener_builder()
        .create()
        .map_err(Failure::runtime_debug("hopper/events/wake listener"))?;
    let plan = services::open_plan(&node)
        .map_err(Failure::runtime)?
        .publisher_builder()
        .create()
        .map_err(Failure::runtime_debug("hopper/plan publisher"))?;
    let model = services::open_model(&node)
        .map_err(Failure::runtime)?
        .publisher_builder()
        .create()
        .map_err(Failure::runtime_debug("hopper/model publisher"))?;
    Ok(Ports {
        state,
        events,
        wake,
        plan,
        model,
        _node: node,
    })
}

/// The next sample of `sub`, copied out (the sample goes back to iceoryx2 at once).
fn receive<T: std::fmt::Debug + ZeroCopySend + Copy>(
    sub: &iceoryx2::port::subscriber::Subscriber<Ipc, T, ()>,
    what: &str,
) -> Result<Option<T>, Failure> {
    let received = sub
        .receive()
        .map_err(|e| Failure::Runtime(format!("{what}: receive failed: {e:?}")))?;
    Ok(received.map(|s| *s))
}

fn now_ns() -> Result<u64, Failure> {
    proc_rt::rt::clock::now_ns().map_err(Failure::runtime)
}

/// Says once per channel that samples are refused, and why (the first reason).
#[derive(Default)]
struct Refusals {
    state: bool,
    events: bool,
}

impl Refusals {
    fn report(&mut self, channel: &str, e: &PayloadError) {
        let said = if channel == services::STATE {
            &mut self.state
        } else {
            &mut self.events
        };
        if !*said {
            *said = true;
            eprintln!(
                "hopper-planner: refusing samples on {channel}: {e} (further refusals are only counted)"
            );
        }
    }
}

struct Planner {
    core: PlannerCore,
    ports: Ports,
    refusals: Refusals,
    /// The loop's heartbeat for systemd's watchdog (config/systemd/hopper-planner.service is
    /// Type=notify with WatchdogSec): READY=1 once the ports are open, WATCHDOG=1 only while the
    /// loop goes round (it does at least every [`WAIT`]), STOPPING=1 at the end.
    alive: Arc<Heartbeat>,
    /// Where the estimate is saved, and every how many hops (0: only at the end).
    state_dir: Option<PathBuf>,
    save_every_hops: u64,
}

impl Planner {
    /// Publishes hopper/model after a hop or a reset, and saves the estimate when due.
    fn publish_model(&mut self) -> Result<(), Failure> {
        let Some((update, sample)) = self.core.take_model() else {
            return Ok(());
        };
        if let ModelUpdate::Reset(why) = update {
            eprintln!(
                "hopper-planner: the estimator went back to the config's γ, b1, f1 (reset {}): {why}",
                sample.resets
            );
        }
        self.ports
            .model
            .send_copy(sample)
            .map_err(Failure::runtime_debug("hopper/model: send failed"))?;
        let n = self.save_every_hops;
        if matches!(update, ModelUpdate::Hop { .. }) && n > 0 && sample.hops.is_multiple_of(n) {
            self.save();
        }
        Ok(())
    }

    /// Saves the estimate, when identifying into a state directory; a failure is said, not fatal.
    fn save(&self) {
        let (Some(dir), Some(est)) = (&self.state_dir, self.core.model().estimate()) else {
            return;
        };
        if let Err(e) = persist::save(dir, est, persist::now_unix_s()) {
            eprintln!("hopper-planner: {e}");
        }
    }

    fn publish(&mut self, outcome: Outcome) -> Result<(), Failure> {
        let Outcome::Publish { error } = outcome else {
            return Ok(());
        };
        if let Some(e) = error {
            eprintln!("hopper-planner: no plan, publishing Invalid: {e}");
        }
        let sample = self
            .ports
            .plan
            .loan_uninit()
            .map_err(Failure::runtime_debug("hopper/plan: loan failed"))?;
        sample
            .write_payload(*self.core.plan())
            .send()
            .map_err(Failure::runtime_debug("hopper/plan: send failed"))?;
        self.core.published(now_ns()?);
        Ok(())
    }

    fn drain_events(&mut self) -> Result<(), Failure> {
        loop {
            let Some(event) = receive(&self.ports.events, "hopper/events")? else {
                return Ok(());
            };
            match self.core.on_event(&event, now_ns()?) {
                Ok(outcome) => self.publish(outcome)?,
                Err(e) => self.refusals.report(services::EVENTS, &e),
            }
        }
    }

    /// Takes every queued state sample. After a wake-up by hopperd's notification (`woken`) the
    /// newest one was published just before it, so its age is the publish → receive latency.
    fn drain_state(&mut self, woken: bool) -> Result<(), Failure> {
        let mut held: Option<StateSample> = None;
        loop {
            let next = receive(&self.ports.state, "hopper/state")?;
            if let Some(s) = held.take() {
                let newest = woken && next.is_none();
                match self.core.on_state(&s, now_ns()?, newest) {
                    Ok(outcome) => self.publish(outcome)?,
                    Err(e) => self.refusals.report(services::STATE, &e),
                }
                self.publish_model()?;
            }
            match next {
                Some(s) => held = Some(s),
                None => return Ok(()),
            }
        }
    }

    fn run(&mut self) -> Result<(), Failure> {
        self.alive.start();
        let mut woken = false;
        while !signals::stop_requested() {
            self.alive.beat();
            self.drain_events()?;
            self.drain_state(woken)?;
            self.drain_events()?;
            // A signal interrupts the wait: the loop condition then ends the run.
            woken = matches!(self.ports.wake.timed_wait(|_| {}, WAIT), Ok(n) if n > 0);
        }
        Ok(())
    }
}

/// Whether the apex trim and the foot sink are learned: the trim unless told otherwise, never
/// on the planar robot; the sink unless told otherwise only where the trim is off
/// (control::footing::sink_learned).
fn learned_corrections(args: &Args, planar: bool) -> (bool, bool) {
    let trim = args.trim_apex == OnOff::On && !planar;
    (trim, sink_learned(args.learn_sink.choice(), trim))
}

/// The apex trim's parameters: beside the identification a shorter memory, since each rebuilt
/// model misses by its own amount (control::apex_trim::TrimParams::identifying).
fn trim_params(identify: bool) -> TrimParams {
    if identify {
        TrimParams::DEFAULT.identifying()
    } else {
        TrimParams::DEFAULT
    }
}

fn run(args: &Args) -> Result<(), Failure> {
    let cfg =
        PlannerConfig::load(args.config.as_deref()).map_err(|e| Failure::Input(e.to_string()))?;
    let identify = args.identify == OnOff::On;
    let state_dir = persist::state_dir(args.state_dir.as_deref());
    let (belief, said) = persist::load_belief(&cfg.model.model, state_dir.as_deref());
    eprintln!("hopper-planner: {said}");
    let (trim, sink) = learned_corrections(args, cfg.model.planar.is_some());
    let footing = sink
        .then(|| Footing::new(PadSink::DEFAULT_WEIGHT))
        .transpose()
        .map_err(|e| Failure::Input(e.to_string()))?;
    let trimming = trim
        .then(|| Trimming::new(trim_params(identify), cfg.model.model.l0_m))
        .transpose()
        .map_err(|e| Failure::Input(e.to_string()))?;
    let core = PlannerCore::with_belief_and_lead(
        &cfg,
        &belief,
        identify,
        args.current_lead_ms * 1e-3,
        args.pll_bandwidth_rad_per_s,
    )
    .map_err(|e| Failure::Input(e.to_string()))?
    .with_footing(footing)
    .with_trimming(trimming);
    signals::install().map_err(Failure::Runtime)?;
    args.helper.enter_fifo()?;
    let ports = open_ports()?;
    eprintln!(
        "hopper-planner: planning on {} (period {} s, current {}..{} A), identification {}, \
         foot sink {}, apex trim {}",
        services::name(services::PLAN),
        cfg.period_s,
        core.limits().u_min_a,
        core.limits().u_max_a,
        if identify { "on" } else { "off" },
        if sink { "learned" } else { "not learned" },
        if trim { "learned" } else { "off" },
    );
    let alive = Arc::new(Heartbeat::default());
    let watchdog = watchdog::spawn(Arc::clone(&alive));
    let mut planner = Planner {
        core,
        ports,
        refusals: Refusals::default(),
        alive: Arc::clone(&alive),
        state_dir,
        save_every_hops: args.save_every_hops,
    };
    let outcome = planner.run();
    planner.save();
    alive.finish();
    if let Some(w) = watchdog {
        let _ = w.join();
    }
    let stats = planner.core.stats();
    eprintln!("{}", stats.summary_line());
    if args.helper.stats_json {
        println!("{}", stats.to_json());
    }
    outcome
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use clap::Parser;

    #[test]
    fn the_current_lead_defaults_to_the_constant_and_bad_values_are_refused() {
        let a = Args::try_parse_from(["hopper-planner"]).unwrap();
        assert_eq!(a.current_lead_ms, CURRENT_LEAD_S * 1e3);
        let a = Args::try_parse_from(["hopper-planner", "--current-lead-ms", "0.8"]).unwrap();
        assert_eq!(a.current_lead_ms, 0.8);
        for bad in ["-0.1", "1.5", "NaN", "inf", "soon"] {
            let arg = format!("--current-lead-ms={bad}");
            let e = Args::try_parse_from(["hopper-planner", arg.as_str()]).unwrap_err();
            assert!(e.to_string().contains("current lead"), "{bad}: {e}");
        }
    }

    #[test]
    fn the_pll_bandwidth_defaults_to_odrives_and_bad_values_are_refused() {
        let a = Args::try_parse_from(["hopper-planner"]).unwrap();
        assert_eq!(a.pll_bandwidth_rad_per_s, PLL_BANDWIDTH_RAD_PER_S);
        assert_eq!(a.pll_bandwidth_rad_per_s, 1000.0);
        let a =
            Args::try_parse_from(["hopper-planner", "--pll-bandwidth-rad-per-s", "2000"]).unwrap();
        assert_eq!(a.pll_bandwidth_rad_per_s, 2000.0);
        for bad in ["0", "-5", "NaN", "inf", "fast"] {
            let arg = format!("--pll-bandwidth-rad-per-s={bad}");
            let e = Args::try_parse_from(["hopper-planner", arg.as_str()]).unwrap_err();
            assert!(
                e.to_string().contains("pll-bandwidth-rad-per-s"),
                "{bad}: {e}"
            );
        }
    }

    #[test]
    fn the_trim_is_on_and_the_sink_only_without_it() {
        let corrections = |argv: &[&str], planar| {
            let a = Args::try_parse_from([&["hopper-planner"], argv].concat()).unwrap();
            learned_corrections(&a, planar)
        };
        assert_eq!(corrections(&[], false), (true, false));
        assert_eq!(corrections(&["--identify", "on"], false), (true, false));
        assert_eq!(corrections(&["--trim-apex", "off"], false), (false, true));
        assert_eq!(corrections(&["--learn-sink", "on"], false), (true, true));
        assert_eq!(corrections(&["--learn-sink", "off"], false), (true, false));
        assert_eq!(corrections(&[], true), (false, true));
        assert!(Args::try_parse_from(["hopper-planner", "--trim-apex", "maybe"]).is_err());
    }

    #[test]
    fn beside_the_identification_the_trim_forgets_faster() {
        // As the in-process study learns (studies::identify), so the stack matches it.
        assert_eq!(trim_params(false), TrimParams::DEFAULT);
        assert_eq!(trim_params(true), TrimParams::DEFAULT.identifying());
        assert!(trim_params(true).forgetting < trim_params(false).forgetting);
    }
}
