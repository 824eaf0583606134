//! The latency histogram against exact nearest-rank percentiles of data built in the test.
#![allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)

use proc_rt::rt::histogram::{BIN_WIDTH_NS, LatencyHistogram, OVERFLOW_FROM_NS};

/// Deterministic pseudo-random samples (64-bit LCG, Knuth's constants) below `max_ns`.
fn samples(n: usize, seed: u64, max_ns: u64) -> Vec<u64> {
    let mut x = seed;
    (0..n)
        .map(|_| {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (x >> 11) % max_ns
        })
        .collect()
}

/// Nearest-rank quantile of the raw samples: the ceil(q·n)-th smallest.
fn exact(sorted: &[u64], q: f64) -> u64 {
    let rank = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[rank - 1]
}

fn histogram_of(data: &[u64]) -> LatencyHistogram {
    let mut h = LatencyHistogram::new();
    data.iter().for_each(|&v| h.record(v));
    h
}

#[test]
fn percentiles_bound_the_exact_quantile_within_one_bin() {
    // Below 1 ms: the reported value is the exact quantile rounded up to its bin edge.
    let mut data = samples(100_000, 7, OVERFLOW_FROM_NS);
    let h = histogram_of(&data);
    data.sort_unstable();
    for q in [0.0, 0.1, 0.5, 0.9, 0.99, 0.999, 1.0] {
        let want = exact(&data, q);
        let got = h.percentile_ns(q).unwrap();
        assert!(got >= want, "q={q}: {got} < exact {want}");
        assert!(
            got - want <= BIN_WIDTH_NS,
            "q={q}: {got} more than a bin above {want}"
        );
        // The bound is the upper edge of the exact sample's bin (or the max, if smaller).
        assert_eq!(
            got,
            ((want / BIN_WIDTH_NS + 1) * BIN_WIDTH_NS).min(data[data.len() - 1])
        );
    }
    let s = h.summary().unwrap();
    assert_eq!(s.max_ns, *data.last().unwrap());
    assert_eq!(s.min_ns, data[0]);
    assert_eq!(s.count, data.len() as u64);
    assert_eq!(s.overflow, 0);
    assert_eq!(
        s.mean_ns,
        (data.iter().map(|&v| u128::from(v)).sum::<u128>() / data.len() as u128) as u64
    );
}

#[test]
fn a_step_distribution_gives_its_known_percentiles() {
    // 990 samples at 3.5 µs, 9 at 250.5 µs, 1 at 5 ms: p50 and p99 fall in the 3 µs bin (rank 500
    // and 990), p99.9 (rank 999) in the 250 µs bin, the max in the overflow bin.
    let mut data = vec![3_500; 990];
    data.extend([250_500; 9]);
    data.push(5_000_000);
    let h = histogram_of(&data);
    let s = h.summary().unwrap();
    assert_eq!(s.p50_ns, 4 * BIN_WIDTH_NS);
    assert_eq!(s.p99_ns, 4 * BIN_WIDTH_NS);
    assert_eq!(s.p999_ns, 251 * BIN_WIDTH_NS);
    assert_eq!(s.max_ns, 5_000_000);
    assert_eq!(s.overflow, 1);
    assert_eq!(h.bin(3), Some(990));
    assert_eq!(h.bin(250), Some(9));
    assert_eq!(h.percentile_ns(1.0), Some(5_000_000));
}

#[test]
fn bins_are_half_open_and_overflow_starts_at_one_ms() {
    let mut h = LatencyHistogram::new();
    for v in [
        0,
        BIN_WIDTH_NS - 1,
        BIN_WIDTH_NS,
        OVERFLOW_FROM_NS - 1,
        OVERFLOW_FROM_NS,
        u64::MAX,
    ] {
        h.record(v);
    }
    assert_eq!(h.bin(0), Some(2));
    assert_eq!(h.bin(1), Some(1));
    assert_eq!(h.bin(999), Some(1));
    assert_eq!(h.bin(1000), None);
    assert_eq!(h.overflow(), 2);
    assert_eq!(h.count(), 6);
    assert_eq!(h.max_ns(), Some(u64::MAX));
}

#[test]
fn merge_equals_recording_everything_in_one() {
    let a = samples(5_000, 1, 2 * OVERFLOW_FROM_NS);
    let b = samples(3_000, 2, 2 * OVERFLOW_FROM_NS);
    let mut merged = histogram_of(&a);
    merged.merge(&histogram_of(&b));
    let all: Vec<u64> = a.iter().chain(b.iter()).copied().collect();
    assert_eq!(merged, histogram_of(&all));
    assert!(
        merged.overflow() > 0,
        "the data must exercise the overflow bin"
    );
}

#[test]
fn empty_or_bad_quantile_gives_none_and_clear_empties() {
    let mut h = LatencyHistogram::new();
    assert_eq!(h.summary(), None);
    assert_eq!(h.percentile_ns(0.5), None);
    h.record(10);
    assert_eq!(h.percentile_ns(1.5), None);
    assert_eq!(h.percentile_ns(f64::NAN), None);
    h.clear();
    assert_eq!(h, LatencyHistogram::new());
}
