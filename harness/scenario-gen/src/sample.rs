//! Seeded sampling of scene parameters; every value drawn is recorded for scenario.json.

use std::collections::BTreeMap;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::GenError;
use crate::spec::Range;

/// The seed of one scene: a pure function of the spec seed, family, regulation and index,
/// so scenes can be generated in any order or in parallel with the same result.
pub fn scene_seed(spec_seed: u64, family: &str, regulation: &str, index: u32) -> u64 {
    let mut h = sim_api::Fnv1a::from_state(
        sim_api::fnv::OFFSET ^ spec_seed.wrapping_mul(0x9e37_79b9_7f4a_7c15),
    );
    h.write(family.as_bytes())
        .write(&[0])
        .write(regulation.as_bytes())
        .write(&[0])
        .write(&index.to_le_bytes());
    h.finish()
}

/// Draws parameters and remembers them by name.
#[derive(Debug)]
pub struct Sampler {
    rng: ChaCha8Rng,
    pub drawn: BTreeMap<String, f64>,
}

impl Sampler {
    pub fn new(seed: u64) -> Self {
        Self {
            rng: ChaCha8Rng::seed_from_u64(seed),
            drawn: BTreeMap::new(),
        }
    }

    /// A uniform draw from the user's range (or the default), checked against `[min, max]`.
    pub fn real(
        &mut self,
        name: &str,
        given: Option<Range>,
        default: Range,
        min: f64,
        max: f64,
    ) -> Result<f64, GenError> {
        let (lo, hi) = given.unwrap_or(default).check(name, min, max)?.bounds();
        let value = if hi > lo {
            self.rng.random_range(lo..=hi)
        } else {
            lo
        };
        self.drawn.insert(name.to_owned(), value);
        Ok(value)
    }

    /// A uniform integer draw from `[ceil(lo), floor(hi)]`.
    pub fn integer(
        &mut self,
        name: &str,
        given: Option<Range>,
        default: Range,
        min: f64,
        max: f64,
    ) -> Result<u32, GenError> {
        let (lo, hi) = given.unwrap_or(default).check(name, min, max)?.bounds();
        let (lo, hi) = (lo.ceil(), hi.floor());
        if lo > hi {
            return Err(GenError::parameter(name, "the range holds no whole number"));
        }
        // Bounds were checked against small `[min, max]`, so the casts are exact.
        let value = self.rng.random_range(lo as u32..=hi as u32);
        self.drawn.insert(name.to_owned(), f64::from(value));
        Ok(value)
    }

    /// A uniform draw in [0, 1) that is not recorded (jitter, per-vehicle draws).
    pub fn unit(&mut self) -> f64 {
        self.rng.random::<f64>()
    }

    /// An exponential inter-arrival time for a Poisson process of `rate_per_s`.
    pub fn exponential(&mut self, rate_per_s: f64) -> f64 {
        let u = 1.0 - self.unit(); // in (0, 1]: ln stays finite
        -u.ln() / rate_per_s
    }

    /// Picks an index with probability proportional to `weights`.
    pub fn weighted(&mut self, weights: &[f64]) -> usize {
        let total: f64 = weights.iter().sum();
        let mut x = self.unit() * total;
        for (i, w) in weights.iter().enumerate() {
            if x < *w {
                return i;
            }
            x -= w;
        }
        weights.len().saturating_sub(1)
    }

    pub fn record(&mut self, name: &str, value: f64) {
        self.drawn.insert(name.to_owned(), value);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_same_seed_draws_the_same_values() {
        let draw = |seed| {
            let mut s = Sampler::new(seed);
            (0..5).map(|_| s.unit()).collect::<Vec<_>>()
        };
        assert_eq!(draw(3), draw(3));
        assert_ne!(draw(3), draw(4));
    }

    #[test]
    fn scene_seeds_differ_by_every_input() {
        let base = scene_seed(1, "roundabout", "yield", 0);
        assert_ne!(base, scene_seed(2, "roundabout", "yield", 0));
        assert_ne!(base, scene_seed(1, "merge", "yield", 0));
        assert_ne!(base, scene_seed(1, "roundabout", "stop", 0));
        assert_ne!(base, scene_seed(1, "roundabout", "yield", 1));
    }

    #[test]
    fn a_bad_range_names_the_parameter() {
        let mut s = Sampler::new(0);
        let err = s.real(
            "geometry.legs",
            Some(Range::Span([5.0, 3.0])),
            Range::Fixed(4.0),
            3.0,
            8.0,
        );
        let text = err
            .map(|_| ())
            .map_err(|e| e.to_string())
            .err()
            .unwrap_or_default();
        assert!(
            text.contains("geometry.legs") && text.contains("above"),
            "{text}"
        );
        let err = s.integer(
            "geometry.legs",
            Some(Range::Span([3.2, 3.8])),
            Range::Fixed(4.0),
            3.0,
            8.0,
        );
        assert!(err.is_err());
        let err = s.real(
            "x",
            Some(Range::Fixed(f64::NAN)),
            Range::Fixed(1.0),
            0.0,
            2.0,
        );
        assert!(err.is_err());
    }

    #[test]
    fn draws_stay_in_range() {
        let mut s = Sampler::new(9);
        for _ in 0..1000 {
            let v = s
                .real(
                    "v",
                    Some(Range::Span([2.0, 3.0])),
                    Range::Fixed(0.0),
                    0.0,
                    10.0,
                )
                .unwrap_or(-1.0);
            assert!((2.0..=3.0).contains(&v));
            let n = s
                .integer(
                    "n",
                    Some(Range::Span([3.0, 8.0])),
                    Range::Fixed(0.0),
                    3.0,
                    8.0,
                )
                .unwrap_or(0);
            assert!((3..=8).contains(&n));
        }
    }
}
