//! The stack's configuration, loaded the same way by every process: hopperd, hopper-planner, the
//! launcher (for hopper-sim), `hopper run`, `hopper log record` and `hopper replay`.
//!
//! A stack config is a `hopperd.toml` ([`DaemonConfig`]) and the two files it names relative to
//! itself: `files.model_config`, the robot ([`HopperConfig`]: `config/hopper-c.toml`, or the
//! planar `config/hopper-2d.toml`), and `files.can_config`, the CAN layout ([`CanLayout`]). With
//! no file, the embedded `config/hopperd.toml` with the embedded `config/hopper-c.toml` and
//! `config/can.toml`. [`Sources`] are the three texts read but not parsed (what a recording
//! keeps); [`Sources::parse`] checks each with its own parser, whose errors name file:line, the
//! dotted key and the rule.
//!
//! A hopperd.toml may also name `files.calibration`, the robot's calibration (`hopper calibrate`
//! writes it): its offsets and signs replace the CAN layout's, so every process that reads the
//! stack config sees the robot's positions the same way.

pub mod daemon;

pub use daemon::{DEFAULT_HOPPERD_TOML, DaemonConfig};

use can_driver::calibration::Calibration;
use can_driver::layout::CanLayout;
use control::HopperConfig;
use std::path::{Path, PathBuf};

/// The embedded copy of `config/hopper-c.toml` (the embedded hopperd.toml's `files.model_config`).
pub const DEFAULT_MODEL_TOML: &str = include_str!("../../config/hopper-c.toml");

/// How errors name the embedded files.
pub const EMBEDDED_DAEMON: &str = "(embedded) config/hopperd.toml";
pub const EMBEDDED_MODEL: &str = "(embedded) config/hopper-c.toml";
pub const EMBEDDED_CAN: &str = can_driver::layout::DEFAULT_ORIGIN;

/// One config text and the name its errors give it (the path, or what embedded it).
#[derive(Debug, Clone, PartialEq)]
pub struct Source {
    pub name: String,
    pub text: String,
}

impl Source {
    fn embedded(name: &str, text: &str) -> Self {
        Self {
            name: name.to_string(),
            text: text.to_string(),
        }
    }
}

/// The three texts of a stack config, read but not parsed.
#[derive(Debug, Clone, PartialEq)]
pub struct Sources {
    pub daemon: Source,
    pub model: Source,
    pub can: Source,
    /// The calibration `files.calibration` names (None: none named, or not read).
    pub calibration: Option<Source>,
    /// Where they were read from; None for the embedded ones.
    pub paths: Option<Paths>,
}

/// The files of a stack config: the hopperd.toml and the two files it names, resolved.
#[derive(Debug, Clone, PartialEq)]
pub struct Paths {
    pub daemon: PathBuf,
    pub model: PathBuf,
    pub can: PathBuf,
    pub calibration: Option<PathBuf>,
}

/// A parsed and validated stack config.
#[derive(Debug, Clone, PartialEq)]
pub struct StackConfig {
    pub daemon: DaemonConfig,
    /// The believed model; planar when the model config is (`model.planar` is `Some`).
    pub model: HopperConfig,
    /// The CAN layout, with the calibration's offsets and signs when there is one.
    pub can: CanLayout,
    /// The robot's calibration, already applied to `can`.
    pub calibration: Option<Calibration>,
    /// Where it was read from; None for the embedded configs.
    pub paths: Option<Paths>,
}

/// Why a stack config could not be loaded; each message names the file and what is wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LoadError {
    /// The hopperd.toml itself: unreadable, or a mistake in it.
    #[error("{0}")]
    Daemon(String),
    /// A file it names cannot be read.
    #[error("{0}")]
    File(String),
    /// A mistake in the model config or the CAN layout.
    #[error("{0}")]
    Config(String),
}

/// The stack config at `path` (a hopperd.toml), or the embedded one.
pub fn load(path: Option<&Path>) -> Result<StackConfig, LoadError> {
    match path {
        Some(p) => Sources::read(p)?.parse(),
        None => Sources::embedded().parse(),
    }
}

/// As [`load`] without reading `files.calibration` (the layout's own offsets and signs): what
/// `hopper calibrate` starts from, when the calibration file does not exist yet.
pub fn load_uncalibrated(path: Option<&Path>) -> Result<StackConfig, LoadError> {
    match path {
        Some(p) => Sources::read_with(p, false)?.parse(),
        None => Sources::embedded().parse(),
    }
}

impl Sources {
    /// The embedded configs.
    pub fn embedded() -> Self {
        Self {
            daemon: Source::embedded(EMBEDDED_DAEMON, DEFAULT_HOPPERD_TOML),
            model: Source::embedded(EMBEDDED_MODEL, DEFAULT_MODEL_TOML),
            can: Source::embedded(EMBEDDED_CAN, can_driver::layout::DEFAULT_CAN_TOML),
            calibration: None,
            paths: None,
        }
    }

    /// `path` (a hopperd.toml) and the files its `files` section names, relative to it.
    pub fn read(path: &Path) -> Result<Self, LoadError> {
        Self::read_with(path, true)
    }

    /// As [`Sources::read`]; the calibration file is read only with `calibration`.
    fn read_with(path: &Path, calibration: bool) -> Result<Self, LoadError> {
        let name = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| {
            LoadError::Daemon(format!("{name}: cannot read the daemon config: {e}"))
        })?;
        let d = DaemonConfig::from_toml_str(&text, &name)
            .map_err(|e| LoadError::Daemon(e.to_string()))?;
        let paths = Paths {
            daemon: path.to_path_buf(),
            model: d.resolve(path, &d.files.model_config),
            can: d.resolve(path, &d.files.can_config),
            calibration: d.files.calibration.as_ref().map(|c| d.resolve(path, c)),
        };
        let file = |key: &str, p: &Path| -> Result<Source, LoadError> {
            let text = std::fs::read_to_string(p).map_err(|e| {
                LoadError::File(format!(
                    "{name}: files.{key}: cannot read {}: {e}",
                    p.display()
                ))
            })?;
            Ok(Source {
                name: p.display().to_string(),
                text,
            })
        };
        let calibration = match &paths.calibration {
            Some(p) if calibration => Some(
                file("calibration", p)
                    .map_err(|e| LoadError::File(format!("{e} (`hopper calibrate` takes one)")))?,
            ),
            _ => None,
        };
        Ok(Self {
            model: file("model_config", &paths.model)?,
            can: file("can_config", &paths.can)?,
            calibration,
            daemon: Source { name, text },
            paths: Some(paths),
        })
    }

    /// Each text parsed and validated by its own parser.
    pub fn parse(&self) -> Result<StackConfig, LoadError> {
        let err = |e: &dyn std::fmt::Display| LoadError::Config(e.to_string());
        let daemon = DaemonConfig::from_toml_str(&self.daemon.text, &self.daemon.name)
            .map_err(|e| LoadError::Daemon(e.to_string()))?;
        let model = control::config::parse_config(&self.model.text, &self.model.name)
            .map_err(|e| err(&e))?;
        let raw = CanLayout::from_toml_str(&self.can.text, &self.can.name).map_err(|e| err(&e))?;
        let (can, calibration) = match &self.calibration {
            None => (raw, None),
            Some(src) => {
                let c = Calibration::from_toml_str(&src.text, &src.name).map_err(|e| err(&e))?;
                (c.apply(&raw, &src.name).map_err(|e| err(&e))?, Some(c))
            }
        };
        daemon
            .check_with_layout(&self.daemon.text, &self.daemon.name, &can)
            .map_err(|e| LoadError::Daemon(e.to_string()))?;
        check_model_with_layout(&model, &self.model, &can).map_err(|e| err(&e))?;
        Ok(StackConfig {
            daemon,
            model,
            can,
            calibration,
            paths: self.paths.clone(),
        })
    }
}

/// The model's current limits within the drive's (`actuator.current_limit_a` of the CAN layout),
/// named at the model file's line.
fn check_model_with_layout(
    model: &HopperConfig,
    source: &Source,
    can: &CanLayout,
) -> Result<(), config_check::ConfigError> {
    let limit = can.actuator.current_limit_a;
    for (key, v) in [
        ("limits.u_min_a", model.limits.u_min_a),
        ("limits.u_max_a", model.limits.u_max_a),
    ] {
        if v.abs() > limit {
            let schema = control::config::schema();
            let lines = config_check::check::structure(&source.text, &source.name, &schema)?;
            let rule = format!(
                "must be within the drive's current limit (the CAN layout's                  actuator.current_limit_a = {limit} A), got {v}"
            );
            return Err(lines.broken(&schema, config_check::rules::broken(key, rule)));
        }
    }
    Ok(())
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)
mod tests {
    use super::*;

    fn config(name: &str) -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../config")
            .join(name)
    }

    #[test]
    fn the_embedded_stack_is_hopper_c_on_the_1d_layout() {
        let s = load(None).unwrap();
        assert_eq!(s.model, HopperConfig::HOPPER_C);
        assert!(s.can.leg_angle.is_none());
        assert_eq!(s.paths, None);
        assert_eq!(load(Some(&config("hopperd.toml"))).unwrap().model, s.model);
    }

    #[test]
    fn the_planar_stack_gets_the_planar_model_and_layout_relative_to_its_file() {
        let s = load(Some(&config("hopperd-2d.toml"))).unwrap();
        assert_eq!(s.model, HopperConfig::HOPPER_2D);
        assert!(s.can.leg_angle.is_some() && s.can.boom_encoder.is_some());
        let paths = s.paths.unwrap();
        assert!(paths.model.ends_with("hopper-2d.toml") && paths.model.is_file());
        assert!(paths.can.ends_with("can-2d.toml") && paths.can.is_file());
    }

    #[test]
    fn every_failure_names_its_file() {
        let dir = std::env::temp_dir().join(format!("stack-config-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let d = dir.join("hopperd.toml");
        std::fs::write(&d, DEFAULT_HOPPERD_TOML).unwrap();
        let e = load(Some(&d)).unwrap_err();
        assert!(matches!(e, LoadError::File(_)), "{e}");
        assert!(
            e.to_string().contains("files.model_config") && e.to_string().contains("hopper-c.toml"),
            "{e}"
        );
        std::fs::write(dir.join("hopper-c.toml"), "[model]\n").unwrap();
        std::fs::write(dir.join("can.toml"), can_driver::layout::DEFAULT_CAN_TOML).unwrap();
        let e = load(Some(&d)).unwrap_err();
        assert!(matches!(e, LoadError::Config(_)), "{e}");
        assert!(
            e.to_string().contains("hopper-c.toml") && e.to_string().contains("missing key"),
            "{e}"
        );
        let e = load(Some(&dir.join("nope.toml"))).unwrap_err();
        assert!(
            matches!(e, LoadError::Daemon(_)) && e.to_string().contains("nope.toml"),
            "{e}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_named_calibration_replaces_the_layouts_offsets_and_signs() {
        let dir = std::env::temp_dir().join(format!("stack-config-cal-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let d = dir.join("hopperd.toml");
        let named = DEFAULT_HOPPERD_TOML.replace(
            "can_config = \"can.toml\"",
            "can_config = \"can.toml\"\ncalibration = \"cal.toml\"",
        );
        assert_ne!(named, DEFAULT_HOPPERD_TOML);
        std::fs::write(&d, named).unwrap();
        std::fs::write(dir.join("hopper-c.toml"), DEFAULT_MODEL_TOML).unwrap();
        std::fs::write(dir.join("can.toml"), can_driver::layout::DEFAULT_CAN_TOML).unwrap();
        // Named but not there: the error names the key and what takes one.
        let e = load(Some(&d)).unwrap_err();
        assert!(matches!(e, LoadError::File(_)), "{e}");
        assert!(
            e.to_string().contains("files.calibration")
                && e.to_string().contains("hopper calibrate"),
            "{e}"
        );
        let raw = load_uncalibrated(Some(&d)).unwrap();
        assert!(raw.calibration.is_none());
        let mut cal =
            can_driver::calibration::Calibration::from_toml_str(CALIBRATION_SAMPLE, "sample")
                .unwrap();
        cal.actuator.offset_m = -0.25;
        cal.leg_encoder.sign = -1;
        std::fs::write(dir.join("cal.toml"), cal.to_toml()).unwrap();
        let s = load(Some(&d)).unwrap();
        assert_eq!(s.calibration.as_ref(), Some(&cal));
        assert_eq!(
            (s.can.actuator.offset_m, s.can.leg_encoder.sign),
            (-0.25, -1)
        );
        assert_eq!(s.can.actuator.node_id, raw.can.actuator.node_id);
        // Another robot's node ids are refused, naming the file.
        cal.body_encoder.node_id = 9;
        std::fs::write(dir.join("cal.toml"), cal.to_toml()).unwrap();
        let e = load(Some(&d)).unwrap_err();
        assert!(
            e.to_string().contains("cal.toml") && e.to_string().contains("body_encoder"),
            "{e}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    const CALIBRATION_SAMPLE: &str = "[taken]\ndate_utc = \"2026-12-20T18:40:53Z\"\nbus = \"can0\"\n\
        current_a = 2.5\nground_m = 0.0\n[actuator]\nnode_id = 1\noffset_m = 0.0\nsign = 1\n\
        [leg_encoder]\nnode_id = 2\noffset_m = 0.0\nsign = 1\n\
        [body_encoder]\nnode_id = 3\noffset_m = 1.0\nsign = -1\n";
}
