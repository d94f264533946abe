//! predict-api: the contract between the harness and every predictor.
//!
//! A predictor gets a batch of semantic graphs ([`Graph`]: per node — one DIA — a short
//! history of the ten Table I features in [`FEATURES`] order) and returns, per graph, a
//! [`Prediction`]: each node's insertion probability (summing to 1) and a 3-D Gaussian
//! mixture over (y_s1, y_s2, y_t). The SGN, the baselines, and predictors written in
//! Python all implement [`Predictor`]; the scorer reads only these types. Definitions:
//! DESIGN.md ("Features", "Labels", "Predictors").

use serde::Serialize;

/// One Table I feature of a DIA: its name in sample files and exports, and its unit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct FeatureSpec {
    pub name: &'static str,
    pub unit: &'static str,
    pub meaning: &'static str,
}

/// The node features, in the order every graph stores them (paper Table I).
pub const FEATURES: [FeatureSpec; 10] = [
    FeatureSpec {
        name: "l",
        unit: "m",
        meaning: "DIA length, front bound minus rear bound",
    },
    FeatureSpec {
        name: "theta",
        unit: "rad",
        meaning: "path heading at the DIA's centre",
    },
    FeatureSpec {
        name: "v_f",
        unit: "m/s",
        meaning: "front bound's speed",
    },
    FeatureSpec {
        name: "v_r",
        unit: "m/s",
        meaning: "rear bound's speed",
    },
    FeatureSpec {
        name: "a_f",
        unit: "m/s^2",
        meaning: "front bound's acceleration",
    },
    FeatureSpec {
        name: "a_r",
        unit: "m/s^2",
        meaning: "rear bound's acceleration",
    },
    FeatureSpec {
        name: "d_lon_f",
        unit: "m",
        meaning: "front bound's signed distance to the active point along the DIA's path",
    },
    FeatureSpec {
        name: "d_lon_r",
        unit: "m",
        meaning: "rear bound's signed distance to the active point along the DIA's path",
    },
    FeatureSpec {
        name: "d_lat_f",
        unit: "m",
        meaning: "front bound's lateral offset from the path",
    },
    FeatureSpec {
        name: "d_lat_r",
        unit: "m",
        meaning: "rear bound's lateral offset from the path",
    },
];

/// The feature names alone, in order.
pub const FEATURE_NAMES: [&str; 10] = {
    let mut names = [""; 10];
    let mut k = 0;
    while k < FEATURES.len() {
        names[k] = FEATURES[k].name;
        k += 1;
    }
    names
};

/// Indices of the Table I features in [`FEATURES`].
pub mod normal;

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

/// A graph or prediction whose sizes do not fit together.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ShapeError {
    #[error(
        "a graph of {nodes} nodes × {history} steps × {per_step} features needs {expected} values, got {got}"
    )]
    GraphFeatures {
        nodes: usize,
        history: usize,
        per_step: usize,
        expected: usize,
        got: usize,
    },
    #[error("a graph needs at least one node and one history step")]
    EmptyGraph,
    #[error(
        "node {node}, history step {step}, feature {feature} is outside a graph of {nodes} nodes × {history} steps × {per_step} features"
    )]
    OutOfRange {
        node: usize,
        step: usize,
        feature: usize,
        nodes: usize,
        history: usize,
        per_step: usize,
    },
}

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
    /// A graph whose feature count matches its shape.
    pub fn new(
        nodes: usize,
        history: usize,
        features_per_step: usize,
        features: Vec<f32>,
    ) -> Result<Self, ShapeError> {
        let graph = Self {
            nodes,
            history,
            features_per_step,
            features,
        };
        graph.check()?;
        Ok(graph)
    }

    /// Whether the sizes fit together (a graph built field by field may not).
    pub fn check(&self) -> Result<(), ShapeError> {
        if self.nodes == 0 || self.history == 0 {
            return Err(ShapeError::EmptyGraph);
        }
        let expected = self
            .nodes
            .checked_mul(self.history)
            .and_then(|n| n.checked_mul(self.features_per_step));
        if expected != Some(self.features.len()) {
            return Err(ShapeError::GraphFeatures {
                nodes: self.nodes,
                history: self.history,
                per_step: self.features_per_step,
                expected: expected.unwrap_or(usize::MAX),
                got: self.features.len(),
            });
        }
        Ok(())
    }

    /// One feature value, or why the indices do not fit this graph.
    pub fn feature(&self, node: usize, step: usize, feature: usize) -> Result<f32, ShapeError> {
        if feature >= self.features_per_step {
            return Err(self.out_of_range(node, step, feature));
        }
        self.step_features(node, step).map(|row| row[feature])
    }

    /// All features of one node at one history step (oldest step 0).
    pub fn step_features(&self, node: usize, step: usize) -> Result<&[f32], ShapeError> {
        let out = || self.out_of_range(node, step, 0);
        if node >= self.nodes || step >= self.history {
            return Err(out());
        }
        let start = (node * self.history + step) * self.features_per_step;
        self.features
            .get(start..start + self.features_per_step)
            .ok_or_else(out)
    }

    /// The current (last) step's features of a node.
    pub fn current(&self, node: usize) -> Result<&[f32], ShapeError> {
        self.step_features(node, self.history.saturating_sub(1))
    }

    /// Per node, per history step (oldest first), the feature row: the checked way for
    /// a model to read the whole graph without indexing.
    pub fn rows(&self) -> Result<std::slice::ChunksExact<'_, f32>, ShapeError> {
        self.check()?;
        Ok(self.features.chunks_exact(self.features_per_step))
    }

    fn out_of_range(&self, node: usize, step: usize, feature: usize) -> ShapeError {
        ShapeError::OutOfRange {
            node,
            step,
            feature,
            nodes: self.nodes,
            history: self.history,
            per_step: self.features_per_step,
        }
    }
}

/// The input a predictor reads: every graph must have this many features per step
/// (Table I: [`FEATURES`]) and, where the model was trained on a fixed history, that
/// many history steps.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct InputShape {
    pub features_per_step: usize,
    pub history: Option<usize>,
}

impl InputShape {
    /// Table I features, any history length.
    pub const TABLE_ONE: Self = Self {
        features_per_step: FEATURES.len(),
        history: None,
    };

    /// Table I features and exactly `history` steps.
    pub const fn table_one_with_history(history: usize) -> Self {
        Self {
            features_per_step: FEATURES.len(),
            history: Some(history),
        }
    }
}

/// Checks every graph of a call against what the predictor reads; the error names the
/// first graph that does not fit, and how.
pub fn check_graphs(graphs: &[Graph], shape: InputShape) -> Result<(), PredictError> {
    for (i, graph) in graphs.iter().enumerate() {
        graph
            .check()
            .map_err(|e| PredictError::new(format!("graph {i}: {e}")))?;
        if graph.features_per_step != shape.features_per_step {
            return Err(PredictError::new(format!(
                "graph {i}: expected {} features per step, got {}",
                shape.features_per_step, graph.features_per_step
            )));
        }
        if let Some(history) = shape.history.filter(|&h| h != graph.history) {
            return Err(PredictError::new(format!(
                "graph {i}: expected {history} history steps, got {}",
                graph.history
            )));
        }
    }
    Ok(())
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
    /// Per node, the mixture over (y_s1, y_s2, y_t); **empty when the predictor gives no
    /// mixtures** (a Python predictor may return probabilities only). Scorers must then
    /// report the mixture metrics as not available, never score an empty mixture.
    pub mixtures: Vec<Vec<Gaussian3>>,
}

impl Prediction {
    /// Whether the predictor gave a mixture for this graph (see [`Prediction::mixtures`]).
    pub fn has_mixtures(&self) -> bool {
        !self.mixtures.is_empty()
    }
}

/// Who and when a graph is about: what the harness knows beyond the features. Only
/// predictors that ask for it ([`Predictor::wants_frame_info`]) get it, since building
/// the DIA ids costs a string per node.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameInfo {
    /// The ego vehicle's SUMO id.
    pub ego: String,
    /// Simulation time of the frame, s.
    pub time: f64,
    /// Per node, the DIA's stable id `p<path>|<front>|<rear>` (as in events.jsonl).
    pub dia_ids: Vec<String>,
}

/// One call's graphs (in the loop: all frames of one step) and, when the caller has
/// them, who and when each is about.
#[derive(Debug, Clone, Copy)]
pub struct Batch<'a> {
    pub graphs: &'a [Graph],
    /// One per graph, in order; `None` where the caller has no frame identity (scoring
    /// sample files offline) or no predictor of the call asked for it.
    pub frames: Option<&'a [FrameInfo]>,
}

impl<'a> Batch<'a> {
    /// Graphs without frame identity.
    pub fn of(graphs: &'a [Graph]) -> Self {
        Self {
            graphs,
            frames: None,
        }
    }
}

/// A predictor that could not answer (user code raised, or its answer broke the
/// contract); the message says what was expected and what came back.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{message}")]
pub struct PredictError {
    pub message: String,
}

impl PredictError {
    pub fn new(message: impl Into<String>) -> Self {
        Self {
            message: message.into(),
        }
    }
}

/// Anything that predicts insertions for a batch of graphs. Users add their own by
/// implementing this; `predict` must return one prediction per graph, in order.
///
/// The harness calls [`Predictor::predict_batch`]; its default is `predict`, so most
/// predictors implement `predict` alone. A predictor that wants the frames' identity
/// (Python code) overrides `predict_batch` (and `wants_frame_info`).
pub trait Predictor: Send + Sync {
    fn name(&self) -> &str;

    /// One prediction per graph, in order; an error (never a panic) when a graph does not
    /// fit the model ([`check_graphs`]) or the model cannot answer.
    fn predict(&self, graphs: &[Graph]) -> Result<Vec<Prediction>, PredictError>;

    /// Whether [`Batch::frames`] should be filled for this predictor.
    fn wants_frame_info(&self) -> bool {
        false
    }

    /// One prediction per graph of the batch, in order, or why there is none.
    fn predict_batch(&self, batch: &Batch<'_>) -> Result<Vec<Prediction>, PredictError> {
        self.predict(batch.graphs)
    }

    /// Per graph, the attention coefficients α_jk (rows j over columns k) — for models
    /// that have them (the SGN's heatmaps); `None` otherwise.
    fn attention(&self, _graphs: &[Graph]) -> Option<Vec<Vec<Vec<f64>>>> {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_graph_checks_its_shape() {
        assert!(Graph::new(2, 2, 10, vec![0.0; 40]).is_ok());
        assert!(matches!(
            Graph::new(2, 2, 10, vec![0.0; 39]),
            Err(ShapeError::GraphFeatures {
                expected: 40,
                got: 39,
                ..
            })
        ));
        assert_eq!(Graph::new(0, 2, 10, vec![]), Err(ShapeError::EmptyGraph));
    }

    #[test]
    fn accessors_refuse_indices_outside_the_graph() {
        let g = Graph::new(2, 3, 2, (0..12).map(|v| v as f32).collect()).expect("fits");
        assert_eq!(g.feature(1, 2, 1), Ok(11.0));
        assert_eq!(g.current(0), Ok(&[4.0, 5.0][..]));
        assert!(matches!(
            g.feature(2, 0, 0),
            Err(ShapeError::OutOfRange { node: 2, .. })
        ));
        assert!(matches!(
            g.feature(0, 3, 0),
            Err(ShapeError::OutOfRange { step: 3, .. })
        ));
        assert!(matches!(
            g.feature(0, 0, 2),
            Err(ShapeError::OutOfRange { feature: 2, .. })
        ));
        // Built field by field with too few values: an error, not a slice out of bounds.
        let short = Graph {
            features: vec![0.0; 5],
            ..g.clone()
        };
        assert!(short.current(1).is_err());
        assert!(short.rows().is_err());
        assert_eq!(g.rows().expect("fits").count(), 6);
    }

    #[test]
    fn a_call_is_checked_against_the_models_input_shape() {
        let ok = Graph::new(1, 2, FEATURES.len(), vec![0.0; 20]).expect("fits");
        let wide = Graph::new(1, 2, 11, vec![0.0; 22]).expect("fits");
        assert!(check_graphs(std::slice::from_ref(&ok), InputShape::TABLE_ONE).is_ok());
        let e = check_graphs(&[ok.clone(), wide], InputShape::TABLE_ONE).expect_err("refused");
        assert_eq!(e.message, "graph 1: expected 10 features per step, got 11");
        let e = check_graphs(&[ok], InputShape::table_one_with_history(3)).expect_err("refused");
        assert_eq!(e.message, "graph 0: expected 3 history steps, got 2");
    }

    #[test]
    fn the_feature_layout_is_table_one() {
        assert_eq!(FEATURE_NAMES[feature::D_LON_F], "d_lon_f");
        assert_eq!(FEATURE_NAMES.len(), FEATURES.len());
        assert_eq!(FEATURES[feature::THETA].unit, "rad");
    }

    #[test]
    fn a_standard_normal_has_its_known_log_density() {
        let g = Gaussian3 {
            weight: 1.0,
            mean: [0.0; 3],
            cov: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        };
        let expected = -1.5 * (2.0 * std::f64::consts::PI).ln();
        assert!((g.log_density([0.0; 3]) - expected).abs() < 1e-12);
        assert!((mixture_log_density(&[g], [1.0, 0.0, 0.0]) - (expected - 0.5)).abs() < 1e-12);
        let singular = Gaussian3 {
            cov: [[0.0; 3]; 3],
            ..g
        };
        assert_eq!(singular.log_density([1.0; 3]), f64::NEG_INFINITY);
    }
}
