//! The standard normal distribution function, the one home of it: the mixtures'
//! marginals (a planner's P(y_t ≤ t), crate `closed-loop`) and the samplers' expected
//! improvement (crate `search`) both need Φ, which std lacks (no `erf`).

/// Φ(z), the standard normal distribution function, as erfc(−z/√2)/2.
pub fn cdf(z: f64) -> f64 {
    0.5 * erfc(-z / std::f64::consts::SQRT_2)
}

/// The complementary error function by the Chebyshev fit of Numerical Recipes (Press et
/// al., 3rd ed., §6.2.2, `erfccheb`'s predecessor `erfcc`): fractional error below 1.2e-7
/// everywhere.
pub fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let poly = -z * z - 1.265_512_23
        + t * (1.000_023_68
            + t * (0.374_091_96
                + t * (0.096_784_18
                    + t * (-0.186_288_06
                        + t * (0.278_868_07
                            + t * (-1.135_203_98
                                + t * (1.488_515_87 + t * (-0.822_152_23 + t * 0.170_872_77))))))));
    let r = t * poly.exp();
    if x >= 0.0 { r } else { 2.0 - r }
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_distribution_function_at_known_quantiles() {
        for (z, phi) in [
            (0.0, 0.5),
            (1.0, 0.841_344_746),
            (-1.96, 0.024_997_895),
            (3.0, 0.998_650_102),
        ] {
            assert!((super::cdf(z) - phi).abs() < 2e-7, "{z}");
        }
    }
}
