//! The standard normal distribution: density, distribution function and draws, what
//! expected improvement and the cross-entropy method need of it (std has no `erf`, and
//! `rand_distr` would be a dependency for one Box–Muller line).

use rand::RngExt;

/// φ(z), the standard normal density.
pub(crate) fn pdf(z: f64) -> f64 {
    (-0.5 * z * z).exp() / (2.0 * std::f64::consts::PI).sqrt()
}

/// Φ(z), the standard normal distribution function (its one home is `predict-api`).
pub(crate) use predict_api::normal::cdf;

/// One standard normal draw by the Box–Muller transform (one of the pair is dropped:
/// simpler than caching it, and draws are cheap next to an evaluation).
pub(crate) fn sample(rng: &mut impl RngExt) -> f64 {
    // 1 − u lies in (0, 1], so the logarithm is finite.
    let u: f64 = 1.0 - rng.random::<f64>();
    let v: f64 = rng.random();
    (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cdf_matches_known_values() {
        for (z, p) in [
            (0.0, 0.5),
            (1.0, 0.841_344_746),
            (-1.959_964, 0.025),
            (3.0, 0.998_650_102),
        ] {
            assert!((cdf(z) - p).abs() < 1e-6, "Φ({z}) = {} ≠ {p}", cdf(z));
        }
    }

    #[test]
    fn draws_have_unit_variance() {
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let draws: Vec<f64> = (0..20_000).map(|_| sample(&mut rng)).collect();
        let mean = draws.iter().sum::<f64>() / draws.len() as f64;
        let var = draws.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / draws.len() as f64;
        assert!(
            mean.abs() < 0.03 && (var - 1.0).abs() < 0.05,
            "mean {mean}, var {var}"
        );
    }
}
