//! The three stance laws on single samples: FF holds u_FF, FF+EFL is exactly u_FF on the plan
//! and corrects off it, EFL is (v − ε)/β, saturation and invalid states.

#![allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)

use control::controller::{Controller, ControllerKind};
use control::efl::EflState;
use control::ff::FfPlan;
use control::flight::touchdown_from_apex;
use control::stance::StanceState;
use control::{CurrentLimits, HopperConfig};

const CFG: HopperConfig = HopperConfig::HOPPER_C;

fn controller(kind: ControllerKind, jounce_ff: bool) -> Controller {
    Controller::new(kind, &CFG.model, CFG.limits, &CFG.efl, jounce_ff).unwrap()
}

fn plan(c: &Controller) -> FfPlan {
    let td = touchdown_from_apex(&CFG.model, 0.70, 0.0).unwrap();
    c.on_touchdown(&td, 0.0, 0.72).unwrap()
}

fn times(p: &FfPlan) -> Vec<f64> {
    (0..50)
        .map(|i| p.stance_time_s() * i as f64 / 50.0)
        .collect()
}

#[test]
fn ff_holds_its_current_whatever_the_state() {
    let c = controller(ControllerKind::Ff, false);
    let p = plan(&c);
    let x = StanceState {
        la_m: 0.05,
        l_m: 0.45,
        dla_m_per_s: 1.0,
        dl_m_per_s: -2.0,
    };
    let cmd = c.command(&p, 0.05, &x);
    assert_eq!(
        (cmd.u_a, cmd.u_ff_a, cmd.u_efl_a),
        (p.u_ff_a, p.u_ff_a, 0.0)
    );
}

#[test]
fn ff_efl_is_exactly_ff_on_the_plan() {
    let c = controller(ControllerKind::FfEfl, false);
    let p = plan(&c);
    for t in times(&p) {
        let cmd = c.command(&p, t, &p.reference_state_at(t));
        assert!(
            cmd.u_efl_a.abs() < 1e-9,
            "t {t}: correction {}",
            cmd.u_efl_a
        );
        assert!((cmd.u_a - p.u_ff_a).abs() < 1e-9);
    }
}

#[test]
fn ff_efl_off_the_plan_adds_the_efl_correction_relative_to_the_plan() {
    let c = controller(ControllerKind::FfEfl, false);
    let p = plan(&c);
    let model = c.efl().model();
    for t in times(&p) {
        let on = p.reference_state_at(t);
        for (dl, dv, dla) in [(1e-3, 0.0, 0.0), (0.0, -0.02, 0.0), (-5e-4, 0.01, 0.03)] {
            let x = StanceState {
                l_m: on.l_m + dl,
                dl_m_per_s: on.dl_m_per_s + dv,
                dla_m_per_s: on.dla_m_per_s + dla,
                ..on
            };
            let cmd = c.command(&p, t, &x);
            // u = u_FF + u_EFL(X) − u_EFL(X_ref), both with the reference taken from the smoothed
            // model at X_ref (module docs of control::controller).
            let d = model.derivatives(&EflState::from(&x));
            let d_ref = model.derivatives(&EflState::from(&on));
            let g = c.efl().gains();
            let v_fb = g.kp * (d_ref.l_m - d.l_m)
                + g.kd * (d_ref.dl_m_per_s - d.dl_m_per_s)
                + g.kdd * (d_ref.ddl_m_per_s2 - d.ddl_m_per_s2)
                + g.kddd * (d_ref.dddl_m_per_s3 - d.dddl_m_per_s3);
            let want = (v_fb - d.epsilon_m_per_s4) / d.beta_m_per_s4_per_a
                - (-d_ref.epsilon_m_per_s4) / d_ref.beta_m_per_s4_per_a;
            assert!(
                (cmd.u_efl_a - want).abs() <= 1e-9 * want.abs().max(1.0),
                "t {t}: {} vs {want}",
                cmd.u_efl_a
            );
            assert_eq!(cmd.u_ff_a, p.u_ff_a);
        }
    }
}

#[test]
fn efl_is_the_inverse_of_the_smoothed_jounce() {
    for jounce_ff in [false, true] {
        let c = controller(ControllerKind::Efl, jounce_ff);
        let p = plan(&c);
        let model = c.efl().model();
        for t in times(&p) {
            let x = p.reference_state_at(t);
            let cmd = c.command(&p, t, &x);
            let ex = EflState {
                la_m: x.la_m,
                l_m: x.l_m,
                dla_m_per_s: x.dla_m_per_s,
                dl_m_per_s: x.dl_m_per_s,
            };
            let d = model.derivatives(&ex);
            let r = p.reference_at(t);
            // The unsaturated EFL current makes the model's L'''' equal v of (14).
            let v = c.efl().virtual_input(&d, &r);
            assert!((d.jounce_m_per_s4(cmd.u_efl_a) - v).abs() <= 1e-9 * v.abs().max(1.0));
            let ff_term = if jounce_ff { r.derivatives[4] } else { 0.0 };
            assert!((v - c.efl().feedback(&d, &r) - ff_term).abs() <= 1e-9 * v.abs().max(1.0));
        }
    }
}

#[test]
fn commands_are_saturated_and_flagged() {
    let c = controller(ControllerKind::FfEfl, false);
    let p = plan(&c);
    let t = 0.5 * p.stance_time_s();
    let on = p.reference_state_at(t);
    let (mut high, mut low) = (0, 0);
    for (dl, dv) in [(0.05, 0.0), (-0.05, 0.0), (0.0, 1.0), (0.0, -1.0)] {
        let x = StanceState {
            l_m: on.l_m + dl,
            dl_m_per_s: on.dl_m_per_s + dv,
            ..on
        };
        let cmd = c.command(&p, t, &x);
        let raw = cmd.u_ff_a + cmd.u_efl_a;
        let lim = CFG.limits;
        assert_eq!(cmd.u_a, raw.clamp(lim.u_min_a, lim.u_max_a));
        assert_eq!(cmd.saturated, raw > lim.u_max_a || raw < lim.u_min_a);
        high += usize::from(raw > lim.u_max_a);
        low += usize::from(raw < lim.u_min_a);
    }
    assert!(high > 0 && low > 0, "{high} high, {low} low");
    let narrow = CurrentLimits {
        u_min_a: 1.0,
        u_max_a: 2.0,
    };
    let c = Controller::new(ControllerKind::Ff, &CFG.model, narrow, &CFG.efl, false).unwrap();
    assert_eq!(
        c.flight_command().u_a,
        1.0,
        "flight current is 0 clamped into the limits"
    );
}

#[test]
fn a_non_finite_state_gives_u_min_and_says_so() {
    for kind in ControllerKind::ALL {
        let c = controller(kind, false);
        let p = plan(&c);
        let bad = StanceState {
            dl_m_per_s: f64::NAN,
            ..p.reference_state_at(0.01)
        };
        let cmd = c.command(&p, 0.01, &bad);
        assert!(cmd.invalid_state && cmd.u_a == CFG.limits.u_min_a);
        let cmd = c.command(&p, f64::INFINITY, &p.reference_state_at(0.01));
        assert!(cmd.invalid_state);
    }
}

#[test]
fn kinds_round_trip_through_their_names() {
    for kind in ControllerKind::ALL {
        assert_eq!(ControllerKind::from_name(kind.name()), Some(kind));
    }
    assert_eq!(ControllerKind::from_name("pid"), None);
}

#[test]
fn a_touchdown_state_a_count_outside_the_stance_domain_is_planned_from_its_edge() {
    use control::controller::{MEASUREMENT_SLACK_M, onto_stance_domain};
    let p = HopperConfig::HOPPER_C.model;
    let td = StanceState {
        la_m: -1e-6,
        l_m: p.l0_m + 1e-6,
        dla_m_per_s: 0.0,
        dl_m_per_s: -1.4,
    };
    let on = onto_stance_domain(&td, &p);
    assert_eq!((on.la_m, on.l_m, on.dl_m_per_s), (0.0, p.l0_m, -1.4));
    // Inside: unchanged to the bit. Far outside: left for the planner to refuse.
    let inside = StanceState {
        la_m: 0.01,
        l_m: p.l0_m - 0.001,
        ..td
    };
    assert_eq!(onto_stance_domain(&inside, &p), inside);
    let far = StanceState {
        la_m: -2.0 * MEASUREMENT_SLACK_M,
        ..td
    };
    assert_eq!(onto_stance_domain(&far, &p).la_m, far.la_m);
    let c = Controller::new(
        ControllerKind::Ff,
        &p,
        HopperConfig::HOPPER_C.limits,
        &HopperConfig::HOPPER_C.efl,
        false,
    )
    .unwrap();
    assert!(c.on_touchdown(&td, 0.0, 0.7).is_ok());
    assert!(c.on_touchdown(&far, 0.0, 0.7).is_err());
}
