//! `diabench score --data FILE --predictors LIST`: offline scores of predictors on
//! labelled samples (accuracy, NLL, Brier, mixture NLL), interactive frames and all —
//! computed by the in-loop scorer's own per-frame scores (`bench::FrameScore`).

use std::path::PathBuf;
use std::process::ExitCode;

use bench::Metric;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Sample files (binary form).
    #[arg(long, required = true, num_args = 1..)]
    data: Vec<PathBuf>,
    /// Comma-separated: `sgn` and `mlp3` (the shipped models), `sgn:MODEL_DIR`, `sgn-nc:DIR`, `sgn-ua:DIR`, `mlp3:DIR`, `cv`, `nearest`, `prior`, `prior:DIR`, `uniform`, `py:PATH.py:CLASS` (a Python class); `LABEL=sgn:DIR` names a model in reports. `prior` joins the list when not named (the skill columns are over it); the last column compares with `sgn` when listed, else with the first.
    #[arg(long, default_value = "cv,nearest")]
    predictors: String,
}

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let (examples, _) = sgn::load::load_examples(&args.data)?;
    let graphs: Vec<sgn::Graph> = examples.iter().map(|e| e.graph.clone()).collect();
    println!(
        "{} samples ({} interactive)",
        examples.len(),
        examples.iter().filter(|e| e.graph.nodes >= 2).count()
    );
    let specs = roster::with_prior(roster::PredictorSpec::parse_list(&args.predictors)?);
    let names: Vec<String> = specs.iter().map(|p| p.name().to_owned()).collect();
    let reference = bench::report::reference_of(None, &names).unwrap_or_default();
    // Per predictor: (interactive frames' sums, all frames' sums).
    let mut scored: Vec<(String, [bench::Sums; 2])> = Vec::new();
    for p in roster::load_all(&specs)? {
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
        let sums = [true, false].map(|interactive_only| {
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
            sums
        });
        scored.push((p.name().to_owned(), sums));
    }
    print_table(&scored, &reference);
    Ok(ExitCode::SUCCESS)
}

/// The scores as a Markdown table: each predictor's metrics, its accuracy gain and Brier
/// skill over `prior`, and its top-1 difference from the reference, on the same frames.
fn print_table(scored: &[(String, [bench::Sums; 2])], reference: &str) {
    let find = |name: &str, k: usize| scored.iter().find(|(n, _)| n == name).map(|(_, s)| &s[k]);
    println!(
        "| predictor | frames | top-1 | top-2 | NLL class | Brier | mixture NLL (true DIA) | accuracy gain over prior | Brier skill | top-1 − {reference} |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for (name, sums) in scored {
        for (k, label) in ["interactive", "all"].iter().enumerate() {
            let s = &sums[k];
            let m = |metric: Metric| s.metric(metric);
            let skill = |metric: Metric| {
                find(bench::report::PRIOR, k).map_or(f64::NAN, |prior| s.skill_over(prior, metric))
            };
            let against = find(reference, k).map_or(f64::NAN, |r| {
                m(Metric::Accuracy) - r.metric(Metric::Accuracy)
            });
            println!(
                "| {name} ({label}) | {} | {:.3} | {:.3} | {:.3} | {:.3} | {} | {:+.3} | {:+.3} | {:+.3} |",
                s.frames,
                m(Metric::Accuracy),
                m(Metric::Top2Accuracy),
                m(Metric::NllClass),
                m(Metric::Brier),
                // No mixture (prior, uniform, a Python predictor without one): n/a.
                if m(Metric::NllGmm).is_finite() {
                    format!("{:.2}", m(Metric::NllGmm))
                } else {
                    "n/a".to_owned()
                },
                skill(Metric::SkillAccuracy),
                skill(Metric::BrierSkill),
                against
            );
        }
    }
}
