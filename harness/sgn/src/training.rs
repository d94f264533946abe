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

use crate::backprop::{self, Trainer};
use crate::data::{Normalizer, batch_at_least, targets};
use crate::loss::{insertion_probabilities, loss};
use crate::mlp3::{Mlp3, Mlp3Config};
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
    #[error("example {index}: its class {class} is not one of its {nodes} nodes")]
    BadExample {
        index: usize,
        class: usize,
        nodes: usize,
    },
    #[error(
        "training diverged: the loss of batch {batch} in epoch {epoch} is not finite (try a lower learning rate or check the samples)"
    )]
    Diverged { epoch: usize, batch: usize },
    #[error(
        "training diverged: the validation loss of epoch {0} is not finite (try a lower learning rate or check the samples)"
    )]
    ValidationDiverged(usize),
    #[error("training option {name} = {value}: {why}")]
    BadOption {
        name: &'static str,
        value: String,
        why: &'static str,
    },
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

impl TrainOptions {
    /// Whether these settings can train a model: a zero batch or epoch count, or a
    /// learning rate that is not a positive number, would otherwise train nothing, or
    /// train away from the data, and still write a model.
    pub fn validate(&self) -> Result<(), TrainError> {
        let bad = |name, value: &dyn std::fmt::Display, why| {
            Err(TrainError::BadOption {
                name,
                value: value.to_string(),
                why,
            })
        };
        if self.epochs == 0 {
            return bad("epochs", &self.epochs, "must be at least 1");
        }
        if self.batch_size == 0 {
            return bad("batch_size", &self.batch_size, "must be at least 1");
        }
        if !(self.learning_rate.is_finite() && self.learning_rate > 0.0) {
            return bad(
                "learning_rate",
                &self.learning_rate,
                "must be a positive number",
            );
        }
        if !(self.beta.is_finite() && self.beta >= 0.0) {
            return bad("beta", &self.beta, "must be a number ≥ 0");
        }
        if !(self.validation_fraction > 0.0 && self.validation_fraction < 1.0) {
            return bad(
                "validation_fraction",
                &self.validation_fraction,
                "must lie strictly between 0 and 1",
            );
        }
        Ok(())
    }
}

/// [`Recipe::PAPER`]'s optimisation settings.
impl Default for TrainOptions {
    fn default() -> Self {
        Recipe::PAPER.options()
    }
}

pub use samples::Recipe;

/// What the model crate does with a [`Recipe`].
pub trait RecipeExt {
    /// The optimisation settings (recorded next to the weights).
    fn options(&self) -> TrainOptions;
    /// The examples of `all` this recipe trains on ([`select`]).
    fn select(&self, all: Vec<Example>) -> Vec<Example>;
}

impl RecipeExt for Recipe {
    fn options(&self) -> TrainOptions {
        TrainOptions {
            seed: self.seed,
            epochs: self.epochs,
            batch_size: self.batch_size,
            learning_rate: self.learning_rate,
            beta: self.beta,
            patience: self.patience,
            validation_fraction: self.validation_fraction,
        }
    }

    fn select(&self, all: Vec<Example>) -> Vec<Example> {
        select(
            all,
            self.interactive_only,
            self.stride,
            Some(self.max_samples),
        )
    }
}

/// The training recipe's choice of examples: interactive ones only (if asked), every
/// `stride`-th of those, then thinned evenly to at most `max` (none or 0: no limit).
/// `bench` sizes in-domain sets with it, so it counts what `train` will train on.
pub fn select(
    all: Vec<Example>,
    interactive_only: bool,
    stride: usize,
    max: Option<usize>,
) -> Vec<Example> {
    let stride = stride.max(1);
    let examples: Vec<Example> = all
        .into_iter()
        .filter(|e| !interactive_only || e.graph.nodes >= 2)
        .enumerate()
        .filter(|(i, _)| i % stride == 0)
        .map(|(_, e)| e)
        .collect();
    thin(examples, max)
}

/// Keeps exactly `max` examples spread evenly over the set (all when there are no more):
/// example ⌊i·n/max⌋ for i < max, so runs stay represented in proportion. (Keeping every
/// k-th, k = ⌈n/max⌉, could leave little more than half of `max`.)
fn thin(examples: Vec<Example>, max: Option<usize>) -> Vec<Example> {
    let Some(max) = max.filter(|&m| m > 0 && examples.len() > m) else {
        return examples;
    };
    let n = examples.len();
    let mut next = 0;
    let mut kept = 0;
    examples
        .into_iter()
        .enumerate()
        .filter(|(i, _)| {
            let keep = *i == next && kept < max;
            if keep {
                kept += 1;
                next = kept * n / max;
            }
            keep
        })
        .map(|(_, e)| e)
        .collect()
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

/// What the training loop reports as it goes (for progress bars and logs).
#[derive(Debug, Clone, Copy)]
pub enum Progress<'a> {
    /// A batch of `epoch` is done: `batch` of `batches`.
    Batch {
        epoch: usize,
        batch: usize,
        batches: usize,
    },
    /// An epoch is done and validated.
    Epoch(&'a EpochStats),
}

/// What a model directory's config.json holds.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ModelCard {
    pub model: SgnConfig,
    pub normalizer: Normalizer,
    pub options: TrainOptions,
    pub history: usize,
    /// Samples the model was fitted and validated on (after any filtering).
    #[serde(default)]
    pub samples: usize,
    pub epochs: Vec<EpochStats>,
    pub best_epoch: usize,
    pub train_runs: Vec<u32>,
    pub validation_runs: Vec<u32>,
    /// Free-form provenance (data files and their hashes, command line).
    pub provenance: serde_json::Value,
    /// Present for an `mlp3` baseline (its weights are an [`Mlp3`], not an SGN; `model`
    /// then holds the shared sizes: features, mixtures, dropout, covariance floor).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mlp3: Option<Mlp3Config>,
}

pub struct Trained {
    pub model: Sgn,
    pub card: ModelCard,
}

/// A trained `mlp3` baseline.
pub struct TrainedMlp3 {
    pub model: Mlp3,
    pub card: ModelCard,
}

impl TrainedMlp3 {
    /// The model as a predictor named `name` (its f32 inference path).
    pub fn predictor(&self, name: impl Into<String>) -> crate::mlp3::Mlp3Predictor {
        crate::mlp3::Mlp3Predictor::new(
            name,
            &self.model,
            self.card.history,
            &self.card.normalizer,
            &self.card.model,
        )
    }
}

impl std::fmt::Debug for TrainedMlp3 {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TrainedMlp3")
            .field("card", &self.card)
            .finish()
    }
}

/// A burn module trained by burn's autodiff (the MLP3 baseline), with SGN-shaped outputs
/// so that one loss (eq. 16) serves.
trait Fit: Module + Clone {
    /// Nodes every batch is padded to at least (MLP3: its fixed slots).
    const MIN_NODES: usize;
    fn run(&self, x: Tensor<4>, node_mask: Tensor<2>) -> crate::model::SgnOutput;
}

impl Fit for Mlp3 {
    const MIN_NODES: usize = crate::mlp3::SLOTS;
    fn run(&self, x: Tensor<4>, node_mask: Tensor<2>) -> crate::model::SgnOutput {
        self.forward(x, node_mask)
    }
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

/// Trains SGN (or an ablation) on examples with the hand-written reverse pass of
/// [`crate::backprop`]; `on_progress` sees each batch and each epoch's statistics.
pub fn train(
    examples: &[Example],
    config: &SgnConfig,
    options: &TrainOptions,
    device: &Device,
    on_progress: impl FnMut(Progress<'_>),
) -> Result<Trained, TrainError> {
    let split = Split::new(examples, options, config.features)?;
    device.seed(options.seed);
    let mut model = config.init(device);
    let learner = Backprop {
        trainer: Trainer::new(
            &model,
            config,
            options.learning_rate,
            options.beta,
            options.seed,
        ),
        norm: &split.normalizer,
    };
    let fitted = fit(learner, examples, &split, options, on_progress)?;
    fitted.model.write_into(&mut model);
    Ok(Trained {
        model,
        card: split.card(
            config,
            options,
            examples,
            fitted.epochs,
            fitted.best_epoch,
            None,
        ),
    })
}

/// Trains the `mlp3` baseline: each example reduced to its three nearest DIAs (see
/// [`crate::mlp3`]); examples whose true DIA is outside them cannot be learned from and
/// are left out (their count is returned).
pub fn train_mlp3(
    examples: &[Example],
    shared: &SgnConfig,
    options: &TrainOptions,
    device: &Device,
    on_progress: impl FnMut(Progress<'_>),
) -> Result<(TrainedMlp3, usize), TrainError> {
    let slotted: Vec<Example> = examples
        .iter()
        .filter_map(|e| {
            let slots = crate::mlp3::slots(&e.graph);
            let class = slots.iter().position(|&j| j == e.class)?;
            Some(Example {
                graph: crate::mlp3::slot_graph(&e.graph, &slots),
                class,
                y: e.y,
                run: e.run,
            })
        })
        .collect();
    let left_out = examples.len() - slotted.len();
    if slotted.is_empty() {
        return Err(TrainError::Empty);
    }
    let split = Split::new(&slotted, options, shared.features)?;
    let mlp = Mlp3Config {
        hidden: 128,
        history: slotted[0].graph.history,
    };
    let train_device = seeded(device, options.seed);
    let learner = Burn {
        model: mlp.init(shared, &train_device),
        optim: AdamConfig::new().init(),
        norm: &split.normalizer,
        learning_rate: options.learning_rate,
        loss: (options.beta, shared.covariance_floor),
        devices: (device, &train_device),
    };
    let fitted = fit(learner, &slotted, &split, options, on_progress)?;
    let card = split.card(
        shared,
        options,
        &slotted,
        fitted.epochs,
        fitted.best_epoch,
        Some(mlp),
    );
    Ok((
        TrainedMlp3 {
            model: fitted.model,
            card,
        },
        left_out,
    ))
}

/// The run-wise split, its example indices, and the normaliser fitted on the training runs.
struct Split {
    train_runs: Vec<u32>,
    val_runs: Vec<u32>,
    train_ix: Vec<usize>,
    val_ix: Vec<usize>,
    normalizer: Normalizer,
}

impl Split {
    fn new(
        examples: &[Example],
        options: &TrainOptions,
        features: usize,
    ) -> Result<Self, TrainError> {
        options.validate()?;
        if examples.is_empty() {
            return Err(TrainError::Empty);
        }
        if let Some((index, e)) = examples
            .iter()
            .enumerate()
            .find(|(_, e)| e.class >= e.graph.nodes)
        {
            return Err(TrainError::BadExample {
                index,
                class: e.class,
                nodes: e.graph.nodes,
            });
        }
        let (train_runs, val_runs) =
            split_runs(examples, options.validation_fraction, options.seed)?;
        let train_ix: Vec<usize> = (0..examples.len())
            .filter(|&i| train_runs.contains(&examples[i].run))
            .collect();
        let val_ix: Vec<usize> = (0..examples.len())
            .filter(|&i| val_runs.contains(&examples[i].run))
            .collect();
        let graphs: Vec<&Graph> = train_ix.iter().map(|&i| &examples[i].graph).collect();
        let ys: Vec<[f32; 3]> = train_ix.iter().map(|&i| examples[i].y).collect();
        let normalizer = Normalizer::fit(&graphs, &ys, features);
        Ok(Self {
            train_runs,
            val_runs,
            train_ix,
            val_ix,
            normalizer,
        })
    }

    fn card(
        self,
        config: &SgnConfig,
        options: &TrainOptions,
        examples: &[Example],
        epochs: Vec<EpochStats>,
        best_epoch: usize,
        mlp3: Option<Mlp3Config>,
    ) -> ModelCard {
        ModelCard {
            model: config.clone(),
            normalizer: self.normalizer,
            options: options.clone(),
            history: examples[0].graph.history,
            samples: examples.len(),
            epochs,
            best_epoch,
            train_runs: self.train_runs,
            validation_runs: self.val_runs,
            provenance: serde_json::Value::Null,
            mlp3,
        }
    }
}

/// The autodiff device, with burn's random state seeded (initialisation, dropout).
fn seeded(device: &Device, seed: u64) -> Device {
    let train_device = device.clone().autodiff();
    device.seed(seed);
    train_device.seed(seed);
    train_device
}

struct Fitted<M> {
    model: M,
    epochs: Vec<EpochStats>,
    best_epoch: usize,
}

/// One model and its optimiser, as the epoch loop drives them.
trait Learner {
    /// What is kept of the best epoch.
    type Model;
    /// One optimiser step on the examples `ix`; returns the batch's loss (eq. 16).
    fn step(&mut self, examples: &[Example], ix: &[usize]) -> f64;
    /// The current model in eval mode on the examples `ix`: mean standardised mixture
    /// NLL of the true DIA, mean cross-entropy, and the most probable DIA of each.
    fn validate(&self, examples: &[Example], ix: &[usize]) -> (f64, f64, Vec<usize>);
    /// The current model (inference copy).
    fn snapshot(&self) -> Self::Model;
}

/// SGN through [`crate::backprop`].
struct Backprop<'a> {
    trainer: Trainer,
    norm: &'a Normalizer,
}

impl Backprop<'_> {
    fn batch(&self, examples: &[Example], ix: &[usize]) -> backprop::Batch {
        let graphs: Vec<&Graph> = ix.iter().map(|&i| &examples[i].graph).collect();
        let classes: Vec<usize> = ix.iter().map(|&i| examples[i].class).collect();
        let ys: Vec<[f32; 3]> = ix.iter().map(|&i| examples[i].y).collect();
        backprop::Batch::new(&graphs, &classes, &ys, self.norm)
    }
}

impl Learner for Backprop<'_> {
    type Model = Trainer;

    fn step(&mut self, examples: &[Example], ix: &[usize]) -> f64 {
        let batch = self.batch(examples, ix);
        self.trainer.step(&batch).total
    }

    fn validate(&self, examples: &[Example], ix: &[usize]) -> (f64, f64, Vec<usize>) {
        let loss = self.trainer.evaluate(&self.batch(examples, ix));
        (loss.nll, loss.ce, loss.predicted)
    }

    fn snapshot(&self) -> Trainer {
        self.trainer.clone()
    }
}

/// A burn module through burn's autodiff and Adam.
struct Burn<'a, M> {
    model: M,
    optim: burn::optim::ModuleOptimizer,
    norm: &'a Normalizer,
    learning_rate: f64,
    /// β and the covariance floor k.
    loss: (f64, f64),
    /// (eval, autodiff) devices.
    devices: (&'a Device, &'a Device),
}

impl<M: Fit> Learner for Burn<'_, M> {
    type Model = M;

    fn step(&mut self, examples: &[Example], ix: &[usize]) -> f64 {
        let (_, _, terms) = forward_loss(
            &self.model,
            examples,
            ix,
            self.norm,
            self.devices.1,
            self.loss,
        );
        let grads = terms.total.backward();
        let loss = to_f64(terms.total);
        let grads = GradientsParams::from_grads(grads, &self.model);
        self.model = self
            .optim
            .step(self.learning_rate, self.model.clone(), grads);
        loss
    }

    fn validate(&self, examples: &[Example], ix: &[usize]) -> (f64, f64, Vec<usize>) {
        let model = self.model.valid();
        let (b, out, terms) =
            forward_loss(&model, examples, ix, self.norm, self.devices.0, self.loss);
        let probs = insertion_probabilities(out.insertion_score, b.node_mask.clone());
        let n = b.node_mask.dims()[1];
        let p: Vec<f32> = probs.into_data().try_to_vec::<f32>().unwrap_or_default();
        let predicted = p
            .chunks(n.max(1))
            .map(|row| {
                row.iter()
                    .enumerate()
                    .max_by(|a, b| a.1.total_cmp(b.1).then(b.0.cmp(&a.0)))
                    .map_or(0, |(j, _)| j)
            })
            .collect();
        (to_f64(terms.nll), to_f64(terms.ce), predicted)
    }

    fn snapshot(&self) -> M {
        self.model.valid()
    }
}

/// Seeded shuffles of the training runs' examples, early stopping on the validation NLL;
/// returns the best epoch's model.
fn fit<L: Learner>(
    mut learner: L,
    examples: &[Example],
    split: &Split,
    options: &TrainOptions,
    mut on_progress: impl FnMut(Progress<'_>),
) -> Result<Fitted<L::Model>, TrainError> {
    let mut rng = ChaCha8Rng::seed_from_u64(options.seed);
    let mut best: Option<(f64, usize, L::Model)> = None;
    let mut epochs = Vec::new();
    for epoch in 1..=options.epochs {
        let mut order = split.train_ix.clone();
        order.shuffle(&mut rng);
        let (mut loss_sum, mut batches) = (0.0, 0usize);
        // batch_size ≥ 1: `Split::new` validated the options.
        let chunks = order.chunks(options.batch_size);
        let total = chunks.len();
        for chunk in chunks {
            let loss = learner.step(examples, chunk);
            batches += 1;
            if !loss.is_finite() {
                return Err(TrainError::Diverged {
                    epoch,
                    batch: batches,
                });
            }
            loss_sum += loss;
            on_progress(Progress::Batch {
                epoch,
                batch: batches,
                batches: total,
            });
        }
        let stats = evaluate(
            &learner,
            examples,
            &split.val_ix,
            &split.normalizer,
            options.batch_size,
            (epoch, loss_sum / batches.max(1) as f64),
        );
        on_progress(Progress::Epoch(&stats));
        // A model whose validation loss is NaN or infinite is no model to keep.
        if !stats.val_nll.is_finite() {
            return Err(TrainError::ValidationDiverged(epoch));
        }
        let improved = best.as_ref().is_none_or(|(nll, _, _)| stats.val_nll < *nll);
        if improved {
            best = Some((stats.val_nll, epoch, learner.snapshot()));
        }
        epochs.push(stats);
        if best
            .as_ref()
            .is_some_and(|(_, e, _)| epoch - e >= options.patience)
        {
            break;
        }
    }
    let (_, best_epoch, model) = best.ok_or(TrainError::Empty)?;
    Ok(Fitted {
        model,
        epochs,
        best_epoch,
    })
}

/// One batch of examples through the model and the loss (eq. 16); `(beta, floor)` are
/// β and the covariance floor k.
fn forward_loss<M: Fit>(
    model: &M,
    examples: &[Example],
    ix: &[usize],
    norm: &Normalizer,
    device: &Device,
    (beta, floor): (f64, f64),
) -> (
    crate::data::Batch,
    crate::model::SgnOutput,
    crate::loss::LossTerms,
) {
    let graphs: Vec<&Graph> = ix.iter().map(|&i| &examples[i].graph).collect();
    let b = batch_at_least(&graphs, norm, device, M::MIN_NODES);
    let n = b.node_mask.dims()[1];
    let classes: Vec<usize> = ix.iter().map(|&i| examples[i].class).collect();
    let ys: Vec<[f32; 3]> = ix.iter().map(|&i| examples[i].y).collect();
    let (onehot, y) = targets(&classes, &ys, n, norm, device);
    let out = model.run(b.x.clone(), b.node_mask.clone());
    let terms = loss(&out, &onehot, &b.node_mask, y, beta, floor);
    (b, out, terms)
}

/// Validation statistics of the learner's current model; `(epoch, train_loss)` are
/// recorded with them.
fn evaluate<L: Learner>(
    learner: &L,
    examples: &[Example],
    ix: &[usize],
    norm: &Normalizer,
    batch_size: usize,
    (epoch, train_loss): (usize, f64),
) -> EpochStats {
    let (mut nll, mut ce, mut correct, mut count) = (0.0, 0.0, 0usize, 0usize);
    for chunk in ix.chunks(batch_size) {
        let (batch_nll, batch_ce, predicted) = learner.validate(examples, chunk);
        let k = chunk.len() as f64;
        nll += batch_nll * k;
        ce += batch_ce * k;
        correct += chunk
            .iter()
            .zip(&predicted)
            .filter(|&(&i, &p)| p == examples[i].class)
            .count();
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

/// A file problem in a model directory.
fn io_error(dir: &Path, e: &dyn std::fmt::Display) -> TrainError {
    TrainError::Io {
        path: dir.display().to_string(),
        message: e.to_string(),
    }
}

/// Writes `config.json` (the model card) and `model.bpk` (weights) side by side.
pub fn save(trained: &Trained, dir: &Path) -> Result<(), TrainError> {
    save_parts(&trained.card, trained.model.clone(), dir)
}

/// [`save`] for an `mlp3` baseline.
pub fn save_mlp3(trained: &TrainedMlp3, dir: &Path) -> Result<(), TrainError> {
    save_parts(&trained.card, trained.model.clone(), dir)
}

/// Numbers a module's parameters 1, 2, … in its field order. burn draws parameter ids at
/// random per process and saves them in `model.bpk`; numbered, a retrained model's file is
/// byte-identical to the shipped one.
#[derive(Debug, Default)]
struct NumberParams {
    next: u64,
}

impl burn::module::ModuleMapper for NumberParams {
    fn map_float<const D: usize>(
        &mut self,
        param: burn::module::Param<Tensor<D>>,
    ) -> burn::module::Param<Tensor<D>> {
        let (_, tensor, mapper) = param.consume();
        self.next += 1;
        burn::module::Param::from_mapped_value(self.next.into(), tensor, mapper)
    }
}

fn save_parts(card: &ModelCard, model: impl Module, dir: &Path) -> Result<(), TrainError> {
    let model = model.map(&mut NumberParams::default());
    let io = |e: &dyn std::fmt::Display| io_error(dir, e);
    std::fs::create_dir_all(dir).map_err(|e| io(&e))?;
    let json = serde_json::to_string_pretty(card).map_err(|e| io(&e))?;
    std::fs::write(dir.join("config.json"), json + "\n").map_err(|e| io(&e))?;
    model.save_file(dir.join("model.bpk")).map_err(|e| io(&e))
}

/// The card of a model directory and the path of its weights (checked to exist).
pub fn read_card(dir: &Path) -> Result<(ModelCard, std::path::PathBuf), TrainError> {
    let io = |e: &dyn std::fmt::Display| io_error(dir, e);
    let text = std::fs::read_to_string(dir.join("config.json")).map_err(|e| io(&e))?;
    let card: ModelCard =
        serde_json::from_str(&text).map_err(|e| io(&format!("config.json: {e}")))?;
    let weights = dir.join("model.bpk");
    if !weights.is_file() {
        return Err(io(&"model.bpk is missing"));
    }
    Ok((card, weights))
}

/// Loads an SGN model directory written by [`save`].
pub fn load(dir: &Path, device: &Device) -> Result<Trained, TrainError> {
    let (card, weights) = read_card(dir)?;
    let io = |e: &dyn std::fmt::Display| io_error(dir, e);
    if card.mlp3.is_some() {
        return Err(io(
            &"config.json: this is an mlp3 model (use the `mlp3:DIR` predictor)",
        ));
    }
    let model = card
        .model
        .init(device)
        .try_load_file(&weights)
        .map_err(|e| io(&format!("model.bpk: {e}")))?;
    Ok(Trained { model, card })
}

/// Loads an `mlp3` model directory written by [`save_mlp3`].
pub fn load_mlp3(dir: &Path, device: &Device) -> Result<TrainedMlp3, TrainError> {
    let (card, weights) = read_card(dir)?;
    let io = |e: &dyn std::fmt::Display| io_error(dir, e);
    let Some(mlp) = card.mlp3 else {
        return Err(io(&"config.json: this is an SGN model, not an mlp3 one"));
    };
    let model = mlp
        .init(&card.model, device)
        .try_load_file(&weights)
        .map_err(|e| io(&format!("model.bpk: {e}")))?;
    Ok(TrainedMlp3 { model, card })
}
