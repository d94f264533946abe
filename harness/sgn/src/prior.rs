//! The two uninformed predictors every score is measured against (README, "Reading the
//! report"):
//! - `prior`: how often the inserted DIA is node k of a graph of n nodes, counted on a
//!   model's training samples. It reads nothing of the scene but the graph's size, so a
//!   predictor that does not beat it has learnt nothing from what the vehicles do. Node 0
//!   (the ego's own front gap) is the answer in most interactive frames of the default
//!   suite, which this captures and `cv` or `nearest` do not.
//! - `uniform`: 1/n on every node, the chance level of the fair tie rule.
//!
//! Neither predicts a mixture, so their mixture metrics are n/a.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::predictor::{Graph, Prediction, Predictor};
use crate::training::{Example, split_runs};
use predict_api::PredictError;

/// The file a prior's folder holds.
pub const PRIOR_FILE: &str = "prior.json";

/// Pseudo-frames of the back-off distribution added to each graph size's counts: a size
/// seen in thousands of frames keeps its own frequencies, one seen a few times (or never:
/// larger graphs of families the prior was not counted on) falls back on the back-off.
pub const BACK_OFF_STRENGTH: f64 = 10.0;

/// Position frequencies per graph size, and how they were counted.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PositionPrior {
    /// `counts[n - 1][k]`: training frames of graphs with n nodes whose true DIA is node k.
    pub counts: Vec<Vec<u64>>,
    /// Pseudo-frames of the back-off ([`BACK_OFF_STRENGTH`] when fitted here).
    pub strength: f64,
    /// The scenario runs counted (the training runs of the model's own split).
    pub train_runs: Vec<u32>,
    /// Free-form provenance (data, command line), written by `diabench train`.
    #[serde(default)]
    pub provenance: serde_json::Value,
}

/// Why a prior could not be fitted, read or written.
#[derive(Debug, thiserror::Error)]
pub enum PriorError {
    #[error("{0}: cannot read the prior ({1})")]
    Read(String, String),
    #[error("{0}: not a prior ({1})")]
    Parse(String, String),
    #[error("{0}: cannot write the prior ({1})")]
    Write(String, String),
    #[error("no training samples to count")]
    Empty,
    #[error(transparent)]
    Split(#[from] crate::training::TrainError),
}

impl PositionPrior {
    /// Counts the true positions of the examples of the training runs: the runs the SGN
    /// trains on with the same `seed` and `validation_fraction` (its validation runs are
    /// left out, as they are of the SGN's gradient steps).
    pub fn fit(
        examples: &[Example],
        seed: u64,
        validation_fraction: f64,
    ) -> Result<Self, PriorError> {
        let (train_runs, _) = split_runs(examples, validation_fraction, seed)?;
        let mut counts: Vec<Vec<u64>> = Vec::new();
        for e in examples.iter().filter(|e| train_runs.contains(&e.run)) {
            let n = e.graph.nodes;
            if n == 0 || e.class >= n {
                continue;
            }
            if counts.len() < n {
                counts.resize_with(n, Vec::new);
            }
            let row = &mut counts[n - 1];
            row.resize(n, 0);
            row[e.class] += 1;
        }
        if counts.iter().all(|row| row.iter().all(|&c| c == 0)) {
            return Err(PriorError::Empty);
        }
        Ok(Self {
            counts,
            strength: BACK_OFF_STRENGTH,
            train_runs,
            provenance: serde_json::Value::Null,
        })
    }

    /// Frames counted.
    pub fn frames(&self) -> u64 {
        self.counts.iter().flatten().sum()
    }

    /// The share of interactive frames (two or more nodes) whose true DIA is node 0, with
    /// one pseudo-frame each way so it is never 0 or 1.
    fn own_gap_share(&self) -> f64 {
        let interactive = self.counts.iter().skip(1);
        let own: u64 = interactive
            .clone()
            .map(|row| row.first().copied().unwrap_or(0))
            .sum();
        let all: u64 = interactive.flatten().sum();
        (own as f64 + 1.0) / (all as f64 + 2.0)
    }

    /// P(true DIA = node k) for a graph of `n` nodes: the size's counts plus
    /// `strength` pseudo-frames of the back-off (node 0 at the own-gap share, the rest
    /// spread evenly), so every node keeps a finite NLL.
    pub fn probs(&self, n: usize) -> Vec<f64> {
        if n <= 1 {
            return vec![1.0; n];
        }
        let own = self.own_gap_share();
        let back_off = |k: usize| {
            if k == 0 {
                own
            } else {
                (1.0 - own) / (n - 1) as f64
            }
        };
        let row = self.counts.get(n - 1).map_or(&[][..], Vec::as_slice);
        let seen: u64 = row.iter().sum();
        let total = seen as f64 + self.strength;
        (0..n)
            .map(|k| {
                (row.get(k).copied().unwrap_or(0) as f64 + self.strength * back_off(k)) / total
            })
            .collect()
    }

    /// Reads `DIR/prior.json`.
    pub fn load(dir: &Path) -> Result<Self, PriorError> {
        let path = dir.join(PRIOR_FILE);
        let shown = path.display().to_string();
        let text = std::fs::read_to_string(&path)
            .map_err(|e| PriorError::Read(shown.clone(), e.to_string()))?;
        let prior: Self = serde_json::from_str(&text)
            .map_err(|e| PriorError::Parse(shown.clone(), e.to_string()))?;
        let finite = prior.strength.is_finite() && prior.strength > 0.0;
        let shaped = prior
            .counts
            .iter()
            .enumerate()
            .all(|(i, row)| row.len() <= i + 1);
        if !finite || !shaped || prior.frames() == 0 {
            return Err(PriorError::Parse(
                shown,
                "counts must have at most n entries for graphs of n nodes, at least one frame, and a positive strength".into(),
            ));
        }
        Ok(prior)
    }

    /// The prior as pretty JSON (what [`PositionPrior::load`] reads).
    pub fn to_json(&self) -> Result<String, PriorError> {
        serde_json::to_string_pretty(self)
            .map_err(|e| PriorError::Write(PRIOR_FILE.into(), e.to_string()))
    }

    /// The prior as a predictor called `name`.
    pub fn predictor(self, name: &str) -> PriorPredictor {
        PriorPredictor {
            name: name.to_owned(),
            prior: self,
        }
    }
}

/// [`PositionPrior`] behind the [`Predictor`] trait.
#[derive(Debug, Clone)]
pub struct PriorPredictor {
    name: String,
    prior: PositionPrior,
}

impl Predictor for PriorPredictor {
    fn name(&self) -> &str {
        &self.name
    }

    fn predict(&self, graphs: &[Graph]) -> Result<Vec<Prediction>, PredictError> {
        Ok(graphs
            .iter()
            .map(|g| Prediction {
                probs: self.prior.probs(g.nodes),
                mixtures: Vec::new(),
            })
            .collect())
    }
}

/// Equal probability on every node: the chance level.
#[derive(Debug, Default, Clone, Copy)]
pub struct Uniform;

impl Predictor for Uniform {
    fn name(&self) -> &str {
        "uniform"
    }

    fn predict(&self, graphs: &[Graph]) -> Result<Vec<Prediction>, PredictError> {
        Ok(graphs
            .iter()
            .map(|g| Prediction {
                probs: vec![1.0 / g.nodes.max(1) as f64; g.nodes],
                mixtures: Vec::new(),
            })
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn example(nodes: usize, class: usize, run: u32) -> Example {
        Example {
            graph: Graph {
                nodes,
                history: 1,
                features_per_step: 1,
                features: vec![0.0; nodes],
            },
            class,
            y: [0.0; 3],
            run,
        }
    }

    /// Runs 0–9; with seed 1 and a fifth held out, two of them are validation runs.
    fn examples() -> Vec<Example> {
        let mut all = Vec::new();
        for run in 0..10 {
            for _ in 0..30 {
                all.push(example(2, 0, run));
            }
            for _ in 0..10 {
                all.push(example(2, 1, run));
            }
            all.push(example(3, 2, run));
            all.push(example(1, 0, run));
        }
        all
    }

    #[test]
    fn the_prior_counts_the_training_runs_positions_with_a_back_off() {
        let all = examples();
        let prior = PositionPrior::fit(&all, 1, 0.2).expect("fit");
        assert_eq!(prior.train_runs.len(), 8);
        assert_eq!(prior.counts[1], [240, 80]);
        assert_eq!(prior.counts[2], [0, 0, 8]);
        let own = (240.0 + 1.0) / (240.0 + 80.0 + 8.0 + 2.0);
        let p2 = prior.probs(2);
        assert_eq!(p2[0], (240.0 + 10.0 * own) / 330.0);
        assert!((p2.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        // A size never counted is the back-off alone: own gap, then the rest evenly.
        let p5 = prior.probs(5);
        assert!((p5[0] - own).abs() < 1e-12);
        assert!(
            p5[1..]
                .iter()
                .all(|&p| (p - (1.0 - own) / 4.0).abs() < 1e-12)
        );
        assert!(prior.probs(3).iter().all(|&p| p > 0.0));
        assert_eq!(prior.probs(1), [1.0]);
    }

    #[test]
    fn a_prior_round_trips_through_its_file_and_bad_files_are_refused() {
        let prior = PositionPrior::fit(&examples(), 1, 0.2).expect("fit");
        let dir = std::env::temp_dir().join(format!("diabench-prior-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        std::fs::write(dir.join(PRIOR_FILE), prior.to_json().expect("json")).expect("write");
        assert_eq!(PositionPrior::load(&dir).expect("load"), prior);
        std::fs::write(
            dir.join(PRIOR_FILE),
            r#"{"counts": [[1, 2]], "strength": 10, "train_runs": []}"#,
        )
        .expect("write");
        let e = PositionPrior::load(&dir)
            .expect_err("row too long")
            .to_string();
        assert!(
            e.contains(PRIOR_FILE) && e.contains("at most n entries"),
            "{e}"
        );
        std::fs::write(dir.join(PRIOR_FILE), "{").expect("write");
        assert!(PositionPrior::load(&dir).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn uniform_gives_one_over_n() {
        let graphs = [example(4, 0, 0).graph, example(1, 0, 0).graph];
        let preds = Uniform.predict(&graphs).expect("predict");
        assert_eq!(preds[0].probs, [0.25; 4]);
        assert_eq!(preds[1].probs, [1.0]);
        assert!(preds[0].mixtures.is_empty());
    }
}
