//! The observer's gains from the sensors' noise: the closed form is the Riccati equation's
//! fixed point, noisier readings are trusted less, a worse model is corrected harder, bad
//! descriptions are refused by key.

#![allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report

use control::observer::{ChannelGains, ObserverError};
use control::observer_noise::{ChannelNoise, SensorNoise, riccati_gains, steady_state_gains};

const DT_S: f64 = 1e-3;

/// robot.toml's encoders (config/realism/robot.toml's [sensing]), no additive noise.
fn robot(process_noise_m_per_s2: f64) -> SensorNoise {
    let count = |count_m| ChannelNoise {
        count_m,
        noise_m: 0.0,
    };
    SensorNoise {
        carriage: count(0.01 / 8192.0),
        leg: count(1e-6),
        hip: count(1e-5),
        process_noise_m_per_s2,
    }
}

fn close(a: ChannelGains, b: ChannelGains, rel: f64) -> bool {
    (a.position_gain - b.position_gain).abs() <= rel * b.position_gain
        && (a.rate_gain_per_s - b.rate_gain_per_s).abs() <= rel * b.rate_gain_per_s
}

#[test]
fn the_closed_form_is_the_riccati_fixed_point() {
    for (count_m, noise_m, sigma_a) in [
        (1e-6, 0.0, 1.0),
        (1e-5, 0.0, 1.0),
        (1.220703125e-6, 2e-5, 10.0),
        (1e-6, 0.0, 100.0),
        (1e-4, 1e-4, 0.1),
    ] {
        let r = ChannelNoise { count_m, noise_m }.variance_m2();
        let closed = steady_state_gains(r, sigma_a, DT_S);
        let iterated = riccati_gains(r, sigma_a, DT_S, 20_000);
        assert!(
            close(closed, iterated, 1e-9),
            "q {count_m}, noise {noise_m}, σa {sigma_a}: {closed:?} against {iterated:?}"
        );
        // And a steady state: more steps do not move it.
        assert!(close(
            riccati_gains(r, sigma_a, DT_S, 40_000),
            iterated,
            1e-12
        ));
    }
}

/// A value worked by hand: q = 1 µm gives R = q²/12, σa = 1 m/s² at 1 ms gives
/// λ = 1e-6 / (1e-6/√12) = √12, r = 4 / (4 + √12 + √(12 + 8√12)) = 4 / 13.766 = 0.2906,
/// α = 1 − r² = 0.9156, β = 2(1 − r)² = 1.0066, a rate gain of 1006.6 /s.
#[test]
fn a_known_count_and_process_noise_give_the_hand_worked_gain() {
    let lambda = 12f64.sqrt();
    let r = 4.0 / (4.0 + lambda + (lambda * lambda + 8.0 * lambda).sqrt());
    let g = steady_state_gains(1e-12 / 12.0, 1.0, DT_S);
    assert!((g.position_gain - (1.0 - r * r)).abs() < 1e-12, "{g:?}");
    assert!((g.rate_gain_per_s - 2.0 * (1.0 - r).powi(2) / DT_S).abs() < 1e-9);
    assert!((g.position_gain - 0.9156).abs() < 1e-4, "{g:?}");
    assert!((g.rate_gain_per_s - 1006.6).abs() < 0.1, "{g:?}");
}

#[test]
fn noisier_readings_are_trusted_less_and_a_worse_model_is_corrected_harder() {
    let mut last = steady_state_gains(0.0, 1.0, DT_S);
    assert_eq!(last.position_gain, 1.0);
    assert!((last.rate_gain_per_s - 2.0 / DT_S).abs() < 1e-9);
    for noise_m in [1e-7, 1e-6, 1e-5, 2e-5, 1e-4] {
        let r = ChannelNoise {
            count_m: 1e-6,
            noise_m,
        }
        .variance_m2();
        let g = steady_state_gains(r, 1.0, DT_S);
        assert!(g.position_gain < last.position_gain, "{noise_m}: {g:?}");
        assert!(g.rate_gain_per_s < last.rate_gain_per_s, "{noise_m}: {g:?}");
        assert!(g.position_gain > 0.0);
        last = g;
    }
    let r = 1e-12 / 12.0;
    let mut last = steady_state_gains(r, 0.01, DT_S);
    for sigma_a in [0.1, 1.0, 10.0, 100.0] {
        let g = steady_state_gains(r, sigma_a, DT_S);
        assert!(g.position_gain > last.position_gain, "{sigma_a}: {g:?}");
        assert!(g.rate_gain_per_s > last.rate_gain_per_s, "{sigma_a}: {g:?}");
        last = g;
    }
}

#[test]
fn each_channel_gets_its_own_encoders_gain() {
    let p = robot(1.0).params(DT_S, 1000.0).unwrap();
    // The boom's 10 µm counts are the coarsest: its channel trusts its readings least.
    // 10 µm on the boom, 1.22 µm on the carriage, 1 µm on the rod.
    assert!(p.hip.position_gain < p.carriage.position_gain);
    assert!(p.carriage.position_gain < p.leg.position_gain);
    assert!(p.hip.rate_gain_per_s < p.carriage.rate_gain_per_s);
    assert!(p.carriage.rate_gain_per_s < p.leg.rate_gain_per_s);
    let carriage_r = robot(1.0).carriage.variance_m2();
    assert_eq!(p.carriage, steady_state_gains(carriage_r, 1.0, DT_S));
    assert_eq!(
        (p.current_bandwidth_rad_per_s, p.predict_ahead_s),
        (1000.0, 0.0)
    );
}

#[test]
fn a_bad_description_is_refused_by_key() {
    let d = robot(1.0);
    let cases = [
        (
            SensorNoise {
                leg: ChannelNoise {
                    noise_m: -1e-6,
                    ..d.leg
                },
                ..d
            },
            "leg_noise_m",
        ),
        (
            SensorNoise {
                carriage: ChannelNoise {
                    count_m: f64::NAN,
                    ..d.carriage
                },
                ..d
            },
            "carriage_count_m",
        ),
        (
            SensorNoise {
                hip: ChannelNoise {
                    count_m: f64::INFINITY,
                    ..d.hip
                },
                ..d
            },
            "body_count_m",
        ),
        (
            SensorNoise {
                process_noise_m_per_s2: 0.0,
                ..d
            },
            "process_noise_m_per_s2",
        ),
    ];
    for (noise, key) in cases {
        let ObserverError::Param { name, .. } = noise.params(DT_S, 1000.0).unwrap_err();
        assert_eq!(name, key);
    }
    let ObserverError::Param { name, .. } = d.params(0.0, 1000.0).unwrap_err();
    assert_eq!(name, "dt_s");
}
