//! The online estimator on synthetic data: the carriage equation integrated with known γ, b1
//! and f1 under a prescribed leg and current, sampled at 1 kHz. It converges to them from a
//! wrong start, skips and counts bad samples, does not update on data that cannot separate the
//! parameters, resets on an estimate far out of bounds, and allocates nothing.

#![allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report

use control::ModelParams;
use control::carriage_sim::{hopper_c_with as model, wandering_drive as leg_and_current};
use control::identify::{
    DriveTiming, Estimator, EstimatorParams, IdentError, IdentSample, MeanCurrent, ResetReason,
    with_theta,
};

#[global_allocator]
static ALLOC: alloc_count::CountingAllocator = alloc_count::CountingAllocator::new();

const DT_S: f64 = 0.001;
const TRUE: [f64; 3] = [45.99, 3.333, 1.52];

/// `seconds` of samples of the carriage of true parameters `truth`.
fn synthetic(truth: [f64; 3], seconds: f64) -> Vec<IdentSample> {
    synthetic_of(&model(truth), seconds, leg_and_current)
}

/// `seconds` of samples of the carriage `m` under `drive`.
fn synthetic_of(
    m: &ModelParams,
    seconds: f64,
    drive: impl Fn(f64) -> (f64, f64),
) -> Vec<IdentSample> {
    control::carriage_sim::simulate(m, 0.066, seconds, DT_S, drive)
        .into_iter()
        .map(|s| IdentSample {
            la_m: s.la_m,
            l_m: s.l_m,
            current_a: s.current_a,
            mean_current_a: None,
        })
        .collect()
}

fn estimator_from(start: [f64; 3]) -> Estimator {
    Estimator::new(&model(start), EstimatorParams::DEFAULT, DT_S).unwrap()
}

/// `e` reads `s` with the period's mean current as `c` models it: `u_a` sent at the sample, the
/// drive's current measured there.
fn update_on_mean(e: &mut Estimator, c: &mut MeanCurrent, s: &IdentSample, u_a: f64) {
    let m = c.next(u_a, Some(s.current_a));
    e.update(&IdentSample {
        mean_current_a: Some(m),
        ..*s
    });
}

fn theta(e: &Estimator) -> [f64; 3] {
    let x = e.estimate();
    [x.gamma_n_per_a, x.b1_n_s_per_m, x.f1_n]
}

#[test]
fn the_data_move_the_carriage_over_its_range_with_reversals() {
    let s = synthetic(TRUE, 10.0);
    let la_min = s.iter().map(|x| x.la_m).fold(f64::INFINITY, f64::min);
    let la_max = s.iter().map(|x| x.la_m).fold(0.0, f64::max);
    assert!(la_min > 0.001 && la_max < 0.099, "{la_min} {la_max}");
    let reversals = s
        .windows(3)
        .filter(|w| (w[2].la_m - w[1].la_m).signum() != (w[1].la_m - w[0].la_m).signum())
        .count();
    assert!(reversals > 20, "{reversals}");
}

#[test]
fn converges_to_the_true_parameters_from_a_wrong_start() {
    let data = synthetic(TRUE, 20.0);
    let mut e = estimator_from([60.0, 15.0, 0.3]);
    for s in &data {
        e.update(s);
    }
    let got = theta(&e);
    let est = e.estimate();
    assert!(est.windows >= 3, "{est:?}");
    assert_eq!(est.resets, 0, "{est:?}");
    for (i, tol) in [0.005, 0.03, 0.03].iter().enumerate() {
        let rel = (got[i] - TRUE[i]).abs() / TRUE[i];
        assert!(
            rel < *tol,
            "parameter {i}: {} against {} ({est:?})",
            got[i],
            TRUE[i]
        );
    }
    // The confidence is honest (the truth within 3 std) and has shrunk below the prior's.
    for i in 0..3 {
        assert!((got[i] - TRUE[i]).abs() <= 3.0 * est.std[i], "{est:?}");
        assert!(
            est.std[i] < EstimatorParams::DEFAULT.prior_std[i],
            "{est:?}"
        );
    }
}

#[test]
fn bad_samples_are_skipped_and_counted() {
    let data = synthetic(TRUE, 20.0);
    let mut clean = estimator_from([60.0, 15.0, 0.3]);
    let mut dirty = estimator_from([60.0, 15.0, 0.3]);
    let mut bad = 0;
    for (k, s) in data.iter().enumerate() {
        clean.update(s);
        dirty.update(s);
        if k % 997 == 0 {
            let mut b = *s;
            match (k / 997) % 4 {
                0 => b.la_m = f64::NAN,
                1 => b.current_a = f64::INFINITY,
                2 => b.current_a = 1e6,
                _ => b.l_m = -1.0,
            }
            assert!(!dirty.update(&b));
            bad += 1;
        }
    }
    let d = dirty.estimate();
    assert_eq!(d.samples_skipped, bad);
    assert_eq!(clean.estimate().samples_skipped, 0);
    assert!(theta(&dirty).iter().all(|v| v.is_finite()));
    // A skipped sample only cuts a segment: the estimate still converges.
    let got = theta(&dirty);
    for i in 0..3 {
        assert!((got[i] - TRUE[i]).abs() / TRUE[i] < 0.05, "{d:?}");
    }
}

#[test]
fn no_update_when_the_data_cannot_separate_the_parameters() {
    // The carriage driven out at a constant speed under a constant current, the leg compressed
    // and still: γ·i, b1·La' and f1 all act as one constant force.
    let p = ModelParams::HOPPER_C;
    let mut e = estimator_from([60.0, 15.0, 0.3]);
    for _ in 0..50 {
        for k in 0..80 {
            let s = IdentSample {
                la_m: 0.01 + 0.001 * k as f64,
                l_m: p.l0_m - 0.01,
                current_a: 6.0,
                mean_current_a: None,
            };
            e.update(&s);
        }
        // Back at the stop: the segment ends.
        e.update(&IdentSample {
            la_m: 0.0,
            l_m: p.l0_m,
            current_a: 0.0,
            mean_current_a: None,
        });
    }
    let est = e.estimate();
    assert!(est.samples_used > 1000, "{est:?}");
    assert_eq!(est.windows, 0, "{est:?}");
    assert_eq!(theta(&e), [60.0, 15.0, 0.3]);
}

#[test]
fn an_estimate_far_out_of_bounds_resets_to_the_config_values() {
    // The drive reports a current 6.5 times too small: the data say γ ≈ 300 N/A, far beyond
    // the bounds' 100.
    let data = synthetic(TRUE, 10.0);
    let start = [51.1, 3.333, 1.52];
    let mut e = estimator_from(start);
    let mut reset_seen = false;
    for s in &data {
        let scaled = IdentSample {
            current_a: s.current_a * TRUE[0] / 300.0,
            ..*s
        };
        e.update(&scaled);
        reset_seen |= e.estimate().resets > 0;
    }
    let est = e.estimate();
    assert!(reset_seen, "{est:?}");
    assert!(matches!(
        est.last_reset,
        Some(ResetReason::OutOfBounds { param: 0, .. })
    ));
    // The first such window was refused as a glitch; the next, saying the same, was folded in.
    assert!(est.windows_refused >= 1, "{est:?}");
    // Each reset went back to the config's values; whatever was folded in since stays in bounds.
    let got = theta(&e);
    assert!(got[0] <= EstimatorParams::DEFAULT.bounds[0][1], "{got:?}");
}

/// `data` with the current wrong by `extra_a` for `periods` samples from each of `at`: what
/// lost command frames do on the robot (the drive stays on the last command, the model of the
/// current follows the new one).
fn with_lost_commands(
    data: &[IdentSample],
    at: &[usize],
    periods: usize,
    extra_a: f64,
) -> Vec<IdentSample> {
    let mut out = data.to_vec();
    for &k in at {
        for s in out.iter_mut().skip(k).take(periods) {
            s.current_a += extra_a;
        }
    }
    out
}

/// A window whose samples fit no physical carriage (its own solution far outside the bounds)
/// is refused and counted, not folded in: the estimate stays on the truth and never resets,
/// where folding it (the check off) drags the estimate out and resets it. (Data that keep
/// saying so still reset it: `an_estimate_far_out_of_bounds_resets_to_the_config_values`.)
#[test]
fn a_window_that_fits_no_physical_carriage_is_refused_not_folded() {
    let data = with_lost_commands(&synthetic(TRUE, 20.0), &[9000, 14000], 40, 15.0);
    let run = |p: EstimatorParams| {
        let mut e = Estimator::new(&model(TRUE), p, DT_S).unwrap();
        for s in &data {
            e.update(s);
        }
        *e.estimate()
    };
    let refusing = run(EstimatorParams::DEFAULT);
    assert!(refusing.windows_refused >= 1, "{refusing:?}");
    assert!(
        matches!(refusing.last_refused, Some(ResetReason::OutOfBounds { .. })),
        "{refusing:?}"
    );
    assert_eq!(refusing.resets, 0, "{refusing:?}");
    let got = refusing.theta();
    for (i, tol) in [0.005, 0.03, 0.03].iter().enumerate() {
        let rel = (got[i] - TRUE[i]).abs() / TRUE[i];
        assert!(rel < *tol, "parameter {i}: {} ({refusing:?})", got[i]);
    }
    let folding = run(EstimatorParams {
        max_refused_in_a_row: 0,
        ..EstimatorParams::DEFAULT
    });
    assert_eq!(folding.windows_refused, 0, "{folding:?}");
    assert!(folding.resets >= 1, "{folding:?}");
}

#[test]
fn a_wrong_start_is_refused_with_its_name() {
    let err = Estimator::new(&model([51.1, 3.3, 50.0]), EstimatorParams::DEFAULT, DT_S)
        .unwrap_err()
        .to_string();
    assert!(err.contains("f1_n"), "{err}");
    let bad = EstimatorParams {
        forgetting: 0.0,
        ..EstimatorParams::DEFAULT
    };
    let err = Estimator::new(&model(TRUE), bad, DT_S)
        .unwrap_err()
        .to_string();
    assert!(err.contains("forgetting"), "{err}");
    assert!(Estimator::new(&model(TRUE), EstimatorParams::DEFAULT, f64::NAN).is_err());
}

#[test]
fn an_update_allocates_nothing() {
    let data = synthetic(TRUE, 3.0);
    let mut e = estimator_from([60.0, 15.0, 0.3]);
    let (n, counts) = ALLOC.during(|| data.iter().filter(|s| e.update(s)).count());
    assert!(n > 100);
    assert_eq!(counts.thread_allocations, 0);
}

#[test]
fn a_saved_start_is_the_estimate_and_a_reset_goes_back_to_the_config() {
    let config = [51.1, 3.333, 1.52];
    let saved = [46.0, 3.0, 1.4];
    let mut e = estimator_from(config).starting_at(&model(saved)).unwrap();
    assert_eq!(theta(&e), saved);
    e.reset(ResetReason::Covariance);
    assert_eq!(
        theta(&e),
        config,
        "a reset returns to the config, not the file"
    );
    let far = estimator_from(config).starting_at(&model([51.1, 3.3, 50.0]));
    assert!(far.unwrap_err().to_string().contains("f1_n"));
}

#[test]
fn a_gap_ends_the_segment_so_the_rate_is_not_taken_across_it() {
    let data = synthetic(TRUE, 20.0);
    let mut e = estimator_from([60.0, 15.0, 0.3]);
    let mut used_after_gap = None;
    for (i, s) in data.iter().enumerate() {
        if i % 500 == 0 {
            e.gap();
        }
        let used = e.update(s);
        if i % 500 == 1 {
            // The sample after a gap starts the rate's history again: never regressed.
            assert!(!used, "sample {i}");
        }
        if i % 500 == 250 {
            used_after_gap = Some(used_after_gap.unwrap_or(false) | used);
        }
    }
    assert_eq!(
        used_after_gap,
        Some(true),
        "samples between gaps are regressed"
    );
    assert_eq!(e.estimate().samples_skipped, 0, "a gap is no bad sample");
    let got = theta(&e);
    assert!((got[0] - TRUE[0]).abs() / TRUE[0] < 0.01, "{got:?}");
}

/// The carriage of `TRUE` whose spring is `ratio` times the config's.
fn spring_of(ratio: f64) -> ModelParams {
    let m = model(TRUE);
    ModelParams {
        k_n_per_m: ratio * m.k_n_per_m,
        ..m
    }
}

/// The leg spring 5 % softer than the config says: k is learned with the rest, each within a
/// tight tolerance. Believing k (the estimator before k was in θ) the spring's error
/// 0.05·k·(L − La − L0 − c) is a force of several newtons the other three cannot absorb.
#[test]
fn recovers_a_spring_rate_5_percent_off() {
    let truth = spring_of(0.95);
    let data = synthetic_of(&truth, 20.0, leg_and_current);
    let mut e = estimator_from([60.0, 15.0, 0.3]);
    for s in &data {
        e.update(s);
    }
    let est = e.estimate();
    assert_eq!(est.resets, 0, "{est:?}");
    assert!(est.windows >= 3, "{est:?}");
    let want = control::identify::theta_of(&truth);
    for (i, tol) in [0.005, 0.03, 0.03, 0.003].iter().enumerate() {
        let got = est.theta()[i];
        let rel = (got - want[i]).abs() / want[i];
        assert!(
            rel < *tol,
            "parameter {i}: {got} against {} ({est:?})",
            want[i]
        );
        assert!((got - want[i]).abs() <= 3.0 * est.std[i], "{i}: {est:?}");
    }
    // The model the estimate applies to the belief carries the learned k.
    let applied = est.apply_to(&model([60.0, 15.0, 0.3]));
    assert_eq!(applied.k_n_per_m, est.k_n_per_m);
}

/// In flight (the leg at L0) the spring's deflection −(La + c) moves only with the carriage:
/// even under a current rich enough to separate every parameter, nothing is folded in, k
/// included, and the window is dropped unexcited.
#[test]
fn a_flight_only_stream_does_not_fold_k_in() {
    let truth = spring_of(0.95);
    let flight = |t: f64| (ModelParams::HOPPER_C.l0_m, leg_and_current(t).1);
    let data = synthetic_of(&truth, 20.0, flight);
    let mut e = estimator_from(TRUE);
    for s in &data {
        e.update(s);
    }
    let est = e.estimate();
    assert!(est.samples_used > 5000, "{est:?}");
    assert_eq!(est.windows, 0, "{est:?}");
    assert!(est.windows_dropped > 0, "{est:?}");
    assert_eq!(est.k_n_per_m, model(TRUE).k_n_per_m);
    // The same stream counted as stance (the check off) would have folded it in: the stance
    // rule, not the data's rank, is what holds it out.
    let p = EstimatorParams {
        min_stance_samples: 0,
        ..EstimatorParams::DEFAULT
    };
    let mut open = Estimator::new(&model(TRUE), p, DT_S).unwrap();
    for s in &data {
        open.update(s);
    }
    assert!(open.estimate().windows > 0, "{:?}", open.estimate());
}

/// k is projected onto ±20 % of the config's; a spring the data put far beyond resets with k
/// named, and a start outside the bounds is refused.
#[test]
fn k_is_bounded_and_far_out_resets() {
    let config = model(TRUE);
    let b = EstimatorParams::DEFAULT.bounds_for(&config)[3];
    assert_eq!(b, [0.8 * config.k_n_per_m, 1.2 * config.k_n_per_m]);
    // A spring 1.15 × the config's: within the bounds, learned.
    let data = synthetic_of(&spring_of(1.15), 20.0, leg_and_current);
    let mut e = estimator_from(TRUE);
    data.iter().for_each(|s| {
        e.update(s);
    });
    let est = e.estimate();
    assert_eq!(est.resets, 0, "{est:?}");
    assert!(
        (est.k_n_per_m / config.k_n_per_m - 1.15).abs() < 0.005,
        "{est:?}"
    );
    // 1.45 × the config's: beyond the bounds by more than half their width (1.4): reset.
    let data = synthetic_of(&spring_of(1.45), 20.0, leg_and_current);
    let mut e = estimator_from(TRUE);
    let (mut k_max, mut first_reset) = (0.0f64, None);
    for s in &data {
        e.update(s);
        k_max = k_max.max(e.estimate().k_n_per_m);
        first_reset = first_reset.or(e.estimate().last_reset);
    }
    let est = e.estimate();
    assert!(est.resets > 0, "{est:?}");
    assert!(
        matches!(first_reset, Some(ResetReason::OutOfBounds { param: 3, .. })),
        "{first_reset:?} {est:?}"
    );
    assert!(k_max <= b[1], "projected: {k_max}");
    let far = with_theta(&config, [TRUE[0], TRUE[1], TRUE[2], 1.3 * config.k_n_per_m]);
    let err = estimator_from(TRUE)
        .starting_at(&far)
        .unwrap_err()
        .to_string();
    assert!(err.contains("k_n_per_m"), "{err}");
}

/// One RK4 step of `h_s` from `t_s` on the carriage (La, L̇a; its acceleration `accel(t, La,
/// L̇a, i)`) and the drive's current i, a first-order loop of `w_rad_per_s` towards `u_a`.
fn rk4_carriage_and_current(
    accel: &impl Fn(f64, f64, f64, f64) -> f64,
    w_rad_per_s: f64,
    u_a: f64,
    t_s: f64,
    (la, dla, i): (f64, f64, f64),
    h_s: f64,
) -> (f64, f64, f64) {
    let f = |la: f64, dla: f64, i: f64, dt: f64| {
        (dla, accel(t_s + dt, la, dla, i), w_rad_per_s * (u_a - i))
    };
    let k1 = f(la, dla, i, 0.0);
    let k2 = f(
        la + h_s / 2.0 * k1.0,
        dla + h_s / 2.0 * k1.1,
        i + h_s / 2.0 * k1.2,
        h_s / 2.0,
    );
    let k3 = f(
        la + h_s / 2.0 * k2.0,
        dla + h_s / 2.0 * k2.1,
        i + h_s / 2.0 * k2.2,
        h_s / 2.0,
    );
    let k4 = f(la + h_s * k3.0, dla + h_s * k3.1, i + h_s * k3.2, h_s);
    (
        la + h_s / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0),
        dla + h_s / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1),
        i + h_s / 6.0 * (k1.2 + 2.0 * k2.2 + 2.0 * k3.2 + k4.2),
    )
}

/// A carriage under a per-period feedback command through the drive: each sample's command (a
/// feed-forward, a PD on the carriage's position against a reference, a dither of ±0.1 A) is
/// held over the period and reaches a first-order current loop `DRIVE.command_latency_s`
/// after it is sent, as the EFL's does on the robot. Returns each sample's positions, the
/// current at it and the command sent at it.
fn fed_back_carriage(
    m: &ModelParams,
    drive: &DriveTiming,
    seconds: f64,
) -> Vec<(IdentSample, f64)> {
    fed_back_carriage_on(m, drive, seconds, 0.1, |_| Some(drive.command_latency_s))
}

/// [`fed_back_carriage`] with a dither of ±`dither_a` and a bus that delivers the command
/// sent at sample k `bus(k)` after it (less than a period), or loses it (None: the drive keeps
/// the command before). RK4 at 5 µs on the carriage and the current together, the command's
/// switch on a step.
fn fed_back_carriage_on(
    m: &ModelParams,
    drive: &DriveTiming,
    seconds: f64,
    dither_a: f64,
    bus: impl Fn(usize) -> Option<f64>,
) -> Vec<(IdentSample, f64)> {
    const H_S: f64 = 5e-6;
    let w = drive.current_bandwidth_rad_per_s;
    let per_sample = (DT_S / H_S).round() as usize;
    let accel = |t: f64, la: f64, dla: f64, i: f64| {
        let (l, _) = leg_and_current(t);
        (m.k_n_per_m * (l - la - m.l0_m - m.c_m) - m.b1_n_s_per_m * dla + m.gamma_n_per_a * i
            - m.f1_n * dla.signum())
            / m.me_kg
    };
    let (mut la, mut dla, mut i, mut t) = (0.05, 0.0, 0.0, 0.0);
    let (mut held, mut seed) = (0.0, 12345u64);
    let n = (seconds / DT_S) as usize;
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        let (l, u_ff) = leg_and_current(t);
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let dither = ((seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 2.0 * dither_a;
        let reference = 0.05 + 0.025 * (6.0 * t).sin();
        let u = u_ff + 200.0 * (reference - la) - 0.5 * dla + dither;
        out.push((IdentSample::at(la, l, i), u));
        let switch_at = bus(k).map(|lat_s| (lat_s / H_S).round() as usize);
        for step in 0..per_sample {
            let u_now = match switch_at {
                Some(at) if step >= at => u,
                _ => held,
            };
            (la, dla, i) = rk4_carriage_and_current(&accel, w, u_now, t, (la, dla, i), H_S);
            t += H_S;
        }
        if switch_at.is_some() {
            held = u;
        }
    }
    out
}

/// A uniform number in [0, 1) from the sample index (splitmix64): the bus's jitter per command.
fn unit_of(k: usize) -> f64 {
    let mut z = (k as u64).wrapping_add(0x9e3779b97f4a7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58476d1ce4e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d049bb133111eb);
    ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
}

/// The relative errors of b1 and f1 of `e` against `truth`.
fn friction_errors(e: &Estimator, truth: [f64; 3]) -> [f64; 2] {
    let got = theta(e);
    [1, 2].map(|i| (got[i] - truth[i]).abs() / truth[i])
}

/// The current of a feedback command changing every period, reaching a fast (10 000 rad/s)
/// loop 0.1 ms into the period, is nearly a staircase, not the straight line between the
/// samples' currents: regressed as that line it is a current ≈ 0.4 ms late, whose error
/// (on a command that follows the position) falls on b1 (measured: 18 % low). Each period's
/// exact mean ([`MeanCurrent`]) finds b1 and f1 within 0.5 % and 0.1 %. (A 1000 rad/s loop
/// reached 0.6 ms in is closer to the line: its kink and its exponential's bend nearly cancel,
/// and the line is within 1 % there too. A dither of ±0.5 A every period instead of ±0.1 A
/// leaves the mean 6 % off b1: the positions' own trapezoid then.)
#[test]
fn each_periods_mean_current_finds_the_friction_under_a_per_period_command() {
    let drive = DriveTiming {
        current_bandwidth_rad_per_s: 10_000.0,
        command_latency_s: 0.0001,
        position_age_s: 0.0,
        ..DriveTiming::IDEAL
    };
    let data = fed_back_carriage(&model(TRUE), &drive, 20.0);
    let la_min = data.iter().map(|s| s.0.la_m).fold(f64::INFINITY, f64::min);
    let la_max = data.iter().map(|s| s.0.la_m).fold(0.0, f64::max);
    assert!(la_min > 0.001 && la_max < 0.099, "{la_min} {la_max}");
    let start = [60.0, 15.0, 0.3];
    let mut line = estimator_from(start);
    let mut mean = estimator_from(start);
    let mut current = MeanCurrent::new(drive, DT_S).unwrap();
    for (s, u_a) in &data {
        line.update(s);
        update_on_mean(&mut mean, &mut current, s, *u_a);
    }
    let (line_err, mean_err) = (friction_errors(&line, TRUE), friction_errors(&mean, TRUE));
    eprintln!(
        "straight line: {:?} (b1, f1 errors {line_err:?}); period means: {:?} ({mean_err:?})",
        theta(&line),
        theta(&mean)
    );
    let est = mean.estimate();
    assert!(est.windows >= 3 && est.resets == 0, "{est:?}");
    assert!(mean_err.iter().all(|e| *e < 0.03), "{mean_err:?} {est:?}");
    let gamma_err = (theta(&mean)[0] - TRUE[0]).abs() / TRUE[0];
    assert!(gamma_err < 0.005, "{:?}", theta(&mean));
    // The straight line between the samples' currents is off by far more.
    assert!(line_err[0] > 0.1, "{line_err:?}");
}

/// The mean of a current the model knows exactly: a step of the command reaching an instant
/// loop mid-period, and a first-order loop's exponential against its closed form.
#[test]
fn the_mean_current_is_the_exact_integral_over_the_positions_period() {
    // An instant loop, the command reaching it 0.3 ms into the period, positions 0.1 ms old: a
    // command stepping 0 → 10 A is in effect for 1 − 0.4 of the period the positions end.
    let instant = DriveTiming {
        current_bandwidth_rad_per_s: f64::INFINITY,
        command_latency_s: 0.0003,
        position_age_s: 0.0001,
        ..DriveTiming::IDEAL
    };
    let mut c = MeanCurrent::new(instant, DT_S).unwrap();
    assert_eq!(c.next(10.0, None), 0.0);
    assert!((c.next(10.0, None) - 6.0).abs() < 1e-12);
    assert!((c.next(10.0, None) - 10.0).abs() < 1e-12);
    // A 1000 rad/s loop from rest, the command reaching it at once: the mean over the first
    // period is u·(1 − (1 − e^(−ω·dt))/(ω·dt)).
    let lag = DriveTiming {
        current_bandwidth_rad_per_s: 1000.0,
        ..DriveTiming::IDEAL
    };
    let mut c = MeanCurrent::new(lag, DT_S).unwrap();
    c.next(4.0, None);
    let want = 4.0 * (1.0 - (1.0 - (-1.0f64).exp()));
    assert!((c.next(4.0, None) - want).abs() < 1e-12);
    // Restarted on a measured current, and anchored on the measurement: a current measured at
    // the command's value holds it.
    c.restart(2.0, 2.0);
    assert!((c.next(2.0, Some(2.0)) - 2.0).abs() < 1e-12);
    assert!((c.next(2.0, Some(2.0)) - 2.0).abs() < 1e-12);
    // A latency with the age beyond the period is refused.
    let late = DriveTiming {
        command_latency_s: 0.0009,
        position_age_s: 0.0002,
        ..lag
    };
    assert!(MeanCurrent::new(late, DT_S).is_err());
}

#[test]
fn a_command_replaced_after_its_sample_is_modelled_as_sent() {
    // Lock-step's stack: the sample of a re-solve's cycle went out with the old command (4 A),
    // the drive got the re-solve's (9 A), and the next sample says so (`u_prev_a`). Taken
    // back, the periods are those of the commands as sent, bit for bit.
    let drive = DriveTiming {
        current_bandwidth_rad_per_s: 1000.0,
        command_latency_s: 0.0005,
        position_age_s: 0.000125,
        ..DriveTiming::IDEAL
    };
    let sent = [4.0, 4.0, 9.0, 9.0, 9.0, 2.0, 2.0];
    let mut truth = MeanCurrent::new(drive, DT_S).unwrap();
    let want: Vec<f64> = sent.iter().map(|&u| truth.next(u, None)).collect();
    let published = [4.0, 4.0, 4.0, 9.0, 9.0, 9.0, 2.0];
    let mut told = MeanCurrent::new(drive, DT_S).unwrap();
    let mut fooled = MeanCurrent::new(drive, DT_S).unwrap();
    let (mut got, mut wrong) = (Vec::new(), Vec::new());
    for (k, &u) in published.iter().enumerate() {
        if k > 0 {
            told.resent(sent[k - 1]);
        }
        told.resent(f64::NAN); // not a number: nothing changes
        got.push(told.next(u, None));
        wrong.push(fooled.next(u, None));
    }
    assert_eq!(got, want);
    // Unaware, the two switched commands' periods are off by amperes.
    let worst = wrong
        .iter()
        .zip(&want)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(worst > 1.0, "{wrong:?} against {want:?}");
}

/// ODrive's encoder PLL as plant-sim's sensing runs it (`realism::sensing::Pll`, without the
/// velocity snap): predict by the velocity, correct by kp = 2ω and ki = ω² times the error.
struct DrivePll {
    kp: f64,
    ki: f64,
    pos_m: f64,
    vel_m_per_s: f64,
}

impl DrivePll {
    fn new(bandwidth_rad_per_s: f64, pos_m: f64) -> Self {
        Self {
            kp: 2.0 * bandwidth_rad_per_s,
            ki: bandwidth_rad_per_s * bandwidth_rad_per_s,
            pos_m,
            vel_m_per_s: 0.0,
        }
    }

    fn update(&mut self, meas_m: f64, dt_s: f64) {
        self.pos_m += dt_s * self.vel_m_per_s;
        let e = meas_m - self.pos_m;
        self.pos_m += dt_s * self.kp * e;
        self.vel_m_per_s += dt_s * self.ki * e;
    }
}

/// robot.toml's encoders: a 1000 rad/s PLL at 8 kHz.
const PLL_BANDWIDTH_RAD_PER_S: f64 = 1000.0;
const PLL_RATE_HZ: f64 = 8000.0;

/// A carriage under an EFL-like command, read through the drives' PLL: each sample's command
/// cancels the spring force the *reported* positions give, with the friction, and adds a PD on
/// the reported carriage against a reference and a dither, so that the current changes every
/// period and nearly cancels the spring (as the EFL's on the robot). The command reaches a
/// first-order current loop `drive.command_latency_s` after its sample; La and L are read
/// through [`DrivePll`] at 8 kHz. Returns each sample's reported positions, the current at it
/// and the command sent at it. RK4 at 5 µs on the carriage and the current.
fn pll_read_carriage(
    m: &ModelParams,
    drive: &DriveTiming,
    seconds: f64,
) -> Vec<(IdentSample, f64)> {
    const H_S: f64 = 5e-6;
    let per_sample = (DT_S / H_S).round() as usize;
    let per_pll = (1.0 / (PLL_RATE_HZ * H_S)).round() as usize;
    let switch_at = (drive.command_latency_s / H_S).round() as usize;
    let w = drive.current_bandwidth_rad_per_s;
    let deflection = |l: f64, la: f64| l - la - m.l0_m - m.c_m;
    let leg = |t: f64| leg_and_current(t).0;
    let accel = |t: f64, la: f64, dla: f64, i: f64| {
        let l = leg(t);
        (m.k_n_per_m * deflection(l, la) - m.b1_n_s_per_m * dla + m.gamma_n_per_a * i
            - m.f1_n * dla.signum())
            / m.me_kg
    };
    let (mut la, mut dla, mut i, mut t) = (0.05, 0.0, 0.0, 0.0f64);
    let mut pll_la = DrivePll::new(PLL_BANDWIDTH_RAD_PER_S, la);
    let mut pll_l = DrivePll::new(PLL_BANDWIDTH_RAD_PER_S, leg(0.0));
    let (mut held, mut seed) = (0.0, 12345u64);
    let n = (seconds / DT_S) as usize;
    let mut out = Vec::with_capacity(n);
    for _ in 0..n {
        let (la_m, l_m, v_m) = (pll_la.pos_m, pll_l.pos_m, pll_la.vel_m_per_s);
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        // ±1 A a period: the EFL's current jumps from period to period on the robot.
        let dither = ((seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 2.0;
        let reference = 0.05 + 0.025 * (6.0 * t).sin();
        // A critically damped PD at 20 rad/s on the reported carriage.
        let wanted = m.me_kg * (400.0 * (reference - la_m) - 40.0 * v_m);
        let force = wanted - m.k_n_per_m * deflection(l_m, la_m)
            + m.b1_n_s_per_m * v_m
            + m.f1_n * v_m.signum();
        let u = force / m.gamma_n_per_a + dither;
        out.push((IdentSample::at(la_m, l_m, i), u));
        for step in 0..per_sample {
            let u_now = if step < switch_at { held } else { u };
            (la, dla, i) = rk4_carriage_and_current(&accel, w, u_now, t, (la, dla, i), H_S);
            t += H_S;
            if (step + 1) % per_pll == 0 {
                let pll_dt = per_pll as f64 * H_S;
                pll_la.update(la, pll_dt);
                pll_l.update(leg(t), pll_dt);
            }
        }
        held = u;
    }
    out
}

/// Positions read through the drives' 1000 rad/s PLL under a command that nearly cancels the
/// spring on them and jumps from period to period (the EFL's case, docs/model.md §4), the
/// command reaching robot.toml's 1000 rad/s current loop 0.75 ms into the period: each
/// period's mean current regressed as it is, not through the PLL the positions beside it went
/// through, leaves b1 12.4 % off (f1 3.0 %); the mean of the current through the same PLL
/// ([`DriveTiming::pll_bandwidth_rad_per_s`]) 0.9 % (f1 0.2 %). (Before each segment's initial
/// rate was taken by the central difference, 18.6 % and 7.0 %: the backward difference's error
/// on a carriage whose acceleration jumps every period was most of what the PLL left.) With a
/// ±0.1 A dither the PLL's error is within 0.1 % here either way: it takes a current that
/// changes fast from period to period.
#[test]
fn the_mean_current_through_the_positions_pll_finds_the_friction() {
    let drive = DriveTiming {
        current_bandwidth_rad_per_s: 1000.0,
        command_latency_s: 0.00075,
        ..DriveTiming::IDEAL
    };
    let data = pll_read_carriage(&model(TRUE), &drive, 20.0);
    let la_min = data.iter().map(|s| s.0.la_m).fold(f64::INFINITY, f64::min);
    let la_max = data.iter().map(|s| s.0.la_m).fold(0.0, f64::max);
    assert!(la_min > 0.001 && la_max < 0.099, "{la_min} {la_max}");
    let through = DriveTiming {
        pll_bandwidth_rad_per_s: PLL_BANDWIDTH_RAD_PER_S,
        pll_rate_hz: PLL_RATE_HZ,
        ..drive
    };
    let start = [60.0, 15.0, 0.3];
    let (mut old, mut new) = (estimator_from(start), estimator_from(start));
    let mut old_current = MeanCurrent::new(drive, DT_S).unwrap();
    let mut new_current = MeanCurrent::new(through, DT_S).unwrap();
    for (s, u_a) in &data {
        update_on_mean(&mut old, &mut old_current, s, *u_a);
        update_on_mean(&mut new, &mut new_current, s, *u_a);
    }
    let (old_err, new_err) = (friction_errors(&old, TRUE), friction_errors(&new, TRUE));
    eprintln!(
        "without the PLL: {:?} (b1, f1 errors {old_err:?}); through it: {:?} ({new_err:?})",
        theta(&old),
        theta(&new)
    );
    let est = new.estimate();
    assert!(est.windows >= 3 && est.resets == 0, "{est:?}");
    assert!(
        new_err[0] < 0.02 && new_err[1] < 0.01,
        "{new_err:?} {est:?}"
    );
    assert!(old_err[0] > 0.08, "{old_err:?}");
    assert!(
        new_err[0] < 0.5 * old_err[0],
        "{new_err:?} against {old_err:?}"
    );
}

/// A PLL its drive's rate cannot run, a NaN or non-positive bandwidth and a rate of no step
/// per period are refused, naming the setting.
#[test]
fn bad_pll_settings_are_refused_with_their_name() {
    let with = |bw: f64, rate: f64| DriveTiming {
        pll_bandwidth_rad_per_s: bw,
        pll_rate_hz: rate,
        ..DriveTiming::IDEAL
    };
    for (bw, rate, name) in [
        (f64::NAN, 8000.0, "pll_bandwidth_rad_per_s"),
        (0.0, 8000.0, "pll_bandwidth_rad_per_s"),
        (-1000.0, 8000.0, "pll_bandwidth_rad_per_s"),
        (20_000.0, 8000.0, "pll_bandwidth_rad_per_s"),
        (1000.0, 0.0, "pll_rate_hz"),
        (1000.0, f64::NAN, "pll_rate_hz"),
        (1000.0, 1e9, "pll_rate_hz"),
    ] {
        let e = MeanCurrent::new(with(bw, rate), DT_S)
            .unwrap_err()
            .to_string();
        assert!(e.contains(name), "{bw} {rate}: {e}");
    }
    assert!(MeanCurrent::new(with(1000.0, 8000.0), DT_S).is_ok());
    assert!(MeanCurrent::new(with(f64::INFINITY, 8000.0), DT_S).is_ok());
}

/// A lead past the period is its own error (not a parameter's), carrying the lead and the
/// period; a bad current loop names itself.
#[test]
fn a_lead_past_the_period_and_a_bad_current_loop_are_told_apart() {
    let late = DriveTiming {
        command_latency_s: 0.0009,
        position_age_s: 0.0002,
        ..DriveTiming::IDEAL
    };
    match MeanCurrent::new(late, DT_S) {
        Err(IdentError::LeadBeyondPeriod { lead_s, period_s }) => {
            assert!((lead_s - 0.0011).abs() < 1e-12, "{lead_s}");
            assert_eq!(period_s, DT_S);
        }
        other => panic!("{other:?}"),
    }
    let stalled = DriveTiming {
        current_bandwidth_rad_per_s: 0.0,
        ..DriveTiming::IDEAL
    };
    match MeanCurrent::new(stalled, DT_S) {
        Err(IdentError::Param { name, .. }) => assert_eq!(name, "current_bandwidth_rad_per_s"),
        other => panic!("{other:?}"),
    }
}

/// The drive of robot.toml: a 1000 rad/s current loop, the command 0.5 ms after its sample.
const SLOW_LOOP: DriveTiming = DriveTiming {
    current_bandwidth_rad_per_s: 1000.0,
    command_latency_s: 0.0005,
    ..DriveTiming::IDEAL
};

/// `data` regressed on each period's mean current as `timing` models it, with the drive's
/// measured current or without; returns the estimator and the model of the current.
fn regress_on(
    data: &[(IdentSample, f64)],
    timing: DriveTiming,
    measured: bool,
) -> (Estimator, MeanCurrent) {
    let mut e = estimator_from([60.0, 15.0, 0.3]);
    let mut c = MeanCurrent::new(timing, DT_S).unwrap();
    for (s, u_a) in data {
        let m = c.next(*u_a, measured.then_some(s.current_a));
        e.update(&IdentSample {
            mean_current_a: Some(m),
            ..*s
        });
    }
    (e, c)
}

/// Each command reaching robot.toml's slow loop anywhere in 0.4–0.7 ms (a jittering bus)
/// under a command that jumps by up to ±1 A every period (the EFL's case): modelled at the
/// mean latency b1 is 7.7 % off (f1 2.3 %); with the measured current each arrival is placed,
/// and b1 is within 1.6 % (f1 0.4 %), what the same command on a bus without jitter gives
/// (the positions' own trapezoid under so fast a command).
#[test]
fn the_measured_current_places_each_commands_arrival() {
    let bus = |k: usize| Some(0.0004 + 0.0003 * unit_of(k));
    let data = fed_back_carriage_on(&model(TRUE), &SLOW_LOOP, 20.0, 1.0, bus);
    let mean_latency = DriveTiming {
        command_latency_s: 0.00055,
        ..SLOW_LOOP
    };
    let (placed, c) = regress_on(&data, mean_latency, true);
    let (modelled, _) = regress_on(&data, mean_latency, false);
    let (placed_err, modelled_err) = (
        friction_errors(&placed, TRUE),
        friction_errors(&modelled, TRUE),
    );
    eprintln!("placed: {placed_err:?}; modelled at the mean latency: {modelled_err:?}");
    let (n_placed, n_missed) = c.placed_and_missed();
    assert!(
        n_placed as usize > data.len() * 9 / 10,
        "{n_placed} of {}",
        data.len()
    );
    assert_eq!(n_missed, 0);
    assert!(placed_err.iter().all(|e| *e < 0.03), "{placed_err:?}");
    assert!(
        modelled_err[0] > 3.0 * placed_err[0],
        "{modelled_err:?} {placed_err:?}"
    );
}

/// Commands lost on the bus (one in 97: the drive keeps the one before) are found by the
/// measured current, which says the new one never arrived: each is counted, the drive is
/// modelled on the command it kept, and the friction is as without losses (measured: b1 2.6 %
/// off against 2.8 % without; the commands jump by ±1 A a period). Taken as arrived, each loss
/// would put a period's current amperes off (the refused window's case on robot.toml).
#[test]
fn a_lost_command_is_found_by_the_measured_current() {
    let latency = |_| Some(SLOW_LOOP.command_latency_s);
    let clean = fed_back_carriage_on(&model(TRUE), &SLOW_LOOP, 20.0, 1.0, latency);
    let bus = |k: usize| (k % 97 != 50).then_some(SLOW_LOOP.command_latency_s);
    let data = fed_back_carriage_on(&model(TRUE), &SLOW_LOOP, 20.0, 1.0, bus);
    let lost = (0..data.len()).filter(|k| k % 97 == 50).count() as u64;
    let (e, c) = regress_on(&data, SLOW_LOOP, true);
    let (e_clean, _) = regress_on(&clean, SLOW_LOOP, true);
    let (err, clean_err) = (friction_errors(&e, TRUE), friction_errors(&e_clean, TRUE));
    let (_, missed) = c.placed_and_missed();
    eprintln!(
        "{missed} of {lost} lost commands found; b1, f1 errors {err:?}, {clean_err:?} without losses"
    );
    // A lost command within MIN_STEP_TO_PLACE_A of the one before is not placed.
    assert!(
        missed <= lost && missed * 10 >= lost * 9,
        "{missed} of {lost}"
    );
    for (got, without) in err.iter().zip(clean_err) {
        assert!(*got < without + 0.005, "{err:?} against {clean_err:?}");
    }
    assert_eq!(e.estimate().resets, 0);
}

/// A carriage reading that repeats the last one exactly while the carriage moves is a lost
/// frame (hopperd holds the last reading): skipped and counted, as a gap; the estimate is the
/// one the same data give with those samples left out. A leg reading that repeats is not
/// skipped (the rod rests on its stop in flight).
#[test]
fn a_repeated_reading_of_a_moving_carriage_is_skipped_as_a_lost_frame() {
    let clean = synthetic(TRUE, 20.0);
    let mut held = clean.clone();
    let carriage_at = [3001, 7003, 12005];
    for k in carriage_at {
        held[k].la_m = held[k - 1].la_m;
    }
    held[5002].l_m = held[5001].l_m;
    let mut e = estimator_from(TRUE);
    let mut gapped = estimator_from(TRUE);
    for (k, s) in held.iter().enumerate() {
        e.update(s);
        if carriage_at.contains(&k) {
            gapped.gap();
        } else {
            gapped.update(s);
        }
    }
    assert_eq!(e.estimate().samples_skipped, 3, "{:?}", e.estimate());
    assert_eq!(e.estimate().theta(), gapped.estimate().theta());
    // The clean data skip none: a moving carriage's readings never repeat.
    let mut c = estimator_from(TRUE);
    for s in &clean {
        c.update(s);
    }
    assert_eq!(c.estimate().samples_skipped, 0);
}

/// The friction of the first window an estimator starting at `start` with `prior_std` folds
/// in, and its relative errors against [`TRUE`]'s b1 and f1.
fn first_window_friction_errors(start: [f64; 3], prior_std: [f64; 3]) -> [f64; 2] {
    let p = EstimatorParams {
        prior_std,
        ..EstimatorParams::DEFAULT
    };
    let mut e = Estimator::new(&model(start), p, DT_S).unwrap();
    for s in &synthetic(TRUE, 20.0) {
        e.update(s);
        if e.estimate().windows > 0 {
            break;
        }
    }
    assert_eq!(e.estimate().windows, 1, "{:?}", e.estimate());
    friction_errors(&e, TRUE)
}

/// The prior is the belief's spread: one that says the config's b1 is within 10 N·s/m pulls
/// the first estimate from a start 27 N·s/m off a quarter of the way back towards it (on the
/// robot, FF+EFL's first estimate from the grid's b1 ≥ 17 N·s/m was 4.2 N·s/m for the true
/// 3.33). At b1's prior of 20 N·s/m the first window's own data decide (measured here: b1
/// 3.2 % off against 9.1 %, f1 0.9 % against 2.4 %).
#[test]
fn the_first_window_is_not_held_back_at_a_far_start() {
    // The robustness grid's far corner: b1 9× the truth, f1 a tenth of it.
    let start = [51.1, 30.0, 0.15];
    let now = first_window_friction_errors(start, EstimatorParams::DEFAULT.prior_std);
    let narrow = first_window_friction_errors(start, [10.0, 10.0, 2.0]);
    eprintln!("first window's |b1, f1| error: {now:?} against {narrow:?} at the narrow prior");
    assert!(now[0] < 0.05, "{now:?}");
    for i in 0..2 {
        assert!(now[i] < 0.5 * narrow[i], "{now:?} against {narrow:?}");
    }
}
