//! Batching variable-size graphs (padding + masks) and standardisation.

use burn::prelude::*;
use serde::{Deserialize, Serialize};

use crate::predictor::{Graph, checked_feature};

/// Per-feature and per-target mean and standard deviation, fitted on training samples.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Normalizer {
    pub feature_mean: Vec<f32>,
    pub feature_std: Vec<f32>,
    pub target_mean: [f32; 3],
    pub target_std: [f32; 3],
}

fn mean_std(values: impl Iterator<Item = f64>) -> (f32, f32) {
    let (mut n, mut sum, mut sq) = (0.0, 0.0, 0.0);
    for v in values {
        n += 1.0;
        sum += v;
        sq += v * v;
    }
    if n == 0.0 {
        return (0.0, 1.0);
    }
    let mean = sum / n;
    let std = (sq / n - mean * mean).max(0.0).sqrt();
    (mean as f32, if std > 1e-6 { std as f32 } else { 1.0 })
}

impl Normalizer {
    /// Fits on graphs (current step of every real node) and their targets.
    pub fn fit(graphs: &[&Graph], targets: &[[f32; 3]], features: usize) -> Self {
        let mut feature_mean = Vec::with_capacity(features);
        let mut feature_std = Vec::with_capacity(features);
        for f in 0..features {
            let (m, s) = mean_std(graphs.iter().flat_map(|g| {
                (0..g.nodes).map(move |j| f64::from(checked_feature(g, j, g.history - 1, f)))
            }));
            feature_mean.push(m);
            feature_std.push(s);
        }
        let mut target_mean = [0.0; 3];
        let mut target_std = [1.0; 3];
        for d in 0..3 {
            let (m, s) = mean_std(targets.iter().map(|t| f64::from(t[d])));
            target_mean[d] = m;
            target_std[d] = s;
        }
        Self {
            feature_mean,
            feature_std,
            target_mean,
            target_std,
        }
    }

    /// Σ log σ_d: added to a standardised NLL it gives the NLL in original units.
    pub fn log_jacobian(&self) -> f64 {
        self.target_std.iter().map(|s| f64::from(*s).ln()).sum()
    }
}

/// A padded batch on a device.
#[derive(Debug, Clone)]
pub struct Batch {
    /// [B, N, H, F] standardised features.
    pub x: Tensor<4>,
    /// [B, N] 1 for real nodes.
    pub node_mask: Tensor<2>,
    /// Real node counts.
    pub nodes: Vec<usize>,
}

/// Pads graphs to the largest node count in the batch.
pub fn batch(graphs: &[&Graph], norm: &Normalizer, device: &Device) -> Batch {
    batch_at_least(graphs, norm, device, 1)
}

/// Pads graphs to the largest node count in the batch, and to at least `min_nodes`.
pub fn batch_at_least(
    graphs: &[&Graph],
    norm: &Normalizer,
    device: &Device,
    min_nodes: usize,
) -> Batch {
    let b = graphs.len().max(1);
    let n = graphs
        .iter()
        .map(|g| g.nodes)
        .max()
        .unwrap_or(1)
        .max(min_nodes)
        .max(1);
    let h = graphs.first().map_or(1, |g| g.history);
    let f = norm.feature_mean.len();
    let mut x = vec![0f32; b * n * h * f];
    let mut mask = vec![0f32; b * n];
    for (bi, g) in graphs.iter().enumerate() {
        for j in 0..g.nodes {
            mask[bi * n + j] = 1.0;
            for t in 0..h {
                for k in 0..f {
                    let v =
                        (checked_feature(g, j, t, k) - norm.feature_mean[k]) / norm.feature_std[k];
                    x[((bi * n + j) * h + t) * f + k] = v;
                }
            }
        }
    }
    Batch {
        x: Tensor::from_data(TensorData::new(x, [b, n, h, f]), device),
        node_mask: Tensor::from_data(TensorData::new(mask, [b, n]), device),
        nodes: graphs.iter().map(|g| g.nodes).collect(),
    }
}

/// One-hot classes and standardised targets for a batch.
pub fn targets(
    classes: &[usize],
    y: &[[f32; 3]],
    n: usize,
    norm: &Normalizer,
    device: &Device,
) -> (Tensor<2>, Tensor<2>) {
    let b = classes.len();
    let mut onehot = vec![0f32; b * n];
    for (i, &c) in classes.iter().enumerate() {
        onehot[i * n + c.min(n - 1)] = 1.0;
    }
    let ys: Vec<f32> = y
        .iter()
        .flat_map(|t| (0..3).map(move |d| (t[d] - norm.target_mean[d]) / norm.target_std[d]))
        .collect();
    (
        Tensor::from_data(TensorData::new(onehot, [b, n]), device),
        Tensor::from_data(TensorData::new(ys, [b, 3]), device),
    )
}
