//! The predictor contract lives in `predict-api`; re-exported here so model code reads
//! `sgn::Graph`, `sgn::Predictor`, … as before.

pub use predict_api::{Gaussian3, Graph, Prediction, Predictor, feature, mixture_log_density};
