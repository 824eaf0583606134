//! The replay check proper: every recorded state sample's currents recomputed with hopperd's own
//! code and compared bit for bit.
//!
//! **Taken from the recording**, per cycle: the estimate hopperd published (`la_m`, `l_m`,
//! `dla_m_per_s`, `dl_m_per_s`), the phase, the stance id and the plan flags (`PLAN_ACTIVE`,
//! `PLAN_FALLBACK`) — i.e. the outcome of the estimator, the phase machine and the plan
//! bookkeeping; the cycle number (the recorded clock: hopperd's time since touchdown is
//! `(cycle − touchdown cycle) × period_s`, as in `daemon::cycle`); the touchdown cycle of each
//! stance (its Touchdown event, else its first stance sample); the first plan recorded for each
//! stance. **Taken from the daemon config** (the recording's copy, or `--config`): the period,
//! the controller kind (or `--controller`), the believed model and the current limits.
//! **Re-run**: the controller, built by `daemon::cycle::controller_for` exactly as hopperd builds
//! it, and per cycle the law hopperd applies in that phase: zero current (idle, fault),
//! `Controller::flight_command` (armed, flight, stance before its plan), `command_on_table` on
//! the stance's plan (stance with a plan), `daemon::cycle::fallback_command` at the last applied
//! plan's u_FF (fallback). Compared: `u_a`, `u_ff_a`, `u_efl_a` bit for bit, and the SATURATED
//! flag. Not re-run: the estimator and the phase machine themselves (they need the raw CAN
//! frames), and the safety checks.

use crate::diag::timeline::Timeline;
use control::controller::{Controller, CurrentCommand};
use control::stance::StanceState;
use daemon::cycle::fallback_command;
use daemon::reference::command_on_table;
use ipc_types::{Phase, StateSample, state_flags};

/// The first difference found.
#[derive(Debug, Clone, PartialEq)]
pub struct Difference {
    pub cycle: u64,
    pub t_s: f64,
    pub phase: String,
    pub stance_id: u64,
    pub field: &'static str,
    pub recorded: f64,
    pub replayed: f64,
}

/// What a replay went through.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Outcome {
    /// Cycles whose currents were recomputed and compared.
    pub checked: u64,
    /// Of those, in stance on a plan / on the fallback.
    pub on_plan: u64,
    pub on_fallback: u64,
    /// Fallback cycles before any applied plan of a recording that began mid-run: hopperd's
    /// fallback current (the last applied plan's u_FF) is unknown there.
    pub unknown_fallback: u64,
    /// Cycles missing between the first and last recorded one.
    pub missing_cycles: u64,
    pub first_difference: Option<Difference>,
}

/// Recomputes the currents of every sample of `t` (stopping at the first difference).
pub fn replay(t: &Timeline, controller: &Controller, period_s: f64) -> Result<Outcome, String> {
    let mut out = Outcome::default();
    // hopperd's last applied u_FF: 0 before any plan, known only when the recording starts
    // before the first touchdown.
    let mut last_u_ff: Option<f64> = match t.states.first() {
        Some(s) if s.stance_id == 0 => Some(0.0),
        _ => None,
    };
    let mut prev_cycle: Option<u64> = None;
    let mut prev_stance: Option<u64> = None;
    for s in &t.states {
        if let Some(p) = prev_cycle {
            out.missing_cycles += s.cycle - p - 1;
        }
        prev_cycle = Some(s.cycle);
        // Entering a new stance: the previous one's applied plan is now the last one applied.
        if prev_stance != Some(s.stance_id) {
            if let Some(prev) = prev_stance
                && stance_had_plan(t, prev)
                && let Some(p) = t.usable_plan(prev)
            {
                last_u_ff = Some(p.u_ff_a);
            }
            prev_stance = Some(s.stance_id);
        }
        let Some(cmd) = expected(t, controller, period_s, s, last_u_ff, &mut out)? else {
            continue;
        };
        out.checked += 1;
        if let Some(d) = compare(s, &cmd) {
            out.first_difference = Some(d);
            return Ok(out);
        }
    }
    Ok(out)
}

/// Some sample of stance `id` ran on its plan.
fn stance_had_plan(t: &Timeline, id: u64) -> bool {
    t.states
        .iter()
        .any(|s| s.stance_id == id && s.flags & state_flags::PLAN_ACTIVE != 0)
}

/// The command hopperd's code gives for sample `s`; None when it cannot be known.
fn expected(
    t: &Timeline,
    c: &Controller,
    period_s: f64,
    s: &StateSample,
    last_u_ff: Option<f64>,
    out: &mut Outcome,
) -> Result<Option<CurrentCommand>, String> {
    let phase = Phase::from_code(s.phase).map_err(|e| e.to_string())?;
    let cmd = match phase {
        Phase::Idle | Phase::Fault => CurrentCommand::default(),
        Phase::Armed | Phase::Flight => c.flight_command(),
        Phase::Stance if s.flags & state_flags::PLAN_ACTIVE != 0 => {
            let plan = t.usable_plan(s.stance_id).ok_or_else(|| {
                format!(
                    "cycle {}: stance {} ran on a plan that is not in the recording",
                    s.cycle, s.stance_id
                )
            })?;
            let td = t.touchdowns.get(&s.stance_id).copied().ok_or_else(|| {
                format!("cycle {}: stance {} has no touchdown", s.cycle, s.stance_id)
            })?;
            let since_td = s.cycle.checked_sub(td).ok_or_else(|| {
                format!(
                    "cycle {}: before its stance's touchdown (cycle {td})",
                    s.cycle
                )
            })?;
            out.on_plan += 1;
            // As daemon::cycle::Cycle::since_touchdown_s.
            let t_s = since_td as f64 * period_s;
            command_on_table(c, plan, t_s, &stance_state(s))
        }
        Phase::Stance if s.flags & state_flags::PLAN_FALLBACK != 0 => {
            let Some(u) = last_u_ff else {
                out.unknown_fallback += 1;
                return Ok(None);
            };
            out.on_fallback += 1;
            fallback_command(c, u)
        }
        Phase::Stance => c.flight_command(),
    };
    Ok(Some(cmd))
}

fn stance_state(s: &StateSample) -> StanceState {
    StanceState {
        la_m: s.la_m,
        l_m: s.l_m,
        dla_m_per_s: s.dla_m_per_s,
        dl_m_per_s: s.dl_m_per_s,
    }
}

/// The first field where `s` and `cmd` differ (as hopperd publishes: non-finite parts as 0).
fn compare(s: &StateSample, cmd: &CurrentCommand) -> Option<Difference> {
    let f = |v: f64| if v.is_finite() { v } else { 0.0 };
    let saturated = |on: bool| if on { 1.0 } else { 0.0 };
    let fields = [
        ("u_a", s.u_a, cmd.u_a),
        ("u_ff_a", s.u_ff_a, f(cmd.u_ff_a)),
        ("u_efl_a", s.u_efl_a, f(cmd.u_efl_a)),
        (
            "saturated",
            saturated(s.flags & state_flags::SATURATED != 0),
            saturated(cmd.saturated),
        ),
    ];
    fields
        .into_iter()
        .find(|(_, rec, rep)| rec.to_bits() != rep.to_bits())
        .map(|(field, recorded, replayed)| Difference {
            cycle: s.cycle,
            t_s: s.t_s,
            phase: crate::diag::json::phase_name(s.phase),
            stance_id: s.stance_id,
            field,
            recorded,
            replayed,
        })
}
