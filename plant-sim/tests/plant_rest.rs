//! Dying hops come to rest on the leg rod's extension stop instead of bouncing forever (Zeno),
//! and `Plant::advance` always returns with a bounded amount of work.

#![allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report

use control::ModelParams;
use plant_sim::{
    CarriageMode, LegMode, MAX_EVENTS_PER_STEP, Phase, Plant, PlantEvent, ROD_STOP_REST_RISE_M,
    Terrain,
};

const P: ModelParams = ModelParams::HOPPER_C;
const DT_S: f64 = 1e-3;
/// The repro of the freeze: this current held in stance and flight makes the hops die out.
const U_REPRO_A: f64 = 2.46;

fn repro_plant() -> Plant {
    Plant::new(P, Terrain::new(1, 0.01).unwrap(), 0.6).unwrap()
}

/// What a run of `advance` calls saw.
#[derive(Default)]
struct RunLog {
    most_events_in_a_call: usize,
    worst_energy_drift_j: f64,
    last_event_t_s: f64,
    liftoff_speeds_m_per_s: Vec<f64>,
}

/// Holds `u_a` for `t_s`, checking every call: not rejected, within its work budget, every event
/// listed.
fn run(plant: &mut Plant, u_a: f64, t_s: f64, log: &mut RunLog) {
    let e0 = plant.energy().total_j();
    let n = (t_s / DT_S).round() as usize;
    for _ in 0..n {
        let report = plant.advance(u_a, DT_S);
        assert!(report.rejected.is_none());
        assert!(
            !report.work_limit_hit,
            "work limit at t = {}",
            plant.state().t_s
        );
        assert_eq!(report.dropped, 0);
        log.most_events_in_a_call = log.most_events_in_a_call.max(report.located_events);
        if report.located_events > 0 {
            log.last_event_t_s = plant.state().t_s;
        }
        for e in report.events() {
            if let PlantEvent::Liftoff { dl_m_per_s, .. } = e {
                log.liftoff_speeds_m_per_s.push(dl_m_per_s);
            }
        }
        let drift = (plant.energy().total_j() - e0).abs();
        log.worst_energy_drift_j = log.worst_energy_drift_j.max(drift);
    }
}

/// The net leg force at the rod stop, k (c + La) − ms g (positive pushes into the stop).
fn leg_force_at_stop_n(la_m: f64) -> f64 {
    P.k_n_per_m * (P.c_m + la_m) - P.ms_kg * P.g_m_per_s2
}

/// The repro (it froze `advance` from t ≈ 3.69 s): 10 s of it now run with a handful of events
/// per call, energy closed, and the hopper ends at rest on the ground, the rod on its stop.
#[test]
fn dying_hops_come_to_rest_on_the_rod_stop() {
    let mut plant = repro_plant();
    let mut log = RunLog::default();
    run(&mut plant, U_REPRO_A, 10.0, &mut log);
    // A physical period holds a few events; the list's capacity is far above what we saw.
    assert!(
        log.most_events_in_a_call <= MAX_EVENTS_PER_STEP,
        "{} events in one call",
        log.most_events_in_a_call
    );
    assert!(
        log.worst_energy_drift_j < 1e-6,
        "{}",
        log.worst_energy_drift_j
    );
    let s = plant.state();
    assert_eq!((s.phase, s.leg), (Phase::Stance, Some(LegMode::AtStop)));
    assert_eq!(
        (s.hip_dy_m_per_s, s.dl_m_per_s, s.dla_m_per_s),
        (0.0, 0.0, 0.0)
    );
    assert!((s.l_m - P.l0_m).abs() < 1e-12);
    assert!((s.hip_y_m - (s.ground_m + P.l0_m)).abs() < 1e-12);
    assert!(leg_force_at_stop_n(s.la_m) >= -P.f2_n);
    // At rest: nothing has happened for the last seconds of the run.
    assert!(
        log.last_event_t_s < 9.0,
        "last event at {} s",
        log.last_event_t_s
    );
    assert!(plant.energy().rod_stop_j > 0.0);
    // Every lift-off that did happen rises at least the rest threshold.
    let v_min = (2.0 * P.g_m_per_s2 * ROD_STOP_REST_RISE_M).sqrt();
    assert!(!log.liftoff_speeds_m_per_s.is_empty());
    for v in &log.liftoff_speeds_m_per_s {
        assert!(
            P.ms_kg * v / (P.ms_kg + P.mf_kg) >= v_min,
            "lift-off at {v} m/s"
        );
    }
}

/// At rest on the stop, u = 0 lets the carriage return home; the leg force there, k c − ms g,
/// compresses the leg beyond f2, so it leaves the stop and settles in static equilibrium with the
/// foot still down.
#[test]
fn the_leg_leaves_the_stop_when_the_carriage_stops_pushing() {
    assert!(leg_force_at_stop_n(0.0) < -P.f2_n);
    let mut plant = repro_plant();
    let mut log = RunLog::default();
    run(&mut plant, U_REPRO_A, 6.0, &mut log);
    assert_eq!(plant.state().leg, Some(LegMode::AtStop));
    let mut left_the_stop = false;
    for _ in 0..5000 {
        plant.advance(0.0, DT_S);
        let s = plant.state();
        assert_eq!(s.phase, Phase::Stance);
        left_the_stop |= s.leg == Some(LegMode::Compress);
    }
    assert!(left_the_stop);
    let s = plant.state();
    assert_eq!(
        (s.leg, s.carriage),
        (Some(LegMode::Stuck), CarriageMode::Home)
    );
    assert!(s.l_m < P.l0_m);
    let net = P.k_n_per_m * (P.c_m + P.l0_m - s.l_m) - P.ms_kg * P.g_m_per_s2;
    assert!(net.abs() <= P.f2_n, "net leg force {net} N exceeds f2");
}

/// Over many currents held constant (the hops die out for each: the rest on the stop or on
/// friction is reached for every one) on rough terrain, no call comes near its work budget and
/// the energy closes.
#[test]
fn advance_stays_bounded_for_any_constant_current() {
    for u_a in (0..=20).map(|i| f64::from(i) * 0.25) {
        let mut plant = Plant::new(P, Terrain::new(4, 0.01).unwrap(), 0.7).unwrap();
        let mut log = RunLog::default();
        run(&mut plant, u_a, 6.0, &mut log);
        assert!(log.most_events_in_a_call <= MAX_EVENTS_PER_STEP, "u {u_a}");
        assert!(
            log.worst_energy_drift_j < 1e-6,
            "u {u_a}: {}",
            log.worst_energy_drift_j
        );
    }
}
