//! `diabench report --runs DIR… --out DIR`: one report from the finished runs of several
//! `bench` outputs — the shards of a suite (`bench --shard K/N`), or a run resumed
//! elsewhere (`campaign::report::merge`, which refuses parts of different runs).

use std::path::PathBuf;
use std::process::ExitCode;

use campaign::report::{merge, write_report};

use super::bench::exit_for;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// `bench` output folders (each with report-inputs.json and runs/).
    #[arg(long, required = true, num_args = 1..)]
    runs: Vec<PathBuf>,
    #[arg(long)]
    out: PathBuf,
}

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let merged = merge(&args.runs)?;
    let report = write_report(&args.out, &merged.inputs, &merged.runs)?;
    eprintln!(
        "{} runs from {} part(s) ({} failed) → {}",
        merged.runs.len(),
        args.runs.len(),
        report.failed_runs.len(),
        args.out.join("report.md").display()
    );
    Ok(exit_for(&report.failed_runs))
}
