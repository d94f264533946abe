//! `mlp3`: the fixed-input baseline the paper's learned baselines got — an MLP over the
//! three DIAs nearest the active point, zero-padded when a graph has fewer.
//!
//! Slots: the graph's nodes ranked by the distance of their centre to the active point
//! (|d_lon_f + d_lon_r| / 2, ties by node index); the three nearest fill slots 0–2.
//! Outputs per slot: an insertion score and a mixture, the same heads as SGN's (eqs.
//! 11–15), so the loss (eq. 16) and the predictor interface are shared. DIAs outside the
//! three slots get a small floor probability ([`OUTSIDE_SLOTS_MASS`], spread evenly) so
//! that the classification NLL stays finite when the true DIA is not among them.

use burn::nn::{Dropout, DropoutConfig, Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation::relu;
use predict_api::{InputShape, PredictError, check_graphs};
use serde::{Deserialize, Serialize};

use crate::data::Normalizer;
use crate::fast::Dense;
use crate::model::{SgnConfig, SgnOutput};
use crate::predictor::{Graph, Prediction, Predictor, checked_feature};
use crate::scratch::Buf;

/// Input slots (the paper's baselines saw a fixed number of candidates).
pub const SLOTS: usize = 3;

/// The probability mass left for DIAs outside the slots (spread evenly over them).
pub const OUTSIDE_SLOTS_MASS: f64 = 1e-3;

/// The MLP's own hyperparameters; features, mixtures, dropout and the covariance floor
/// come from the shared [`SgnConfig`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Mlp3Config {
    pub hidden: usize,
    pub history: usize,
}

#[derive(Module, Debug)]
pub struct Mlp3 {
    input: Linear,
    hidden: Linear,
    output: Linear,
    dropout: Dropout,
    mixtures: usize,
}

impl Mlp3Config {
    pub fn init(&self, shared: &SgnConfig, device: &Device) -> Mlp3 {
        let inputs = SLOTS * self.history * shared.features + SLOTS;
        Mlp3 {
            input: LinearConfig::new(inputs, self.hidden).init(device),
            hidden: LinearConfig::new(self.hidden, self.hidden).init(device),
            output: LinearConfig::new(self.hidden, SLOTS * (1 + shared.mixtures * 10)).init(device),
            dropout: DropoutConfig::new(shared.dropout).init(),
            mixtures: shared.mixtures,
        }
    }
}

impl Mlp3 {
    /// # Shapes
    /// - `x`: [B, N, H, F] slot-ordered graphs (see [`slot_graph`]), N ≤ 3
    /// - `node_mask`: [B, N]
    /// - returns SGN-shaped outputs over the 3 slots (attention: uniform, unused)
    pub fn forward(&self, x: Tensor<4>, node_mask: Tensor<2>) -> SgnOutput {
        let [b, n, h, f] = x.dims();
        let device = x.device();
        // Zero padding up to three slots.
        let (x, mask) = if n < SLOTS {
            (
                Tensor::cat(vec![x, Tensor::zeros([b, SLOTS - n, h, f], &device)], 1),
                Tensor::cat(vec![node_mask, Tensor::zeros([b, SLOTS - n], &device)], 1),
            )
        } else {
            (x.narrow(1, 0, SLOTS), node_mask.narrow(1, 0, SLOTS))
        }; // [B, 3, H, F], [B, 3]
        let flat = x.reshape([b, SLOTS * h * f]); // [B, 3·H·F]
        let input = Tensor::cat(vec![flat, mask.clone()], 1); // [B, 3·H·F + 3]
        let hid = self.dropout.forward(relu(self.input.forward(input))); // [B, D]
        let hid = self.dropout.forward(relu(self.hidden.forward(hid))); // [B, D]
        let m = self.mixtures;
        let out = self.output.forward(hid).reshape([b, SLOTS, 1 + m * 10]); // [B, 3, 1 + 10M]
        let insertion_score = out.clone().narrow(2, 0, 1).reshape([b, SLOTS]); // [B, 3]
        let mix = out.narrow(2, 1, m * 10).reshape([b, SLOTS, m, 10]); // [B, 3, M, 10]
        SgnOutput {
            insertion_score,
            mix_logits: mix.clone().narrow(3, 0, 1).reshape([b, SLOTS, m]),
            mean: mix.clone().narrow(3, 1, 3),
            chol: mix.narrow(3, 4, 6),
            attention: Tensor::ones([b, SLOTS, SLOTS], &device).div_scalar(SLOTS as f64),
        }
    }

    pub(crate) fn layers(&self) -> [&Linear; 3] {
        [&self.input, &self.hidden, &self.output]
    }
}

/// Node indices of the (up to) three slots: nearest centre to the active point first.
pub fn slots(graph: &Graph) -> Vec<usize> {
    // Checked graphs always have a centre; a node without one sorts last.
    let centre = |j: usize| crate::baselines::centre_distance(graph, j).unwrap_or(f64::INFINITY);
    let mut order: Vec<usize> = (0..graph.nodes).collect();
    order.sort_by(|&a, &b| centre(a).total_cmp(&centre(b)).then(a.cmp(&b)));
    order.truncate(SLOTS);
    order
}

/// The graph reduced to its slots, in slot order.
pub fn slot_graph(graph: &Graph, slots: &[usize]) -> Graph {
    let per_node = graph.history * graph.features_per_step;
    Graph {
        nodes: slots.len(),
        history: graph.history,
        features_per_step: graph.features_per_step,
        features: slots
            .iter()
            .flat_map(|&j| {
                graph.features[j * per_node..(j + 1) * per_node]
                    .iter()
                    .copied()
            })
            .collect(),
    }
}

/// A trained MLP3 behind the [`Predictor`] trait (f32 inference on the saved weights).
#[derive(Debug)]
pub struct Mlp3Predictor {
    name: String,
    layers: [Dense; 3],
    /// History steps the MLP's input holds.
    history: usize,
    normalizer: Normalizer,
    mixtures: usize,
    covariance_floor: f64,
}

impl Mlp3Predictor {
    /// The f32 inference form of a trained MLP3: its layers, the history its input
    /// holds, the standardisation, and the head sizes of `config`.
    pub fn new(
        name: impl Into<String>,
        model: &Mlp3,
        history: usize,
        normalizer: &Normalizer,
        config: &SgnConfig,
    ) -> Self {
        Self {
            name: name.into(),
            layers: model.layers().map(Dense::from_linear),
            history,
            normalizer: normalizer.clone(),
            mixtures: config.mixtures,
            covariance_floor: config.covariance_floor,
        }
    }

    /// The MLP's raw outputs for one graph: [3, 1 + 10M]. The input holds the model's
    /// last `history` steps (zeros where the graph has fewer).
    #[inline(always)]
    fn forward(&self, graph: &Graph, slots: &[usize]) -> Buf {
        let norm = &self.normalizer;
        let features = norm.feature_mean.len();
        let per_slot = self.history * features;
        let mut input = Buf::zeroed(SLOTS * per_slot + SLOTS);
        let skip = self.history.saturating_sub(graph.history);
        for (slot, &j) in slots.iter().enumerate() {
            for t in skip..self.history {
                let step = graph.history + t - self.history;
                for k in 0..features.min(graph.features_per_step) {
                    input[slot * per_slot + t * features + k] =
                        (checked_feature(graph, j, step, k) - norm.feature_mean[k])
                            / norm.feature_std[k];
                }
            }
            input[SLOTS * per_slot + slot] = 1.0;
        }
        let [l1, l2, l3] = &self.layers;
        let mut h = l1.forward(&input, 1);
        for v in h.iter_mut() {
            *v = v.max(0.0);
        }
        let mut h = l2.forward(&h, 1);
        for v in h.iter_mut() {
            *v = v.max(0.0);
        }
        l3.forward(&h, 1)
    }
}

impl Predictor for Mlp3Predictor {
    fn name(&self) -> &str {
        &self.name
    }

    fn predict(&self, graphs: &[Graph]) -> Result<Vec<Prediction>, PredictError> {
        // Fewer history steps than trained on are zero-filled (see `forward`).
        check_graphs(graphs, InputShape::TABLE_ONE)?;
        // As in `FastSgn::forward`: compiled for the CPU's SIMD level (and its FMA, which
        // `mul_add` needs to be fast), chosen at run time.
        Ok(pulp::Arch::new().dispatch(Predict {
            predictor: self,
            graphs,
        }))
    }
}

/// [`Mlp3Predictor::predict`] as a pulp operation (see `crate::fast`).
struct Predict<'a> {
    predictor: &'a Mlp3Predictor,
    graphs: &'a [Graph],
}

impl pulp::WithSimd for Predict<'_> {
    type Output = Vec<Prediction>;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> Self::Output {
        self.predictor.predict_inlined(self.graphs)
    }
}

impl Mlp3Predictor {
    #[inline(always)]
    fn predict_inlined(&self, graphs: &[Graph]) -> Vec<Prediction> {
        // The products in a plain loop: closures are not inlined into the SIMD-compiled
        // caller, and outside it `mul_add` falls back to a slow software FMA.
        let mut outputs = Vec::with_capacity(graphs.len());
        for g in graphs {
            let slots = slots(g);
            let out = self.forward(g, &slots);
            outputs.push((slots, out));
        }
        graphs
            .iter()
            .zip(outputs)
            .map(|(g, (slots, out))| self.prediction(g, &slots, &out))
            .collect()
    }

    /// Per-DIA probabilities and mixtures from the MLP's outputs over the slots.
    fn prediction(&self, g: &Graph, slots: &[usize], out: &[f32]) -> Prediction {
        let width = 1 + self.mixtures * 10;
        let scores: Vec<f32> = (0..slots.len()).map(|s| out[s * width]).collect();
        let in_slots = crate::heads::insertion_probabilities(&scores);
        let outside = g.nodes - slots.len();
        let keep = if outside > 0 {
            1.0 - OUTSIDE_SLOTS_MASS
        } else {
            1.0
        };
        let floor = OUTSIDE_SLOTS_MASS / outside.max(1) as f64;
        let mut probs = vec![floor; g.nodes];
        let mut mixtures = vec![Vec::new(); g.nodes];
        for (s, &j) in slots.iter().enumerate() {
            probs[j] = in_slots[s] * keep;
            mixtures[j] = crate::heads::mixture(
                &out[s * width + 1..(s + 1) * width],
                self.covariance_floor,
                &self.normalizer,
            );
        }
        // Outside the slots the MLP has no opinion: borrow the nearest slot's mixture.
        let nearest = slots
            .first()
            .map(|&j| mixtures[j].clone())
            .unwrap_or_default();
        for m in mixtures.iter_mut().filter(|m| m.is_empty()) {
            m.clone_from(&nearest);
        }
        Prediction { probs, mixtures }
    }
}
