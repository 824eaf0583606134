//! Everything hopperd reads before the loop: the stack config (`stack_config::load`: a
//! hopperd.toml and the model and CAN files it names, or the embedded ones), the command-line
//! overrides and the apex schedule. Every error names the file or the option and the rule.
//!
//! **Calibration.** On a real bus (any SocketCAN interface the kernel does not call vcan:
//! [`can_driver::bus_kind`], the rule `hopper run` applies) hopperd arms only with a calibration
//! file (`files.calibration`, taken by `hopper calibrate`): without one `Arm` is refused
//! (NotReady, reason NotCalibrated) and `--arm` is an input error. Simulated buses need none.

use crate::service::options::{Options, load_schedule};
use can_driver::BusSpec;
use can_driver::bus_kind::{BusKind, kernel_bus_kind};
use can_driver::calibration::Calibration;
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
    /// The calibration applied to `layout` (files.calibration), if any.
    pub calibration: Option<Calibration>,
    /// A real bus without a calibration: `Arm` is refused.
    pub needs_calibration: bool,
}

/// Whether `Arm` must be refused for want of a calibration on a bus of `kind`; `--arm` there is
/// an input error (the message names what to do).
pub fn calibration_rule(
    bus: &BusSpec,
    kind: &BusKind,
    calibrated: bool,
    arm: bool,
) -> Result<bool, String> {
    let BusKind::Real { why } = kind else {
        return Ok(false);
    };
    if calibrated {
        return Ok(false);
    }
    if arm {
        return Err(format!(
            "--arm: {bus} is a real CAN bus ({why}) and no calibration is loaded: take one with \
             `hopper calibrate --bus {bus} --config <hopperd.toml>` and name it in files.calibration"
        ));
    }
    Ok(true)
}

/// A note when the calibration was taken on another bus than this run's (the same robot on a
/// renamed interface is fine; another robot's would have other node ids, which is refused).
pub fn calibration_note(c: &Calibration, bus: &BusSpec) -> String {
    let on = bus.to_string();
    let t = &c.taken;
    if t.bus == on {
        format!("calibration of {} on {}", t.date_utc, t.bus)
    } else {
        format!(
            "warning: the calibration was taken on {} ({}), this run is on {on}",
            t.bus, t.date_utc
        )
    }
}

/// Reads and checks everything the options name. The error is the message for exit code 2.
pub fn load(opts: &Options) -> Result<Setup, String> {
    let stack = stack_config::load(opts.config.as_deref()).map_err(|e| e.to_string())?;
    let (mut cfg, model, layout, calibration) =
        (stack.daemon, stack.model, stack.can, stack.calibration);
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
    if let Some(h) = &opts.ff_horizon {
        let horizon = h.parse().map_err(|e| format!("--ff-horizon: {e}"))?;
        cfg.controller.ff_horizon = Some(horizon);
    }
    if let Some(order) = &opts.efl_order {
        cfg.controller.efl_order = Some(match order.as_str() {
            "4" => 4,
            "5" => 5,
            _ => return Err(format!("--efl-order: must be 4 or 5, got {order:?}")),
        });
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
    // A bus the kernel cannot classify is treated as the robot's (it fails to open later).
    let kind =
        kernel_bus_kind(&bus.to_string()).unwrap_or_else(|e| BusKind::Real { why: e.to_string() });
    let needs_calibration = calibration_rule(&bus, &kind, calibration.is_some(), opts.arm)?;
    Ok(Setup {
        cfg,
        model,
        layout,
        bus,
        schedule,
        calibration,
        needs_calibration,
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)
mod tests {
    use super::*;

    #[test]
    fn a_real_bus_arms_only_calibrated_and_simulated_buses_need_none() {
        let can0: BusSpec = "can0".parse().unwrap();
        let real = BusKind::Real {
            why: "the kernel reports can0 as a \"can\" interface".into(),
        };
        assert_eq!(calibration_rule(&can0, &real, false, false), Ok(true));
        assert_eq!(calibration_rule(&can0, &real, true, false), Ok(false));
        assert_eq!(calibration_rule(&can0, &real, true, true), Ok(false));
        let e = calibration_rule(&can0, &real, false, true).unwrap_err();
        assert!(e.contains("hopper calibrate") && e.contains("can0"), "{e}");
        let shm: BusSpec = "shm:x".parse().unwrap();
        for kind in [BusKind::SharedMemory, BusKind::Virtual] {
            assert_eq!(calibration_rule(&shm, &kind, false, true), Ok(false));
        }
    }
}
