//! `diabench score --data FILE --predictors LIST`: offline scores of predictors on
//! labelled samples (accuracy, NLL, Brier, mixture NLL), interactive frames and all.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use sgn::baselines::{ConstantVelocity, NearestGap};
use sgn::{Predictor, SgnPredictor, mixture_log_density};

use super::train::{device, load_examples};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Sample files (binary form).
    #[arg(long, required = true, num_args = 1..)]
    data: Vec<PathBuf>,
    /// Comma-separated: `sgn` and `mlp3` (the shipped models), `sgn:MODEL_DIR`, `sgn-nc:DIR`, `sgn-ua:DIR`, `mlp3:DIR`, `cv`, `nearest`; `LABEL=sgn:DIR` names a model in reports.
    #[arg(long, default_value = "cv,nearest")]
    predictors: String,
}

/// The zero-shot model shipped in the repository (models/sgn-roundabout).
pub const SHIPPED_MODEL: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/sgn-roundabout");

/// The `mlp3` baseline shipped beside it, trained on the same samples (models/mlp3-roundabout).
pub const SHIPPED_MLP3: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/mlp3-roundabout");

pub fn predictors(list: &str) -> anyhow::Result<Vec<Box<dyn Predictor>>> {
    let mut out: Vec<Box<dyn Predictor>> = Vec::new();
    for entry in list.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        // `LABEL=SPEC` names a predictor in reports (e.g. `sgn-in-domain=sgn:DIR`).
        let (label, name) = match entry.split_once('=') {
            Some((label, spec)) => (Some(label.trim()), spec.trim()),
            None => (None, entry),
        };
        if let Some(label) = label {
            anyhow::ensure!(
                !label.is_empty()
                    && label
                        .chars()
                        .all(|c| c.is_ascii_alphanumeric() || "-_".contains(c)),
                "predictor label `{label}` must be letters, digits, `-` or `_`"
            );
        }
        let name = match name {
            "sgn" => format!("sgn:{SHIPPED_MODEL}"),
            "mlp3" => format!("mlp3:{SHIPPED_MLP3}"),
            _ => name.to_owned(),
        };
        let name = name.as_str();
        match name.split_once(':') {
            None if name == "cv" && label.is_none() => out.push(Box::new(ConstantVelocity)),
            None if name == "nearest" && label.is_none() => out.push(Box::new(NearestGap)),
            Some((kind @ ("sgn" | "sgn-nc" | "sgn-ua"), dir)) => {
                let dev = device("flex")?;
                let trained = sgn::training::load(std::path::Path::new(dir), &dev)
                    .with_context(|| format!("predictor {kind}: cannot load the model"))?;
                out.push(Box::new(SgnPredictor::new(label.unwrap_or(kind), trained)));
            }
            Some(("mlp3", dir)) => {
                let trained = sgn::training::load_mlp3(std::path::Path::new(dir), &device("flex")?)
                    .context("predictor mlp3: cannot load the model")?;
                out.push(Box::new(sgn::mlp3::Mlp3Predictor::new(
                    label.unwrap_or("mlp3"),
                    &trained,
                )));
            }
            _ => anyhow::bail!(
                "unknown predictor `{entry}` (sgn, mlp3, cv, nearest, sgn:MODEL_DIR, sgn-nc:MODEL_DIR, sgn-ua:MODEL_DIR, mlp3:MODEL_DIR; LABEL=sgn:MODEL_DIR renames a model)"
            ),
        }
    }
    anyhow::ensure!(!out.is_empty(), "no predictors given");
    Ok(out)
}

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let (examples, _) = load_examples(&args.data)?;
    let graphs: Vec<sgn::Graph> = examples.iter().map(|e| e.graph.clone()).collect();
    println!(
        "{} samples ({} interactive)",
        examples.len(),
        examples.iter().filter(|e| e.graph.nodes >= 2).count()
    );
    println!("| predictor | frames | top-1 | top-2 | NLL class | Brier | mixture NLL (true DIA) |");
    println!("|---|---|---|---|---|---|---|");
    for p in predictors(&args.predictors)? {
        let preds = p.predict(&graphs);
        for (label, interactive_only) in [("interactive", true), ("all", false)] {
            let (mut n, mut top1, mut top2, mut nll, mut brier, mut gmm) =
                (0usize, 0usize, 0usize, 0.0, 0.0, 0.0);
            for (e, pr) in examples.iter().zip(&preds) {
                if interactive_only && e.graph.nodes < 2 {
                    continue;
                }
                n += 1;
                let mut order: Vec<usize> = (0..pr.probs.len()).collect();
                order.sort_by(|&a, &b| pr.probs[b].total_cmp(&pr.probs[a]).then(a.cmp(&b)));
                top1 += usize::from(order.first() == Some(&e.class));
                top2 += usize::from(order.iter().take(2).any(|&k| k == e.class));
                nll -= pr.probs[e.class].max(1e-9).ln();
                brier += pr
                    .probs
                    .iter()
                    .enumerate()
                    .map(|(k, &q)| (q - if k == e.class { 1.0 } else { 0.0 }).powi(2))
                    .sum::<f64>();
                let y = [f64::from(e.y[0]), f64::from(e.y[1]), f64::from(e.y[2])];
                gmm -= mixture_log_density(&pr.mixtures[e.class], y).max(-1e6);
            }
            let d = n.max(1) as f64;
            println!(
                "| {} ({label}) | {n} | {:.3} | {:.3} | {:.3} | {:.3} | {:.2} |",
                p.name(),
                top1 as f64 / d,
                top2 as f64 / d,
                nll / d,
                brier / d,
                gmm / d
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}
