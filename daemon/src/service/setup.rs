//! Everything hopperd reads before the loop: the stack config (`stack_config::load`: a
//! hopperd.toml and the model and CAN files it names, or the embedded ones), the command-line
//! overrides and the apex schedule. Every error names the file or the option and the rule.

use crate::service::options::{Options, load_schedule};
use can_driver::BusSpec;
use can_driver::layout::CanLayout;
use control::HopperConfig;
use control::controller::ControllerKind;
use stack_config::DaemonConfig;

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
    let stack = stack_config::load(opts.config.as_deref()).map_err(|e| e.to_string())?;
    let (mut cfg, model, layout) = (stack.daemon, stack.model, stack.can);
    if let Some(kind) = &opts.controller {
        cfg.controller.kind = kind
            .parse::<ControllerKind>()
            .map_err(|_| format!("--controller: must be ff, efl or ffefl, got {kind:?}"))?;
    }
    if let Some(on) = &opts.observer {
        cfg.observer.enabled = match on.as_str() {
            "on" => true,
            "off" => false,
            _ => return Err(format!("--observer: must be on or off, got {on:?}")),
        };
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
