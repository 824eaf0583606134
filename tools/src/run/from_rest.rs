//! `hopper run --from-rest`: the schedule of a start from standstill. The simulated robot stands
//! at rest on its foot; hopperd (`--launch-from-rest`) begins a launch stance once armed and
//! still, and the hops count from that first flight. One launch reaches only ≈ 2.7 cm of
//! clearance on Hopper C, so the schedule begins with a pump-up (control::launch::pump_up_m:
//! each apex at 0.9 of the highest clearance reachable from the one before, less the terrain's
//! amplitude) into the first target, then the targets as given. AE covers every hop, the pump-up's
//! too.

use crate::cli_error::CliError;
use control::HopperConfig;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The pump-up into `targets_m[0]`, then `targets_m`, written as a schedule file to `scratch`
/// (the format of config/study-apex.toml); the file and all the targets.
pub fn schedule(
    model: &HopperConfig,
    targets_m: &[f64],
    scratch: &Path,
) -> Result<(PathBuf, Vec<f64>), CliError> {
    if model.planar.is_some() {
        return Err(CliError::Input(
            "--from-rest: a start from standstill is built for the 1D robot only".into(),
        ));
    }
    let first_m = targets_m.first().copied().unwrap_or(model.model.l0_m);
    let ramp = control::launch::pump_up_m(
        &model.model,
        model.limits,
        first_m,
        model.sim.terrain_amplitude_m,
    )
    .map_err(|e| CliError::Input(format!("--from-rest: {e}")))?;
    let all: Vec<f64> = ramp.iter().chain(targets_m).copied().collect();
    let mut text = String::from("apex_m = [");
    for (i, h) in all.iter().enumerate() {
        let _ = write!(text, "{}{h}", if i > 0 { ", " } else { "" });
    }
    text.push_str("]\n");
    let path = scratch.join("from-rest.toml");
    std::fs::write(&path, text)
        .map_err(|e| CliError::Runtime(format!("cannot write {}: {e}", path.display())))?;
    eprintln!(
        "hopper run: from rest: a launch and a pump-up over {} stance(s) (apex {} m), then the {} target(s)",
        ramp.len(),
        ramp.iter()
            .map(|h| format!("{h:.3}"))
            .collect::<Vec<_>>()
            .join(", "),
        targets_m.len()
    );
    Ok((path, all))
}
