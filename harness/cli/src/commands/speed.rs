//! `diabench speed --report FILE`: the speed table of a bench report (where the
//! in-the-loop time goes, per vehicle-step and against plain SUMO; per-step batch sizes).

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// A report.json written by `diabench bench`.
    #[arg(long)]
    report: PathBuf,
}

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let text = std::fs::read_to_string(&args.report)
        .with_context(|| format!("{}: cannot read", args.report.display()))?;
    let json: serde_json::Value = serde_json::from_str(&text)
        .with_context(|| format!("{}: not a report (bad JSON)", args.report.display()))?;
    let timing: BTreeMap<String, f64> = serde_json::from_value(json["timing"].clone())
        .with_context(|| format!("{}: no `timing` table of numbers", args.report.display()))?;
    anyhow::ensure!(
        timing.contains_key("vehicle_steps"),
        "{}: its timing has no vehicle_steps (written by an older diabench?)",
        args.report.display()
    );
    print!("{}", bench::speed::table(&timing));
    Ok(ExitCode::SUCCESS)
}
