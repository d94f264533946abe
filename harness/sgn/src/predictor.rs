//! The predictor contract lives in `predict-api`; re-exported here so model code reads
//! `sgn::Graph`, `sgn::Predictor`, … as before.

pub use predict_api::{Gaussian3, Graph, Prediction, Predictor, feature, mixture_log_density};

/// A feature of a graph whose shape was checked (`predict_api::check_graphs` at each
/// predictor's entry; `train` checks every sample file): the models' inner loops read
/// features without a `Result` per value.
#[inline(always)]
pub(crate) fn checked_feature(g: &Graph, node: usize, step: usize, feature: usize) -> f32 {
    g.features[(node * g.history + step) * g.features_per_step + feature]
}
