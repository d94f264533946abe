//! `diabench check --report FILE --baseline FILE [--tolerance T]`: the CI regression gate.
//! Exit 0 when no metric of any baseline row got worse by more than the tolerance, 1 with
//! a readable list of what regressed.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use serde_json::Value;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The report to check (a `bench` or `report` run's report.json).
    #[arg(long)]
    report: PathBuf,
    /// The report it must not be worse than (e.g. scenarios/suites/ci.baseline.json).
    #[arg(long)]
    baseline: PathBuf,
    /// Allowed worsening: absolute for rates in [0, 1] (accuracy, Brier, ECE, coverage,
    /// flip rate), relative for the others (NLL, RMSE, anticipation).
    #[arg(long, default_value_t = 0.02)]
    tolerance: f64,
    /// Print the outcome as one JSON object instead of text (what `diabench.check` in
    /// Python reads): `comparable`, `differences`, `compared`, `regressions` (each `row`,
    /// `text` and `excess`, tolerances past the allowed worsening; null where a row is
    /// missing or a value broken), worst first. The exit code is the same.
    #[arg(long)]
    json: bool,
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

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(
        args.tolerance.is_finite() && args.tolerance >= 0.0,
        "--tolerance must be a non-negative number, got {}",
        args.tolerance
    );
    let report = load(&args.report)?;
    let baseline = load(&args.baseline)?;
    if args.json {
        return Ok(print_json(&report, &baseline, args.tolerance));
    }
    let differ = bench::gate::differences(&report, &baseline);
    if !differ.is_empty() {
        println!(
            "{} and {} come from different runs, so their rows do not pair:",
            args.report.display(),
            args.baseline.display()
        );
        for d in &differ {
            println!("  {d}");
        }
        return Ok(ExitCode::FAILURE);
    }
    let (compared, regressions) = bench::gate::gated(&report, &baseline, args.tolerance);
    if regressions.is_empty() {
        println!(
            "ok: {compared} metrics within tolerance of {}",
            args.baseline.display()
        );
        return Ok(ExitCode::SUCCESS);
    }
    let (worst, rows) = bench::gate::summary(&regressions);
    println!(
        "{} regression(s) in {rows} row(s) against {} ({compared} metrics compared); the worst:",
        regressions.len(),
        args.baseline.display()
    );
    for r in worst.iter().take(5) {
        println!("  {r}");
    }
    if regressions.len() > 5 {
        println!("all of them:");
        for r in &regressions {
            println!("  {r}");
        }
    }
    Ok(ExitCode::FAILURE)
}

/// `--json`: the gate's outcome as data, one object on stdout; exit 0 when comparable and
/// nothing regressed.
fn print_json(report: &Value, baseline: &Value, tolerance: f64) -> ExitCode {
    let differences: Vec<Value> = bench::gate::differing(report, baseline)
        .into_iter()
        .map(|(what, r, b)| serde_json::json!({"what": what, "report": r, "baseline": b}))
        .collect();
    let comparable = differences.is_empty();
    let (compared, regressions) = if comparable {
        bench::gate::gated(report, baseline, tolerance)
    } else {
        (0, Vec::new())
    };
    let (worst, _) = bench::gate::summary(&regressions);
    let listed: Vec<Value> = worst
        .iter()
        .map(|r| {
            // serde_json writes a non-finite f64 as null: ∞ (a missing row) reads as null.
            serde_json::json!({"row": r.row, "text": r.text, "excess": r.excess})
        })
        .collect();
    let ok = comparable && listed.is_empty();
    let out = serde_json::json!({
        "ok": ok,
        "comparable": comparable,
        "differences": differences,
        "tolerance": tolerance,
        "compared": compared,
        "regressions": listed,
    });
    println!("{out}");
    if ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}
