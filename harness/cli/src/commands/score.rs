//! `diabench score --data FILE --predictors LIST`: offline scores of predictors on
//! labelled samples (accuracy, NLL, Brier, mixture NLL), interactive frames and all —
//! computed by the in-loop scorer's own per-frame scores (`bench::FrameScore`).

use std::path::PathBuf;
use std::process::ExitCode;

use bench::Metric;

use super::train::load_examples;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Sample files (binary form).
    #[arg(long, required = true, num_args = 1..)]
    data: Vec<PathBuf>,
    /// Comma-separated: `sgn` and `mlp3` (the shipped models), `sgn:MODEL_DIR`, `sgn-nc:DIR`, `sgn-ua:DIR`, `mlp3:DIR`, `cv`, `nearest`, `py:PATH.py:CLASS` (a Python class); `LABEL=sgn:DIR` names a model in reports.
    #[arg(long, default_value = "cv,nearest")]
    predictors: String,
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
    for p in crate::predictors::load_list(&args.predictors)? {
        let preds = p
            .predict_batch(&predict_api::Batch::of(&graphs))
            .map_err(|e| anyhow::anyhow!("predictor `{}`: {e}", p.name()))?;
        anyhow::ensure!(
            preds.len() == graphs.len(),
            "predictor `{}` returned {} predictions for {} samples",
            p.name(),
            preds.len(),
            graphs.len()
        );
        for (label, interactive_only) in [("interactive", true), ("all", false)] {
            // The same per-frame scores as the in-loop scorer (bench::FrameScore), so a
            // metric means the same number offline and in the loop.
            let mut sums = bench::Sums::default();
            for (e, pr) in examples.iter().zip(&preds) {
                if interactive_only && e.graph.nodes < 2 {
                    continue;
                }
                sums.add(&bench::FrameScore::of(&bench::FrameInput {
                    probs: &pr.probs,
                    mixture: pr.mixtures.get(e.class).map_or(&[], Vec::as_slice),
                    class: e.class,
                    y: e.y.map(f64::from),
                }));
            }
            let m = |metric: Metric| sums.metric(metric);
            println!(
                "| {} ({label}) | {} | {:.3} | {:.3} | {:.3} | {:.3} | {:.2} |",
                p.name(),
                sums.frames,
                m(Metric::Accuracy),
                m(Metric::Top2Accuracy),
                m(Metric::NllClass),
                m(Metric::Brier),
                m(Metric::NllGmm)
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}
