//! Everything hopperd reads before the loop: the daemon config (a file or the embedded default
//! with the embedded files it names), the believed model, the CAN layout, the command-line
//! overrides and the apex schedule. Every error names the file or the option and the rule.

use crate::config::{DEFAULT_HOPPERD_TOML, DaemonConfig};
use crate::service::options::{Options, load_schedule};
use can_driver::BusSpec;
use can_driver::layout::CanLayout;
use control::HopperConfig;
use control::controller::ControllerKind;
use std::path::Path;

/// The embedded copy of config/hopper-c.toml (the default config's `files.model_config`).
pub const DEFAULT_MODEL_TOML: &str = include_str!("../../../config/hopper-c.toml");
const EMBEDDED: &str = "(embedded) config/hopperd.toml";

/// The validated inputs of one hopperd run.
#[derive(Debug, Clone)]
pub struct Setup {
    pub cfg: DaemonConfig,
    /// The believed model; planar when `files.model_config` is (config/hopper-2d.toml).
    pub model: HopperConfig,
    pub layout: CanLayout,
    pub bus: BusSpec,
    /// The `--schedule` entries (empty without one).
    pub schedule: Vec<f64>,
}

/// Reads and checks everything the options name. The error is the message for exit code 2.
pub fn load(opts: &Options) -> Result<Setup, String> {
    let (mut cfg, model, layout) = match &opts.config {
        Some(path) => from_file(path)?,
        None => embedded()?,
    };
    if let Some(kind) = &opts.controller {
        if ControllerKind::from_name(kind).is_none() {
            return Err(format!(
                "--controller: must be ff, efl or ffefl, got {kind:?}"
            ));
        }
        cfg.controller.kind = kind.clone();
    }
    let bus = match &opts.bus {
        Some(spec) => spec.parse().map_err(|e| format!("--bus: {e}"))?,
        None => cfg.bus_spec().map_err(|e| format!("bus.spec: {e}"))?,
    };
    if !(opts.lockstep_timeout_s.is_finite() && opts.lockstep_timeout_s > 0.0) {
        return Err(format!(
            "--lockstep-timeout-s: must be finite and > 0, got {}",
            opts.lockstep_timeout_s
        ));
    }
    let schedule = match &opts.schedule {
        Some(p) => load_schedule(p)?,
        None => Vec::new(),
    };
    Ok(Setup {
        cfg,
        model,
        layout,
        bus,
        schedule,
    })
}

fn embedded() -> Result<(DaemonConfig, HopperConfig, CanLayout), String> {
    let cfg =
        DaemonConfig::from_toml_str(DEFAULT_HOPPERD_TOML, EMBEDDED).map_err(|e| e.to_string())?;
    let model =
        control::config::parse_config(DEFAULT_MODEL_TOML, "(embedded) config/hopper-c.toml")
            .map_err(|e| e.to_string())?;
    let layout = CanLayout::embedded().map_err(|e| e.to_string())?;
    Ok((cfg, model, layout))
}

fn from_file(path: &Path) -> Result<(DaemonConfig, HopperConfig, CanLayout), String> {
    let cfg = DaemonConfig::load(path).map_err(|e| e.to_string())?;
    let model_path = cfg.resolve(path, &cfg.files.model_config);
    let text = std::fs::read_to_string(&model_path).map_err(|e| {
        format!(
            "{}: files.model_config: cannot read {}: {e}",
            path.display(),
            model_path.display()
        )
    })?;
    let model = control::config::parse_config(&text, &model_path.display().to_string())
        .map_err(|e| e.to_string())?;
    let can_path = cfg.resolve(path, &cfg.files.can_config);
    let layout = CanLayout::load(&can_path).map_err(|e| e.to_string())?;
    Ok((cfg, model, layout))
}
