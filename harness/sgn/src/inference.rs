//! A trained SGN (or ablation) behind the [`Predictor`] trait.

use burn::prelude::*;
use burn::tensor::activation::softmax;

use crate::data::batch;
use crate::loss::insertion_probabilities;
use crate::predictor::{Gaussian3, Graph, Prediction, Predictor};
use crate::training::Trained;

pub struct SgnPredictor {
    name: String,
    trained: Trained,
    device: Device,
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
    pub fn new(name: impl Into<String>, trained: Trained, device: Device) -> Self {
        Self {
            name: name.into(),
            trained,
            device,
            batch_size: 512,
        }
    }

    pub fn trained(&self) -> &Trained {
        &self.trained
    }

    /// Predictions and the attention coefficients α_jk of each graph (for heatmaps).
    pub fn predict_with_attention(&self, graphs: &[Graph]) -> Vec<(Prediction, Vec<Vec<f64>>)> {
        let mut out = Vec::with_capacity(graphs.len());
        let norm = &self.trained.card.normalizer;
        let k = self.trained.card.model.covariance_floor;
        for chunk in graphs.chunks(self.batch_size.max(1)) {
            let refs: Vec<&Graph> = chunk.iter().collect();
            let b = batch(&refs, norm, &self.device);
            let n = b.node_mask.dims()[1];
            let o = self.trained.model.forward(b.x, b.node_mask.clone());
            let m = o.mix_logits.dims()[2];
            let probs = values(insertion_probabilities(o.insertion_score, b.node_mask).into_data());
            let weights = values(softmax(o.mix_logits, 2).into_data());
            let mean = values(o.mean.into_data());
            let chol = values(o.chol.into_data());
            let att = values(o.attention.into_data());
            for (row, g) in chunk.iter().enumerate() {
                let p: Vec<f64> = (0..g.nodes).map(|j| probs[row * n + j]).collect();
                let mixtures = (0..g.nodes)
                    .map(|j| {
                        (0..m)
                            .map(|c| {
                                let at = (row * n + j) * m + c;
                                gaussian(
                                    weights[at],
                                    &mean[at * 3..at * 3 + 3],
                                    &chol[at * 6..at * 6 + 6],
                                    k,
                                    norm,
                                )
                            })
                            .collect()
                    })
                    .collect();
                let attention = (0..g.nodes)
                    .map(|j| (0..g.nodes).map(|l| att[(row * n + j) * n + l]).collect())
                    .collect();
                out.push((Prediction { probs: p, mixtures }, attention));
            }
        }
        out
    }
}

fn values(data: TensorData) -> Vec<f64> {
    data.try_to_vec::<f32>()
        .unwrap_or_default()
        .into_iter()
        .map(f64::from)
        .collect()
}

/// A component in original units: mean μ·σ + m, covariance D·(L·Lᵀ + kI)·D with D = diag(σ).
fn gaussian(
    weight: f64,
    mean: &[f64],
    chol: &[f64],
    k: f64,
    norm: &crate::data::Normalizer,
) -> Gaussian3 {
    let d = |i: usize| chol[i].clamp(-7.0, 7.0).exp();
    let a = [
        [d(0), 0.0, 0.0],
        [chol[3], d(1), 0.0],
        [chol[4], chol[5], d(2)],
    ];
    let std = norm.target_std.map(f64::from);
    let mut cov = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            let s: f64 =
                (0..3).map(|l| a[i][l] * a[j][l]).sum::<f64>() + if i == j { k } else { 0.0 };
            cov[i][j] = s * std[i] * std[j];
        }
    }
    let mean = [0, 1, 2].map(|i| mean[i] * std[i] + f64::from(norm.target_mean[i]));
    Gaussian3 { weight, mean, cov }
}

impl Predictor for SgnPredictor {
    fn name(&self) -> &str {
        &self.name
    }

    fn predict(&self, graphs: &[Graph]) -> Vec<Prediction> {
        self.predict_with_attention(graphs)
            .into_iter()
            .map(|(p, _)| p)
            .collect()
    }
}
