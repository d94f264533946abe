//! `diabench train --data FILE… --out MODEL_DIR`: trains SGN (or an ablation) on labelled
//! samples; writes config.json (the model card, with data hashes) and model.bpk.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use burn::prelude::Device;
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::json;
use sgn::training::{Example, Progress, Recipe, RecipeExt, save, train};
use sgn::{SgnConfig, Variant};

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

pub fn parse_variant(name: &str) -> anyhow::Result<Variant> {
    match name {
        "full" | "sgn" => Ok(Variant::Full),
        "nc" | "sgn-nc" => Ok(Variant::NoConcat),
        "ua" | "sgn-ua" => Ok(Variant::UniformAttention),
        other => anyhow::bail!("unknown variant `{other}` (full, nc or ua)"),
    }
}

pub fn device(name: &str) -> anyhow::Result<Device> {
    match name {
        "flex" | "cpu" => Ok(Device::flex()),
        other => anyhow::bail!(
            "device `{other}` is not available in this build (only `flex`, the CPU): burn 0.22's CUDA backend build-depends on cubecl-llvm, whose build script downloads an LLVM bundle from outside the package registries, which this project's builds do not use"
        ),
    }
}

/// FNV-1a of a file's bytes, for the model card.
pub fn file_hash(path: &Path) -> anyhow::Result<String> {
    let bytes = std::fs::read(path).with_context(|| format!("{}: cannot read", path.display()))?;
    Ok(format!("{:016x}", sim_api::Fnv1a::hash(&bytes)))
}

/// Reads sample files into examples, runs numbered across files: `sgn::load::load_examples`
/// (kept here for `bench`).
pub fn load_examples(files: &[PathBuf]) -> anyhow::Result<(Vec<Example>, usize)> {
    Ok(sgn::load::load_examples(files)?)
}

/// The training recipe's choice of examples: `sgn::training::select` (kept here for
/// `bench`).
pub use sgn::training::select;

/// What `train` produced.
enum Model {
    Sgn(Box<sgn::training::Trained>),
    Mlp3(Box<sgn::training::TrainedMlp3>),
}

impl Model {
    fn card(&mut self) -> &mut sgn::training::ModelCard {
        match self {
            Model::Sgn(t) => &mut t.card,
            Model::Mlp3(t) => &mut t.card,
        }
    }

    fn save(&self, dir: &Path) -> Result<(), sgn::training::TrainError> {
        match self {
            Model::Sgn(t) => save(t, dir),
            Model::Mlp3(t) => sgn::training::save_mlp3(t, dir),
        }
    }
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
        "samples_digest": samples_digest(&args.data)?,
        "diabench": env!("CARGO_PKG_VERSION"),
    }))
}

/// The content digest of sample files' samples, in order.
pub fn samples_digest(files: &[PathBuf]) -> anyhow::Result<String> {
    let mut digest = samples::ContentDigest::default();
    for file in files {
        let (header, samples) = samples::read(file)?;
        digest.add(&header, &samples);
    }
    Ok(digest.hex())
}

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let mlp3 = args.variant == "mlp3";
    let prior = args.variant == "prior";
    let variant = if mlp3 || prior {
        Variant::Full
    } else {
        parse_variant(&args.variant)?
    };
    let device = device(&args.device)?;
    let recipe = args.recipe();
    let (all, _) = load_examples(&args.data)?;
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
    if prior {
        return fit_prior(args, &examples);
    }
    let config = SgnConfig::new(variant);
    let options = recipe.options();
    eprintln!(
        "training {} on {} samples from {} file(s)",
        args.variant,
        examples.len(),
        args.data.len()
    );
    // A bar over every batch of every epoch (hidden when stderr is not a terminal); the
    // epoch lines are printed either way.
    let bar = ProgressBar::new(0);
    bar.set_style(
        ProgressStyle::with_template("[{bar:30}] {pos}/{len} batches, epoch {msg} ({eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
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
    let mut trained = pool.install(|| -> anyhow::Result<Model> {
        Ok(if mlp3 {
            let (t, left_out) =
                sgn::training::train_mlp3(&examples, &config, &options, &device, on_progress)?;
            bar.suspend(|| {
                eprintln!(
                    "mlp3: {left_out} of {} samples left out (the true DIA is not among the three nearest)",
                    examples.len()
                );
            });
            Model::Mlp3(Box::new(t))
        } else {
            Model::Sgn(Box::new(train(
                &examples,
                &config,
                &options,
                &device,
                on_progress,
            )?))
        })
    })?;
    bar.finish_and_clear();
    let mut curve = String::from("epoch,train_loss,val_nll,val_ce,val_accuracy\n");
    for s in &trained.card().epochs {
        curve.push_str(&format!(
            "{},{},{},{},{}\n",
            s.epoch, s.train_loss, s.val_nll, s.val_ce, s.val_accuracy
        ));
    }
    trained.card().provenance = provenance(args)?;
    // Written to a staging folder and renamed: a killed run leaves no half model behind,
    // and a failed one removes its staging folder.
    let staging = sim_api::fs::staging_dir(&args.out)?;
    trained.save(staging.path())?;
    write_atomic(&staging.path().join("loss.csv"), curve.as_bytes())?;
    write_atomic(
        &staging.path().join("loss.svg"),
        loss_svg(&trained.card().epochs).as_bytes(),
    )?;
    write_atomic(
        &staging.path().join("loss.png"),
        &loss_png(&trained.card().epochs)?,
    )?;
    sim_api::fs::replace_dir(staging, &args.out)?;
    eprintln!(
        "best epoch {} → {}",
        trained.card().best_epoch,
        args.out.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// The loss curves (train loss, validation NLL) against epoch, on one shared scale.
fn loss_series(epochs: &[sgn::training::EpochStats]) -> [plot::Series; 2] {
    let n = (epochs.len().max(2) - 1) as f64;
    let line = |name: &str, colour, value: fn(&sgn::training::EpochStats) -> f64| plot::Series {
        name: name.to_owned(),
        colour,
        points: epochs
            .iter()
            .enumerate()
            .map(|(k, e)| (k as f64 / n, value(e)))
            .collect(),
    };
    [
        line("train loss", [0x4e, 0x79, 0xa7], |e| e.train_loss),
        line("val NLL", [0xe1, 0x57, 0x59], |e| e.val_nll),
    ]
}

const LOSS_LABELS: plot::Labels<'static> = plot::Labels {
    title: "training loss",
    x: "epoch",
    y: "loss",
};

/// The loss curves as a small SVG.
fn loss_svg(epochs: &[sgn::training::EpochStats]) -> String {
    let series = loss_series(epochs);
    let last = epochs.len().max(1).to_string();
    plot::Chart::fitting(640.0, 360.0, 48.0, &series).line_chart_svg(
        LOSS_LABELS,
        &series,
        ("1", &last),
    )
}

/// The same curves as a PNG (axes, ticks and legend in the built-in pixel font).
fn loss_png(epochs: &[sgn::training::EpochStats]) -> anyhow::Result<Vec<u8>> {
    let series = loss_series(epochs);
    let last = epochs.len().max(1).to_string();
    Ok(
        plot::Chart::fitting(640.0, 360.0, 56.0, &series).line_chart_png(
            LOSS_LABELS,
            &series,
            ("1", &last),
        )?,
    )
}
