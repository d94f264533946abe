//! `diabench check --report FILE --baseline FILE [--tolerance T]`: the CI regression gate.
//! Exit 0 when no metric of any baseline row got worse by more than the tolerance, 1 with
//! a readable list of what regressed.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use serde_json::Value;

#[derive(Debug, clap::Args)]
pub struct Args {
    #[arg(long)]
    report: PathBuf,
    #[arg(long)]
    baseline: PathBuf,
    /// Allowed worsening: absolute for rates in [0, 1] (accuracy, Brier, ECE, coverage,
    /// flip rate), relative for the others (NLL, RMSE, anticipation).
    #[arg(long, default_value_t = 0.02)]
    tolerance: f64,
}

/// Whether larger is better, and whether the metric is a rate (absolute tolerance).
fn direction(metric: &str) -> Option<(bool, bool)> {
    match metric {
        "accuracy" | "top2_accuracy" | "accuracy_all_frames" | "coverage_50" | "coverage_90" => {
            Some((true, true))
        }
        "anticipation_s" => Some((true, false)),
        "brier" | "ece" | "flip_rate" => Some((false, true)),
        "nll_class" | "nll_gmm" | "rmse_t" | "rmse_s1" | "rmse_s2" => Some((false, false)),
        _ => None, // spreads (std_*) are reported, not gated
    }
}

fn load(path: &PathBuf) -> anyhow::Result<Value> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read", path.display()))?;
    let json: Value = serde_json::from_str(&text)
        .with_context(|| format!("{}: not a report (bad JSON)", path.display()))?;
    anyhow::ensure!(
        json["results"].is_array(),
        "{}: not a report (no `results` list)",
        path.display()
    );
    Ok(json)
}

fn key(row: &Value) -> String {
    ["predictor", "family", "regulation", "horizon"]
        .map(|k| row[k].as_str().unwrap_or("?").to_owned())
        .join(" / ")
}

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let report = load(&args.report)?;
    let baseline = load(&args.baseline)?;
    let rows: Vec<&Value> = report["results"]
        .as_array()
        .map(|v| v.iter().collect())
        .unwrap_or_default();
    let mut regressions = Vec::new();
    let mut compared = 0;
    for base in baseline["results"].as_array().into_iter().flatten() {
        let k = key(base);
        let Some(now) = rows.iter().find(|r| key(r) == k) else {
            regressions.push(format!("{k}: row missing from the report"));
            continue;
        };
        for (metric, b) in base["metrics"].as_object().into_iter().flatten() {
            let Some((higher_better, rate)) = direction(metric) else {
                continue;
            };
            let (Some(bv), Some(nv)) = (
                b["value"].as_f64(),
                now["metrics"][metric]["value"].as_f64(),
            ) else {
                continue;
            };
            compared += 1;
            let allowed = if rate {
                args.tolerance
            } else {
                args.tolerance * bv.abs().max(1e-9)
            };
            let worse = if higher_better { bv - nv } else { nv - bv };
            if worse > allowed {
                regressions.push(format!(
                    "{k}: {metric} {bv:.4} → {nv:.4} ({}{:.4}, tolerance {allowed:.4})",
                    if higher_better { "−" } else { "+" },
                    worse
                ));
            }
        }
    }
    if regressions.is_empty() {
        println!(
            "ok: {compared} metrics within tolerance of {}",
            args.baseline.display()
        );
        Ok(ExitCode::SUCCESS)
    } else {
        println!(
            "{} regression(s) against {}:",
            regressions.len(),
            args.baseline.display()
        );
        for r in &regressions {
            println!("  {r}");
        }
        Ok(ExitCode::FAILURE)
    }
}
