//! What a campaign's report is built from, and how the parts of one merge: the
//! [`ReportInputs`] every `bench` run leaves beside runs/ (OUT/report-inputs.json), the
//! planned runs' results ([`collect_runs`]), the report's files ([`write_report`]), and
//! the merge of shards or of a run resumed elsewhere ([`merge`], `diabench report`).
//! Parts of different suites, seeds, versions, predictor lists or recipes are refused,
//! naming the difference.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::Context;
use bench::RunResult;
use bench::report::FailedRun;

use crate::plan::IN_DOMAIN;
use crate::store::KindStats;

/// What a report is built from besides the run results: written by every `bench` run
/// (OUT/report-inputs.json), read back by `diabench report` to merge shards.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ReportInputs {
    pub suite: String,
    pub seed: u64,
    pub versions: BTreeMap<String, String>,
    pub config: serde_json::Value,
    pub predictors: Vec<String>,
    /// The transfer table compares `sgn` with the in-domain models.
    pub transfer: bool,
    /// Scenes of this run's part whose result is missing, with why.
    pub failed: Vec<FailedRun>,
    /// The paired comparisons' reference (`bench::report::reference_of`).
    #[serde(default)]
    pub reference: Option<String>,
    /// The run was stopped by a signal before every scene ran: the report is partial.
    #[serde(default)]
    pub stopped: bool,
    /// `K/N` for a shard, absent for a whole run.
    #[serde(default)]
    pub shard: Option<(usize, usize)>,
    /// The suite's `[report] min_runs`.
    pub min_runs: usize,
    /// Per test set, its regulations in the suite's order (the regulation effect's
    /// reference is the first).
    #[serde(default)]
    pub regulation_order: BTreeMap<String, Vec<String>>,
    /// What came from the content-addressed cache, by kind (a fact of this run, like
    /// timing).
    #[serde(default)]
    pub cache: BTreeMap<String, KindStats>,
}

/// The file `bench` leaves beside runs/ for `diabench report`.
pub const REPORT_INPUTS: &str = "report-inputs.json";

impl ReportInputs {
    /// DIR/report-inputs.json.
    pub fn read(dir: &Path) -> anyhow::Result<Self> {
        let path = dir.join(REPORT_INPUTS);
        let text = std::fs::read_to_string(&path).with_context(|| {
            format!(
                "{}: cannot read (not the output folder of a `diabench bench` run?)",
                path.display()
            )
        })?;
        serde_json::from_str(&text)
            .with_context(|| format!("{}: not report inputs", path.display()))
    }

    /// What must be equal for two parts to make one report: (name, value as JSON).
    fn identity(&self) -> Vec<(&'static str, serde_json::Value)> {
        vec![
            ("suite", serde_json::json!(self.suite)),
            ("seed", serde_json::json!(self.seed)),
            ("versions", serde_json::json!(self.versions)),
            ("predictors", serde_json::json!(self.predictors)),
            ("comparison reference", serde_json::json!(self.reference)),
            ("transfer table", serde_json::json!(self.transfer)),
            ("extraction settings", self.config["extraction"].clone()),
            ("training recipe", self.config["training"].clone()),
            ("simulated seconds (--end)", self.config["end_s"].clone()),
            (
                "training samples",
                self.config["models"]["training_samples"].clone(),
            ),
            ("shard count", serde_json::json!(self.shard.map(|(_, n)| n))),
            ("min_runs", serde_json::json!(self.min_runs)),
        ]
    }
}

/// Builds and writes report.json, report.md, report.html, results.csv and plots/ into `out`.
pub fn write_report(
    out: &Path,
    inputs: &ReportInputs,
    runs: &[RunResult],
) -> anyhow::Result<bench::Report> {
    let report = bench::build_report(
        bench::ReportContext {
            suite: &inputs.suite,
            seed: inputs.seed,
            min_runs: inputs.min_runs,
            regulation_order: inputs.regulation_order.clone(),
            cache: serde_json::to_value(&inputs.cache)?,
            versions: inputs.versions.clone(),
            config: inputs.config.clone(),
            failed: inputs.failed.clone(),
            reference: inputs.reference.clone(),
            stopped: inputs.stopped,
            transfer: inputs.transfer.then_some(bench::TransferPair {
                zero_shot: "sgn",
                in_domain: IN_DOMAIN,
            }),
        },
        runs,
        &inputs.predictors,
    );
    let write = |name: &Path, bytes: &[u8]| sim_api::fs::write_atomic(&out.join(name), bytes);
    write(
        "report.json".as_ref(),
        serde_json::to_string_pretty(&report)?.as_bytes(),
    )?;
    write("report.md".as_ref(), report.markdown().as_bytes())?;
    write("results.csv".as_ref(), &report.to_csv()?)?;
    let plots: Vec<(String, String)> = bench::plots::plots(&report)
        .into_iter()
        .chain(bench::plots::example_plots(runs))
        .collect();
    write(
        "report.html".as_ref(),
        bench::report::html(&report, runs, &inputs.predictors, &plots).as_bytes(),
    )?;
    for (name, svg) in &plots {
        write(&Path::new("plots").join(name), svg.as_bytes())?;
    }
    Ok(report)
}

/// The planned runs' results, and the runs without one with why (their task's failure,
/// a stop, or the result file's own fault); results sorted by (set, scene), so a
/// report does not depend on the order runs finished in.
pub fn collect_runs(
    planned: &[crate::plan::PlannedRun],
    outcome: &crate::Outcome,
) -> (Vec<RunResult>, Vec<FailedRun>) {
    let mut runs = Vec::new();
    let mut failed_runs: Vec<FailedRun> = Vec::new();
    for run in planned {
        match read_run(&run.result) {
            Ok(r) => runs.push(r),
            Err(unreadable) => failed_runs.push(FailedRun {
                reason: match outcome.failed.get(&run.result) {
                    Some(f) => f.reason.clone(),
                    None if outcome.stopped => {
                        "not run: bench was stopped by a signal (`--resume` runs it)".into()
                    }
                    None => unreadable,
                },
                scene: run.scene.clone(),
            }),
        }
    }
    failed_runs.sort();
    failed_runs.dedup();
    runs.sort_by(|a, b| {
        (a.family.as_str(), a.scene.as_str()).cmp(&(b.family.as_str(), b.scene.as_str()))
    });
    (runs, failed_runs)
}

/// A run's result file, or why there is none.
fn read_run(path: &Path) -> Result<RunResult, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("{}: no result ({e})", path.display()))?;
    serde_json::from_str(&text).map_err(|e| format!("{}: not a run result ({e})", path.display()))
}

/// Every finished result file under DIR/runs.
pub fn results_in(dir: &Path) -> anyhow::Result<Vec<RunResult>> {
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

/// The parts of one run merged: one set of inputs and each scene's result once.
#[derive(Debug)]
pub struct Merged {
    pub inputs: ReportInputs,
    pub runs: Vec<RunResult>,
}

/// Merges the `bench` output folders `dirs` (at least one): their inputs must agree
/// ([`ReportInputs`]' identity), their runs must have been made the same way; a scene
/// run in two parts counts once; failures another part ran are dropped; the cache
/// facts are summed.
pub fn merge(dirs: &[PathBuf]) -> anyhow::Result<Merged> {
    let mut parts = Vec::new();
    for dir in dirs {
        parts.push((dir, ReportInputs::read(dir)?));
    }
    let (first_dir, first) = parts.first().context("no parts to merge")?;
    for (dir, inputs) in &parts[1..] {
        for ((what, a), (_, b)) in first.identity().into_iter().zip(inputs.identity()) {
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
    let mut failed: Vec<FailedRun> = parts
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
    inputs.cache = summed_cache(parts.iter().map(|(_, p)| p));
    Ok(Merged {
        inputs,
        runs: runs.into_values().collect(),
    })
}

/// Each part's cache facts, summed.
fn summed_cache<'a>(parts: impl Iterator<Item = &'a ReportInputs>) -> BTreeMap<String, KindStats> {
    let mut cache: BTreeMap<String, KindStats> = BTreeMap::new();
    for part in parts {
        for (kind, stats) in &part.cache {
            let sum = cache.entry(kind.clone()).or_default();
            sum.hits += stats.hits;
            sum.misses += stats.misses;
            sum.from_cache.extend(stats.from_cache.iter().cloned());
        }
    }
    for stats in cache.values_mut() {
        stats.from_cache.sort();
    }
    cache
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
