#![allow(clippy::unwrap_used)]
use control::controller::ControllerKind;
use control::identify::{Estimator, EstimatorParams};
use control::observer::ObserverParams;
use control::{HopperConfig, ModelParams};
use plant_sim::closed_loop::{IdentInputs, Replan, run_apex_schedule_identifying_on};
use studies::closed_loop::{LoopSetup, ReplanChoice, loop_settings, observer_for};
use studies::identify::{ae_from_pct, learn};
use studies::schedule::Schedule;

#[test]
fn gap() {
    let cfg = HopperConfig::HOPPER_C;
    let wrong = ModelParams {
        f1_n: 1.75,
        b1_n_s_per_m: 30.0,
        ..cfg.model
    };
    let realism =
        plant_sim::realism::Profile::load(std::path::Path::new("../config/realism/robot.toml"))
            .unwrap()
            .nominal();
    let s = Schedule::parse(
        studies::schedule::BUILT_IN,
        "b",
        cfg.model.l0_m,
        cfg.sim.terrain_amplitude_m,
    )
    .unwrap();
    let schedule = Schedule {
        initial_apex_m: s.initial_apex_m,
        apex_m: s.apex_m[..30].to_vec(),
    };
    let kind = ControllerKind::Ff;
    let setup = LoopSetup {
        cfg,
        believed: wrong,
        kind,
        jounce_ff: false,
        seed: cfg.sim.seed,
        realism,
        observer: observer_for(&realism, true),
        replan: ReplanChoice::Always(Replan::Off),
        sink_weight: studies::closed_loop::sink_weight_for(&realism, true),
        current_loop: control::current_loop::CurrentLoopUse {
            omega_c_rad_per_s: studies::closed_loop::believed_current_bandwidth_rad_per_s(&realism),
            ff: control::current_loop::DEFAULT_FF_CURRENT_LOOP,
            efl_order: control::current_loop::DEFAULT_EFL_ORDER,
        },
    };
    let l = learn(&setup, &schedule, kind, wrong).unwrap();
    let e = |i: usize| {
        let x = &l.estimates[i];
        (x.gamma_n_per_a, x.b1_n_s_per_m, x.f1_n)
    };
    eprintln!(
        "study: AE11 {:.3} est10 {:?} est30 {:?}",
        ae_from_pct(&l.result, 11),
        e(9),
        e(29)
    );
    let wc = setup.controller(kind, &wrong).unwrap();
    let settings = loop_settings(&setup, &schedule).unwrap();
    for age_s in [0.0, 0.000125, 0.000625, 0.00075, 0.001] {
        let est = Estimator::new(
            &cfg.model,
            EstimatorParams {
                position_age_s: age_s,
                ..EstimatorParams::DEFAULT
            },
            settings.control_period_s,
        )
        .unwrap()
        .starting_at(&wrong)
        .unwrap();
        let r = run_apex_schedule_identifying_on(
            &cfg,
            &wc,
            est,
            IdentInputs::Published {
                current_bandwidth_rad_per_s: ObserverParams::DEFAULT.current_bandwidth_rad_per_s,
            },
            &schedule.apex_m,
            &settings,
        )
        .unwrap();
        let e = |i: usize| {
            let x = &r.estimates[i];
            (x.gamma_n_per_a, x.b1_n_s_per_m, x.f1_n)
        };
        let worst = (0..30)
            .map(|i| {
                (100.0 * r.result.hops[i].relative_error().abs()
                    - 100.0 * l.result.hops[i].relative_error().abs())
                .abs()
            })
            .fold(0.0, f64::max);
        eprintln!(
            "published age {age_s}: AE11 {:.3} worst-hop diff {worst:.3} est10 {:?} est30 {:?}",
            ae_from_pct(&r.result, 11),
            e(9),
            e(29)
        );
    }
}
