//! The controllers with the drive's current loop in their model (docs/model.md §5), on the
//! idealised robot with only its drive's first-order current loop on (no force error, no
//! sensing, timing, mechanics or floor effects): the FF planning with the lagged current lands
//! the robot closer to its targets than the paper's FF, the fifth-order EFL, which knows the
//! current lags, tracks closer than the fourth-order one, and FF+EFL on the lag-aware plan is
//! exact with either order.

#![allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report

use control::HopperConfig;
use control::controller::{Controller, ControllerKind};
use control::current_loop::CurrentLoopUse;
use control::efl::EflOrder;
use plant_sim::Terrain;
use plant_sim::closed_loop::{Detection, LoopSettings, Replan, RunResult, run_apex_schedule};
use plant_sim::realism::{DriveEffects, Realism};

const CFG: HopperConfig = HopperConfig::HOPPER_C;
/// From config/study-apex.toml's start: climbs, a hold and descents.
const SCHEDULE: [f64; 8] = [0.674, 0.714, 0.754, 0.784, 0.784, 0.739, 0.704, 0.674];
const OMEGA_C: f64 = 1000.0;

/// The idealised robot whose drive has a first-order current loop at ODrive's default bandwidth
/// and nothing else: its force per ampere is the believed γ.
fn current_loop_only() -> Realism {
    Realism {
        drive: DriveEffects {
            enabled: true,
            current_bandwidth_rad_per_s: OMEGA_C,
            ..DriveEffects::IDEAL
        },
        ..Realism::IDEAL
    }
}

fn run(kind: ControllerKind, ff: bool, efl_order: EflOrder) -> RunResult {
    let use_loop = CurrentLoopUse {
        omega_c_rad_per_s: OMEGA_C,
        ff,
        efl_order,
    };
    let c = Controller::new(kind, &CFG.model, CFG.limits, &CFG.efl, false)
        .unwrap()
        .with_current_loop(&CFG.efl, &use_loop)
        .unwrap();
    let settings = LoopSettings {
        control_period_s: CFG.sim.control_period_s,
        start_apex_m: 0.634,
        terrain: Terrain::new(7, 0.01).unwrap(),
        realism: current_loop_only(),
        detection: Detection::PlantEvents,
        observer: None,
        replan: Replan::Off,
        sink_weight: None,
        apex_trim: None,
    };
    let r = run_apex_schedule(&CFG, &c, &SCHEDULE, &settings).unwrap();
    assert_eq!(r.stalled_at, None, "{kind} ff {ff} order {efl_order}");
    r
}

#[test]
fn the_ff_with_the_lagged_current_lands_closer_than_the_papers() {
    let paper = run(ControllerKind::Ff, false, EflOrder::Four);
    let lagged = run(ControllerKind::Ff, true, EflOrder::Four);
    let (a, b) = (paper.ae_pct(), lagged.ae_pct());
    assert!(b < 0.1 * a, "AE with the lag {b} % vs without {a} %");
    // The paper's FF overshoots (it expects the push from touchdown on), the lagged one does not.
    for (p, l) in paper.hops.iter().zip(&lagged.hops) {
        let (ep, el) = (p.relative_error(), l.relative_error());
        assert!(el.abs() < ep.abs(), "hop errors {el} vs {ep}");
    }
}

#[test]
fn the_fifth_order_efl_tracks_closer_than_the_fourth_order_one() {
    let four = run(ControllerKind::Efl, false, EflOrder::Four).ae_pct();
    let five = run(ControllerKind::Efl, false, EflOrder::Five).ae_pct();
    assert!(
        five < 0.5 * four,
        "EFL: AE fifth order {five} % vs fourth {four} %"
    );
}

/// On the plan FF+EFL's command is u_FF, so on the lag-aware plan it is exact with either order.
#[test]
fn ff_efl_on_the_lag_aware_plan_is_exact_with_either_order() {
    for order in [EflOrder::Four, EflOrder::Five] {
        let ae = run(ControllerKind::FfEfl, true, order).ae_pct();
        assert!(ae < 1e-4, "FF+EFL order {order}: AE {ae} %");
    }
}
