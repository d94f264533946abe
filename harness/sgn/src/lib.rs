//! sgn: the Semantic Graph Network of Hu, Zhan and Tomizuka ("Scenario-Transferable
//! Semantic Graph Reasoning for Interaction-Aware Probabilistic Prediction", paper §V),
//! its ablations NC and UA (§IX), and the predictor baselines — behind one [`Predictor`]
//! trait. Knows nothing of SUMO: it reads graphs (nodes × history × features) and writes
//! per-DIA insertion probabilities and 3-D Gaussian mixtures over (y_s1, y_s2, y_t).
//!
//! Layout follows burn's examples: `model` (modules and `forward`), `data` (batching and
//! standardisation), `loss` (mixture NLL + β·CE), `training`, `predictor` (the trait,
//! baselines, and the learned models behind it), `export` (the weights as safetensors for
//! PyTorch). Two f32 paths bypass burn's per-op overhead where speed matters, each
//! tested against burn: `fast` (inference) and `backprop` (SGN's training step). The
//! device is chosen once, at the edge.

pub mod backprop;
pub mod baselines;
pub mod data;
mod device;
pub mod export;
pub mod fast;
mod head_loss;
mod heads;
pub mod inference;
pub mod learner;
pub mod load;
pub mod loss;
pub mod mlp3;
pub mod model;
pub mod predictor;
pub mod prior;
mod scratch;
pub mod speed;
#[cfg(test)]
mod tests;
pub mod training;

pub use device::{UnknownDevice, device};
pub use inference::SgnPredictor;
pub use model::{Sgn, SgnConfig, Variant};
pub use predictor::{Gaussian3, Graph, Prediction, Predictor, mixture_log_density};
