//! A frame as a predictor sees it.

use extract::Frame;
use predict_api::Graph;

/// The model's view of a frame: nodes × history × the Table I features, f32, in the
/// layout `predict_api::FEATURES` defines (the one flattening every consumer uses).
pub fn graph_of(frame: &Frame) -> Graph {
    Graph {
        nodes: frame.dias.len(),
        history: frame.history.first().map_or(1, Vec::len),
        features_per_step: predict_api::FEATURE_NAMES.len(),
        features: frame.features_f32(),
    }
}
