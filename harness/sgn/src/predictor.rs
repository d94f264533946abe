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
