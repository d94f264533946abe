//! `diabench train --data FILE… --out MODEL_DIR`: trains SGN (or an ablation) on labelled
//! samples; writes config.json (the model card, with data hashes) and model.bpk.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use burn::prelude::Device;
use serde_json::json;
use sgn::training::{Example, TrainOptions, save, train};
use sgn::{Graph, SgnConfig, Variant};

use crate::atomic::write_atomic;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Sample files written by `diabench extract` (binary form).
    #[arg(long, required = true, num_args = 1..)]
    data: Vec<PathBuf>,
    /// Model directory to write.
    #[arg(long)]
    out: PathBuf,
    /// full (SGN), nc (no concatenation) or ua (uniform attention).
    #[arg(long, default_value = "full")]
    variant: String,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[arg(long, default_value_t = 30)]
    epochs: usize,
    #[arg(long, default_value_t = 512)]
    batch: usize,
    #[arg(long, default_value_t = 1e-3)]
    lr: f64,
    /// Train on interactive frames only (two or more candidate DIAs).
    #[arg(long)]
    interactive_only: bool,
    /// Keep every k-th frame of each run (consecutive 0.1 s frames are nearly identical).
    #[arg(long, default_value_t = 1)]
    stride: usize,
    /// Epochs without validation improvement before stopping.
    #[arg(long, default_value_t = 5)]
    patience: usize,
    /// Compute device: `flex` (CPU, the default and the only one this build has).
    #[arg(long, default_value = "flex")]
    device: String,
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
            "device `{other}` is not available in this build (only `flex`; a GPU backend of burn 0.22 cannot be built offline here)"
        ),
    }
}

/// FNV-1a of a file's bytes, for the model card.
pub fn file_hash(path: &Path) -> anyhow::Result<String> {
    let bytes = std::fs::read(path).with_context(|| format!("{}: cannot read", path.display()))?;
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    Ok(format!("{h:016x}"))
}

/// Reads sample files into examples; runs are numbered across files.
pub fn load_examples(files: &[PathBuf]) -> anyhow::Result<(Vec<Example>, usize)> {
    let mut examples = Vec::new();
    let mut history = 0;
    let mut run_base = 0u32;
    for file in files {
        let (header, samples) = samples::read(file)?;
        history = header.history;
        let f = header.feature_names.len();
        let mut max_run = 0;
        for s in samples {
            max_run = max_run.max(s.run);
            examples.push(Example {
                graph: Graph {
                    nodes: usize::from(s.nodes),
                    history: header.history,
                    features_per_step: f,
                    features: s.features,
                },
                class: usize::from(s.class),
                y: s.y,
                run: run_base + s.run,
            });
        }
        run_base += max_run + 1;
    }
    Ok((examples, history))
}

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let variant = parse_variant(&args.variant)?;
    let device = device(&args.device)?;
    let (all, _) = load_examples(&args.data)?;
    let total = all.len();
    let stride = args.stride.max(1);
    let examples: Vec<Example> = all
        .into_iter()
        .filter(|e| !args.interactive_only || e.graph.nodes >= 2)
        .enumerate()
        .filter(|(i, _)| i % stride == 0)
        .map(|(_, e)| e)
        .collect();
    anyhow::ensure!(
        !examples.is_empty(),
        "no samples to train on in {:?}",
        args.data
    );
    eprintln!(
        "{} of {total} samples kept (interactive only: {}, stride {stride})",
        examples.len(),
        args.interactive_only
    );
    let config = SgnConfig::new(variant);
    let options = TrainOptions {
        seed: args.seed,
        epochs: args.epochs,
        batch_size: args.batch,
        learning_rate: args.lr,
        patience: args.patience,
        ..TrainOptions::default()
    };
    eprintln!(
        "training {} on {} samples from {} file(s)",
        args.variant,
        examples.len(),
        args.data.len()
    );
    let mut curve = String::from("epoch,train_loss,val_nll,val_ce,val_accuracy\n");
    let mut trained = train(&examples, &config, &options, &device, |s| {
        eprintln!(
            "epoch {:>3}  train loss {:.4}  val NLL {:.4}  val CE {:.4}  val acc {:.3}",
            s.epoch, s.train_loss, s.val_nll, s.val_ce, s.val_accuracy
        );
        curve.push_str(&format!(
            "{},{},{},{},{}\n",
            s.epoch, s.train_loss, s.val_nll, s.val_ce, s.val_accuracy
        ));
    })?;
    let hashes: Vec<serde_json::Value> = args
        .data
        .iter()
        .map(|p| Ok(json!({ "file": p, "fnv1a": file_hash(p)? })))
        .collect::<anyhow::Result<_>>()?;
    trained.card.provenance = json!({
        "command": std::env::args().collect::<Vec<_>>().join(" "),
        "data": hashes,
        "diabench": env!("CARGO_PKG_VERSION"),
    });
    save(&trained, &args.out)?;
    write_atomic(&args.out.join("loss.csv"), curve.as_bytes())?;
    write_atomic(
        &args.out.join("loss.svg"),
        loss_svg(&trained.card.epochs).as_bytes(),
    )?;
    eprintln!(
        "best epoch {} → {}",
        trained.card.best_epoch,
        args.out.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// The loss curves (train loss, validation NLL) as a small SVG.
fn loss_svg(epochs: &[sgn::training::EpochStats]) -> String {
    let (w, h, pad) = (640.0, 360.0, 40.0);
    let series: [(&str, &str, Vec<f64>); 2] = [
        (
            "train loss",
            "#4e79a7",
            epochs.iter().map(|e| e.train_loss).collect(),
        ),
        (
            "val NLL",
            "#e15759",
            epochs.iter().map(|e| e.val_nll).collect(),
        ),
    ];
    let all: Vec<f64> = series
        .iter()
        .flat_map(|s| s.2.iter().copied())
        .filter(|v| v.is_finite())
        .collect();
    let (lo, hi) = all
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    let span = if hi > lo { hi - lo } else { 1.0 };
    let n = epochs.len().max(2) as f64 - 1.0;
    let mut svg = format!(
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}"><rect width="100%" height="100%" fill="white"/>"#
    );
    for (i, (name, colour, values)) in series.iter().enumerate() {
        let pts: Vec<String> = values
            .iter()
            .enumerate()
            .map(|(k, v)| {
                format!(
                    "{:.1},{:.1}",
                    pad + (w - 2.0 * pad) * k as f64 / n,
                    h - pad - (h - 2.0 * pad) * (v - lo) / span
                )
            })
            .collect();
        svg.push_str(&format!(r#"<polyline points="{}" fill="none" stroke="{colour}" stroke-width="2"/><text x="{}" y="20" fill="{colour}" font-family="sans-serif" font-size="13">{name}</text>"#, pts.join(" "), pad + 120.0 * i as f64));
    }
    svg.push_str(&format!(r#"<text x="{pad}" y="{}" font-family="sans-serif" font-size="11">epochs 1–{} · range {lo:.3} … {hi:.3}</text></svg>"#, h - 10.0, epochs.len()));
    svg
}
