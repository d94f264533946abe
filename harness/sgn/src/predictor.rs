//! The one interface every predictor implements, and the graph it reads.

use serde::Serialize;

/// A semantic graph with history: node 0 is the reference DIA.
#[derive(Debug, Clone, PartialEq)]
pub struct Graph {
    pub nodes: usize,
    pub history: usize,
    pub features_per_step: usize,
    /// nodes × history × features, oldest history step first (raw units).
    pub features: Vec<f32>,
}

impl Graph {
    pub fn feature(&self, node: usize, step: usize, feature: usize) -> f32 {
        self.features[(node * self.history + step) * self.features_per_step + feature]
    }

    /// The current (last) step's features of a node.
    pub fn current(&self, node: usize) -> &[f32] {
        let start = (node * self.history + self.history - 1) * self.features_per_step;
        &self.features[start..start + self.features_per_step]
    }
}

/// One component of a 3-D mixture over (y_s1, y_s2, y_t), original units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Gaussian3 {
    pub weight: f64,
    pub mean: [f64; 3],
    pub cov: [[f64; 3]; 3],
}

impl Gaussian3 {
    /// log N(y | mean, cov), by a closed-form 3×3 Cholesky; −∞ for a singular covariance.
    pub fn log_density(&self, y: [f64; 3]) -> f64 {
        let s = &self.cov;
        let l11 = s[0][0].sqrt();
        let l21 = s[1][0] / l11;
        let l31 = s[2][0] / l11;
        let l22 = (s[1][1] - l21 * l21).sqrt();
        let l32 = (s[2][1] - l31 * l21) / l22;
        let l33 = (s[2][2] - l31 * l31 - l32 * l32).sqrt();
        let e = [
            y[0] - self.mean[0],
            y[1] - self.mean[1],
            y[2] - self.mean[2],
        ];
        let z1 = e[0] / l11;
        let z2 = (e[1] - l21 * z1) / l22;
        let z3 = (e[2] - l31 * z1 - l32 * z2) / l33;
        let value = -0.5 * (z1 * z1 + z2 * z2 + z3 * z3)
            - (l11 * l22 * l33).ln()
            - 1.5 * (2.0 * std::f64::consts::PI).ln();
        if value.is_finite() {
            value
        } else {
            f64::NEG_INFINITY
        }
    }
}

/// log Σ_m w_m N(y | μ_m, Σ_m), max-shifted.
pub fn mixture_log_density(mixture: &[Gaussian3], y: [f64; 3]) -> f64 {
    let terms: Vec<f64> = mixture
        .iter()
        .map(|g| g.weight.max(1e-300).ln() + g.log_density(y))
        .collect();
    let max = terms.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if !max.is_finite() {
        return f64::NEG_INFINITY;
    }
    max + terms.iter().map(|t| (t - max).exp()).sum::<f64>().ln()
}

/// Per node of the graph: the insertion probability (summing to 1) and a mixture.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Prediction {
    pub probs: Vec<f64>,
    pub mixtures: Vec<Vec<Gaussian3>>,
}

/// Anything that predicts insertions for a batch of graphs. Users add their own by
/// implementing this; `predict` must return one prediction per graph, in order.
pub trait Predictor: Send + Sync {
    fn name(&self) -> &str;
    fn predict(&self, graphs: &[Graph]) -> Vec<Prediction>;

    /// Per graph, the attention coefficients α_jk (rows j over columns k) — for models
    /// that have them (the SGN's heatmaps); `None` otherwise.
    fn attention(&self, _graphs: &[Graph]) -> Option<Vec<Vec<Vec<f64>>>> {
        None
    }
}

/// Indices of Table I features (see extract::FEATURE_NAMES).
pub mod feature {
    pub const L: usize = 0;
    pub const THETA: usize = 1;
    pub const V_F: usize = 2;
    pub const V_R: usize = 3;
    pub const A_F: usize = 4;
    pub const A_R: usize = 5;
    pub const D_LON_F: usize = 6;
    pub const D_LON_R: usize = 7;
    pub const D_LAT_F: usize = 8;
    pub const D_LAT_R: usize = 9;
}
