//! `config/hopperd.toml`: the daemon's own settings, parsed with `deny_unknown_fields` and checked
//! rule by rule; every error names the file, the dotted key and the rule.

use can_driver::BusSpec;
use control::CurrentLimits;
use control::controller::ControllerKind;
use serde::Deserialize;
use std::fmt;
use std::path::{Path, PathBuf};

/// The embedded copy of `config/hopperd.toml`.
pub const DEFAULT_HOPPERD_TOML: &str = include_str!("../../config/hopperd.toml");
/// Linux's CPU_SETSIZE: the highest core a cpu_set_t can name, plus one.
pub const MAX_CORES: u32 = 1024;
/// Shortest and longest control periods the loop supports (10 kHz … 10 Hz).
pub const PERIOD_RANGE_S: (f64, f64) = (1e-4, 0.1);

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
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerSection {
    pub kind: String,
    pub initial_apex_m: f64,
    pub plan_deadline_s: f64,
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
}

/// Why the daemon config could not be loaded.
#[derive(Debug, Clone, PartialEq)]
pub enum DaemonConfigError {
    Io {
        file: String,
        detail: String,
    },
    /// TOML syntax, an unknown or missing key, a wrong type.
    Parse {
        file: String,
        detail: String,
    },
    /// A value breaks a rule.
    Invalid {
        file: String,
        key: String,
        rule: String,
    },
}

impl fmt::Display for DaemonConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Io { file, detail } => {
                write!(f, "{file}: cannot read the daemon config: {detail}")
            }
            Self::Parse { file, detail } => write!(f, "{file}: {detail}"),
            Self::Invalid { file, key, rule } => write!(f, "{file}: {key}: {rule}"),
        }
    }
}

impl std::error::Error for DaemonConfigError {}

/// (dotted key, rule broken).
type Broken = (&'static str, String);

fn finite(key: &'static str, v: f64) -> Result<(), Broken> {
    if v.is_finite() {
        Ok(())
    } else {
        Err((key, format!("must be finite, got {v}")))
    }
}

fn positive(key: &'static str, v: f64) -> Result<(), Broken> {
    finite(key, v)?;
    if v > 0.0 {
        Ok(())
    } else {
        Err((key, format!("must be > 0, got {v}")))
    }
}

impl DaemonConfig {
    /// Read, parse and validate a file.
    pub fn load(path: &Path) -> Result<Self, DaemonConfigError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| DaemonConfigError::Io {
            file: file.clone(),
            detail: e.to_string(),
        })?;
        Self::from_toml_str(&text, &file)
    }

    /// Parse and validate TOML text; `origin` names the file in errors.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, DaemonConfigError> {
        let cfg: DaemonConfig = toml::from_str(text).map_err(|e| DaemonConfigError::Parse {
            file: origin.to_string(),
            detail: e.to_string().trim_end().to_string(),
        })?;
        cfg.validate()
            .map_err(|(key, rule)| DaemonConfigError::Invalid {
                file: origin.to_string(),
                key: key.to_string(),
                rule,
            })?;
        Ok(cfg)
    }

    /// The controller kind (validated).
    pub fn controller_kind(&self) -> ControllerKind {
        ControllerKind::from_name(&self.controller.kind).unwrap_or(ControllerKind::FfEfl)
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

    fn validate(&self) -> Result<(), Broken> {
        self.validate_rt()?;
        if let Err(e) = self.bus.spec.parse::<BusSpec>() {
            return Err(("bus.spec", e.to_string()));
        }
        for (key, p) in [
            ("files.model_config", &self.files.model_config),
            ("files.can_config", &self.files.can_config),
        ] {
            if p.as_os_str().is_empty() {
                return Err((key, "must name a file, got an empty path".to_string()));
            }
        }
        self.validate_controller()?;
        self.validate_phase()?;
        self.validate_safety()
    }

    fn validate_rt(&self) -> Result<(), Broken> {
        let rt = &self.rt;
        if rt.core >= MAX_CORES {
            return Err((
                "rt.core",
                format!("must be < {MAX_CORES} (CPU_SETSIZE), got {}", rt.core),
            ));
        }
        if !(1..=99).contains(&rt.priority) {
            return Err((
                "rt.priority",
                format!("SCHED_FIFO priorities are 1..=99, got {}", rt.priority),
            ));
        }
        finite("rt.period_s", rt.period_s)?;
        let (lo, hi) = PERIOD_RANGE_S;
        if !(lo..=hi).contains(&rt.period_s) {
            return Err((
                "rt.period_s",
                format!("must be in [{lo}, {hi}] s, got {}", rt.period_s),
            ));
        }
        Ok(())
    }

    fn validate_controller(&self) -> Result<(), Broken> {
        let c = &self.controller;
        if ControllerKind::from_name(&c.kind).is_none() {
            return Err((
                "controller.kind",
                format!("must be ff, efl or ffefl, got {:?}", c.kind),
            ));
        }
        positive("controller.initial_apex_m", c.initial_apex_m)?;
        positive("controller.plan_deadline_s", c.plan_deadline_s)?;
        if c.plan_deadline_s < self.rt.period_s {
            return Err((
                "controller.plan_deadline_s",
                format!(
                    "must be at least one control period (rt.period_s = {} s), got {} s",
                    self.rt.period_s, c.plan_deadline_s
                ),
            ));
        }
        Ok(())
    }

    fn validate_phase(&self) -> Result<(), Broken> {
        let p = &self.phase;
        positive("phase.touchdown_compression_m", p.touchdown_compression_m)?;
        finite("phase.liftoff_compression_m", p.liftoff_compression_m)?;
        if p.liftoff_compression_m < 0.0 || p.liftoff_compression_m >= p.touchdown_compression_m {
            return Err((
                "phase.liftoff_compression_m",
                format!(
                    "must be in [0, phase.touchdown_compression_m = {}) for hysteresis, got {}",
                    p.touchdown_compression_m, p.liftoff_compression_m
                ),
            ));
        }
        Ok(())
    }

    fn validate_safety(&self) -> Result<(), Broken> {
        let s = &self.safety;
        if s.stale_encoder_cycles == 0 {
            return Err((
                "safety.stale_encoder_cycles",
                "must be >= 1, got 0".to_string(),
            ));
        }
        finite("safety.la_min_m", s.la_min_m)?;
        finite("safety.la_max_m", s.la_max_m)?;
        if s.la_min_m >= s.la_max_m {
            return Err((
                "safety.la_max_m",
                format!(
                    "must be > safety.la_min_m = {}, got {}",
                    s.la_min_m, s.la_max_m
                ),
            ));
        }
        finite("safety.u_min_a", s.u_min_a)?;
        finite("safety.u_max_a", s.u_max_a)?;
        if s.u_min_a > s.u_max_a {
            return Err((
                "safety.u_max_a",
                format!(
                    "must be >= safety.u_min_a = {}, got {}",
                    s.u_min_a, s.u_max_a
                ),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)
mod tests {
    use super::*;

    fn with(from: &str, to: &str) -> Result<DaemonConfig, DaemonConfigError> {
        assert!(
            DEFAULT_HOPPERD_TOML.contains(from),
            "{from:?} not in the default"
        );
        DaemonConfig::from_toml_str(&DEFAULT_HOPPERD_TOML.replacen(from, to, 1), "t.toml")
    }

    fn key_of(r: Result<DaemonConfig, DaemonConfigError>) -> String {
        match r {
            Err(e @ DaemonConfigError::Invalid { .. }) => {
                let text = e.to_string();
                let DaemonConfigError::Invalid { key, rule, .. } = e else {
                    unreachable!()
                };
                assert!(text.starts_with(&format!("t.toml: {key}: ")), "{text}");
                assert!(!rule.is_empty());
                key
            }
            other => panic!("expected an Invalid error, got {other:?}"),
        }
    }

    #[test]
    fn the_default_is_valid() {
        let c = DaemonConfig::from_toml_str(DEFAULT_HOPPERD_TOML, "d").unwrap();
        assert_eq!(c.controller_kind(), ControllerKind::FfEfl);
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
        assert!(matches!(
            with("priority = 80", "priority = -1"),
            Err(DaemonConfigError::Parse { .. })
        ));
    }

    #[test]
    fn bus_files_and_controller_rules() {
        assert_eq!(
            key_of(with("spec = \"shm:hopper\"", "spec = \"shm:\"")),
            "bus.spec"
        );
        assert_eq!(
            key_of(with("can_config = \"can.toml\"", "can_config = \"\"")),
            "files.can_config"
        );
        assert_eq!(
            key_of(with("kind = \"ffefl\"", "kind = \"pid\"")),
            "controller.kind"
        );
        assert_eq!(
            key_of(with("initial_apex_m = 0.634", "initial_apex_m = -1.0")),
            "controller.initial_apex_m"
        );
        assert_eq!(
            key_of(with("plan_deadline_s = 0.002", "plan_deadline_s = 0.0005")),
            "controller.plan_deadline_s"
        );
        for (name, kind) in [("ff", ControllerKind::Ff), ("efl", ControllerKind::Efl)] {
            let c = with("kind = \"ffefl\"", &format!("kind = \"{name}\"")).unwrap();
            assert_eq!(c.controller_kind(), kind);
        }
    }

    #[test]
    fn phase_thresholds_need_hysteresis() {
        assert_eq!(
            key_of(with(
                "liftoff_compression_m = 0.0005",
                "liftoff_compression_m = 0.002"
            )),
            "phase.liftoff_compression_m"
        );
        assert_eq!(
            key_of(with(
                "liftoff_compression_m = 0.0005",
                "liftoff_compression_m = -0.001"
            )),
            "phase.liftoff_compression_m"
        );
        assert_eq!(
            key_of(with(
                "touchdown_compression_m = 0.002",
                "touchdown_compression_m = 0.0"
            )),
            "phase.touchdown_compression_m"
        );
    }

    #[test]
    fn safety_rules() {
        assert_eq!(
            key_of(with("stale_encoder_cycles = 5", "stale_encoder_cycles = 0")),
            "safety.stale_encoder_cycles"
        );
        assert_eq!(
            key_of(with("la_max_m = 0.105", "la_max_m = -0.01")),
            "safety.la_max_m"
        );
        assert_eq!(
            key_of(with("la_min_m = -0.005", "la_min_m = inf")),
            "safety.la_min_m"
        );
        assert_eq!(
            key_of(with("u_max_a = 20.0", "u_max_a = -1.0")),
            "safety.u_max_a"
        );
        assert_eq!(
            key_of(with("u_min_a = 0.0", "u_min_a = nan")),
            "safety.u_min_a"
        );
    }

    #[test]
    fn unknown_and_missing_keys_are_parse_errors_naming_the_file_and_key() {
        for (from, to) in [("core = 1", "core = 1\ncpu = 2"), ("period_s = 0.001", "")] {
            match with(from, to) {
                Err(e @ DaemonConfigError::Parse { .. }) => {
                    let text = e.to_string();
                    assert!(text.starts_with("t.toml: "), "{text}");
                    assert!(text.contains("cpu") || text.contains("period_s"), "{text}");
                }
                other => panic!("expected a parse error, got {other:?}"),
            }
        }
        let e = DaemonConfig::load(Path::new("/nonexistent/hopperd.toml")).unwrap_err();
        assert!(e.to_string().starts_with("/nonexistent/hopperd.toml: "));
    }
}
