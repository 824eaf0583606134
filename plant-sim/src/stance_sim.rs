//! One stance integrated numerically from a touchdown state at constant current, to lift-off.

use control::ModelParams;

use crate::dynamics::Field;
use crate::dynamics::{LA, N, validate_params};
use crate::energy::EnergyAccount;
use crate::error::{PlantError, check_input};
use crate::hybrid::{DEFAULT_STEP_S, Fired, Hybrid1d, StepTaken, reintegrate};
use crate::modes::{LegMode, ModesSeen, Phase, stance_label};

/// A stance that has not lifted off after this long is reported as an error.
pub const STANCE_TIME_LIMIT_S: f64 = 30.0;
/// Recording finer than this would only fill memory.
pub const MIN_RECORD_DT_S: f64 = 1e-6;

/// One recorded point of a stance trajectory.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StanceSample {
    pub t_s: f64,
    /// [La, L, L̇a, L̇].
    pub x: [f64; 4],
    /// The stance mode label, e.g. "slide+/compress".
    pub mode: &'static str,
}

/// The numerical stance.
#[derive(Debug, Clone, PartialEq)]
pub struct NumericStance {
    /// [La, L, L̇a, L̇] when L returns to L0 (before the momentum map of lift-off).
    pub liftoff: [f64; 4],
    pub stance_time_s: f64,
    /// The largest carriage position during the stance.
    pub la_max_m: f64,
    /// Changes of the carriage or leg mode between touchdown and lift-off.
    pub mode_changes: usize,
    /// Stance mode labels in the order they occurred (first the touchdown mode).
    pub mode_sequence: Vec<&'static str>,
    /// Every `record_dt_s` from touchdown, plus the lift-off point; empty when not recording.
    pub samples: Vec<StanceSample>,
    pub modes_seen: ModesSeen,
    /// max |total energy − its touchdown value| over the stance (a measure of integration error).
    pub energy_drift_j: f64,
    /// The plant's energy account just after lift-off (the lift-off loss booked), losses counted
    /// from the start of the simulation (touchdown for `simulate_stance`, the apex for `hop`).
    pub energy: EnergyAccount,
}

/// Integrates one stance with the default internal step (`DEFAULT_STEP_S`).
///
/// `touchdown` is [La, L, L̇a, L̇] on ground 0: La within the stops and not moving into one,
/// 0 < L ≤ L0. `record_dt_s`, if given, records the trajectory at that period (≥ 1 µs); the
/// samples are interpolated by re-integration, so recording does not change the result.
pub fn simulate_stance(
    params: &ModelParams,
    touchdown: [f64; 4],
    u_a: f64,
    record_dt_s: Option<f64>,
) -> Result<NumericStance, PlantError> {
    simulate_stance_with_step(params, touchdown, u_a, record_dt_s, DEFAULT_STEP_S)
}

/// `simulate_stance` with an explicit internal RK4 step (for convergence studies).
pub fn simulate_stance_with_step(
    params: &ModelParams,
    touchdown: [f64; 4],
    u_a: f64,
    record_dt_s: Option<f64>,
    step_s: f64,
) -> Result<NumericStance, PlantError> {
    validate_params(params)?;
    validate_touchdown(params, touchdown)?;
    check_input("u_a", u_a, true, "must be finite")?;
    check_input("step_s", step_s, step_s > 0.0, "must be finite and > 0")?;
    if let Some(dt) = record_dt_s {
        check_input(
            "record_dt_s",
            dt,
            dt >= MIN_RECORD_DT_S,
            "must be >= 1e-6 s",
        )?;
    }
    let mut sim = Hybrid1d::in_stance(*params, touchdown, u_a, step_s);
    let e_ref = sim.energy().total_j();
    run_stance(&mut sim, record_dt_s, e_ref)
}

fn validate_touchdown(p: &ModelParams, s: [f64; 4]) -> Result<(), PlantError> {
    let [la, l, dla, dl] = s;
    check_input(
        "la_m",
        la,
        (0.0..=p.la_max_m).contains(&la),
        "must lie in [0, la_max_m]",
    )?;
    check_input("l_m", l, l > 0.0 && l <= p.l0_m, "must lie in (0, l0_m]")?;
    let into_stop = (la <= 0.0 && dla < 0.0) || (la >= p.la_max_m && dla > 0.0);
    check_input(
        "dla_m_per_s",
        dla,
        !into_stop,
        "must not move the carriage into a stop",
    )?;
    check_input("dl_m_per_s", dl, true, "must be finite")
}

/// Steps a stance simulation until lift-off (leaving `sim` just after it, in flight), recording
/// as asked; the energy drift is measured against `e_ref_j`.
pub(crate) fn run_stance(
    sim: &mut Hybrid1d,
    record_dt_s: Option<f64>,
    e_ref_j: f64,
) -> Result<NumericStance, PlantError> {
    let t_start = sim.t_s;
    let label = stance_label(sim.field.mode.carriage, sim.field.mode.leg);
    let mut out = NumericStance {
        liftoff: Hybrid1d::stance_vector(&sim.field, &sim.x),
        stance_time_s: 0.0,
        la_max_m: sim.x[LA],
        mode_changes: 0,
        mode_sequence: vec![label],
        samples: Vec::new(),
        modes_seen: ModesSeen::default(),
        energy_drift_j: 0.0,
        energy: sim.energy(),
    };
    out.modes_seen
        .record(sim.field.mode.carriage, sim.field.mode.leg);
    let mut recorder = record_dt_s.map(|dt| Recorder { dt_s: dt, next: 0 });
    let t_limit = t_start + STANCE_TIME_LIMIT_S;
    loop {
        let leg_at_rest = matches!(sim.field.mode.leg, LegMode::Stuck | LegMode::AtStop);
        if sim.field.mode.carriage.at_rest() && leg_at_rest {
            let (l_m, _) = sim.leg();
            return Err(PlantError::StanceAtRest {
                t_s: sim.t_s - t_start,
                l_m,
            });
        }
        if sim.t_s >= t_limit {
            return Err(PlantError::StanceTimeout {
                limit_s: STANCE_TIME_LIMIT_S,
            });
        }
        let taken = sim.step_until(t_limit);
        if let Some(rec) = recorder.as_mut() {
            rec.record(&taken, sim.t_s, t_start, &mut out.samples);
        }
        out.la_max_m = out.la_max_m.max(sim.x[LA]);
        out.energy_drift_j = out
            .energy_drift_j
            .max((sim.energy().total_j() - e_ref_j).abs());
        match taken.fired {
            Some(Fired::Liftoff { dl_m_per_s }) => {
                let mut liftoff = Hybrid1d::stance_vector(&taken.field0, &sim.x);
                liftoff[3] = dl_m_per_s;
                out.liftoff = liftoff;
                out.stance_time_s = sim.t_s - t_start;
                out.energy = sim.energy();
                if recorder.is_some() {
                    out.samples
                        .push(sample(out.stance_time_s, liftoff, &taken.field0));
                }
                return Ok(out);
            }
            Some(Fired::Mode) => {
                out.mode_changes += 1;
                out.modes_seen
                    .record(sim.field.mode.carriage, sim.field.mode.leg);
                out.mode_sequence
                    .push(stance_label(sim.field.mode.carriage, sim.field.mode.leg));
            }
            _ => {}
        }
    }
}

/// Samples every `dt_s` from the stance start.
struct Recorder {
    dt_s: f64,
    next: usize,
}

impl Recorder {
    /// Records the sample times inside the step just taken (which ended at `t_end_s`), by
    /// re-integrating from the step start in the mode of the step.
    fn record(
        &mut self,
        step: &StepTaken<Field, N>,
        t_end_s: f64,
        t_start_s: f64,
        out: &mut Vec<StanceSample>,
    ) {
        loop {
            let t_rel = self.next as f64 * self.dt_s;
            let t = t_start_s + t_rel;
            if t > t_end_s {
                return;
            }
            let x = reintegrate(&step.field0, &step.x0, (t - step.t0_s).max(0.0));
            out.push(sample(
                t_rel,
                Hybrid1d::stance_vector(&step.field0, &x),
                &step.field0,
            ));
            self.next += 1;
        }
    }
}

fn sample(t_s: f64, x: [f64; 4], field: &Field) -> StanceSample {
    debug_assert_eq!(field.mode.phase, Phase::Stance);
    StanceSample {
        t_s,
        x,
        mode: stance_label(field.mode.carriage, field.mode.leg),
    }
}
