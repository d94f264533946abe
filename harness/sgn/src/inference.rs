//! A trained SGN (or ablation) behind the [`Predictor`] trait.

use crate::fast::FastSgn;
use crate::heads::{insertion_probabilities, mixture};
use predict_api::{InputShape, PredictError, check_graphs};

use crate::predictor::{Graph, Prediction, Predictor};
use crate::training::Trained;

/// One graph's attention coefficients α_jk: row j over columns k (eq. 6).
pub type Attention = Vec<Vec<f64>>;

pub struct SgnPredictor {
    name: String,
    trained: Trained,
    /// The same weights laid out for the f32 inference path (what `predict` runs).
    fast: FastSgn,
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
    pub fn new(name: impl Into<String>, trained: Trained) -> Self {
        let fast = FastSgn::from_model(&trained.model);
        Self {
            name: name.into(),
            trained,
            fast,
            batch_size: 512,
        }
    }

    pub fn trained(&self) -> &Trained {
        &self.trained
    }

    /// Predictions and the attention coefficients α_jk of each graph (for heatmaps).
    pub fn predict_with_attention(
        &self,
        graphs: &[Graph],
    ) -> Result<Vec<(Prediction, Attention)>, PredictError> {
        check_graphs(graphs, self.input_shape())?;
        Ok(self.run(graphs, true))
    }

    /// Table I features over exactly the history the model was trained on: one forward
    /// pass runs every graph of a batch over the same steps.
    pub fn input_shape(&self) -> InputShape {
        InputShape::table_one_with_history(self.trained.card.history)
    }

    fn run(&self, graphs: &[Graph], with_attention: bool) -> Vec<(Prediction, Vec<Vec<f64>>)> {
        let mut out = Vec::with_capacity(graphs.len());
        let norm = &self.trained.card.normalizer;
        let k = self.trained.card.model.covariance_floor;
        let m = self.fast.mixtures();
        for chunk in graphs.chunks(self.batch_size.max(1)) {
            let refs: Vec<&Graph> = chunk.iter().collect();
            for (g, o) in chunk.iter().zip(self.fast.forward(&refs, norm)) {
                let n = g.nodes;
                let probs = insertion_probabilities(&o.insertion_score);
                let mixtures = (0..n)
                    .map(|j| mixture(&o.mixture[j * m * 10..(j + 1) * m * 10], k, norm))
                    .collect();
                let attention = if with_attention {
                    o.attention
                        .chunks_exact(n.max(1))
                        .map(|row| row.iter().map(|&a| f64::from(a)).collect())
                        .collect()
                } else {
                    Vec::new()
                };
                out.push((Prediction { probs, mixtures }, attention));
            }
        }
        out
    }
}

impl Predictor for SgnPredictor {
    fn name(&self) -> &str {
        &self.name
    }

    fn predict(&self, graphs: &[Graph]) -> Result<Vec<Prediction>, PredictError> {
        check_graphs(graphs, self.input_shape())?;
        Ok(self
            .run(graphs, false)
            .into_iter()
            .map(|(p, _)| p)
            .collect())
    }

    fn attention(&self, graphs: &[Graph]) -> Option<Vec<Vec<Vec<f64>>>> {
        check_graphs(graphs, self.input_shape()).ok()?;
        Some(self.run(graphs, true).into_iter().map(|(_, a)| a).collect())
    }
}
