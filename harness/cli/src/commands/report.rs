//! `diabench report --runs DIR… --out DIR`: one report from the finished runs of several
//! `bench` outputs — the shards of a suite (`bench --shard K/N`), or a run resumed
//! elsewhere. Parts of different suites, seeds, versions, predictor lists or recipes are
//! refused, naming the difference.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use bench::RunResult;

use super::bench::{REPORT_INPUTS, ReportInputs, exit_for, write_report};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// `bench` output folders (each with report-inputs.json and runs/).
    #[arg(long, required = true, num_args = 1..)]
    runs: Vec<PathBuf>,
    #[arg(long)]
    out: PathBuf,
}

fn read_inputs(dir: &Path) -> anyhow::Result<ReportInputs> {
    let path = dir.join(REPORT_INPUTS);
    let text = std::fs::read_to_string(&path).with_context(|| {
        format!(
            "{}: cannot read (not the output folder of a `diabench bench` run?)",
            path.display()
        )
    })?;
    serde_json::from_str(&text).with_context(|| format!("{}: not report inputs", path.display()))
}

/// What must be equal for two parts to make one report: (name, value as JSON).
fn identity(i: &ReportInputs) -> Vec<(&'static str, serde_json::Value)> {
    vec![
        ("suite", serde_json::json!(i.suite)),
        ("seed", serde_json::json!(i.seed)),
        ("versions", serde_json::json!(i.versions)),
        ("predictors", serde_json::json!(i.predictors)),
        ("comparison reference", serde_json::json!(i.reference)),
        ("transfer table", serde_json::json!(i.transfer)),
        ("extraction settings", i.config["extraction"].clone()),
        ("training recipe", i.config["training"].clone()),
        ("simulated seconds (--end)", i.config["end_s"].clone()),
        (
            "training samples",
            i.config["models"]["training_samples"].clone(),
        ),
        ("shard count", serde_json::json!(i.shard.map(|(_, n)| n))),
        ("min_runs", serde_json::json!(i.min_runs)),
    ]
}

/// Every finished result file under DIR/runs.
pub(crate) fn results_in(dir: &Path) -> anyhow::Result<Vec<RunResult>> {
    Ok(result_files_in(dir)?.into_iter().map(|(_, r)| r).collect())
}

/// Every finished result file under DIR/runs, with its path.
fn result_files_in(dir: &Path) -> anyhow::Result<Vec<(PathBuf, RunResult)>> {
    let mut out = Vec::new();
    let runs = dir.join("runs");
    let Ok(sets) = std::fs::read_dir(&runs) else {
        return Ok(out);
    };
    let mut files: Vec<PathBuf> = sets
        .filter_map(Result::ok)
        .flat_map(|set| std::fs::read_dir(set.path()).into_iter().flatten())
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .collect();
    files.sort();
    for file in files {
        let text = std::fs::read_to_string(&file)
            .with_context(|| format!("{}: cannot read", file.display()))?;
        let run: RunResult = serde_json::from_str(&text)
            .with_context(|| format!("{}: not a run result", file.display()))?;
        out.push((file, run));
    }
    Ok(out)
}

/// Refuses runs made differently: the runs of one family (the same predictor list)
/// must record the same predictors, models, settings and binary; runs of different
/// families the same settings and binary. The error names two such runs and what
/// differs.
fn check_same_making(runs: &[(PathBuf, RunResult)]) -> anyhow::Result<()> {
    let mut first_of_family: BTreeMap<(&str, bool), &(PathBuf, RunResult)> = BTreeMap::new();
    let mut first_any: Option<&(PathBuf, RunResult)> = None;
    for run in runs {
        let (path, r) = run;
        let group = first_of_family
            .entry((r.family.as_str(), r.reference))
            .or_insert(run);
        for (other, same_family) in [(Some(*group), true), (first_any, false)] {
            let Some((other_path, o)) = other else {
                continue;
            };
            let why = match (&r.provenance, &o.provenance) {
                (None, None) => None,
                (Some(_), None) | (None, Some(_)) => Some((
                    "record of what made them",
                    "one records none (written before diabench recorded it)".to_owned(),
                    "the other does".to_owned(),
                )),
                (Some(a), Some(b)) => a
                    .difference(b)
                    .filter(|(what, _, _)| same_family || !what.starts_with("predictors")),
            };
            if let Some((what, a, b)) = why {
                anyhow::bail!(
                    "{} and {} were made differently: their {what} differ ({a} against {b}); run the parts again with the same invocation (or `bench --resume`, which recomputes such runs)",
                    path.display(),
                    other_path.display()
                );
            }
        }
        first_any.get_or_insert(run);
    }
    Ok(())
}

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let mut parts = Vec::new();
    for dir in &args.runs {
        parts.push((dir, read_inputs(dir)?));
    }
    let (first_dir, first) = &parts[0];
    for (dir, inputs) in &parts[1..] {
        for ((what, a), (_, b)) in identity(first).into_iter().zip(identity(inputs)) {
            anyhow::ensure!(
                a == b,
                "{} and {} are parts of different runs: their {what} differ ({a} against {b})",
                first_dir.display(),
                dir.display()
            );
        }
    }
    // Each scene once (a scene run twice, e.g. resumed elsewhere, is the same result).
    let mut files: Vec<(PathBuf, RunResult)> = Vec::new();
    for (dir, _) in &parts {
        files.extend(result_files_in(dir)?);
    }
    check_same_making(&files)?;
    let mut runs: BTreeMap<(String, String), RunResult> = BTreeMap::new();
    for (_, r) in files {
        runs.entry((r.family.clone(), r.scene.clone())).or_insert(r);
    }
    let mut inputs = first.clone();
    let mut failed: Vec<bench::report::FailedRun> = parts
        .iter()
        .flat_map(|(_, i)| i.failed.iter().cloned())
        .filter(|f| {
            !runs.keys().any(|(_, scene)| {
                scene.ends_with(f.scene.as_str()) || f.scene.ends_with(scene.as_str())
            })
        })
        .collect();
    failed.sort();
    failed.dedup();
    inputs.failed = failed;
    inputs.shard = None;
    // Partial while a stopped part's unrun scenes are not run in another part.
    inputs.stopped = parts.iter().any(|(_, p)| p.stopped) && !inputs.failed.is_empty();
    // Each part's cache facts, summed.
    inputs.cache = BTreeMap::new();
    for (_, part) in &parts {
        for (kind, stats) in &part.cache {
            let sum = inputs.cache.entry(kind.clone()).or_default();
            sum.hits += stats.hits;
            sum.misses += stats.misses;
            sum.from_cache.extend(stats.from_cache.iter().cloned());
        }
    }
    for stats in inputs.cache.values_mut() {
        stats.from_cache.sort();
    }
    let runs: Vec<RunResult> = runs.into_values().collect();
    let report = write_report(&args.out, &inputs, &runs)?;
    eprintln!(
        "{} runs from {} part(s) ({} failed) → {}",
        runs.len(),
        parts.len(),
        report.failed_runs.len(),
        args.out.join("report.md").display()
    );
    Ok(exit_for(&report.failed_runs))
}
