//! The output heads decoded into a prediction (shared by SGN and the MLP3 baseline):
//! eqs. 11–14 (mixtures in original units) and eq. 15 (insertion probabilities).

use crate::predictor::Gaussian3;

/// Eqs. 11–14 in original units: one node's M components from its raw outputs
/// (per component: logit, mean ×3, Cholesky ×6; standardised).
pub(crate) fn mixture(rows: &[f32], k: f64, norm: &crate::data::Normalizer) -> Vec<Gaussian3> {
    let weights = softmax(rows.chunks_exact(10).map(|r| f64::from(r[0])));
    rows.chunks_exact(10)
        .zip(weights)
        .map(|(r, w)| gaussian(w, &r[1..4], &r[4..10], k, norm))
        .collect()
}

/// Eq. 15: w_j = 1/(1 + exp(s_j)), normalised over the graph's DIAs.
pub(crate) fn insertion_probabilities(scores: &[f32]) -> Vec<f64> {
    let w: Vec<f64> = scores
        .iter()
        .map(|&s| 1.0 / (1.0 + f64::from(s).exp()))
        .collect();
    let total = w.iter().sum::<f64>() + 1e-12;
    w.iter().map(|v| v / total).collect()
}

fn softmax(logits: impl Iterator<Item = f64> + Clone) -> Vec<f64> {
    let max = logits.clone().fold(f64::NEG_INFINITY, f64::max);
    let e: Vec<f64> = logits.map(|l| (l - max).exp()).collect();
    let total: f64 = e.iter().sum();
    e.iter().map(|v| v / total).collect()
}

/// A component in original units: mean μ·σ + m, covariance D·(L·Lᵀ + kI)·D with D = diag(σ).
fn gaussian(
    weight: f64,
    mean: &[f32],
    chol: &[f32],
    k: f64,
    norm: &crate::data::Normalizer,
) -> Gaussian3 {
    let c = |i: usize| f64::from(chol[i]);
    let d = |i: usize| c(i).clamp(-7.0, 7.0).exp();
    let a = [[d(0), 0.0, 0.0], [c(3), d(1), 0.0], [c(4), c(5), d(2)]];
    let std = norm.target_std.map(f64::from);
    let mut cov = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            let s: f64 =
                (0..3).map(|l| a[i][l] * a[j][l]).sum::<f64>() + if i == j { k } else { 0.0 };
            cov[i][j] = s * std[i] * std[j];
        }
    }
    let mean = [0, 1, 2].map(|i| f64::from(mean[i]) * std[i] + f64::from(norm.target_mean[i]));
    Gaussian3 { weight, mean, cov }
}
