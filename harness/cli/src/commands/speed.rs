//! `diabench speed --report FILE`: the speed table of a bench report (where the
//! in-the-loop time goes, per vehicle-step and against plain SUMO; per-step batch sizes).

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;

#[derive(Debug, clap::Args)]
#[group(required = true, multiple = false)]
pub struct Args {
    /// A report.json written by `diabench bench`.
    #[arg(long)]
    report: Option<PathBuf>,
    /// Or a folder with run results in `runs/SET/*.json` (`bench-scene` outputs, e.g.
    /// `make bench-harness`'s runs without predictors): the table of their summed timing.
    #[arg(long)]
    runs: Option<PathBuf>,
}

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    match (&args.report, &args.runs) {
        (Some(report), _) => of_report(report),
        (None, Some(dir)) => of_runs(dir),
        (None, None) => anyhow::bail!("give --report or --runs"),
    }
}

fn of_runs(dir: &std::path::Path) -> anyhow::Result<ExitCode> {
    let runs = campaign::report::results_in(dir)?;
    anyhow::ensure!(
        !runs.is_empty(),
        "{}: no run results in runs/SET/*.json",
        dir.display()
    );
    let refs: Vec<&bench::RunResult> = runs.iter().collect();
    println!("{} runs under {}:\n", runs.len(), dir.display());
    print!(
        "{}",
        bench::speed::table(&bench::report::summed_timing(&refs))
    );
    Ok(ExitCode::SUCCESS)
}

fn of_report(report: &std::path::Path) -> anyhow::Result<ExitCode> {
    let text = std::fs::read_to_string(report)
        .with_context(|| format!("{}: cannot read", report.display()))?;
    let json: serde_json::Value = serde_json::from_str(&text)
        .with_context(|| format!("{}: not a report (bad JSON)", report.display()))?;
    let timing: BTreeMap<String, f64> = serde_json::from_value(json["timing"].clone())
        .with_context(|| format!("{}: no `timing` table of numbers", report.display()))?;
    anyhow::ensure!(
        timing.contains_key("vehicle_steps"),
        "{}: its timing has no vehicle_steps (written by an older diabench?)",
        report.display()
    );
    print!("{}", bench::speed::table(&timing));
    Ok(ExitCode::SUCCESS)
}
