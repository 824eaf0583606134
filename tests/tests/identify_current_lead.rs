//! Why hopper-planner's modelled current reaches the loop `CURRENT_LEAD_S` into the period: in
//! process, on config/realism/robot.toml, FF from the wrong friction, the estimator reading what
//! hopper/state carries (the positions as the drives read them, the drive's measured Iq and the
//! current modelled from the commands) with and without the lead, against the study's estimator (the same positions and
//! the drive's actual current). Prints the figures docs/realism.md quotes ("Online identification", on the stack).
#![allow(clippy::unwrap_used)]

mod common;

use common::identify::{on_published_inputs, setup, wrong_belief};
use control::ModelParams;
use control::controller::ControllerKind;
use control::identify::Estimate;
use studies::identify::{ae_from_pct, learn, truth};

/// The largest relative error of b1 and f1 in `e` against `truth`.
fn friction_error(e: &Estimate, truth: &ModelParams) -> f64 {
    let rel = |v: f64, t: f64| ((v - t) / t).abs();
    rel(e.b1_n_s_per_m, truth.b1_n_s_per_m).max(rel(e.f1_n, truth.f1_n))
}

#[test]
fn the_lead_makes_the_published_inputs_learn_like_the_drives() {
    let (kind, hops) = (ControllerKind::Ff, common::HOPS);
    let (_, realism) = common::robot_profile_spec("identify-current-lead", kind);
    let (setup, schedule) = setup(kind, realism);
    let cfg = setup.cfg;
    let truth = truth(&cfg.model, &realism);
    let study = learn(&setup, &schedule, kind, wrong_belief()).unwrap();
    let study_ae = ae_from_pct(&study.result, 11);
    let study_err = friction_error(&study.estimates[9], &truth);
    eprintln!(
        "study: AE hops 11-{hops} {study_ae:.3} %, f1/b1 error at hop 10 {:.1} %",
        100.0 * study_err
    );
    let published = |lead_s: f64| {
        let r = on_published_inputs(&setup, &schedule, kind, lead_s);
        let (ae, err) = (
            ae_from_pct(&r.result, 11),
            friction_error(&r.estimates[9], &truth),
        );
        let e = &r.estimates[9];
        eprintln!(
            "hopper/state's inputs, lead {:.3} ms: AE hops 11-{hops} {ae:.3} %, at hop 10 b1 \
             {:.3} N·s/m, f1 {:.3} N (error {:.1} %)",
            lead_s * 1e3,
            e.b1_n_s_per_m,
            e.f1_n,
            100.0 * err
        );
        (ae, err)
    };
    let (lagged_ae, lagged_err) = published(0.0);
    let (led_ae, led_err) = published(common::identify::planner_lead_s());
    // With the lead (the commands' 0.75 ms on the positions' clock) the friction is found by hop 10 as well as the
    // study's estimator finds it (within 10 %, or within 2 pp of the study where it is above
    // 10 %; measured since hopper/state carries the drive's Iq: the study and the lead both
    // 4.2 %, AE 4.485 % both) and the AE is the study's or better; without the lead the
    // friction is not (21.8 %; the AE 4.576 %: the measured current places most arrivals
    // whatever the lead, but the lead is what models the commands too small to place and the
    // current between the Iq frames the positions' age puts before them; docs/realism.md).
    assert!(
        led_err < study_err.max(0.1) + 0.02,
        "{led_err} against the study's {study_err}"
    );
    assert!(led_ae < study_ae + 0.1, "{led_ae} % against {study_ae} %");
    assert!(
        lagged_err > 0.1 && lagged_ae > led_ae,
        "{lagged_err} {lagged_ae}"
    );
}
