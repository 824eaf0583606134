//! Terrain: one ground height per hop ("step"), drawn from a seeded ChaCha8 stream.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::error::PlantError;

/// Ground heights per step, uniform in ±amplitude.
///
/// Step `i` is the `i`-th draw of `ChaCha8Rng::seed_from_u64(seed)` (one `u64` per step), computed
/// by seeking the stream to word `2 i`: the height of a step does not depend on which steps were
/// asked for before, so runs are reproducible whatever order they query the terrain in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Terrain {
    seed: u64,
    amplitude_m: f64,
}

impl Terrain {
    /// `amplitude_m` must be finite and ≥ 0 (0 gives flat ground at height 0).
    pub fn new(seed: u64, amplitude_m: f64) -> Result<Terrain, PlantError> {
        if !(amplitude_m.is_finite() && amplitude_m >= 0.0) {
            return Err(PlantError::InvalidInput {
                name: "terrain_amplitude_m",
                value: amplitude_m,
                rule: "must be finite and >= 0",
            });
        }
        Ok(Terrain { seed, amplitude_m })
    }

    /// Flat ground at height 0.
    pub fn flat() -> Terrain {
        Terrain {
            seed: 0,
            amplitude_m: 0.0,
        }
    }

    pub fn seed(&self) -> u64 {
        self.seed
    }

    pub fn amplitude_m(&self) -> f64 {
        self.amplitude_m
    }

    /// Ground height of step `step`, in [−amplitude, +amplitude).
    pub fn ground_m(&self, step: usize) -> f64 {
        if self.amplitude_m == 0.0 {
            return 0.0;
        }
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        // Each u64 draw consumes two 32-bit words of the stream.
        rng.set_word_pos(2 * step as u128);
        let unit: f64 = rng.random();
        self.amplitude_m * (2.0 * unit - 1.0)
    }
}
