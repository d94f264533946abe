//! `diabench train --data FILE… --out MODEL_DIR`: trains SGN (or an ablation) on labelled
//! samples (`sgn::learner`); writes config.json (the model card, with data hashes),
//! model.bpk and the loss curves, or for `--variant prior` prior.json.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::json;
use sgn::learner::{Learner, LossCurves};
use sgn::training::{Example, Progress, Recipe, RecipeExt};

use crate::atomic::write_atomic;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Sample files written by `diabench extract` (binary form).
    #[arg(long, required = true, num_args = 1..)]
    data: Vec<PathBuf>,
    /// Model directory to write.
    #[arg(long)]
    out: PathBuf,
    /// full (SGN), nc (no concatenation), ua (uniform attention), mlp3 (the
    /// fixed-input baseline over the three nearest DIAs), or prior (the position prior:
    /// counts of the true node per graph size on the training runs of the same split,
    /// written as prior.json; the epochs, batch and learning rate do not apply).
    #[arg(long, default_value = "full")]
    variant: String,
    // The defaults are the paper's recipe (`sgn::training::Recipe::PAPER`).
    #[arg(long, default_value_t = Recipe::PAPER.seed)]
    seed: u64,
    #[arg(long, default_value_t = Recipe::PAPER.epochs, value_parser = super::at_least_one)]
    epochs: usize,
    /// Graphs per batch.
    #[arg(long, default_value_t = Recipe::PAPER.batch_size, value_parser = super::at_least_one)]
    batch: usize,
    /// Adam's learning rate (a positive number).
    #[arg(long, default_value_t = Recipe::PAPER.learning_rate, value_parser = super::positive_number)]
    lr: f64,
    /// Train on interactive frames only (two or more candidate DIAs).
    #[arg(long)]
    interactive_only: bool,
    /// Keep every k-th frame of each run (consecutive 0.1 s frames are nearly identical).
    #[arg(long, default_value_t = Recipe::PAPER.stride, value_parser = super::at_least_one)]
    stride: usize,
    /// Epochs without validation improvement before stopping.
    #[arg(long, default_value_t = Recipe::PAPER.patience)]
    patience: usize,
    /// At most this many samples (after --interactive-only and --stride): a larger set is
    /// thinned evenly, keeping every k-th sample. 0: no limit (as a suite's
    /// `training.max_samples = 0`).
    #[arg(long, default_value_t = Recipe::PAPER.max_samples)]
    max_samples: usize,
    /// Worker threads for burn's CPU backend, which trains the mlp3 baseline (SGN trains
    /// through its own reverse pass on one thread). 1 (the default) makes training
    /// bit-reproducible: with more, rayon's adaptive splitting changes the order of float
    /// sums from run to run.
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// Compute device: `flex` (CPU, the default and the only one this build has).
    #[arg(long, default_value = "flex")]
    device: String,
}

// A flag can only turn `--interactive-only` on: the recipe's default must be off.
const _: () = assert!(!Recipe::PAPER.interactive_only);

impl Args {
    /// The recipe these flags ask for.
    fn recipe(&self) -> Recipe {
        Recipe {
            seed: self.seed,
            epochs: self.epochs,
            batch_size: self.batch,
            learning_rate: self.lr,
            patience: self.patience,
            interactive_only: self.interactive_only,
            stride: self.stride,
            max_samples: self.max_samples,
            ..Recipe::PAPER
        }
    }
}

/// FNV-1a of a file's bytes, for the model card.
fn file_hash(path: &Path) -> anyhow::Result<String> {
    let bytes = std::fs::read(path).with_context(|| format!("{}: cannot read", path.display()))?;
    Ok(format!("{:016x}", sim_api::Fnv1a::hash(&bytes)))
}

/// `--variant prior`: counts the selected examples' training runs into OUT/prior.json.
fn fit_prior(args: &Args, examples: &[Example]) -> anyhow::Result<ExitCode> {
    let options = args.recipe().options();
    let mut prior =
        sgn::prior::PositionPrior::fit(examples, options.seed, options.validation_fraction)?;
    prior.provenance = provenance(args)?;
    let staging = sim_api::fs::staging_dir(&args.out)?;
    write_atomic(
        &staging.path().join(sgn::prior::PRIOR_FILE),
        prior.to_json()?.as_bytes(),
    )?;
    sim_api::fs::replace_dir(staging, &args.out)?;
    eprintln!(
        "prior: {} frames of {} training runs counted → {}",
        prior.frames(),
        prior.train_runs.len(),
        args.out.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// What a trained folder records of its making: the command line, the data files and
/// their hashes, the content digest of their samples (`samples::ContentDigest`, the
/// files in the order given: independent of paths, so a reproduction elsewhere can be
/// checked against it), the binary's version.
fn provenance(args: &Args) -> anyhow::Result<serde_json::Value> {
    let hashes: Vec<serde_json::Value> = args
        .data
        .iter()
        .map(|p| Ok(json!({ "file": p, "fnv1a": file_hash(p)? })))
        .collect::<anyhow::Result<_>>()?;
    Ok(json!({
        "command": std::env::args().collect::<Vec<_>>().join(" "),
        "data": hashes,
        "samples_digest": samples::ContentDigest::of_files(&args.data)?,
        "diabench": env!("CARGO_PKG_VERSION"),
    }))
}

/// A bar over every batch of every epoch (hidden when stderr is not a terminal); the
/// epoch lines are printed either way.
fn progress_bar() -> ProgressBar {
    let bar = ProgressBar::new(0);
    bar.set_style(
        ProgressStyle::with_template("[{bar:30}] {pos}/{len} batches, epoch {msg} ({eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar
}

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let learner: Learner = args.variant.parse()?;
    let device = sgn::device(&args.device)?;
    let recipe = args.recipe();
    let (all, _) = sgn::load::load_examples(&args.data)?;
    let total = all.len();
    let examples = recipe.select(all);
    anyhow::ensure!(
        !examples.is_empty(),
        "no samples to train on in {:?}",
        args.data
    );
    eprintln!(
        "{} of {total} samples kept (interactive only: {}, stride {}, at most {:?})",
        examples.len(),
        recipe.interactive_only,
        recipe.stride,
        // As `--max-samples` printed when it was optional: None for no limit.
        Some(recipe.max_samples).filter(|&m| m > 0)
    );
    if learner == Learner::Prior {
        return fit_prior(args, &examples);
    }
    let options = recipe.options();
    eprintln!(
        "training {} on {} samples from {} file(s)",
        args.variant,
        examples.len(),
        args.data.len()
    );
    let bar = progress_bar();
    let epochs = options.epochs;
    let on_progress = |p: Progress<'_>| match p {
        Progress::Batch {
            epoch,
            batch,
            batches,
        } => {
            if epoch == 1 && batch == 1 {
                bar.set_length((batches * epochs) as u64);
            }
            bar.set_message(format!("{epoch}/{epochs}"));
            bar.inc(1);
        }
        Progress::Epoch(s) => bar.suspend(|| {
            eprintln!(
                "epoch {:>3}  train loss {:.4}  val NLL {:.4}  val CE {:.4}  val acc {:.3}",
                s.epoch, s.train_loss, s.val_nll, s.val_ce, s.val_accuracy
            );
        }),
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads.max(1))
        .build()?;
    let (mut trained, left_out) =
        pool.install(|| sgn::learner::train(learner, &examples, &options, &device, on_progress))?;
    if let Some(left_out) = left_out {
        bar.suspend(|| {
            eprintln!(
                "mlp3: {left_out} of {} samples left out (the true DIA is not among the three nearest)",
                examples.len()
            );
        });
    }
    bar.finish_and_clear();
    let curves = LossCurves::of(&trained.card().epochs)?;
    trained.card_mut().provenance = provenance(args)?;
    // Written to a staging folder and renamed: a killed run leaves no half model behind,
    // and a failed one removes its staging folder.
    let staging = sim_api::fs::staging_dir(&args.out)?;
    trained.save(staging.path())?;
    write_atomic(&staging.path().join("loss.csv"), curves.csv.as_bytes())?;
    write_atomic(&staging.path().join("loss.svg"), curves.svg.as_bytes())?;
    write_atomic(&staging.path().join("loss.png"), &curves.png)?;
    sim_api::fs::replace_dir(staging, &args.out)?;
    eprintln!(
        "best epoch {} → {}",
        trained.card().best_epoch,
        args.out.display()
    );
    Ok(ExitCode::SUCCESS)
}
