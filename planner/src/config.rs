//! What the planner takes from hopperd's config: the control period (the plan table's sample
//! period) and the believed model with the current limits hopperd clamps to.
//!
//! The planner reads the same `hopperd.toml` as hopperd (default: the embedded
//! `config/hopperd.toml`, whose model is the embedded Hopper C config), so that the FF search
//! runs on the parameters and limits hopperd checks plans against: a plan whose u_FF is outside
//! hopperd's limits would be a fault there.

use control::HopperConfig;
use daemon::config::{DEFAULT_HOPPERD_TOML, DaemonConfig};
use std::path::Path;

/// The config could not be used; the message names the file and what is wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    #[error("{0}")]
    Daemon(String),
    #[error("{file}: cannot read the model config: {detail}")]
    ModelIo { file: String, detail: String },
    #[error("{0}")]
    Model(String),
}

/// The planner's settings.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannerConfig {
    /// Period of the plan table (hopperd's control period).
    pub period_s: f64,
    /// The model the planner believes (the model config hopperd's controller uses). When it is
    /// planar (config/hopper-2d.toml) the stances are planned with the corrected target
    /// (eqs. 18–21).
    pub model: HopperConfig,
    /// hopperd's config: the planner's controller is built from it as hopperd builds its own
    /// (daemon::cycle::controller_for), so the FF search runs within hopperd's current limits.
    pub daemon: DaemonConfig,
}

impl PlannerConfig {
    /// From `path` (a hopperd.toml, its `files.model_config` relative to it), or the embedded
    /// defaults when `None`.
    pub fn load(path: Option<&Path>) -> Result<Self, ConfigError> {
        let Some(path) = path else {
            let daemon = DaemonConfig::from_toml_str(DEFAULT_HOPPERD_TOML, "embedded hopperd.toml")
                .map_err(|e| ConfigError::Daemon(e.to_string()))?;
            return Ok(Self::from_parts(daemon, HopperConfig::HOPPER_C));
        };
        let daemon = DaemonConfig::load(path).map_err(|e| ConfigError::Daemon(e.to_string()))?;
        let model_path = daemon.resolve(path, &daemon.files.model_config);
        let name = model_path.display().to_string();
        let text = std::fs::read_to_string(&model_path).map_err(|e| ConfigError::ModelIo {
            file: name.clone(),
            detail: e.to_string(),
        })?;
        let model = control::config::parse_config(&text, &name)
            .map_err(|e| ConfigError::Model(e.to_string()))?;
        Ok(Self::from_parts(daemon, model))
    }

    /// The planner's view of a validated daemon config and model config.
    pub fn from_parts(daemon: DaemonConfig, model: HopperConfig) -> Self {
        Self {
            period_s: daemon.rt.period_s,
            model,
            daemon,
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn the_embedded_config_gives_1_ms_and_hopper_c() {
        let c = PlannerConfig::load(None).unwrap();
        assert_eq!(c.period_s, 0.001);
        assert_eq!(c.model, HopperConfig::HOPPER_C);
    }

    #[test]
    fn a_file_loads_its_model_relative_to_itself_and_errors_name_the_file() {
        let dir = std::env::temp_dir().join(format!("planner-cfg-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let model =
            include_str!("../../config/hopper-c.toml").replace("u_max_a = 20.0", "u_max_a = 12.0");
        assert!(
            model.contains("u_max_a = 12.0"),
            "the model config changed its u_max_a line"
        );
        std::fs::write(dir.join("m.toml"), model).unwrap();
        let daemon = DEFAULT_HOPPERD_TOML
            .replace("hopper-c.toml", "m.toml")
            .replace("period_s = 0.001", "period_s = 0.002");
        std::fs::write(dir.join("d.toml"), &daemon).unwrap();
        let c = PlannerConfig::load(Some(&dir.join("d.toml"))).unwrap();
        assert_eq!(c.period_s, 0.002);
        assert_eq!(c.model.limits.u_max_a, 12.0);

        std::fs::write(
            dir.join("bad.toml"),
            daemon.replace("m.toml", "missing.toml"),
        )
        .unwrap();
        let e = PlannerConfig::load(Some(&dir.join("bad.toml"))).unwrap_err();
        assert!(e.to_string().contains("missing.toml"), "{e}");
        let e = PlannerConfig::load(Some(&dir.join("nope.toml"))).unwrap_err();
        assert!(e.to_string().contains("nope.toml"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
