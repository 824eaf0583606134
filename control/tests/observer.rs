//! The state observer: exact on its own model's motion, converging from a wrong start, handing
//! the hip's fall over to the leg at touchdown, allocation-free, refusing bad gains.

#![allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report

use control::efl::SmoothedModel;
use control::observer::{ChannelGains, Observer, ObserverError, ObserverParams, Reading};
use control::{HopperConfig, ModelParams};

#[global_allocator]
static ALLOC: alloc_count::CountingAllocator = alloc_count::CountingAllocator::new();

const P: ModelParams = HopperConfig::HOPPER_C.model;
const DT_S: f64 = 1e-3;

fn observer(params: ObserverParams, y0_m: f64) -> Observer {
    let model = SmoothedModel::new(&P, HopperConfig::HOPPER_C.efl.mu_m_per_s).unwrap();
    let r = reading(y0_m);
    Observer::new(model, params, DT_S, &r, false).unwrap()
}

/// In flight: the carriage on its home stop, the rod on its stop, the hip at `y_m`.
/// The observer fed a hip falling from rest at 0.8 m, sample by sample, until it is at or below
/// `y_stop_m`; returns the hip height of the last sample fed.
fn fall_to(o: &mut Observer, y_stop_m: f64) -> f64 {
    let g = P.g_m_per_s2;
    let (mut t, mut y) = (0.0, 0.8);
    while y > y_stop_m {
        t += DT_S;
        y = 0.8 - 0.5 * g * t * t;
        o.update(&reading(y), 0.0, false);
    }
    y
}

fn reading(y_m: f64) -> Reading {
    Reading {
        la_m: 0.0,
        l_m: P.l0_m,
        hip_y_m: y_m,
    }
}

#[test]
fn a_ballistic_fall_from_the_apex_is_followed_exactly() {
    let mut o = observer(ObserverParams::DEFAULT, 0.8);
    let g = P.g_m_per_s2;
    for k in 1..=200 {
        let t = k as f64 * DT_S;
        let seen = o.update(&reading(0.8 - 0.5 * g * t * t), 0.0, false);
        assert!(
            (seen.hip_dy_m_per_s + g * t).abs() < 1e-9,
            "at {t} s: {seen:?}"
        );
        assert_eq!((seen.leg.la_m, seen.leg.dla_m_per_s), (0.0, 0.0));
    }
}

/// Latency compensation: with `predict_ahead_s` the update gives the fall that far ahead (the
/// flight is ballistic, so exactly), while the observer's own state stays at the reading.
#[test]
fn the_look_ahead_is_the_fall_predicted_that_far_and_moves_nothing() {
    let ahead_s = 7.5e-4;
    let params = ObserverParams {
        predict_ahead_s: ahead_s,
        ..ObserverParams::DEFAULT
    };
    let (mut o, mut plain) = (
        observer(params, 0.8),
        observer(ObserverParams::DEFAULT, 0.8),
    );
    let g = P.g_m_per_s2;
    for k in 1..=100 {
        let t = k as f64 * DT_S;
        let r = reading(0.8 - 0.5 * g * t * t);
        let seen = o.update(&r, 0.0, false);
        let now = plain.update(&r, 0.0, false);
        assert_eq!(o.observed(), now, "the filter itself is the plain one");
        let t_ahead = t + ahead_s;
        assert!((seen.hip_dy_m_per_s + g * t_ahead).abs() < 1e-9, "{seen:?}");
        assert!((seen.hip_y_m - (0.8 - 0.5 * g * t_ahead * t_ahead)).abs() < 1e-9);
    }
}

#[test]
fn a_wrong_start_converges_to_the_fall() {
    // Started at rest while the hip already falls at 1 m/s: the positions pull the rate in.
    let mut o = observer(ObserverParams::DEFAULT, 0.8);
    let g = P.g_m_per_s2;
    let (mut first, mut last) = (0.0, 0.0);
    for k in 1..=100 {
        let t = k as f64 * DT_S;
        let y = 0.8 - t - 0.5 * g * t * t;
        let e = (o.update(&reading(y), 0.0, false).hip_dy_m_per_s - (-1.0 - g * t)).abs();
        if k == 1 {
            first = e;
        }
        last = e;
    }
    assert!(first > 0.1, "{first}");
    assert!(last < 1e-3, "rate error after 0.1 s: {last} m/s");
}

#[test]
fn at_touchdown_the_leg_takes_the_hips_rate() {
    let mut o = observer(ObserverParams::DEFAULT, 0.8);
    let y = fall_to(&mut o, P.l0_m + 0.05);
    let falling = o.observed().hip_dy_m_per_s;
    // The first stance sample: the rod 2 mm in, the hip a step further down.
    let td = Reading {
        la_m: 0.0,
        l_m: P.l0_m - 0.002,
        hip_y_m: y - 0.002,
    };
    let seen = o.update(&td, 0.0, true);
    assert!(falling < -0.9, "{falling}");
    // One sample of the stance model after the hand-over, then the correction: within a few
    // percent of the fall speed (not the 0 a PLL starts the compression rate from).
    assert!(
        (seen.leg.dl_m_per_s - falling).abs() < 0.1 * falling.abs(),
        "{seen:?} vs {falling}"
    );
    assert!((seen.leg.l_m - td.l_m).abs() < 1e-3);
}

/// In stance the foot stands still, so a state predicted ahead moves the hip with the leg and
/// keeps the ground y − L the readings give (the planner reads the ground from hopper/state's
/// look-ahead state). With the hip held while the leg shortened, the ground rose by the fall
/// over the look-ahead: 0.9 mm at 0.5 ms on the lock-step stack's first touchdown.
#[test]
fn the_look_ahead_in_stance_keeps_the_ground() {
    let ahead_s = 5e-4;
    let params = ObserverParams {
        predict_ahead_s: ahead_s,
        ..ObserverParams::DEFAULT
    };
    let mut o = observer(params, 0.8);
    fall_to(&mut o, P.l0_m + 0.001);
    let ground_m = 0.0015;
    for k in 1..=5 {
        let l_m = P.l0_m - 0.002 * k as f64;
        let td = Reading {
            la_m: 0.0,
            l_m,
            hip_y_m: ground_m + l_m,
        };
        let seen = o.update(&td, 0.0, true);
        let now = o.observed();
        // The look-ahead has the leg shortened further (the hip falls at ~1.2 m/s) ...
        assert!(now.leg.l_m - seen.leg.l_m > 4e-4, "{seen:?} vs {now:?}");
        // ... and the hip with it, by as much.
        let (ahead, corrected) = (seen.hip_y_m - seen.leg.l_m, now.hip_y_m - now.leg.l_m);
        assert!((ahead - corrected).abs() < 1e-12, "{ahead} vs {corrected}");
    }
}

#[test]
fn an_update_allocates_nothing() {
    let mut o = observer(ObserverParams::DEFAULT, 0.8);
    // This thread's allocations: the harness's other threads allocate meanwhile.
    let (sum, counts) = ALLOC.during(|| {
        let mut sum = 0.0;
        for k in 0..1000 {
            let stance = (k / 100) % 2 == 1;
            let l = if stance { P.l0_m - 0.01 } else { P.l0_m };
            let r = Reading {
                la_m: 0.01,
                l_m: l,
                hip_y_m: 0.7,
            };
            sum += o.update(&r, 5.0, stance).leg.dl_m_per_s;
        }
        sum
    });
    assert!(sum.is_finite());
    assert_eq!(counts.thread_allocations, 0);
}

#[test]
fn bad_gains_are_refused_by_name() {
    let model = SmoothedModel::new(&P, 0.01).unwrap();
    let d = ObserverParams::DEFAULT;
    for (params, name) in [
        (
            ObserverParams {
                carriage: ChannelGains {
                    position_gain: 0.0,
                    ..d.carriage
                },
                ..d
            },
            "carriage.position_gain",
        ),
        (
            ObserverParams {
                leg: ChannelGains {
                    position_gain: 1.5,
                    ..d.leg
                },
                ..d
            },
            "leg.position_gain",
        ),
        (
            ObserverParams {
                hip: ChannelGains {
                    rate_gain_per_s: f64::NAN,
                    ..d.hip
                },
                ..d
            },
            "hip.rate_gain_per_s",
        ),
        (
            ObserverParams {
                carriage: ChannelGains {
                    rate_gain_per_s: -1.0,
                    ..d.carriage
                },
                ..d
            },
            "carriage.rate_gain_per_s",
        ),
        (
            ObserverParams {
                current_bandwidth_rad_per_s: 0.0,
                ..d
            },
            "current_bandwidth_rad_per_s",
        ),
        (
            ObserverParams {
                predict_ahead_s: -1e-4,
                ..d
            },
            "predict_ahead_s",
        ),
        (
            ObserverParams {
                predict_ahead_s: 0.011,
                ..d
            },
            "predict_ahead_s",
        ),
        (
            ObserverParams {
                predict_ahead_s: f64::NAN,
                ..d
            },
            "predict_ahead_s",
        ),
    ] {
        let e = Observer::new(model, params, DT_S, &reading(0.8), false).unwrap_err();
        let ObserverError::Param { name: got, .. } = e;
        assert_eq!(got, name);
    }
}

#[test]
fn a_reading_the_model_cannot_have_is_divergence() {
    let mut o = observer(ObserverParams::DEFAULT, 0.8);
    o.update(&reading(0.8), 0.0, false);
    assert_eq!(o.diverged(0.01), None, "at rest: {}", o.residual_m());
    // The hip jumps 5 cm between two samples.
    o.update(&reading(0.85), 0.0, false);
    let r = o.diverged(0.01).unwrap();
    assert!((r - 0.05).abs() < 1e-3, "{r}");
    // A NaN reading: diverged, and the state is no longer finite.
    let mut o = observer(ObserverParams::DEFAULT, 0.8);
    let mut bad = reading(0.8);
    bad.la_m = f64::NAN;
    o.update(&bad, 0.0, false);
    assert!(o.diverged(0.01).unwrap().is_nan());
}
