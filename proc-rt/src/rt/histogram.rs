//! Fixed-bin latency histogram: 1 µs bins from 0 to 1 ms plus one overflow bin. The bins live
//! inline in the struct, so recording, merging and reading percentiles never allocate (the RT loop
//! may own one on its stack or in a struct built before the loop starts).

/// Width of one bin, in nanoseconds (1 µs).
pub const BIN_WIDTH_NS: u64 = 1_000;
/// Number of 1 µs bins; samples at or above `BINS * BIN_WIDTH_NS` (1 ms) go to the overflow bin.
pub const BINS: usize = 1_000;
/// First value that no longer fits a regular bin (1 ms).
pub const OVERFLOW_FROM_NS: u64 = BINS as u64 * BIN_WIDTH_NS;

/// Wake-up (or any) latency histogram with 1 µs resolution up to 1 ms.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LatencyHistogram {
    bins: [u64; BINS],
    overflow: u64,
    count: u64,
    min_ns: u64,
    max_ns: u64,
    sum_ns: u128,
}

/// The figures the benchmark and hopper/stats report. Percentiles are upper bounds of the true
/// quantile: exact to within one bin (1 µs) below 1 ms, and the observed maximum above it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LatencySummary {
    pub count: u64,
    pub min_ns: u64,
    pub mean_ns: u64,
    pub p50_ns: u64,
    pub p99_ns: u64,
    pub p999_ns: u64,
    pub max_ns: u64,
    pub overflow: u64,
}

impl Default for LatencyHistogram {
    fn default() -> Self {
        Self::new()
    }
}

impl LatencyHistogram {
    /// An empty histogram.
    pub const fn new() -> Self {
        Self {
            bins: [0; BINS],
            overflow: 0,
            count: 0,
            min_ns: u64::MAX,
            max_ns: 0,
            sum_ns: 0,
        }
    }

    /// Counts one sample of `latency_ns` nanoseconds.
    #[inline]
    pub fn record(&mut self, latency_ns: u64) {
        match usize::try_from(latency_ns / BIN_WIDTH_NS) {
            Ok(i) if i < BINS => self.bins[i] += 1,
            _ => self.overflow += 1,
        }
        self.count += 1;
        self.min_ns = self.min_ns.min(latency_ns);
        self.max_ns = self.max_ns.max(latency_ns);
        self.sum_ns += u128::from(latency_ns);
    }

    /// Adds every sample of `other` to `self` (e.g. per-second histograms into a run total).
    pub fn merge(&mut self, other: &Self) {
        for (mine, theirs) in self.bins.iter_mut().zip(other.bins.iter()) {
            *mine += *theirs;
        }
        self.overflow += other.overflow;
        self.count += other.count;
        self.min_ns = self.min_ns.min(other.min_ns);
        self.max_ns = self.max_ns.max(other.max_ns);
        self.sum_ns += other.sum_ns;
    }

    /// Empties the histogram in place (no allocation).
    pub fn clear(&mut self) {
        *self = Self::new();
    }

    pub fn count(&self) -> u64 {
        self.count
    }

    pub fn overflow(&self) -> u64 {
        self.overflow
    }

    /// Largest sample, `None` when empty.
    pub fn max_ns(&self) -> Option<u64> {
        (self.count > 0).then_some(self.max_ns)
    }

    /// Smallest sample, `None` when empty.
    pub fn min_ns(&self) -> Option<u64> {
        (self.count > 0).then_some(self.min_ns)
    }

    /// Samples in bin `i` (`[i, i+1)` µs); `None` past the last bin.
    pub fn bin(&self, i: usize) -> Option<u64> {
        self.bins.get(i).copied()
    }

    /// Upper bound of the `q`-quantile (nearest rank: the smallest sample with at least
    /// `ceil(q·count)` samples at or below it), `None` when empty or `q` is not in `[0, 1]`.
    /// Below 1 ms the bound is the upper edge of the sample's bin, capped at the maximum, so it is
    /// at most 1 µs above the true value; in the overflow bin it is the observed maximum.
    pub fn percentile_ns(&self, q: f64) -> Option<u64> {
        if self.count == 0 || !(0.0..=1.0).contains(&q) {
            return None;
        }
        let rank = self.rank_for(q);
        let mut seen = 0_u64;
        for (i, n) in self.bins.iter().enumerate() {
            seen += *n;
            if seen >= rank {
                let upper_ns = (i as u64 + 1) * BIN_WIDTH_NS;
                return Some(upper_ns.min(self.max_ns));
            }
        }
        Some(self.max_ns)
    }

    /// Nearest-rank index (1-based) of the `q`-quantile. Computed in integers from q in parts per
    /// million so that q = 0.99 of 1000 samples is exactly rank 990 (no float rounding up).
    fn rank_for(&self, q: f64) -> u64 {
        let q_ppm = (q * 1e6).round() as u128;
        let rank = (q_ppm * u128::from(self.count)).div_ceil(1_000_000);
        u64::try_from(rank)
            .unwrap_or(self.count)
            .clamp(1, self.count)
    }

    /// p50/p99/p99.9/max and friends; `None` when empty.
    pub fn summary(&self) -> Option<LatencySummary> {
        let mean = self.sum_ns / u128::from(self.count.max(1));
        Some(LatencySummary {
            count: self.count,
            min_ns: self.min_ns()?,
            mean_ns: u64::try_from(mean).unwrap_or(u64::MAX),
            p50_ns: self.percentile_ns(0.5)?,
            p99_ns: self.percentile_ns(0.99)?,
            p999_ns: self.percentile_ns(0.999)?,
            max_ns: self.max_ns()?,
            overflow: self.overflow,
        })
    }
}
