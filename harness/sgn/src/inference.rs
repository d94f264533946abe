//! A trained SGN (or ablation) behind the [`Predictor`] trait.

use crate::fast::FastSgn;
use crate::predictor::{Gaussian3, Graph, Prediction, Predictor};
use crate::training::Trained;

pub struct SgnPredictor {
    name: String,
    trained: Trained,
    /// The same weights laid out for the f32 inference path (what `predict` runs).
    fast: FastSgn,
    /// Graphs per forward pass: one step's frames go through in few passes.
    pub batch_size: usize,
}

impl std::fmt::Debug for SgnPredictor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SgnPredictor")
            .field("name", &self.name)
            .finish()
    }
}

impl SgnPredictor {
    pub fn new(name: impl Into<String>, trained: Trained) -> Self {
        let fast = FastSgn::from_model(&trained.model);
        Self {
            name: name.into(),
            trained,
            fast,
            batch_size: 512,
        }
    }

    pub fn trained(&self) -> &Trained {
        &self.trained
    }

    /// Predictions and the attention coefficients α_jk of each graph (for heatmaps).
    pub fn predict_with_attention(&self, graphs: &[Graph]) -> Vec<(Prediction, Vec<Vec<f64>>)> {
        self.run(graphs, true)
    }

    fn run(&self, graphs: &[Graph], with_attention: bool) -> Vec<(Prediction, Vec<Vec<f64>>)> {
        let mut out = Vec::with_capacity(graphs.len());
        let norm = &self.trained.card.normalizer;
        let k = self.trained.card.model.covariance_floor;
        let m = self.fast.mixtures();
        for chunk in graphs.chunks(self.batch_size.max(1)) {
            let refs: Vec<&Graph> = chunk.iter().collect();
            for (g, o) in chunk.iter().zip(self.fast.forward(&refs, norm)) {
                let n = g.nodes;
                let probs = insertion_probabilities(&o.insertion_score);
                let mixtures = (0..n)
                    .map(|j| mixture(&o.mixture[j * m * 10..(j + 1) * m * 10], k, norm))
                    .collect();
                let attention = if with_attention {
                    o.attention
                        .chunks_exact(n.max(1))
                        .map(|row| row.iter().map(|&a| f64::from(a)).collect())
                        .collect()
                } else {
                    Vec::new()
                };
                out.push((Prediction { probs, mixtures }, attention));
            }
        }
        out
    }
}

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

impl Predictor for SgnPredictor {
    fn name(&self) -> &str {
        &self.name
    }

    fn predict(&self, graphs: &[Graph]) -> Vec<Prediction> {
        self.run(graphs, false)
            .into_iter()
            .map(|(p, _)| p)
            .collect()
    }

    fn attention(&self, graphs: &[Graph]) -> Option<Vec<Vec<Vec<f64>>>> {
        Some(self.run(graphs, true).into_iter().map(|(_, a)| a).collect())
    }
}
