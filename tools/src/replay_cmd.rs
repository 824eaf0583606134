//! `hopper replay FILE`: re-run hopperd's controller on a recording (`hopper log record`) with
//! the recorded inputs and clock and check that every commanded current is bit-identical.
//! What is re-run and what is taken from the recording: see `replay/check.rs`.
//!
//! Exit codes: 0 identical, 1 a difference (the first cycle, field and both values are
//! printed) or a recording that cannot be checked, 2 bad input (unreadable file, bad arguments).

use crate::cli_error::CliError;
use crate::diag::daemon_config::ConfigTexts;
use crate::diag::recording;
use crate::diag::timeline::Timeline;
use clap::Args;
use control::controller::controller_with_loop_for;
use control::efl::EflOrder;
use control::planar::controller::planar_controller_for;
use serde_json::json;
use std::path::PathBuf;

#[path = "replay/check.rs"]
mod check;

#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// The recording (from `hopper log record`).
    file: PathBuf,
    /// hopperd's config [default: the copy in the recording, else the embedded one].
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// hopperd's controller [default: the recording's note of hopperd's --controller, else the
    /// config's controller.kind].
    #[arg(long, value_name = "ff|efl|ffefl")]
    controller: Option<String>,
    /// hopperd's EFL order [default: the recording's note of hopperd's --efl-order, else the
    /// config's controller.efl_order].
    #[arg(long, value_enum, value_name = "4|5")]
    efl_order: Option<EflOrder>,
    /// Print the outcome as one JSON line.
    #[arg(long)]
    json: bool,
}

/// `--efl-order`, else the recording's note of hopperd's (checked: 4 or 5), else none.
fn efl_order(
    a: &ReplayArgs,
    meta: &std::collections::BTreeMap<String, String>,
) -> Result<Option<EflOrder>, CliError> {
    if a.efl_order.is_some() {
        return Ok(a.efl_order);
    }
    let Some(noted) = meta.get("efl_order") else {
        return Ok(None);
    };
    noted
        .parse::<i64>()
        .ok()
        .and_then(EflOrder::from_number)
        .map(Some)
        .ok_or_else(|| {
            CliError::Input(format!(
                "the recording's efl_order {noted:?}: must be 4 or 5"
            ))
        })
}

pub fn run(a: ReplayArgs) -> Result<(), CliError> {
    let rec = recording::read(&a.file).map_err(CliError::Input)?;
    let texts = match &a.config {
        Some(p) => ConfigTexts::from_file(Some(p)).map_err(CliError::Input)?,
        None => ConfigTexts::from_metadata(&rec.metadata),
    };
    let (mut daemon_cfg, model) = texts.parse().map_err(CliError::Input)?;
    if let Some(kind) = a.controller.as_ref().or(rec.metadata.get("controller")) {
        daemon_cfg.controller.kind = kind.parse().map_err(|_| {
            CliError::Input(format!("controller {kind:?}: must be ff, efl or ffefl"))
        })?;
    }
    if let Some(order) = efl_order(&a, &rec.metadata)? {
        daemon_cfg.controller.efl_order = Some(i64::from(order.number()));
    }
    let controller = controller_with_loop_for(
        daemon_cfg.controller.kind,
        &model,
        daemon_cfg.current_limits(),
        &daemon_cfg.current_loop_for(&model),
    )
    .map_err(|e| CliError::Input(format!("building the controller: {e}")))?;
    let planar = planar_controller_for(&model, daemon_cfg.current_limits())
        .map_err(|e| CliError::Input(format!("building the planar controller: {e}")))?;
    let laws = check::Laws {
        controller: &controller,
        planar: planar.as_ref(),
        touchdown_compression_m: daemon_cfg.phase.touchdown_compression_m,
    };
    let timeline = Timeline::from_recording(&rec)
        .map_err(|e| CliError::Runtime(format!("{}: {e}", a.file.display())))?;
    if timeline.states.is_empty() {
        return Err(CliError::Runtime(format!(
            "{}: no state sample recorded: nothing to replay",
            a.file.display()
        )));
    }
    let out = check::replay(&timeline, laws, daemon_cfg.rt.period_s)
        .map_err(|e| CliError::Runtime(format!("{}: {e}", a.file.display())))?;
    let hint = if out.first_difference.is_some() {
        other_controller(&timeline, &daemon_cfg, &model, planar.as_ref())
    } else {
        None
    };
    report(&a, daemon_cfg.controller.kind.name(), &out).map_err(|e| match (e, hint) {
        (CliError::Runtime(m), Some(kind)) => CliError::Runtime(format!(
            "{m}\nnote: the recording replays identical with --controller {kind}: was hopperd \
             run with it? (`hopper log record --controller` notes it in the recording)"
        )),
        (e, _) => e,
    })
}

/// Another controller kind under which the whole recording replays identical, if one does (a
/// recording made without noting hopperd's `--controller`).
fn other_controller(
    t: &Timeline,
    cfg: &stack_config::DaemonConfig,
    model: &control::HopperConfig,
    planar: Option<&control::planar::controller::PlanarController>,
) -> Option<&'static str> {
    control::controller::ControllerKind::ALL
        .into_iter()
        .filter(|k| *k != cfg.controller.kind)
        .find(|k| {
            let mut c = cfg.clone();
            c.controller.kind = *k;
            controller_with_loop_for(
                c.controller.kind,
                model,
                c.current_limits(),
                &c.current_loop(),
            )
            .ok()
            .and_then(|ctl| {
                let laws = check::Laws {
                    controller: &ctl,
                    planar,
                    touchdown_compression_m: c.phase.touchdown_compression_m,
                };
                check::replay(t, laws, c.rt.period_s).ok()
            })
            .is_some_and(|o| o.first_difference.is_none() && o.on_plan > 0)
        })
        .map(|k| k.name())
}

fn report(a: &ReplayArgs, kind: &str, o: &check::Outcome) -> Result<(), CliError> {
    if a.json {
        let diff = o.first_difference.as_ref().map(|d| {
            json!({"cycle": d.cycle, "t_s": d.t_s, "phase": d.phase, "stance_id": d.stance_id,
                   "field": d.field, "recorded": d.recorded, "replayed": d.replayed})
        });
        println!(
            "{}",
            json!({"identical": o.first_difference.is_none(), "checked": o.checked,
                   "on_plan": o.on_plan, "on_fallback": o.on_fallback,
                   "unknown_fallback": o.unknown_fallback, "unknown_plan": o.unknown_plan,
                   "missing_cycles": o.missing_cycles,
                   "controller": kind, "first_difference": diff})
        );
    }
    match &o.first_difference {
        None => {
            if !a.json {
                println!(
                    "replay {}: identical: {} cycles re-run with the {kind} controller ({} in stance on a plan, {} on the fallback), every u_a, u_ff_a, u_efl_a bit-identical; not checkable: {} fallback cycles (u_FF before the recording), {} stance cycles (plan before the recording); {} cycles missing from the recording",
                    a.file.display(),
                    o.checked,
                    o.on_plan,
                    o.on_fallback,
                    o.unknown_fallback,
                    o.unknown_plan,
                    o.missing_cycles
                );
            }
            Ok(())
        }
        Some(d) => Err(CliError::Runtime(format!(
            "replay {}: DIFFERENT at cycle {} (t = {} s, {}, stance {}): {} recorded {} ({:#018x}), replayed {} ({:#018x}); {} cycles before it identical",
            a.file.display(),
            d.cycle,
            d.t_s,
            d.phase,
            d.stance_id,
            d.field,
            d.recorded,
            d.recorded.to_bits(),
            d.replayed,
            d.replayed.to_bits(),
            o.checked - 1
        ))),
    }
}
