//! `config/hopperd.toml`: the daemon's own settings, read by [`config_check`] (the structure from
//! these types' serde impls, then [`DaemonConfig`]'s value rules); every error is one
//! [`ConfigError`] naming file:line, the dotted key and the rule.

use can_driver::BusSpec;
use config_check::rules::{Broken, PHYSICAL_CURRENT_MAX_A, broken, number, require, within};
use config_check::{ConfigError, Rule, Schema, check};
use control::CurrentLimits;
use control::controller::ControllerKind;
use control::receding::{FfHorizon, Receding, RecedingCycles};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// The embedded copy of `config/hopperd.toml`.
pub const DEFAULT_HOPPERD_TOML: &str = include_str!("../../config/hopperd.toml");
/// Linux's CPU_SETSIZE: the highest core a cpu_set_t can name, plus one.
pub const MAX_CORES: u32 = 1024;
/// Shortest and longest control periods the loop supports (10 kHz … 100 Hz; config-check's
/// [`config_check::rules::CONTROL_PERIOD_RANGE_S`], shared with the model and CAN configs).
pub const PERIOD_RANGE_S: (f64, f64) = config_check::rules::CONTROL_PERIOD_RANGE_S;
/// The longest controlled landing after `Stop` when the config does not say (s).
pub const DEFAULT_LANDING_TIMEOUT_S: f64 = 15.0;
/// What `safety.landing_timeout_s` may be: 0 (no landing) to a minute.
pub const LANDING_TIMEOUT_RANGE_S: (f64, f64) = (0.0, 60.0);

/// The longest any of the receding FF's durations may be: a stance lasts ≈ 0.06 s.
pub const REPLAN_DURATION_MAX_S: f64 = 1.0;

/// The window error frames are counted over.
pub const ERROR_FRAME_WINDOW_S: f64 = 0.1;

/// Everything in `config/hopperd.toml`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DaemonConfig {
    pub rt: RtSection,
    pub bus: BusSection,
    pub files: FilesSection,
    pub controller: ControllerSection,
    pub phase: PhaseSection,
    pub safety: SafetySection,
    pub observer: ObserverSection,
}

#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RtSection {
    pub core: u32,
    pub priority: u32,
    pub period_s: f64,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BusSection {
    pub spec: String,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FilesSection {
    pub model_config: PathBuf,
    pub can_config: PathBuf,
    /// The robot's calibration (`hopper calibrate` writes it): the encoder offsets and signs that
    /// replace the CAN layout's. Optional; hopperd arms a real bus only with one.
    #[serde(default)]
    pub calibration: Option<PathBuf>,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerSection {
    /// `ff`, `efl` or `ffefl`.
    pub kind: ControllerKind,
    pub initial_apex_m: f64,
    pub plan_deadline_s: f64,
    /// Stances in a row on the fallback that stop the robot (a `FallbackLimit` fault).
    pub max_fallback_hops: u32,
    /// The EFL's order, 4 (the paper's) or 5 (with the drives' current loop, docs/model.md §5).
    /// Optional (default `control::current_loop::DEFAULT_EFL_ORDER`).
    #[serde(default)]
    pub efl_order: Option<i64>,
    /// The FF plans with the drives' lagged current (docs/model.md §5). Optional (default
    /// `control::current_loop::DEFAULT_FF_CURRENT_LOOP`).
    #[serde(default)]
    pub ff_current_loop: Option<bool>,
    /// How the FF plans a stance: `one-shot`, `receding` (hopper-planner solves it again during
    /// the stance from the samples hopperd marks), or `auto` (receding for `kind = "ff"` only).
    /// Optional (default `auto`); the planar robot is always one-shot.
    #[serde(default)]
    pub ff_horizon: Option<FfHorizon>,
    /// The receding FF's schedule: the first re-solve this long after touchdown, then one every
    /// `replan_every_s` while the plan in force leaves more than `replan_until_remaining_s` of
    /// stance. Optional (defaults `control::receding`: 0.020, 0.005, 0.020 s).
    #[serde(default)]
    pub replan_after_s: Option<f64>,
    #[serde(default)]
    pub replan_every_s: Option<f64>,
    #[serde(default)]
    pub replan_until_remaining_s: Option<f64>,
}

impl ControllerSection {
    /// `efl_order`, or its default (a validated config has 4 or 5).
    pub fn efl_order(&self) -> control::efl::EflOrder {
        self.efl_order
            .and_then(control::efl::EflOrder::from_number)
            .unwrap_or(control::current_loop::DEFAULT_EFL_ORDER)
    }

    /// `ff_current_loop`, or its default.
    pub fn ff_current_loop(&self) -> bool {
        self.ff_current_loop
            .unwrap_or(control::current_loop::DEFAULT_FF_CURRENT_LOOP)
    }

    /// `ff_horizon`, or its default.
    pub fn ff_horizon(&self) -> FfHorizon {
        self.ff_horizon.unwrap_or(FfHorizon::Auto)
    }

    /// The receding FF's schedule (the `replan_*_s` keys, or their defaults).
    pub fn receding(&self) -> Receding {
        let d = Receding::default();
        Receding {
            after_s: self.replan_after_s.unwrap_or(d.after_s),
            every_s: self.replan_every_s.unwrap_or(d.every_s),
            until_remaining_s: self.replan_until_remaining_s.unwrap_or(d.until_remaining_s),
        }
    }

    /// The re-solve schedule in control cycles of `period_s` when `kind` recedes under
    /// `ff_horizon`, else None (the one-shot FF).
    pub fn receding_cycles(&self, period_s: f64) -> Option<RecedingCycles> {
        self.ff_horizon()
            .recedes_for(self.kind)
            .then(|| self.receding().in_cycles(period_s))
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhaseSection {
    pub touchdown_compression_m: f64,
    pub liftoff_compression_m: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SafetySection {
    pub stale_encoder_cycles: u32,
    pub la_min_m: f64,
    pub la_max_m: f64,
    pub u_min_a: f64,
    pub u_max_a: f64,
    /// The hip's travel (world frame): estimates outside are implausible.
    pub y_min_m: f64,
    pub y_max_m: f64,
    pub rejected_estimates_max: u32,
    /// In heartbeat periods of the CAN layout.
    pub stale_heartbeat_periods: u32,
    pub closed_loop_timeout_s: f64,
    pub get_error_period_s: f64,
    pub iq_tolerance_a: f64,
    pub iq_mismatch_s: f64,
    pub error_frame_rate_max_hz: f64,
    /// The longest controlled landing after `Stop` before the robot is stopped at once; 0: no
    /// landing (stop at once, as for a fault). Optional (default 15 s).
    #[serde(default)]
    pub landing_timeout_s: Option<f64>,
}

/// The state observer between the drives' estimates and the controller (`control::observer`).
/// Its gains come in one of two forms, exactly one given: the gains themselves
/// (`position_gain`, `rate_gain_per_s`, on every channel), or a description of the robot's
/// sensors (each encoder's count and noise, and the process noise) that each channel's
/// steady-state Kalman gain is derived from (`control::observer_noise`).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObserverSection {
    /// Off: the controller and the planner get the drives' estimates as they come.
    pub enabled: bool,
    /// The gains form: the fraction of a position residual taken each cycle, (0, 1] ...
    #[serde(default)]
    pub position_gain: Option<f64>,
    /// ... and the rate correction per metre of residual, 1/s.
    #[serde(default)]
    pub rate_gain_per_s: Option<f64>,
    /// The sensors form: the carriage's travel per count of its motor encoder, m ...
    #[serde(default)]
    pub carriage_count_m: Option<f64>,
    /// ... the rod's linear encoder's count, m ...
    #[serde(default)]
    pub leg_count_m: Option<f64>,
    /// ... the boom's height encoder's count, m ...
    #[serde(default)]
    pub body_count_m: Option<f64>,
    /// ... the standard deviation of each reading's noise beyond its count, m ...
    #[serde(default)]
    pub carriage_noise_m: Option<f64>,
    #[serde(default)]
    pub leg_noise_m: Option<f64>,
    #[serde(default)]
    pub body_noise_m: Option<f64>,
    /// ... and of the acceleration the observer's model misses, m/s².
    #[serde(default)]
    pub process_noise_m_per_s2: Option<f64>,
    /// The drives' current loop bandwidth the prediction assumes.
    pub current_bandwidth_rad_per_s: f64,
    /// A position residual above this is the observer losing the robot: a fault while armed.
    pub innovation_max_m: f64,
    /// Latency compensation: the controller gets the state predicted this far ahead, s
    /// (`control::observer::ObserverParams::predict_ahead_s`). Optional (default 0: off).
    #[serde(default)]
    pub predict_ahead_s: Option<f64>,
}

/// The keys of `[observer]`'s gains form.
pub const OBSERVER_GAIN_KEYS: [&str; 2] = ["position_gain", "rate_gain_per_s"];
/// The keys of `[observer]`'s sensors form.
pub const OBSERVER_SENSOR_KEYS: [&str; 7] = [
    "carriage_count_m",
    "leg_count_m",
    "body_count_m",
    "carriage_noise_m",
    "leg_noise_m",
    "body_noise_m",
    "process_noise_m_per_s2",
];

/// How `[observer]` gives the observer's gains.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ObserverGainsForm {
    /// The same fixed gains on every channel.
    Gains(control::observer::ChannelGains),
    /// Each channel's derived from the sensors.
    Sensors(control::observer_noise::SensorNoise),
}

impl ObserverSection {
    fn gain_values(&self) -> [Option<f64>; 2] {
        [self.position_gain, self.rate_gain_per_s]
    }

    fn sensor_values(&self) -> [Option<f64>; 7] {
        [
            self.carriage_count_m,
            self.leg_count_m,
            self.body_count_m,
            self.carriage_noise_m,
            self.leg_noise_m,
            self.body_noise_m,
            self.process_noise_m_per_s2,
        ]
    }

    /// The form the section gives its gains in: exactly one of the two, complete; else the
    /// dotted key at fault and why.
    pub fn gains_form(&self) -> Result<ObserverGainsForm, Broken> {
        let key = |k: &str| format!("observer.{k}");
        let given = |keys: &[&'static str], values: &[Option<f64>]| {
            keys.iter()
                .zip(values)
                .find(|(_, v)| v.is_some())
                .map(|(k, _)| *k)
        };
        let missing = |keys: &[&'static str], values: &[Option<f64>]| {
            keys.iter()
                .zip(values)
                .find(|(_, v)| v.is_none())
                .map(|(k, _)| *k)
        };
        let (g, n) = (self.gain_values(), self.sensor_values());
        match (
            given(&OBSERVER_GAIN_KEYS, &g),
            given(&OBSERVER_SENSOR_KEYS, &n),
        ) {
            (Some(gain), Some(sensor)) => Err(broken(
                &key(sensor),
                format!(
                    "give the gains (position_gain, rate_gain_per_s) or the sensors \
                     ({}), not both: `{gain}` is given too",
                    OBSERVER_SENSOR_KEYS.join(", ")
                ),
            )),
            (None, None) => Err(broken(
                "observer",
                format!(
                    "needs its gains (position_gain, rate_gain_per_s) or its sensors ({})",
                    OBSERVER_SENSOR_KEYS.join(", ")
                ),
            )),
            (Some(_), None) => match missing(&OBSERVER_GAIN_KEYS, &g) {
                Some(k) => Err(broken(
                    &key(k),
                    "is missing: the gains form needs position_gain and rate_gain_per_s".into(),
                )),
                None => Ok(ObserverGainsForm::Gains(control::observer::ChannelGains {
                    position_gain: self.position_gain.unwrap_or_default(),
                    rate_gain_per_s: self.rate_gain_per_s.unwrap_or_default(),
                })),
            },
            (None, Some(_)) => match missing(&OBSERVER_SENSOR_KEYS, &n) {
                Some(k) => Err(broken(
                    &key(k),
                    format!(
                        "is missing: the sensors form needs all of {}",
                        OBSERVER_SENSOR_KEYS.join(", ")
                    ),
                )),
                None => {
                    let [cq, lq, bq, cn, ln, bn, pn] = n.map(Option::unwrap_or_default);
                    let ch = |count_m, noise_m| control::observer_noise::ChannelNoise {
                        count_m,
                        noise_m,
                    };
                    Ok(ObserverGainsForm::Sensors(
                        control::observer_noise::SensorNoise {
                            carriage: ch(cq, cn),
                            leg: ch(lq, ln),
                            hip: ch(bq, bn),
                            process_noise_m_per_s2: pn,
                        },
                    ))
                }
            },
        }
    }

    /// The observer's parameters at the control period `period_s` (a validated config's are
    /// valid).
    pub fn params(
        &self,
        period_s: f64,
    ) -> Result<control::observer::ObserverParams, control::observer::ObserverError> {
        let bw = self.current_bandwidth_rad_per_s;
        let params = match self.gains_form() {
            Ok(ObserverGainsForm::Sensors(noise)) => noise.params(period_s, bw)?,
            Ok(ObserverGainsForm::Gains(gains)) => {
                control::observer::ObserverParams::uniform(gains, bw)
            }
            Err(_) => {
                return Err(control::observer::ObserverError::Param {
                    name: "gains",
                    value: f64::NAN,
                    rule: "given in exactly one form",
                });
            }
        };
        Ok(control::observer::ObserverParams {
            predict_ahead_s: self.predict_ahead_s.unwrap_or(0.0),
            ..params
        })
    }
}

impl DaemonConfig {
    /// The current-loop measures of `[controller]` with the drives' bandwidth of `[observer]`
    /// (`current_bandwidth_rad_per_s`, which the observer's prediction assumes too).
    pub fn current_loop(&self) -> control::current_loop::CurrentLoopUse {
        control::current_loop::CurrentLoopUse {
            omega_c_rad_per_s: self.observer.current_bandwidth_rad_per_s,
            ff: self.controller.ff_current_loop(),
            efl_order: self.controller.efl_order(),
        }
    }

    /// The current-loop measures hopperd's controller has for `model`: [`Self::current_loop`],
    /// but none on the planar robot, whose stance law (`PlanarController`) keeps the paper's
    /// form. One place for hopperd and `hopper replay`, which must build the same controller.
    pub fn current_loop_for(
        &self,
        model: &control::HopperConfig,
    ) -> control::current_loop::CurrentLoopUse {
        match model.planar {
            None => self.current_loop(),
            Some(_) => control::current_loop::CurrentLoopUse::NONE,
        }
    }

    /// Read, parse and validate a file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        check::load_valid(path, &Schema::of::<DaemonConfig>(), Self::rules)
    }

    /// Parse and validate TOML text; `origin` names the file in errors.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, ConfigError> {
        check::parse_valid(text, origin, &Schema::of::<DaemonConfig>(), Self::rules)
    }

    /// The rules between this config (its `text`, named `origin` in errors) and the CAN layout it
    /// names: the current limits within the drive's (`actuator.current_limit_a`), and the
    /// closed-loop timeout at least two of the drives' heartbeat periods.
    pub fn check_with_layout(
        &self,
        text: &str,
        origin: &str,
        can: &can_driver::layout::CanLayout,
    ) -> Result<(), ConfigError> {
        let schema = Schema::of::<DaemonConfig>();
        let broken = self.layout_rules(can).err();
        match broken {
            None => Ok(()),
            Some(b) => Err(check::structure(text, origin, &schema)?.broken(&schema, b)),
        }
    }

    fn layout_rules(&self, can: &can_driver::layout::CanLayout) -> Result<(), Broken> {
        let s = &self.safety;
        let limit = can.actuator.current_limit_a;
        let within_drive = |key: &str, v: f64| {
            require(key, v.abs() <= limit, || {
                format!(
                    "must be within the drive's current limit (the CAN layout's                      actuator.current_limit_a = {limit} A), got {v}"
                )
            })
        };
        within_drive("safety.u_min_a", s.u_min_a)?;
        within_drive("safety.u_max_a", s.u_max_a)?;
        let beat = can.timing.heartbeat_period_s;
        require(
            "safety.closed_loop_timeout_s",
            s.closed_loop_timeout_s >= 2.0 * beat,
            || {
                format!(
                    "must be at least two of the drives' heartbeat periods (the CAN layout's                      timing.heartbeat_period_s = {beat} s), got {} s",
                    s.closed_loop_timeout_s
                )
            },
        )
    }

    /// hopperd's own current limits (`[safety]`); `control::controller::controller_for` narrows
    /// them with the model's.
    pub fn current_limits(&self) -> CurrentLimits {
        CurrentLimits {
            u_min_a: self.safety.u_min_a,
            u_max_a: self.safety.u_max_a,
        }
    }

    /// The bus (validated).
    pub fn bus_spec(&self) -> Result<BusSpec, can_driver::BusError> {
        self.bus.spec.parse()
    }

    /// `files.*` resolved against the directory of the config file at `config_path`.
    pub fn resolve(&self, config_path: &Path, file: &Path) -> PathBuf {
        match config_path.parent() {
            Some(dir) if file.is_relative() => dir.join(file),
            _ => file.to_path_buf(),
        }
    }

    /// Stale-encoder threshold in seconds.
    pub fn stale_encoder_s(&self) -> f64 {
        f64::from(self.safety.stale_encoder_cycles) * self.rt.period_s
    }

    /// `s` seconds in control cycles, rounded up (at least 1).
    pub fn cycles(&self, s: f64) -> u32 {
        let n = (s / self.rt.period_s - 1e-9).ceil();
        if n.is_finite() && n >= 1.0 {
            n.min(f64::from(u32::MAX)) as u32
        } else {
            1
        }
    }

    /// Every value rule; the first broken one.
    fn rules(&self) -> Result<(), Broken> {
        self.rt_rules()?;
        if let Err(e) = self.bus.spec.parse::<BusSpec>() {
            return Err(broken("bus.spec", e.to_string()));
        }
        let calibration = self.files.calibration.as_ref();
        for (key, p) in [
            ("files.model_config", &self.files.model_config),
            ("files.can_config", &self.files.can_config),
        ]
        .into_iter()
        .chain(calibration.map(|p| ("files.calibration", p)))
        {
            require(key, !p.as_os_str().is_empty(), || {
                "must name a file, got an empty path".to_string()
            })?;
        }
        self.controller_rules()?;
        self.phase_rules()?;
        self.safety_rules()?;
        self.observer_rules()
    }

    fn observer_rules(&self) -> Result<(), Broken> {
        let o = &self.observer;
        match o.gains_form()? {
            ObserverGainsForm::Gains(g) => {
                number("observer.position_gain", g.position_gain, Rule::Positive)?;
                require("observer.position_gain", g.position_gain <= 1.0, || {
                    format!("must be in (0, 1], got {}", g.position_gain)
                })?;
                number(
                    "observer.rate_gain_per_s",
                    g.rate_gain_per_s,
                    Rule::NonNegative,
                )?;
            }
            ObserverGainsForm::Sensors(_) => {
                for (k, v) in OBSERVER_SENSOR_KEYS.iter().zip(o.sensor_values()) {
                    let rule = match *k {
                        "process_noise_m_per_s2" => Rule::Positive,
                        _ => Rule::NonNegative,
                    };
                    number(&format!("observer.{k}"), v.unwrap_or_default(), rule)?;
                }
            }
        }
        number(
            "observer.current_bandwidth_rad_per_s",
            o.current_bandwidth_rad_per_s,
            Rule::Positive,
        )?;
        number(
            "observer.innovation_max_m",
            o.innovation_max_m,
            Rule::Positive,
        )?;
        if let Some(s) = o.predict_ahead_s {
            number("observer.predict_ahead_s", s, Rule::NonNegative)?;
            let max_s = control::observer::PREDICT_AHEAD_MAX_S;
            within("observer.predict_ahead_s", s, (0.0, max_s), "s")?;
        }
        // What the observer itself refuses (its rules are the ones above: a safety net).
        o.params(self.rt.period_s)
            .map(|_| ())
            .map_err(|e| broken("observer", e.to_string()))
    }

    fn rt_rules(&self) -> Result<(), Broken> {
        let rt = &self.rt;
        require("rt.core", rt.core < MAX_CORES, || {
            format!("must be < {MAX_CORES} (CPU_SETSIZE), got {}", rt.core)
        })?;
        require("rt.priority", (1..=99).contains(&rt.priority), || {
            format!("SCHED_FIFO priorities are 1..=99, got {}", rt.priority)
        })?;
        number("rt.period_s", rt.period_s, Rule::Finite)?;
        let (lo, hi) = PERIOD_RANGE_S;
        require("rt.period_s", (lo..=hi).contains(&rt.period_s), || {
            format!("must be in [{lo}, {hi}] s, got {}", rt.period_s)
        })
    }

    fn controller_rules(&self) -> Result<(), Broken> {
        let c = &self.controller;
        number(
            "controller.initial_apex_m",
            c.initial_apex_m,
            Rule::Positive,
        )?;
        number(
            "controller.plan_deadline_s",
            c.plan_deadline_s,
            Rule::Positive,
        )?;
        require(
            "controller.max_fallback_hops",
            c.max_fallback_hops >= 1,
            || "must be >= 1, got 0".to_string(),
        )?;
        for (key, v) in [
            ("controller.replan_after_s", c.replan_after_s),
            ("controller.replan_every_s", c.replan_every_s),
            (
                "controller.replan_until_remaining_s",
                c.replan_until_remaining_s,
            ),
        ] {
            if let Some(v) = v {
                number(key, v, Rule::NonNegative)?;
                within(key, v, (0.0, REPLAN_DURATION_MAX_S), "s")?;
            }
        }
        if let Some(n) = c.efl_order {
            require(
                "controller.efl_order",
                control::efl::EflOrder::from_number(n).is_some(),
                || format!("must be 4 (the paper's EFL) or 5 (with the current loop), got {n}"),
            )?;
        }
        require(
            "controller.plan_deadline_s",
            c.plan_deadline_s >= self.rt.period_s,
            || {
                format!(
                    "must be at least one control period (rt.period_s = {} s), got {} s",
                    self.rt.period_s, c.plan_deadline_s
                )
            },
        )
    }

    fn phase_rules(&self) -> Result<(), Broken> {
        let p = &self.phase;
        let (td, lo) = (p.touchdown_compression_m, p.liftoff_compression_m);
        number("phase.touchdown_compression_m", td, Rule::Positive)?;
        number("phase.liftoff_compression_m", lo, Rule::Finite)?;
        require(
            "phase.liftoff_compression_m",
            (0.0..td).contains(&lo),
            || {
                format!(
                    "must be in [0, phase.touchdown_compression_m = {td}) for hysteresis, got {lo}"
                )
            },
        )
    }

    fn safety_rules(&self) -> Result<(), Broken> {
        let s = &self.safety;
        require(
            "safety.stale_encoder_cycles",
            s.stale_encoder_cycles >= 1,
            || "must be >= 1, got 0".to_string(),
        )?;
        finite_range(
            ("safety.la_min_m", s.la_min_m),
            ("safety.la_max_m", s.la_max_m),
            true,
        )?;
        number("safety.u_min_a", s.u_min_a, Rule::Finite)?;
        number("safety.u_max_a", s.u_max_a, Rule::Finite)?;
        let i = PHYSICAL_CURRENT_MAX_A;
        within("safety.u_min_a", s.u_min_a, (-i, i), "A")?;
        within("safety.u_max_a", s.u_max_a, (-i, i), "A")?;
        finite_range(
            ("safety.u_min_a", s.u_min_a),
            ("safety.u_max_a", s.u_max_a),
            false,
        )?;
        finite_range(
            ("safety.y_min_m", s.y_min_m),
            ("safety.y_max_m", s.y_max_m),
            true,
        )?;
        for (key, n) in [
            ("safety.rejected_estimates_max", s.rejected_estimates_max),
            ("safety.stale_heartbeat_periods", s.stale_heartbeat_periods),
        ] {
            require(key, n >= 1, || "must be >= 1, got 0".to_string())?;
        }
        let period = self.rt.period_s;
        for (key, v) in [
            ("safety.closed_loop_timeout_s", s.closed_loop_timeout_s),
            ("safety.get_error_period_s", s.get_error_period_s),
            ("safety.iq_mismatch_s", s.iq_mismatch_s),
        ] {
            number(key, v, Rule::Positive)?;
            within(key, v, (period, 10.0), "s")?;
        }
        number("safety.iq_tolerance_a", s.iq_tolerance_a, Rule::Positive)?;
        if let Some(t) = s.landing_timeout_s {
            number("safety.landing_timeout_s", t, Rule::NonNegative)?;
            within("safety.landing_timeout_s", t, LANDING_TIMEOUT_RANGE_S, "s")?;
        }
        number(
            "safety.error_frame_rate_max_hz",
            s.error_frame_rate_max_hz,
            Rule::Positive,
        )
    }

    /// `safety.landing_timeout_s`, or its default.
    pub fn landing_timeout_s(&self) -> f64 {
        self.safety
            .landing_timeout_s
            .unwrap_or(DEFAULT_LANDING_TIMEOUT_S)
    }
}

/// `lo` and `hi` (key, value) finite, and `hi` above `lo` (`strict`) or at least `lo`: the one
/// check of a configured range's two ends.
fn finite_range(lo: (&str, f64), hi: (&str, f64), strict: bool) -> Result<(), Broken> {
    number(lo.0, lo.1, Rule::Finite)?;
    number(hi.0, hi.1, Rule::Finite)?;
    let (ok, op) = if strict {
        (lo.1 < hi.1, ">")
    } else {
        (lo.1 <= hi.1, ">=")
    };
    require(hi.0, ok, || {
        format!("must be {op} {} = {}, got {}", lo.0, lo.1, hi.1)
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)
mod tests {
    use super::*;
    use config_check::ConfigErrorKind as K;

    fn with(from: &str, to: &str) -> Result<DaemonConfig, ConfigError> {
        assert!(
            DEFAULT_HOPPERD_TOML.contains(from),
            "{from:?} not in the default"
        );
        DaemonConfig::from_toml_str(&DEFAULT_HOPPERD_TOML.replacen(from, to, 1), "t.toml")
    }

    /// The key of a value rule's error, checking that the message names file:line and the key.
    fn key_of(r: Result<DaemonConfig, ConfigError>) -> String {
        let e = r.expect_err("a broken rule");
        let text = e.to_string();
        let line = e.line.expect("a line");
        assert!(
            text.starts_with(&format!("t.toml:{line}: `{}`", e.key)),
            "{text}"
        );
        let value_rule = matches!(
            e.kind,
            K::Rule { .. } | K::NotFinite { .. } | K::NotPositive { .. } | K::UnknownChoice { .. }
        );
        assert!(value_rule, "{e:?}");
        e.key.clone()
    }

    #[test]
    fn the_default_is_valid() {
        let c = DaemonConfig::from_toml_str(DEFAULT_HOPPERD_TOML, "d").unwrap();
        assert_eq!(c.controller.kind, ControllerKind::FfEfl);
        assert_eq!(c.rt.period_s, 0.001);
        assert_eq!(
            c.resolve(Path::new("/etc/hopper/hopperd.toml"), &c.files.can_config),
            PathBuf::from("/etc/hopper/can.toml")
        );
        assert_eq!(
            c.resolve(Path::new("x/hopperd.toml"), Path::new("/abs.toml")),
            PathBuf::from("/abs.toml")
        );
    }

    #[test]
    fn observer_rules() {
        for (from, to, key) in [
            (
                "position_gain = 0.8",
                "position_gain = 0.0",
                "observer.position_gain",
            ),
            (
                "position_gain = 0.8",
                "position_gain = 1.5",
                "observer.position_gain",
            ),
            (
                "rate_gain_per_s = 400.0",
                "rate_gain_per_s = nan",
                "observer.rate_gain_per_s",
            ),
            (
                "current_bandwidth_rad_per_s = 1000.0",
                "current_bandwidth_rad_per_s = 0.0",
                "observer.current_bandwidth_rad_per_s",
            ),
            (
                "innovation_max_m = 0.01",
                "innovation_max_m = 0.0",
                "observer.innovation_max_m",
            ),
            (
                "predict_ahead_s = 0.0",
                "predict_ahead_s = 0.02",
                "observer.predict_ahead_s",
            ),
        ] {
            assert_eq!(key_of(with(from, to)), key, "{to}");
        }
        // The look-ahead: the studies' as shipped (off), off when left out; given, it reaches
        // the observer.
        let shipped = DaemonConfig::from_toml_str(DEFAULT_HOPPERD_TOML, "d").unwrap();
        let ahead_s = shipped.observer.params(1e-3).unwrap().predict_ahead_s;
        assert_eq!(ahead_s, control::observer::SHIPPED_PREDICT_AHEAD_S);
        let c = with("predict_ahead_s = 0.0", "#").unwrap();
        assert_eq!(c.observer.params(1e-3).unwrap().predict_ahead_s, 0.0);
        let c = with("predict_ahead_s = 0.0", "predict_ahead_s = 0.00075").unwrap();
        assert_eq!(c.observer.params(1e-3).unwrap().predict_ahead_s, 0.00075);
        let e = with("predict_ahead_s = 0.0", "predict_ahead_s = -0.001").unwrap_err();
        assert_eq!(e.key, "observer.predict_ahead_s");
    }

    /// The shipped file with `[observer]`'s gains replaced by `sensors` (lines of the sensors
    /// form).
    fn with_sensors(sensors: &str) -> Result<DaemonConfig, ConfigError> {
        let text = DEFAULT_HOPPERD_TOML
            .lines()
            .filter(|l| !l.starts_with("position_gain") && !l.starts_with("rate_gain_per_s"))
            .map(|l| match l.starts_with("current_bandwidth_rad_per_s") {
                true => format!("{sensors}\n{l}"),
                false => l.to_string(),
            })
            .collect::<Vec<_>>()
            .join("\n");
        DaemonConfig::from_toml_str(&text, "t.toml")
    }

    /// config/realism/robot.toml's encoders, as the sensors form gives them.
    const ROBOT_SENSORS: &str = "carriage_count_m = 1.220703125e-6\nleg_count_m = 1e-6\n\
        body_count_m = 1e-5\ncarriage_noise_m = 0.0\nleg_noise_m = 0.0\nbody_noise_m = 0.0\n\
        process_noise_m_per_s2 = 2.0";

    #[test]
    fn the_sensors_form_derives_each_channels_gain() {
        use control::observer_noise::{ChannelNoise, SensorNoise};
        let c = with_sensors(ROBOT_SENSORS).unwrap();
        let noise = SensorNoise {
            carriage: ChannelNoise {
                count_m: 1.220703125e-6,
                noise_m: 0.0,
            },
            leg: ChannelNoise {
                count_m: 1e-6,
                noise_m: 0.0,
            },
            hip: ChannelNoise {
                count_m: 1e-5,
                noise_m: 0.0,
            },
            process_noise_m_per_s2: 2.0,
        };
        assert_eq!(
            c.observer.gains_form(),
            Ok(ObserverGainsForm::Sensors(noise))
        );
        let p = c.observer.params(c.rt.period_s).unwrap();
        assert_eq!(p, noise.params(c.rt.period_s, 1000.0).unwrap());
        // The gains form of the shipped file gives its gains on every channel.
        let shipped = DaemonConfig::from_toml_str(DEFAULT_HOPPERD_TOML, "d").unwrap();
        let s = shipped.observer.params(shipped.rt.period_s).unwrap();
        assert_eq!(s.carriage, s.hip);
        assert_ne!(
            p.carriage, p.hip,
            "10 µm on the boom, 1.2 µm on the carriage"
        );
    }

    #[test]
    fn the_observers_gains_come_in_exactly_one_whole_form() {
        // Both forms.
        let both = with(
            "position_gain = 0.8",
            "leg_count_m = 1e-6\nposition_gain = 0.8",
        );
        let e = both.unwrap_err();
        assert_eq!(e.key, "observer.leg_count_m");
        assert!(e.to_string().contains("not both"), "{e}");
        // Neither.
        let e = with_sensors("").unwrap_err();
        assert_eq!(e.key, "observer");
        assert!(e.to_string().contains("needs its gains"), "{e}");
        // Half of one.
        let e = with("rate_gain_per_s = 400.0", "#").unwrap_err();
        assert_eq!(e.key, "observer.rate_gain_per_s");
        assert!(e.to_string().contains("missing"), "{e}");
        let no_process = ROBOT_SENSORS.replace("process_noise_m_per_s2 = 2.0", "");
        let e = with_sensors(&no_process).unwrap_err();
        assert_eq!(e.key, "observer.process_noise_m_per_s2");
        assert!(e.to_string().contains("missing"), "{e}");
        // Bad values, by key.
        for (from, to, key) in [
            (
                "leg_noise_m = 0.0",
                "leg_noise_m = -1e-6",
                "observer.leg_noise_m",
            ),
            (
                "body_count_m = 1e-5",
                "body_count_m = nan",
                "observer.body_count_m",
            ),
            (
                "carriage_count_m = 1.220703125e-6",
                "carriage_count_m = -1e-6",
                "observer.carriage_count_m",
            ),
            (
                "process_noise_m_per_s2 = 2.0",
                "process_noise_m_per_s2 = 0.0",
                "observer.process_noise_m_per_s2",
            ),
            (
                "process_noise_m_per_s2 = 2.0",
                "process_noise_m_per_s2 = inf",
                "observer.process_noise_m_per_s2",
            ),
        ] {
            assert!(ROBOT_SENSORS.contains(from), "{from}");
            let e = with_sensors(&ROBOT_SENSORS.replace(from, to)).unwrap_err();
            assert_eq!(e.key, key, "{to}: {e}");
            assert!(e.line.is_some(), "{e}");
        }
    }

    #[test]
    fn rt_rules() {
        assert_eq!(key_of(with("priority = 80", "priority = 0")), "rt.priority");
        assert_eq!(
            key_of(with("priority = 80", "priority = 100")),
            "rt.priority"
        );
        assert_eq!(key_of(with("core = 1", "core = 1024")), "rt.core");
        assert_eq!(
            key_of(with("period_s = 0.001", "period_s = 0.00001")),
            "rt.period_s"
        );
        assert_eq!(
            key_of(with("period_s = 0.001", "period_s = nan")),
            "rt.period_s"
        );
        // Issue 15: no period slower than 10 ms.
        assert_eq!(
            key_of(with("period_s = 0.001", "period_s = 0.02")),
            "rt.period_s"
        );
        let e = with("priority = 80", "priority = -1").unwrap_err();
        assert!(matches!(e.kind, K::Negative { .. }), "{e:?}");
    }

    #[test]
    fn bus_files_and_controller_rules() {
        for (from, to, key) in [
            ("spec = \"shm:hopper\"", "spec = \"shm:\"", "bus.spec"),
            (
                "can_config = \"can.toml\"",
                "can_config = \"\"",
                "files.can_config",
            ),
            ("kind = \"ffefl\"", "kind = \"pid\"", "controller.kind"),
            (
                "initial_apex_m = 0.634",
                "initial_apex_m = -1.0",
                "controller.initial_apex_m",
            ),
            (
                "plan_deadline_s = 0.002",
                "plan_deadline_s = 0.0005",
                "controller.plan_deadline_s",
            ),
            (
                "max_fallback_hops = 10",
                "max_fallback_hops = 0",
                "controller.max_fallback_hops",
            ),
            ("efl_order = 5", "efl_order = 6", "controller.efl_order"),
        ] {
            assert_eq!(key_of(with(from, to)), key, "{to}");
        }
        // The current-loop measures: optional, the defaults when left out, 4 or 5 and a bool.
        let c = with("efl_order = 5", "efl_order = 4").unwrap();
        assert_eq!(c.controller.efl_order(), control::efl::EflOrder::Four);
        let c = with("efl_order = 5", "#").unwrap();
        assert_eq!(c.controller.efl_order(), control::efl::EflOrder::Five);
        // Left out (the line commented out).
        let c = with("ff_current_loop = false", "#").unwrap();
        assert_eq!(c.controller.ff_current_loop, None);
        assert_eq!(
            c.current_loop().ff,
            control::current_loop::DEFAULT_FF_CURRENT_LOOP
        );
        // The shipped file says what the studies' defaults are.
        let shipped = DaemonConfig::from_toml_str(DEFAULT_HOPPERD_TOML, "hopperd.toml").unwrap();
        assert_eq!(
            (
                shipped.controller.efl_order,
                shipped.controller.ff_current_loop
            ),
            (
                Some(i64::from(control::current_loop::DEFAULT_EFL_ORDER.number())),
                Some(control::current_loop::DEFAULT_FF_CURRENT_LOOP)
            )
        );
        // The receding FF: its schedule as shipped is control::receding's defaults; auto recedes
        // for the FF alone; bad durations and horizons are refused by key.
        assert_eq!(
            shipped.controller.receding(),
            control::receding::Receding::default()
        );
        assert_eq!(shipped.controller.ff_horizon(), FfHorizon::Auto);
        assert_eq!(shipped.controller.receding_cycles(1e-3), None, "ffefl");
        let c = with("kind = \"ffefl\"", "kind = \"ff\"").unwrap();
        let every = c.controller.receding_cycles(1e-3).map(|r| r.every);
        assert_eq!(every, Some(5));
        let c = with("ff_horizon = \"auto\"", "ff_horizon = \"receding\"").unwrap();
        assert!(c.controller.receding_cycles(1e-3).is_some());
        for (from, to, key) in [
            (
                "replan_after_s = 0.020",
                "replan_after_s = 1.5",
                "controller.replan_after_s",
            ),
            (
                "replan_every_s = 0.005",
                "replan_every_s = 2.0",
                "controller.replan_every_s",
            ),
            (
                "replan_until_remaining_s = 0.020",
                "replan_until_remaining_s = nan",
                "controller.replan_until_remaining_s",
            ),
            (
                "ff_horizon = \"auto\"",
                "ff_horizon = \"rolling\"",
                "controller.ff_horizon",
            ),
        ] {
            assert_eq!(key_of(with(from, to)), key, "{to}");
        }
        let e = with("replan_every_s = 0.005", "replan_every_s = -0.001").unwrap_err();
        assert_eq!(e.key, "controller.replan_every_s");
        assert!(matches!(e.kind, K::Negative { .. }), "{e:?}");
        let e = with("ff_current_loop = false", "ff_current_loop = 1").unwrap_err();
        assert_eq!(e.key, "controller.ff_current_loop");
        assert!(matches!(e.kind, K::WrongType { .. }), "{e:?}");
        let e = with("efl_order = 5", "efl_order = 3").unwrap_err();
        assert!(
            e.to_string().contains("must be 4 (the paper's EFL) or 5"),
            "{e}"
        );
        for (name, kind) in [("ff", ControllerKind::Ff), ("efl", ControllerKind::Efl)] {
            let c = with("kind = \"ffefl\"", &format!("kind = \"{name}\"")).unwrap();
            assert_eq!(c.controller.kind, kind);
        }
        // The kind is the one enum, its names checked where the file is read, with a guess.
        let e = with("kind = \"ffefl\"", "kind = \"ffef\"").unwrap_err();
        assert_eq!(
            e.to_string(),
            "t.toml:17: `controller.kind` = \"ffef\": must be one of ff, efl, ffefl; did you mean \"ffefl\"?"
        );
    }

    #[test]
    fn phase_thresholds_need_hysteresis() {
        for (from, to, key) in [
            (
                "liftoff_compression_m = 0.0005",
                "liftoff_compression_m = 0.002",
                "phase.liftoff_compression_m",
            ),
            (
                "liftoff_compression_m = 0.0005",
                "liftoff_compression_m = -0.001",
                "phase.liftoff_compression_m",
            ),
            (
                "touchdown_compression_m = 0.002",
                "touchdown_compression_m = 0.0",
                "phase.touchdown_compression_m",
            ),
        ] {
            assert_eq!(key_of(with(from, to)), key, "{to}");
        }
    }

    #[test]
    fn the_layout_bounds_the_currents_and_the_closed_loop_timeout() {
        let text = DEFAULT_HOPPERD_TOML;
        let c = DaemonConfig::from_toml_str(text, "t.toml").unwrap();
        let mut can = can_driver::layout::CanLayout::embedded().unwrap();
        c.check_with_layout(text, "t.toml", &can).unwrap();
        can.actuator.current_limit_a = 15.0;
        let e = c.check_with_layout(text, "t.toml", &can).unwrap_err();
        assert_eq!(e.key, "safety.u_max_a");
        assert!(
            e.to_string().contains("actuator.current_limit_a = 15 A"),
            "{e}"
        );
        assert!(e.to_string().starts_with("t.toml:"), "{e}");
        let mut can = can_driver::layout::CanLayout::embedded().unwrap();
        can.timing.heartbeat_period_s = 0.1;
        let e = c.check_with_layout(text, "t.toml", &can).unwrap_err();
        assert_eq!(e.key, "safety.closed_loop_timeout_s");
    }

    #[test]
    #[rustfmt::skip] // one rule a line
    fn safety_rules() {
        for (from, to, key) in [
            (
                "stale_encoder_cycles = 5",
                "stale_encoder_cycles = 0",
                "safety.stale_encoder_cycles",
            ),
            ("la_max_m = 0.105", "la_max_m = -0.01", "safety.la_max_m"),
            ("la_min_m = -0.005", "la_min_m = inf", "safety.la_min_m"),
            ("u_max_a = 20.0", "u_max_a = -1.0", "safety.u_max_a"),
            ("u_min_a = 0.0", "u_min_a = nan", "safety.u_min_a"),
            // Issue 15: physical bounds, and the supervision's own limits.
            ("u_max_a = 20.0", "u_max_a = 1e12", "safety.u_max_a"),
            ("y_max_m = 3.0", "y_max_m = -1.0", "safety.y_max_m"),
            ("rejected_estimates_max = 3", "rejected_estimates_max = 0", "safety.rejected_estimates_max"),
            ("stale_heartbeat_periods = 3", "stale_heartbeat_periods = 0", "safety.stale_heartbeat_periods"),
            ("closed_loop_timeout_s = 0.1", "closed_loop_timeout_s = 0.0", "safety.closed_loop_timeout_s"),
            ("get_error_period_s = 0.1", "get_error_period_s = 60.0", "safety.get_error_period_s"),
            ("iq_tolerance_a = 3.0", "iq_tolerance_a = -3.0", "safety.iq_tolerance_a"),
            ("iq_mismatch_s = 0.05", "iq_mismatch_s = 0.0001", "safety.iq_mismatch_s"),
            ("error_frame_rate_max_hz = 100.0", "error_frame_rate_max_hz = nan", "safety.error_frame_rate_max_hz"),
            ("landing_timeout_s = 15.0", "landing_timeout_s = nan", "safety.landing_timeout_s"),
            ("landing_timeout_s = 15.0", "landing_timeout_s = 600.0", "safety.landing_timeout_s"),
        ] {
            assert_eq!(key_of(with(from, to)), key, "{to}");
        }
    }

    #[test]
    fn unknown_and_missing_keys_name_the_file_line_and_key() {
        let e = with("core = 1", "core = 1\ncores = 2").unwrap_err();
        assert_eq!(
            e.to_string(),
            "t.toml:6: unknown key `rt.cores`; did you mean `rt.core`?"
        );
        let e = with("period_s = 0.001", "period_ms = 1").unwrap_err();
        assert!(matches!(e.kind, K::WrongUnit { .. }), "{e:?}");
        assert!(e.to_string().contains("use `rt.period_s` (s)"), "{e}");
        let e = with("period_s = 0.001", "").unwrap_err();
        assert_eq!(e.to_string(), "t.toml:4: missing key `rt.period_s` (s)");
        let e = DaemonConfig::load(Path::new("/nonexistent/hopperd.toml")).unwrap_err();
        assert!(e.to_string().starts_with("/nonexistent/hopperd.toml: "));
    }
}
