//! What the planner takes from hopperd's config: the control period (the plan table's sample
//! period) and the believed model with the current limits hopperd clamps to.
//!
//! The planner reads the same `hopperd.toml` as hopperd, with the same loader
//! (`stack_config::load`; default: the embedded `config/hopperd.toml`, whose model is the embedded
//! Hopper C config), so that the FF search
//! runs on the parameters and limits hopperd checks plans against: a plan whose u_FF is outside
//! hopperd's limits would be a fault there.

use control::HopperConfig;
use stack_config::DaemonConfig;
use std::path::Path;

/// The config could not be used; the message names the file and what is wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(transparent)]
pub struct ConfigError(#[from] pub stack_config::LoadError);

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
    /// (control::controller::controller_for), so the FF search runs within hopperd's current limits.
    pub daemon: DaemonConfig,
}

impl PlannerConfig {
    /// From `path` (a hopperd.toml, its `files.model_config` relative to it), or the embedded
    /// defaults when `None`.
    pub fn load(path: Option<&Path>) -> Result<Self, ConfigError> {
        let stack = stack_config::load(path)?;
        Ok(Self::from_parts(stack.daemon, stack.model))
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
        // The stack config's CAN layout, as hopperd reads it.
        std::fs::write(dir.join("can.toml"), include_str!("../../config/can.toml")).unwrap();
        let daemon = stack_config::DEFAULT_HOPPERD_TOML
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
