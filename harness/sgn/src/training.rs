//! Seeded training (paper §VI: Adam, lr 1e-3, batch 512), validation split by scenario
//! run, early stopping on validation NLL, and saving/loading model directories.

use std::path::Path;

use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams};
use burn::prelude::*;
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::data::{Normalizer, batch, targets};
use crate::loss::{insertion_probabilities, loss};
use crate::model::{Sgn, SgnConfig};
use crate::predictor::Graph;

#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error(
        "training needs samples from at least 2 scenario runs (validation splits by run, never by frame); got {0}"
    )]
    TooFewRuns(usize),
    #[error("no training samples")]
    Empty,
    #[error("{path}: {message}")]
    Io { path: String, message: String },
}

/// Optimisation settings (recorded next to the weights).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainOptions {
    pub seed: u64,
    pub epochs: usize,
    pub batch_size: usize,
    pub learning_rate: f64,
    /// β in L = L_regress + β·L_class (eq. 16).
    pub beta: f64,
    /// Epochs without validation improvement before stopping.
    pub patience: usize,
    /// Share of scenario runs held out for validation.
    pub validation_fraction: f64,
}

impl Default for TrainOptions {
    fn default() -> Self {
        Self {
            seed: 0,
            epochs: 30,
            batch_size: 512,
            learning_rate: 1e-3,
            beta: 1.0,
            patience: 5,
            validation_fraction: 0.2,
        }
    }
}

/// One labelled graph for training.
#[derive(Debug, Clone)]
pub struct Example {
    pub graph: Graph,
    pub class: usize,
    /// (y_s1, y_s2, y_t), original units.
    pub y: [f32; 3],
    /// Scenario run id: the unit of the validation split.
    pub run: u32,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpochStats {
    pub epoch: usize,
    pub train_loss: f64,
    /// Validation mixture NLL of the true DIA in original units (nats).
    pub val_nll: f64,
    pub val_ce: f64,
    pub val_accuracy: f64,
}

/// What a model directory's config.json holds.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ModelCard {
    pub model: SgnConfig,
    pub normalizer: Normalizer,
    pub options: TrainOptions,
    pub history: usize,
    pub epochs: Vec<EpochStats>,
    pub best_epoch: usize,
    pub train_runs: Vec<u32>,
    pub validation_runs: Vec<u32>,
    /// Free-form provenance (data files and their hashes, command line).
    pub provenance: serde_json::Value,
}

pub struct Trained {
    pub model: Sgn,
    pub card: ModelCard,
}

impl std::fmt::Debug for Trained {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Trained").field("card", &self.card).finish()
    }
}

/// Splits runs into (train, validation), seeded.
pub fn split_runs(
    examples: &[Example],
    fraction: f64,
    seed: u64,
) -> Result<(Vec<u32>, Vec<u32>), TrainError> {
    let mut runs: Vec<u32> = examples.iter().map(|e| e.run).collect();
    runs.sort_unstable();
    runs.dedup();
    if runs.len() < 2 {
        return Err(TrainError::TooFewRuns(runs.len()));
    }
    runs.shuffle(&mut ChaCha8Rng::seed_from_u64(seed ^ 0x5eed));
    let n_val = ((runs.len() as f64 * fraction).round() as usize).clamp(1, runs.len() - 1);
    let mut val = runs[..n_val].to_vec();
    let mut train = runs[n_val..].to_vec();
    val.sort_unstable();
    train.sort_unstable();
    Ok((train, val))
}

fn to_f64(t: Tensor<1>) -> f64 {
    t.into_data()
        .try_to_vec::<f32>()
        .ok()
        .and_then(|v| v.first().copied())
        .map_or(f64::NAN, f64::from)
}

/// Trains SGN (or an ablation) on examples; `on_epoch` sees each epoch's statistics.
pub fn train(
    examples: &[Example],
    config: &SgnConfig,
    options: &TrainOptions,
    device: &Device,
    mut on_epoch: impl FnMut(&EpochStats),
) -> Result<Trained, TrainError> {
    if examples.is_empty() {
        return Err(TrainError::Empty);
    }
    let (train_runs, val_runs) = split_runs(examples, options.validation_fraction, options.seed)?;
    let train_ix: Vec<usize> = (0..examples.len())
        .filter(|&i| train_runs.contains(&examples[i].run))
        .collect();
    let val_ix: Vec<usize> = (0..examples.len())
        .filter(|&i| val_runs.contains(&examples[i].run))
        .collect();
    let graphs: Vec<&Graph> = train_ix.iter().map(|&i| &examples[i].graph).collect();
    let ys: Vec<[f32; 3]> = train_ix.iter().map(|&i| examples[i].y).collect();
    let normalizer = Normalizer::fit(&graphs, &ys, config.features);

    let train_device = device.clone().autodiff();
    device.seed(options.seed);
    train_device.seed(options.seed);
    let mut model = config.init(&train_device);
    let mut optim = AdamConfig::new().init();
    let mut rng = ChaCha8Rng::seed_from_u64(options.seed);
    let mut best: Option<(f64, usize, Sgn)> = None;
    let mut epochs = Vec::new();
    for epoch in 1..=options.epochs {
        let mut order = train_ix.clone();
        order.shuffle(&mut rng);
        let (mut loss_sum, mut batches) = (0.0, 0usize);
        for chunk in order.chunks(options.batch_size.max(1)) {
            let (b, onehot, y) = tensors(examples, chunk, &normalizer, &train_device);
            let out = model.forward(b.x, b.node_mask.clone());
            let terms = loss(
                &out,
                &onehot,
                &b.node_mask,
                y,
                options.beta,
                config.covariance_floor,
            );
            let grads = terms.total.backward();
            loss_sum += to_f64(terms.total);
            batches += 1;
            let grads = GradientsParams::from_grads(grads, &model);
            model = optim.step(options.learning_rate, model, grads);
        }
        let stats = evaluate(
            &model.valid(),
            examples,
            &val_ix,
            &normalizer,
            options,
            config,
            device,
            epoch,
            loss_sum / batches.max(1) as f64,
        );
        on_epoch(&stats);
        let improved = best.as_ref().is_none_or(|(nll, _, _)| stats.val_nll < *nll);
        if improved {
            best = Some((stats.val_nll, epoch, model.clone()));
        }
        epochs.push(stats);
        if best
            .as_ref()
            .is_some_and(|(_, e, _)| epoch - e >= options.patience)
        {
            break;
        }
    }
    let (_, best_epoch, best_model) = best.ok_or(TrainError::Empty)?;
    Ok(Trained {
        model: best_model.valid(),
        card: ModelCard {
            model: config.clone(),
            normalizer,
            options: options.clone(),
            history: examples[0].graph.history,
            epochs,
            best_epoch,
            train_runs,
            validation_runs: val_runs,
            provenance: serde_json::Value::Null,
        },
    })
}

fn tensors(
    examples: &[Example],
    ix: &[usize],
    norm: &Normalizer,
    device: &Device,
) -> (crate::data::Batch, Tensor<2>, Tensor<2>) {
    let graphs: Vec<&Graph> = ix.iter().map(|&i| &examples[i].graph).collect();
    let b = batch(&graphs, norm, device);
    let n = b.node_mask.dims()[1];
    let classes: Vec<usize> = ix.iter().map(|&i| examples[i].class).collect();
    let ys: Vec<[f32; 3]> = ix.iter().map(|&i| examples[i].y).collect();
    let (onehot, y) = targets(&classes, &ys, n, norm, device);
    (b, onehot, y)
}

#[allow(clippy::too_many_arguments)]
fn evaluate(
    model: &Sgn,
    examples: &[Example],
    ix: &[usize],
    norm: &Normalizer,
    options: &TrainOptions,
    config: &SgnConfig,
    device: &Device,
    epoch: usize,
    train_loss: f64,
) -> EpochStats {
    let (mut nll, mut ce, mut correct, mut count) = (0.0, 0.0, 0usize, 0usize);
    for chunk in ix.chunks(options.batch_size.max(1)) {
        let (b, onehot, y) = tensors(examples, chunk, norm, device);
        let out = model.forward(b.x, b.node_mask.clone());
        let probs = insertion_probabilities(out.insertion_score.clone(), b.node_mask.clone());
        let terms = loss(
            &out,
            &onehot,
            &b.node_mask,
            y,
            options.beta,
            config.covariance_floor,
        );
        let k = chunk.len() as f64;
        nll += to_f64(terms.nll) * k;
        ce += to_f64(terms.ce) * k;
        let n = b.node_mask.dims()[1];
        let p: Vec<f32> = probs.into_data().try_to_vec::<f32>().unwrap_or_default();
        for (row, &i) in chunk.iter().enumerate() {
            let slice = &p[row * n..(row + 1) * n];
            let arg = slice
                .iter()
                .enumerate()
                .max_by(|a, b| a.1.total_cmp(b.1).then(b.0.cmp(&a.0)))
                .map_or(0, |(j, _)| j);
            correct += usize::from(arg == examples[i].class);
        }
        count += chunk.len();
    }
    let count_f = count.max(1) as f64;
    EpochStats {
        epoch,
        train_loss,
        val_nll: nll / count_f + norm.log_jacobian(),
        val_ce: ce / count_f,
        val_accuracy: correct as f64 / count_f,
    }
}

/// Writes `config.json` (the model card) and `model.bpk` (weights) side by side.
pub fn save(trained: &Trained, dir: &Path) -> Result<(), TrainError> {
    let io = |e: &dyn std::fmt::Display| TrainError::Io {
        path: dir.display().to_string(),
        message: e.to_string(),
    };
    std::fs::create_dir_all(dir).map_err(|e| io(&e))?;
    let json = serde_json::to_string_pretty(&trained.card).map_err(|e| io(&e))?;
    std::fs::write(dir.join("config.json"), json + "\n").map_err(|e| io(&e))?;
    trained
        .model
        .clone()
        .save_file(dir.join("model.bpk"))
        .map_err(|e| io(&e))
}

/// Loads a model directory written by [`save`].
pub fn load(dir: &Path, device: &Device) -> Result<Trained, TrainError> {
    let io = |e: &dyn std::fmt::Display| TrainError::Io {
        path: dir.display().to_string(),
        message: e.to_string(),
    };
    let text = std::fs::read_to_string(dir.join("config.json")).map_err(|e| io(&e))?;
    let card: ModelCard =
        serde_json::from_str(&text).map_err(|e| io(&format!("config.json: {e}")))?;
    let weights = dir.join("model.bpk");
    if !weights.is_file() {
        return Err(io(&"model.bpk is missing"));
    }
    let model = card
        .model
        .init(device)
        .try_load_file(&weights)
        .map_err(|e| io(&format!("model.bpk: {e}")))?;
    Ok(Trained { model, card })
}
