//! The closed loop the apex and robustness studies run, as `plant_sim::closed_loop` builds it:
//! the numeric plant with the true parameters at its own fine step, the controller (believing its
//! own parameters) sampled every control period with zero-order hold, over an apex schedule on
//! seeded terrain; and the metrics of docs/hopper-model.md §5 (`RunResult::ae_pct`, `RunResult::sse`).
//!
//! The controller sees touchdown at the first sample in stance and plans from the state measured
//! there (full state estimation, as in the paper); the reference time starts at that sample.

use crate::schedule::Schedule;
use crate::{Common, StudyError};
use control::HopperConfig;
use control::ModelParams;
use control::apex_trim::TrimParams;
use control::controller::{Controller, ControllerError, ControllerKind};
use control::current_loop::CurrentLoopUse;
use control::efl::EflOrder;
use control::footing::{PadSink, sink_learned};
use control::observer::{ObserverParams, SHIPPED_PREDICT_AHEAD_S};
use control::observer_noise::{ASSUMED_PROCESS_NOISE_M_PER_S2, ChannelNoise, SensorNoise};
use control::receding::FfHorizon;
use plant_sim::Terrain;
pub use plant_sim::closed_loop::RunResult;
use plant_sim::closed_loop::{Detection, LoopSettings, Replan, run_apex_schedule};
use plant_sim::realism::{Profile, Realism};
use std::path::{Path, PathBuf};

/// What a closed-loop run on the apex schedule needs: `apex` and `robustness` share it.
#[derive(Debug, Clone)]
pub struct ScheduleRun {
    pub controller: ControllerKind,
    /// Apex schedule (TOML); `None`: the built-in copy of config/study-apex.toml.
    pub schedule: Option<PathBuf>,
    /// Terrain seed; `None`: the config's sim.seed.
    pub seed: Option<u64>,
    /// Add the L⁗_ref feed-forward term to the EFL law (the paper leaves it out).
    pub efl_jounce_ff: bool,
    /// Realism profile: a file like config/realism/robot.toml, or `robot` / `ideal` (the embedded
    /// copies); `None`: `robot` ([`plant_sim::realism::DEFAULT_PROFILE`]).
    pub realism: Option<PathBuf>,
    /// Put the model-based state observer between the readings and the controller, as hopperd
    /// does (`control::observer`; the 1D robot on a realistic profile: see [`observer_for`]).
    pub observer: bool,
    /// How the observer's gains are had: derived from the profile's sensors, or the swept ones.
    pub observer_gains: ObserverGains,
    /// Re-solve the FF during the stance (the receding FF) or not (the paper's one-shot FF).
    pub replan: ReplanChoice,
    /// Learn the foot's sink into a compliant floor and plan on the ground raised by it, as
    /// hopper-planner does (a realistic robot only: see [`sink_weight_for`]); `None`: where the
    /// apex trim is off ([`control::footing::sink_learned`]).
    pub learn_sink: Option<bool>,
    /// Learn what the apexes miss by and aim each stance so that it lands on its target, as
    /// hopper-planner does (a realistic robot only: see [`apex_trim_for`]).
    pub trim_apex: bool,
    /// The EFL's order: the paper's 4, or 5 with the drive's current loop (docs/model.md §5).
    pub efl_order: EflOrder,
    /// The FF plans with the drive's lagged current (docs/model.md §5).
    pub ff_current_loop: bool,
    /// Latency compensation: the observer's state predicted this far ahead, s (0: off;
    /// [`ObserverParams::predict_ahead_s`]).
    pub predict_ahead_s: f64,
    pub common: Common,
}

/// Whether the FF is re-solved during the stance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ReplanChoice {
    /// This for the controllers with an FF current (FF, FF+EFL).
    Always(Replan),
    /// This receding FF for the FF alone, the one-shot FF under the EFL: the EFL corrects the
    /// stance itself, and re-basing its reference at every re-solve throws that correction away
    /// (docs/realism.md, "The receding FF").
    Auto(Replan),
}

impl ReplanChoice {
    /// What `kind` runs with. The EFL alone has no FF current and always tracks the touchdown
    /// plan: the paper's law has no L⁗_ref term, so a reference re-based every few ms leaves
    /// it tracking the jounce it never feeds forward (the hopper climbs without bound).
    pub fn for_kind(self, kind: ControllerKind) -> Replan {
        let (horizon, r) = match self {
            ReplanChoice::Always(Replan::Off) => (FfHorizon::OneShot, Replan::Off),
            ReplanChoice::Always(r) => (FfHorizon::Receding, r),
            ReplanChoice::Auto(r) => (FfHorizon::Auto, r),
        };
        if horizon.recedes_for(kind) {
            r
        } else {
            Replan::Off
        }
    }
}

/// Everything one run needs.
#[derive(Debug, Clone, Copy)]
pub struct LoopSetup {
    /// The plant's (true) parameters, limits, EFL gains and control period.
    pub cfg: HopperConfig,
    /// The parameters the controller believes.
    pub believed: ModelParams,
    pub kind: ControllerKind,
    pub jounce_ff: bool,
    pub seed: u64,
    /// The robot's effects beyond its model (nominal values of the profile).
    pub realism: Realism,
    /// The state observer between the readings and the controller, if any.
    pub observer: Option<ObserverParams>,
    /// The one-shot FF of the paper, or the receding FF re-solved during the stance.
    pub replan: ReplanChoice,
    /// The weight of the learned foot sink ([`control::footing::PadSink`]), if it is learned.
    pub sink_weight: Option<f64>,
    /// The apex trim ([`control::apex_trim::ApexTrim`]), if the misses are learned.
    pub apex_trim: Option<TrimParams>,
    /// Which controller parts model the drive's current loop, and its believed bandwidth.
    pub current_loop: CurrentLoopUse,
}

impl LoopSetup {
    /// `kind` believing `cfg`'s own model, on the idealised robot, terrain seed `seed`.
    pub fn exact(cfg: HopperConfig, kind: ControllerKind, seed: u64) -> LoopSetup {
        LoopSetup {
            cfg,
            believed: cfg.model,
            kind,
            jounce_ff: false,
            seed,
            realism: Realism::IDEAL,
            observer: None,
            replan: ReplanChoice::Always(Replan::Off),
            sink_weight: None,
            apex_trim: None,
            current_loop: CurrentLoopUse::NONE,
        }
    }

    /// The controller of this setup: `kind` on `believed` with the current-loop measures.
    pub fn controller(
        &self,
        kind: ControllerKind,
        believed: &ModelParams,
    ) -> Result<Controller, StudyError> {
        let cfg = &self.cfg;
        Controller::new(kind, believed, cfg.limits, &cfg.efl, self.jounce_ff)
            .and_then(|c| c.with_current_loop(&cfg.efl, &self.current_loop))
            .map_err(|e: ControllerError| StudyError::Input(format!("controller: {e}")))
    }

    /// The setup and schedule an apex or robustness study asks for, controller believing the
    /// true parameters (the robustness grid then changes `believed`).
    pub fn from_options(
        args: &ScheduleRun,
        cfg: HopperConfig,
    ) -> Result<(LoopSetup, Schedule), StudyError> {
        let schedule = Schedule::load(
            args.schedule.as_deref(),
            cfg.model.l0_m,
            cfg.sim.terrain_amplitude_m,
        )?;
        let realism = load_realism(args.realism.as_deref())?;
        let setup = LoopSetup {
            cfg,
            believed: cfg.model,
            kind: args.controller,
            jounce_ff: args.efl_jounce_ff,
            seed: args.seed.unwrap_or(cfg.sim.seed),
            realism,
            observer: observer_for(
                &realism,
                cfg.sim.control_period_s,
                args.observer.then_some(args.observer_gains),
            )?
            .map(|o| ObserverParams {
                predict_ahead_s: args.predict_ahead_s,
                ..o
            }),
            replan: replan_for(&realism, args.replan),
            sink_weight: sink_weight_for(&realism, sink_learned(args.learn_sink, args.trim_apex)),
            apex_trim: apex_trim_for(&realism, args.trim_apex),
            current_loop: CurrentLoopUse {
                omega_c_rad_per_s: believed_current_bandwidth_rad_per_s(&realism),
                ff: args.ff_current_loop,
                efl_order: args.efl_order,
            },
        };
        Ok((setup, schedule))
    }
}

/// The drive's current-loop bandwidth the controller (and its observer) believes on `realism`:
/// the profile's own (`drive.current_bandwidth_rad_per_s`, its nominal value: what a robot whose
/// drives were calibrated would know; config/hopperd.toml's `[observer]` gives the same for
/// robot.toml) when the robot has a current loop (its `[drive]` on), none (infinite) on a robot
/// whose drive makes the command at once.
pub fn believed_current_bandwidth_rad_per_s(realism: &Realism) -> f64 {
    if realism.drive.enabled {
        realism.drive.current_bandwidth_rad_per_s
    } else {
        f64::INFINITY
    }
}

/// How the loop of `setup` runs `schedule`: its control period, the schedule's start apex, the
/// seeded terrain, the robot's realism, touchdown detected as hopperd does on it, the observer.
pub fn loop_settings(setup: &LoopSetup, schedule: &Schedule) -> Result<LoopSettings, StudyError> {
    let cfg = &setup.cfg;
    let terrain = Terrain::new(setup.seed, cfg.sim.terrain_amplitude_m)
        .map_err(|e| StudyError::Input(format!("terrain: {e}")))?;
    Ok(LoopSettings {
        control_period_s: cfg.sim.control_period_s,
        start_apex_m: schedule.initial_apex_m,
        terrain,
        realism: setup.realism,
        detection: detection(&setup.realism),
        observer: setup.observer,
        replan: setup.replan.for_kind(setup.kind),
        sink_weight: setup.sink_weight,
        apex_trim: setup.apex_trim,
    })
}

/// How a study's observer gets its gains.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ObserverGains {
    /// Each channel's steady-state Kalman gain ([`control::observer_noise`]) from the profile's
    /// `[sensing]` (its counts and noise; exact readings with sensing off) and the control
    /// period, with this process noise, m/s².
    Derived { process_noise_m_per_s2: f64 },
    /// The swept gains of [`ObserverParams::DEFAULT`] on every channel.
    Swept,
}

impl ObserverGains {
    /// What the studies use unless told otherwise, as config/hopperd.toml's `[observer]` does (a
    /// test checks that they agree): the swept gains, which measured a little better than the
    /// derived ones on robot.toml (docs/realism.md, "The observer's gains from the sensors").
    pub const SHIPPED: ObserverGains = ObserverGains::Swept;

    /// The derived gains with the assumed process noise
    /// ([`ASSUMED_PROCESS_NOISE_M_PER_S2`]).
    pub const DERIVED: ObserverGains = ObserverGains::Derived {
        process_noise_m_per_s2: ASSUMED_PROCESS_NOISE_M_PER_S2,
    };
}

/// The sensors of `realism` as the observer's gains are derived from them: each encoder's count
/// and noise (the carriage, the rod, the boom's height), none when its sensing is off (the
/// readings are the state), with the process noise `process_noise_m_per_s2`.
pub fn sensor_noise(realism: &Realism, process_noise_m_per_s2: f64) -> SensorNoise {
    let s = &realism.sensing;
    let channel = |count_m: f64, noise_m: f64| match s.enabled {
        true => ChannelNoise { count_m, noise_m },
        false => ChannelNoise {
            count_m: 0.0,
            noise_m: 0.0,
        },
    };
    SensorNoise {
        carriage: channel(s.carriage_count_m, s.carriage_noise_m),
        leg: channel(s.leg_count_m, s.leg_noise_m),
        hip: channel(s.body_count_m, s.body_noise_m),
        process_noise_m_per_s2,
    }
}

/// The observer a run on `realism` at `control_period_s` gets with `gains` (`None`: switched
/// off): on a realistic robot the gains as `gains` says, the drive's current loop at
/// [`believed_current_bandwidth_rad_per_s`]; none on the idealised robot, whose readings are its
/// state (the paper's figures stay exact). An error if the derivation refuses the profile's
/// sensors or the process noise.
pub fn observer_for(
    realism: &Realism,
    control_period_s: f64,
    gains: Option<ObserverGains>,
) -> Result<Option<ObserverParams>, StudyError> {
    let Some(gains) = gains.filter(|_| !realism.is_ideal()) else {
        return Ok(None);
    };
    let bandwidth = believed_current_bandwidth_rad_per_s(realism);
    let params = match gains {
        ObserverGains::Swept => ObserverParams {
            current_bandwidth_rad_per_s: bandwidth,
            ..ObserverParams::DEFAULT
        },
        ObserverGains::Derived {
            process_noise_m_per_s2,
        } => sensor_noise(realism, process_noise_m_per_s2)
            .params(control_period_s, bandwidth)
            .map_err(|e| StudyError::Input(format!("observer gains: {e}")))?,
    };
    // The look-ahead hopperd.toml ships, whichever the gains.
    Ok(Some(ObserverParams {
        predict_ahead_s: SHIPPED_PREDICT_AHEAD_S,
        ..params
    }))
}

/// What `choice` means on `realism`: `Auto` is the one-shot FF on the idealised robot (the
/// paper's study, its figures bit for bit), else as chosen.
pub fn replan_for(realism: &Realism, choice: ReplanChoice) -> ReplanChoice {
    match choice {
        ReplanChoice::Auto(_) if realism.is_ideal() => ReplanChoice::Always(Replan::Off),
        c => c,
    }
}

/// The learned foot sink a run on `realism` gets unless it is switched off (`wanted` false):
/// hopper-planner's ([`PadSink::DEFAULT_WEIGHT`]) on a realistic robot; none on the idealised
/// one, whose touchdown is detected on the floor itself (the paper's figures stay exact).
pub fn sink_weight_for(realism: &Realism, wanted: bool) -> Option<f64> {
    (wanted && !realism.is_ideal()).then_some(PadSink::DEFAULT_WEIGHT)
}

/// The apex trim a run on `realism` gets unless it is switched off (`wanted` false):
/// hopper-planner's ([`TrimParams::DEFAULT`]) on a realistic robot; none on the idealised one,
/// where the FF is exact and there is nothing to learn (the paper's figures stay exact).
pub fn apex_trim_for(realism: &Realism, wanted: bool) -> Option<TrimParams> {
    (wanted && !realism.is_ideal()).then_some(TrimParams::DEFAULT)
}

/// The nominal robot of the realism profile `path` names ([`Profile::named`]; the robot as it is
/// without one).
pub fn load_realism(path: Option<&Path>) -> Result<Realism, StudyError> {
    Profile::nominal_at(path).map_err(|e| StudyError::Input(e.to_string()))
}

/// How the controller knows touchdown: the plant's events on the idealised robot (the paper's
/// study), and on a realistic one as hopperd does, from the measured compression with the
/// thresholds of the embedded config/hopperd.toml, so that the study and the stack agree.
pub fn detection(realism: &Realism) -> Detection {
    if realism.is_ideal() {
        return Detection::PlantEvents;
    }
    Detection::Compression {
        touchdown_m: HOPPERD_TOUCHDOWN_COMPRESSION_M,
        liftoff_m: HOPPERD_LIFTOFF_COMPRESSION_M,
    }
}

/// config/hopperd.toml's `phase.touchdown_compression_m` and `phase.liftoff_compression_m`
/// (a test checks that they are the file's).
pub const HOPPERD_TOUCHDOWN_COMPRESSION_M: f64 = 0.002;
pub const HOPPERD_LIFTOFF_COMPRESSION_M: f64 = 0.0005;

/// Runs the whole schedule and returns one record per apex. A run in which the hopper stops
/// hopping is not an error: its remaining hops count as reaching only ground + L0.
pub fn run(setup: &LoopSetup, schedule: &Schedule) -> Result<RunResult, StudyError> {
    let cfg = &setup.cfg;
    let controller = setup.controller(setup.kind, &setup.believed)?;
    let settings = loop_settings(setup, schedule)?;
    run_apex_schedule(cfg, &controller, &schedule.apex_m, &settings)
        .map_err(|e| StudyError::Runtime(e.to_string()))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report
mod tests {
    use super::*;

    #[test]
    fn ff_with_true_parameters_tracks_a_short_schedule_closely() {
        let cfg = HopperConfig::HOPPER_C;
        let setup = LoopSetup::exact(cfg, ControllerKind::Ff, 3);
        let schedule = Schedule {
            initial_apex_m: 0.634,
            apex_m: vec![0.66, 0.70, 0.68],
        };
        let r = run(&setup, &schedule).unwrap();
        assert_eq!(r.hops.len(), 3);
        assert_eq!(r.stalled_at, None);
        for h in &r.hops {
            assert!(h.ground_m.abs() <= cfg.sim.terrain_amplitude_m);
            assert!((h.achieved_apex_m - h.desired_apex_m).abs() < 1e-3, "{h:?}");
        }
    }

    #[test]
    fn auto_re_solves_the_ff_alone_and_nothing_re_solves_the_efl_alone() {
        let r = Replan::Receding(control::receding::Receding::default());
        let auto = ReplanChoice::Auto(r);
        assert_eq!(auto.for_kind(ControllerKind::Ff), r);
        assert_eq!(auto.for_kind(ControllerKind::FfEfl), Replan::Off);
        assert_eq!(auto.for_kind(ControllerKind::Efl), Replan::Off);
        let always = ReplanChoice::Always(r);
        assert_eq!(always.for_kind(ControllerKind::FfEfl), r);
        assert_eq!(always.for_kind(ControllerKind::Efl), Replan::Off);
    }

    #[test]
    fn auto_is_the_papers_one_shot_ff_on_the_idealised_robot() {
        let r = Replan::Receding(control::receding::Receding::default());
        let robot = Profile::robot().nominal();
        assert_eq!(
            replan_for(&Realism::IDEAL, ReplanChoice::Auto(r)),
            ReplanChoice::Always(Replan::Off)
        );
        assert_eq!(
            replan_for(&robot, ReplanChoice::Auto(r)),
            ReplanChoice::Auto(r)
        );
        let always = ReplanChoice::Always(r);
        assert_eq!(replan_for(&Realism::IDEAL, always), always);
    }

    #[test]
    fn the_idealised_robot_learns_no_sink_and_a_realistic_one_does_unless_told() {
        let robot = Profile::robot().nominal();
        assert_eq!(sink_weight_for(&Realism::IDEAL, true), None);
        assert_eq!(sink_weight_for(&robot, true), Some(PadSink::DEFAULT_WEIGHT));
        assert_eq!(sink_weight_for(&robot, false), None);
    }

    #[test]
    fn the_observer_takes_its_gains_from_the_profiles_sensors() {
        let robot = Profile::robot().nominal();
        let derived = Some(ObserverGains::DERIVED);
        let dt_s = HopperConfig::HOPPER_C.sim.control_period_s;
        let on_robot = observer_for(&robot, dt_s, derived).unwrap().unwrap();
        // The rod's encoder with 4 µm counts instead of 1 µm: its channel trusts its readings
        // less, the others keep theirs.
        let mut coarse = robot;
        coarse.sensing.leg_count_m = 4e-6;
        let on_coarse = observer_for(&coarse, dt_s, derived).unwrap().unwrap();
        assert!(on_coarse.leg.position_gain < on_robot.leg.position_gain);
        assert!(on_coarse.leg.rate_gain_per_s < on_robot.leg.rate_gain_per_s);
        assert_eq!(on_coarse.carriage, on_robot.carriage);
        assert_eq!(on_coarse.hip, on_robot.hip);
        // So does additive noise on a reading.
        let mut noisy = robot;
        noisy.sensing.carriage_noise_m = 2e-5;
        let on_noisy = observer_for(&noisy, dt_s, derived).unwrap().unwrap();
        assert!(on_noisy.carriage.position_gain < on_robot.carriage.position_gain);
        // The gains are the Kalman gains of the profile's counts at the control period.
        let q = robot.sensing.leg_count_m;
        let s = ASSUMED_PROCESS_NOISE_M_PER_S2;
        let expected = control::observer_noise::steady_state_gains(q * q / 12.0, s, dt_s);
        assert_eq!(on_robot.leg, expected);
        // A different period, different gains.
        let slower = observer_for(&robot, 2.0 * dt_s, derived).unwrap().unwrap();
        assert_ne!(slower.leg, on_robot.leg);
        // The drive's bandwidth is the profile's.
        let mut drive = robot;
        drive.drive.current_bandwidth_rad_per_s = 1234.0;
        let on_drive = observer_for(&drive, dt_s, derived).unwrap().unwrap();
        assert_eq!(on_drive.current_bandwidth_rad_per_s, 1234.0);
        let swept = observer_for(&drive, dt_s, Some(ObserverGains::Swept))
            .unwrap()
            .unwrap();
        assert_eq!(swept.carriage, ObserverParams::DEFAULT.carriage);
        assert_eq!(swept.current_bandwidth_rad_per_s, 1234.0);
        // None on the idealised robot or when switched off; a bad process noise is an error.
        assert_eq!(observer_for(&Realism::IDEAL, dt_s, derived).unwrap(), None);
        assert_eq!(observer_for(&robot, dt_s, None).unwrap(), None);
        let bad = ObserverGains::Derived {
            process_noise_m_per_s2: -1.0,
        };
        let e = observer_for(&robot, dt_s, Some(bad)).unwrap_err();
        assert!(e.to_string().contains("process_noise_m_per_s2"), "{e}");
    }
}
