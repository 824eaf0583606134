//! The replay check proper: every recorded state sample's currents recomputed with hopperd's own
//! code and compared bit for bit.
//!
//! **Taken from the recording**, per cycle: the estimate hopperd published (`la_m`, `l_m`,
//! `dla_m_per_s`, `dl_m_per_s`) and the actuator current it modelled (`i_est_a`, which the
//! fifth-order EFL reads), the phase, the stance id and the plan flags (`PLAN_ACTIVE`,
//! `PLAN_FALLBACK`) — i.e. the outcome of the estimator, the observer, the phase machine and the
//! plan bookkeeping; the cycle number (the recorded clock: hopperd's time since touchdown is
//! `(cycle − touchdown cycle) × period_s`, as in `daemon::cycle`); the touchdown cycle of each
//! stance (its Touchdown event, else its first stance sample); the first plan recorded for each
//! stance. **Taken from the daemon config** (the recording's copy, or `--config`): the period,
//! the controller kind (or `--controller`), the believed model and the current limits.
//! **Re-run**: the controller, built by `control::controller::controller_for` exactly as hopperd builds
//! it (and on the planar robot `control::planar::controller::planar_controller_for`'s, which gives the stance
//! law the leg state it sees and the flight hip torque), and per cycle the law hopperd applies in
//! that phase: zero current (idle, fault),
//! `Controller::flight_command` (armed, flight, stance before its plan), `command_on_table_with`
//! on the stance's plan with the EFL on the parameters the plan came with (`plan_efl`, as
//! hopperd's cycle) (stance with a plan), `Controller::fallback_command` at the last applied
//! plan's u_FF (fallback). Compared: `u_a`, `u_ff_a`, `u_efl_a`, the hip torque `tau_n_m` (0 on
//! the 1D robot) bit for bit, and the SATURATED flag. Not re-run: the estimator and the phase machine themselves (they need the raw CAN
//! frames), and the safety checks.

use crate::diag::timeline::Timeline;
use control::controller::{Controller, CurrentCommand};
use control::plan_table::{command_on_table_with, plan_efl};
use control::planar::StanceState2d;
use control::planar::controller::PlanarController;
use control::stance::StanceState;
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
    /// Stance cycles on a plan that the recording does not hold (published before it began).
    pub unknown_plan: u64,
    /// Cycles missing between the first and last recorded one.
    pub missing_cycles: u64,
    pub first_difference: Option<Difference>,
}

/// hopperd's laws as its cycle builds them: the controller, and the planar robot's.
#[derive(Clone, Copy)]
pub struct Laws<'a> {
    pub controller: &'a Controller,
    pub planar: Option<&'a PlanarController>,
    /// hopperd's `phase.touchdown_compression_m`: armed, the rod compressed beyond it is on the
    /// ground (no hip torque), else in the air (the leg-angle law, as in flight).
    pub touchdown_compression_m: f64,
}

/// Recomputes the currents of every sample of `t` (stopping at the first difference).
pub fn replay(t: &Timeline, laws: Laws<'_>, period_s: f64) -> Result<Outcome, String> {
    let mut out = Outcome::default();
    // hopperd's last applied u_FF: 0 before any plan, known only when the recording starts
    // before the first touchdown.
    let mut last_u_ff: Option<f64> = match t.states.first() {
        Some(s) if s.stance_id == 0 => Some(0.0),
        _ => None,
    };
    let mut prev: Option<&StateSample> = None;
    let mut prev_stance: Option<u64> = None;
    for s in &t.states {
        if let Some(p) = prev {
            out.missing_cycles += s.cycle - p.cycle - 1;
        }
        prev = Some(s);
        // Entering a new stance: the previous one's applied plan is now the last one applied.
        if prev_stance != Some(s.stance_id) {
            if let Some(u) = prev_stance.and_then(|prev| last_applied_u_ff(t, prev)) {
                last_u_ff = Some(u);
            }
            prev_stance = Some(s.stance_id);
        }
        let Some(cmd) = expected(t, laws, period_s, s, last_u_ff, &mut out)? else {
            continue;
        };
        out.checked += 1;
        if let Some(d) = compare(s, &cmd, hip_torque_n_m(laws, s)) {
            out.first_difference = Some(d);
            return Ok(out);
        }
    }
    Ok(out)
}

/// The u_FF of the plan stance `id` last ran on (the last receding re-solve it followed, else
/// its first plan), if it ran on one the recording holds: hopperd's fallback current after it.
fn last_applied_u_ff(t: &Timeline, id: u64) -> Option<f64> {
    let last = t
        .states
        .iter()
        .rfind(|s| s.stance_id == id && s.flags & state_flags::PLAN_ACTIVE != 0)?;
    t.plan_in_force(last).map(|(p, _)| p.u_ff_a)
}

/// The command hopperd's code gives for sample `s`; None when it cannot be known.
fn expected(
    t: &Timeline,
    laws: Laws<'_>,
    period_s: f64,
    s: &StateSample,
    last_u_ff: Option<f64>,
    out: &mut Outcome,
) -> Result<Option<CurrentCommand>, String> {
    let c = laws.controller;
    let phase = Phase::from_code(s.phase).map_err(|e| e.to_string())?;
    let cmd = match phase {
        Phase::Idle | Phase::Fault => CurrentCommand::default(),
        Phase::Armed | Phase::Flight => c.flight_command(),
        Phase::Stance if s.flags & state_flags::PLAN_ACTIVE != 0 => {
            let td = t.touchdowns.get(&s.stance_id).copied().ok_or_else(|| {
                format!("cycle {}: stance {} has no touchdown", s.cycle, s.stance_id)
            })?;
            let Some((plan, from)) = t.plan_in_force(s) else {
                out.unknown_plan += 1;
                return Ok(None);
            };
            let since_plan = s.cycle.checked_sub(from).ok_or_else(|| {
                format!(
                    "cycle {}: before its plan's start (cycle {from}; touchdown {td})",
                    s.cycle
                )
            })?;
            // As daemon::cycle::Cycle: the EFL on the parameters the plan came with.
            let efl = plan_efl(c, plan).map_err(|e| {
                format!(
                    "cycle {}: the plan of stance {}: {e} (hopperd refuses it)",
                    s.cycle, s.stance_id
                )
            })?;
            out.on_plan += 1;
            // As daemon::cycle::Cycle: the time since the plan in force starts.
            let t_s = since_plan as f64 * period_s;
            // The fifth-order law reads the actuator current hopperd modelled, as recorded: the
            // lag of the recorded commands is not it, since in lock-step a sample is published
            // (for the planner) before the plan taken in its cycle replaces its command.
            command_on_table_with(c, &efl, plan, t_s, &stance_state(laws, s), s.i_est_a)
        }
        Phase::Stance if s.flags & state_flags::PLAN_FALLBACK != 0 => {
            let Some(u) = last_u_ff else {
                out.unknown_fallback += 1;
                return Ok(None);
            };
            out.on_fallback += 1;
            c.fallback_command(u)
        }
        Phase::Stance => c.flight_command(),
    };
    Ok(Some(cmd))
}

/// As daemon::cycle::Cycle::stance_state: the 1D state, or the planar state as the corrected
/// controller sees it.
fn stance_state(laws: Laws<'_>, s: &StateSample) -> StanceState {
    match laws.planar {
        None => StanceState::from(s),
        Some(p) => p.leg_state_seen(&StanceState2d::from(s)),
    }
}

/// As daemon::cycle::Cycle::hip_torque_n_m: the flight leg-angle law on the planar robot in
/// flight and armed in the air, else 0.
fn hip_torque_n_m(laws: Laws<'_>, s: &StateSample) -> f64 {
    let in_the_air = match Phase::from_code(s.phase) {
        Ok(Phase::Flight) => true,
        Ok(Phase::Armed) => {
            laws.controller.planner().params().l0_m - s.l_m <= laws.touchdown_compression_m
        }
        _ => false,
    };
    match laws.planar {
        Some(p) if in_the_air => {
            p.leg_law()
                .torque_n_m(s.theta_rad, s.dtheta_rad_per_s, s.dx_m_per_s)
        }
        _ => 0.0,
    }
}

/// The first field where `s` and `cmd` differ (as hopperd publishes: non-finite parts as 0).
fn compare(s: &StateSample, cmd: &CurrentCommand, tau_n_m: f64) -> Option<Difference> {
    let f = |v: f64| if v.is_finite() { v } else { 0.0 };
    let saturated = |on: bool| if on { 1.0 } else { 0.0 };
    let fields = [
        ("u_a", s.u_a, cmd.u_a),
        ("u_ff_a", s.u_ff_a, f(cmd.u_ff_a)),
        ("u_efl_a", s.u_efl_a, f(cmd.u_efl_a)),
        ("tau_n_m", s.tau_n_m, tau_n_m),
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

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use control::HopperConfig;
    use control::controller::{ControllerKind, controller_for, controller_with_loop_for};
    use control::current_loop::CurrentLoopUse;
    use control::efl::EflOrder;
    use control::plan_table::{command_on_table, fill_plan};
    use ipc_types::{Plan, PlanValidity};
    use stack_config::{DEFAULT_HOPPERD_TOML, DaemonConfig};

    const DT_S: f64 = 0.001;

    fn laws(c: &Controller) -> Laws<'_> {
        Laws {
            controller: c,
            planar: None,
            touchdown_compression_m: 0.002,
        }
    }

    fn controller() -> Controller {
        let cfg = DaemonConfig::from_toml_str(DEFAULT_HOPPERD_TOML, "embedded").unwrap();
        controller_for(
            cfg.controller.kind,
            &HopperConfig::HOPPER_C,
            cfg.current_limits(),
        )
        .unwrap()
    }

    fn state(
        cycle: u64,
        phase: Phase,
        stance_id: u64,
        flags: u32,
        cmd: &CurrentCommand,
    ) -> StateSample {
        StateSample {
            cycle,
            t_s: cycle as f64 * DT_S,
            phase: phase.code(),
            flags: flags
                | if cmd.saturated {
                    state_flags::SATURATED
                } else {
                    0
                },
            stance_id,
            u_a: cmd.u_a,
            u_ff_a: cmd.u_ff_a,
            u_efl_a: cmd.u_efl_a,
            ..StateSample::zeroed()
        }
    }

    /// Idle, flight, stance 1 on its plan (touchdown at cycle 2), flight, stance 2 on the
    /// fallback; the currents as hopperd's code makes them.
    fn timeline(c: &Controller) -> Timeline {
        let m = HopperConfig::HOPPER_C.model;
        let td = StanceState {
            la_m: 0.0,
            l_m: m.l0_m,
            dla_m_per_s: 0.0,
            dl_m_per_s: -(2.0 * m.g_m_per_s2 * (0.65 - m.l0_m)).sqrt(),
        };
        let ff = c.on_touchdown(&td, 0.0, 0.7).unwrap();
        let mut plan = Box::new(Plan::zeroed());
        fill_plan(&ff, &m, 1, DT_S, &mut plan).unwrap();
        assert_ne!(plan.validity, PlanValidity::Invalid.code());
        // The plan carries another γ than the config's (the planner's online estimate: the
        // screw's efficiency): hopperd's EFL follows the stance on it, so replay must too.
        plan.gamma_n_per_a *= 0.9;
        let efl = plan_efl(c, &plan).unwrap();
        let mut t = Timeline::default();
        t.states
            .push(state(0, Phase::Idle, 0, 0, &CurrentCommand::default()));
        t.states
            .push(state(1, Phase::Flight, 0, 0, &c.flight_command()));
        for cycle in 2..8 {
            let mut x = ff.reference_state_at((cycle - 2) as f64 * DT_S);
            x.l_m -= 0.001;
            let cmd =
                command_on_table_with(c, &efl, &plan, (cycle - 2) as f64 * DT_S, &x, f64::NAN);
            let own = command_on_table(c, &plan, (cycle - 2) as f64 * DT_S, &x);
            assert_ne!(
                cmd.u_efl_a, own.u_efl_a,
                "the plan's parameters matter here"
            );
            let mut s = state(cycle, Phase::Stance, 1, state_flags::PLAN_ACTIVE, &cmd);
            (s.la_m, s.l_m, s.dla_m_per_s, s.dl_m_per_s) =
                (x.la_m, x.l_m, x.dla_m_per_s, x.dl_m_per_s);
            t.states.push(s);
        }
        t.states
            .push(state(8, Phase::Flight, 1, 0, &c.flight_command()));
        let fb = c.fallback_command(plan.u_ff_a);
        for cycle in 9..12 {
            t.states.push(state(
                cycle,
                Phase::Stance,
                2,
                state_flags::PLAN_FALLBACK,
                &fb,
            ));
        }
        t.touchdowns.insert(1, 2);
        t.touchdowns.insert(2, 9);
        t.plans.insert(1, plan);
        t
    }

    #[test]
    fn hopperds_currents_replay_identical_on_plan_and_fallback() {
        let c = controller();
        let o = replay(&timeline(&c), laws(&c), DT_S).unwrap();
        assert_eq!(o.first_difference, None);
        assert_eq!((o.checked, o.on_plan, o.on_fallback), (12, 6, 3));
        assert_ne!(o.on_plan, 0);
    }

    /// The fifth-order FF+EFL, as hopperd builds it with `controller.efl_order = 5`.
    fn fifth_order_controller() -> Controller {
        let cfg = DaemonConfig::from_toml_str(DEFAULT_HOPPERD_TOML, "embedded").unwrap();
        let current_loop = CurrentLoopUse {
            efl_order: EflOrder::Five,
            ..cfg.current_loop()
        };
        let c = controller_with_loop_for(
            ControllerKind::FfEfl,
            &HopperConfig::HOPPER_C,
            cfg.current_limits(),
            &current_loop,
        )
        .unwrap();
        assert!(c.efl().fifth().is_some());
        c
    }

    #[test]
    fn the_fifth_order_law_is_replayed_on_the_recorded_current() {
        let c = fifth_order_controller();
        let mut t = timeline(&c);
        // hopperd's modelled current is not the lag of the recorded commands (its lock-step
        // touchdown sample went out with the flight command): the stance's currents made on
        // other currents than that lag, as hopperd made them, replay identical.
        let plan = t.plans[&1].clone();
        let efl = plan_efl(&c, &plan).unwrap();
        for s in t
            .states
            .iter_mut()
            .filter(|s| s.stance_id == 1 && s.cycle >= 2)
        {
            if s.flags & state_flags::PLAN_ACTIVE == 0 {
                continue;
            }
            s.i_est_a = 4.0 + s.cycle as f64;
            let t_s = (s.cycle - 2) as f64 * DT_S;
            let cmd =
                command_on_table_with(&c, &efl, &plan, t_s, &StanceState::from(&*s), s.i_est_a);
            s.u_a = cmd.u_a;
            s.u_ff_a = cmd.u_ff_a;
            s.u_efl_a = cmd.u_efl_a;
            s.flags = (s.flags & !state_flags::SATURATED)
                | if cmd.saturated {
                    state_flags::SATURATED
                } else {
                    0
                };
        }
        let o = replay(&t, laws(&c), DT_S).unwrap();
        assert_eq!(o.first_difference, None);
        assert_eq!((o.on_plan, o.unknown_plan), (6, 0));
        // The current matters: one recorded current off by 1 A is a difference at its cycle.
        t.states[4].i_est_a += 1.0;
        let d = replay(&t, laws(&c), DT_S)
            .unwrap()
            .first_difference
            .unwrap();
        assert_eq!(d.cycle, 4);
    }

    #[test]
    fn the_first_changed_field_is_reported_with_both_values() {
        let c = controller();
        let mut t = timeline(&c);
        let s = &mut t.states[5];
        let recorded = s.u_efl_a + 1e-9;
        s.u_efl_a = recorded;
        t.states[7].u_a += 1.0;
        let d = replay(&t, laws(&c), DT_S)
            .unwrap()
            .first_difference
            .unwrap();
        assert_eq!((d.cycle, d.field, d.stance_id), (5, "u_efl_a", 1));
        assert_eq!(d.recorded, recorded);
        assert_ne!(d.replayed.to_bits(), recorded.to_bits());
        // A touchdown one cycle earlier shifts the reference: found at the first stance sample;
        // one later makes that sample precede its own touchdown, which is refused.
        let mut t = timeline(&c);
        t.touchdowns.insert(1, 1);
        let d = replay(&t, laws(&c), DT_S)
            .unwrap()
            .first_difference
            .unwrap();
        assert_eq!(d.cycle, 2);
        t.touchdowns.insert(1, 3);
        assert!(
            replay(&t, laws(&c), DT_S)
                .unwrap_err()
                .contains("before its plan's start")
        );
    }

    /// `t` (of [`timeline`]) with stance 1 re-solved from cycle 5 (the receding FF): cycles 5–7
    /// on the re-solve, the fallback of stance 2 at its u_FF.
    fn with_replan(c: &Controller, t: &mut Timeline) -> Box<Plan> {
        let m = HopperConfig::HOPPER_C.model;
        let x5 = StanceState {
            la_m: 0.002,
            l_m: m.l0_m - 0.004,
            dla_m_per_s: 0.1,
            dl_m_per_s: -1.5,
        };
        let ff = c.on_touchdown(&x5, 0.0, 0.72).unwrap();
        let mut plan = Box::new(Plan::zeroed());
        fill_plan(&ff, &m, 1, DT_S, &mut plan).unwrap();
        plan.from_cycle = 5;
        let efl = plan_efl(c, &plan).unwrap();
        for s in &mut t.states[2..8] {
            s.plan_from_cycle = 2;
        }
        for s in &mut t.states[5..8] {
            let x = StanceState::from(&*s);
            let cmd = command_on_table_with(c, &efl, &plan, (s.cycle - 5) as f64 * DT_S, &x, 0.0);
            (s.u_a, s.u_ff_a, s.u_efl_a) = (cmd.u_a, cmd.u_ff_a, cmd.u_efl_a);
            s.flags = state_flags::PLAN_ACTIVE
                | if cmd.saturated {
                    state_flags::SATURATED
                } else {
                    0
                };
            s.plan_from_cycle = 5;
        }
        let fb = c.fallback_command(plan.u_ff_a);
        for s in &mut t.states[9..12] {
            (s.u_a, s.u_ff_a, s.u_efl_a) = (fb.u_a, fb.u_ff_a, fb.u_efl_a);
        }
        t.replans.insert((1, 5), plan.clone());
        plan
    }

    #[test]
    fn a_receding_re_solve_is_replayed_from_its_cycle_and_its_u_ff_is_the_fallbacks() {
        let c = controller();
        let mut t = timeline(&c);
        let plan = with_replan(&c, &mut t);
        assert_ne!(plan.u_ff_a, t.plans[&1].u_ff_a);
        let o = replay(&t, laws(&c), DT_S).unwrap();
        assert_eq!(o.first_difference, None);
        assert_eq!((o.checked, o.on_plan, o.on_fallback), (12, 6, 3));
        // Read as the first plan (a replay that ignored plan_from_cycle): differs at cycle 5.
        let mut wrong = timeline(&c);
        with_replan(&c, &mut wrong);
        wrong.replans.clear();
        let o = replay(&wrong, laws(&c), DT_S).unwrap();
        assert_eq!(o.unknown_plan, 3, "the re-solve is not recorded");
        for s in &mut wrong.states[5..8] {
            s.plan_from_cycle = 2;
        }
        let d = replay(&wrong, laws(&c), DT_S)
            .unwrap()
            .first_difference
            .unwrap();
        assert_eq!(d.cycle, 5);
    }

    #[test]
    fn a_recording_begun_mid_run_skips_what_it_cannot_know() {
        let c = controller();
        let mut t = timeline(&c);
        // Begins inside stance 1 without its plan: those cycles and the fallback (whose u_FF
        // is the unrecorded plan's) cannot be checked; the flight can.
        t.states.drain(..4);
        t.plans.clear();
        let o = replay(&t, laws(&c), DT_S).unwrap();
        assert_eq!(o.first_difference, None);
        assert_eq!((o.unknown_plan, o.unknown_fallback, o.checked), (4, 3, 1));
        t.states.remove(1);
        assert_eq!(replay(&t, laws(&c), DT_S).unwrap().missing_cycles, 1);
    }
}
