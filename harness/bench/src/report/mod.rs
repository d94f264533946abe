//! Aggregation over runs with seeded run-bootstrap CIs, paired comparisons, and the
//! report.json / report.md renderings.
//!
//! [`build_report`] makes a [`Report`]: the rows and comparisons of every cell
//! (`aggregate`) on the seeded resampling of `stats`; report.md is its sections in order
//! (`render`), their tables (`sections`) and the reading of them (`readings`).

use std::collections::{BTreeMap, BTreeSet};

use serde::Serialize;

use crate::domain::DomainShift;
use crate::metrics::RunResult;

mod aggregate;
mod html;
mod readings;
mod render;
mod sections;
mod stats;

pub(crate) use aggregate::cell_sums;
pub use aggregate::summed_timing;
pub(crate) use html::escape;
pub use html::html;
pub use stats::{RESAMPLES, Resampling};
pub(crate) use stats::{cell_key, percentile, resampled, total, with_interval};

use aggregate::{
    compared_pairs, family_comparisons, family_rows, macro_rows, regulation_effects, transfer_rows,
    with_no_predictor_timing,
};
use stats::seed_for;

/// The label of the position prior, the bar every skill score is measured against.
pub const PRIOR: &str = "prior";

/// The reference of a report's paired comparisons: the suite's `[report] reference`
/// when set, else the zero-shot `sgn` when it was scored, else the first predictor (in
/// `--predictors`, then `[[predictor]]` order). `run`, `bench`, `score` and `report` all
/// use this one rule.
pub fn reference_of(explicit: Option<&str>, predictors: &[String]) -> Option<String> {
    explicit
        .map(str::to_owned)
        .or_else(|| predictors.iter().find(|p| *p == "sgn").cloned())
        .or_else(|| predictors.first().cloned())
}

/// A run that ended early on a deadlock, and where.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DeadlockedRun {
    pub family: String,
    pub scene: String,
    #[serde(flatten)]
    pub deadlock: crate::metrics::Deadlock,
}

/// A scene whose run has no result, and why (the worker's error, whole).
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Serialize, serde::Deserialize)]
pub struct FailedRun {
    pub scene: String,
    pub reason: String,
}

#[derive(Debug, Clone, Serialize)]
pub struct MetricValue {
    pub value: f64,
    /// The 95 % run-bootstrap interval; `None` (null) where the cell rests on fewer runs
    /// than the suite's `min_runs`: a bootstrap over so few runs says nothing.
    pub ci: Option<[f64; 2]>,
}

#[derive(Debug, Clone, Default, Serialize)]
pub struct Counts {
    pub runs: u64,
    pub events: u64,
    pub frames: u64,
    pub dropped_frames: u64,
    pub collisions: u64,
    pub teleports: u64,
}

#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub predictor: String,
    pub family: String,
    pub regulation: String,
    pub horizon: String,
    pub counts: Counts,
    /// Over interactive frames (≥ 2 candidates), except `accuracy_all_frames`.
    pub metrics: BTreeMap<String, MetricValue>,
    /// Reliability diagram (rows over all regulations and horizons): per confidence bin
    /// with frames, (mean confidence, accuracy, frames).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub reliability: Vec<[f64; 3]>,
    /// Rows over all horizons: the share of interactive frames whose top-1 DIA is the
    /// ego's own front gap (node 0), and the share whose true DIA is.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub own_gap: Option<OwnGap>,
}

/// How often a predictor picks the ego's own front gap, against how often it is right.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct OwnGap {
    pub top1_share: f64,
    pub truth_share: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    pub family: String,
    pub metric: String,
    pub a: String,
    pub b: String,
    /// a − b, with a paired run-bootstrap interval.
    pub difference: MetricValue,
    /// The smallest |a − b| this many runs would detect at 80 % power (two-sided 5 %
    /// test): (z₀.₉₇₅ + z₀.₈) times the paired bootstrap's standard error; `None` below
    /// `min_runs`.
    pub minimum_detectable: Option<f64>,
}

/// The paper's transfer table: a zero-shot model against the conventional (in-domain)
/// model of the same family, on the same runs.
#[derive(Debug, Clone, Serialize)]
pub struct TransferRow {
    pub family: String,
    pub metric: String,
    pub zero_shot: MetricValue,
    pub in_domain: MetricValue,
    /// zero-shot − in-domain, with a paired run-bootstrap interval.
    pub gap: MetricValue,
}

/// How much a predictor's score moves when only the rule changes: `regulation` minus
/// `against` (the family's first regulation) over scene pairs that share their layout
/// and demand, with a paired run bootstrap over the pairs.
#[derive(Debug, Clone, Serialize)]
pub struct RegulationEffect {
    pub family: String,
    pub predictor: String,
    pub regulation: String,
    pub against: String,
    pub metric: String,
    pub pairs: usize,
    pub difference: MetricValue,
}

/// Which predictor is the zero-shot model and which the in-domain one.
#[derive(Debug, Clone, Copy)]
pub struct TransferPair<'a> {
    pub zero_shot: &'a str,
    pub in_domain: &'a str,
}

#[derive(Debug, Clone, Serialize)]
pub struct Report {
    pub suite: String,
    pub seed: u64,
    /// The predictor the paired comparisons are measured against ([`reference_of`]).
    pub reference: Option<String>,
    /// Stopped by a signal before every scene ran: a partial report (the runs not run
    /// are among `failed_runs`).
    pub stopped: bool,
    /// Cells resting on fewer runs carry no interval.
    pub min_runs: usize,
    pub versions: BTreeMap<String, String>,
    pub config: serde_json::Value,
    pub results: Vec<Row>,
    pub comparisons: Vec<Comparison>,
    pub transfer: Vec<TransferRow>,
    /// Per family and predictor, each regulation against the family's first on the same
    /// layouts and demand (paired scenes).
    pub regulation_effects: Vec<RegulationEffect>,
    /// How far each test family's inputs are from the training family's (null without
    /// training-family reference runs).
    pub domain_shift: Option<DomainShift>,
    pub failed_runs: Vec<FailedRun>,
    /// Runs that ended early on a deadlock (vehicles remained, none moved for the
    /// standstill limit): scored up to then, listed so no number hides it.
    pub deadlocked_runs: Vec<DeadlockedRun>,
    /// Artefacts by kind: hits, misses and which came from the content-addressed cache
    /// (a fact of the run, like timing; null where no cache was asked).
    pub cache: serde_json::Value,
    pub timing: BTreeMap<String, f64>,
}

/// What a report says about its run besides the scores.
#[derive(Debug, Clone)]
pub struct ReportContext<'a> {
    pub suite: &'a str,
    /// Seeds the bootstrap (and names the suite's seed).
    pub seed: u64,
    /// Cells with fewer runs get no interval (`ci: null`, "—" in report.md).
    pub min_runs: usize,
    /// Per family, its regulations in the suite's order: the first is what the
    /// regulation effect compares against (alphabetical where a family is missing).
    pub regulation_order: BTreeMap<String, Vec<String>>,
    /// What the run took from the cache (reported, not part of the results).
    pub cache: serde_json::Value,
    pub versions: BTreeMap<String, String>,
    pub config: serde_json::Value,
    pub failed: Vec<FailedRun>,
    /// The reference of the paired comparisons, resolved by [`reference_of`].
    pub reference: Option<String>,
    /// The run was stopped before every scene ran: the report is partial.
    pub stopped: bool,
    /// When set, the transfer table compares these two predictors.
    pub transfer: Option<TransferPair<'a>>,
}

/// Builds every row: predictor × family × regulation (+ all) × horizon (+ all), plus
/// `all` (micro) and `macro` family rows, and SGN-vs-baseline comparisons.
pub fn build_report(ctx: ReportContext<'_>, runs: &[RunResult], predictors: &[String]) -> Report {
    let ReportContext {
        suite,
        seed,
        min_runs,
        regulation_order,
        cache,
        versions,
        config,
        failed,
        reference,
        stopped,
        transfer: transfer_pair,
    } = ctx;
    let plan = Resampling { seed, min_runs };
    // Reference runs (the training family's scenes, run without predictors) feed the
    // domain shift only; every score comes from the test runs.
    let (references, tested): (Vec<&RunResult>, Vec<&RunResult>) =
        runs.iter().partition(|r| r.reference);
    let runs = &tested[..];
    let families: BTreeSet<&str> = runs.iter().map(|r| r.family.as_str()).collect();
    let mut results = Vec::new();
    let mut comparisons = Vec::new();
    let pairs = compared_pairs(predictors, reference.as_deref());
    for family in families.iter().copied().chain(["all"]) {
        let fam_runs: Vec<&RunResult> = runs
            .iter()
            .copied()
            .filter(|r| family == "all" || r.family == family)
            .collect();
        results.extend(family_rows(family, &fam_runs, predictors, plan));
        comparisons.extend(family_comparisons(family, &fam_runs, &pairs, plan));
    }
    let transfer = transfer_pair.map_or_else(Vec::new, |pair| {
        transfer_rows(runs, &families, &results, pair, plan)
    });
    let regulation_effects = families
        .iter()
        .flat_map(|family| {
            let order = regulation_order.get(*family).cloned().unwrap_or_default();
            regulation_effects(family, runs, &order, predictors, plan)
        })
        .collect();
    let domain_shift =
        crate::domain::domain_shift(&references, &tested, &transfer, |key| seed_for(seed, key));
    let macros = macro_rows(&results, predictors);
    results.extend(macros);
    Report {
        suite: suite.to_owned(),
        seed,
        reference,
        stopped,
        min_runs,
        versions,
        config,
        results,
        comparisons,
        transfer,
        regulation_effects,
        domain_shift,
        failed_runs: failed,
        deadlocked_runs: runs
            .iter()
            .chain(&references)
            .filter_map(|r| {
                Some(DeadlockedRun {
                    family: r.family.clone(),
                    scene: r.scene.clone(),
                    deadlock: r.deadlock.clone()?,
                })
            })
            .collect(),
        cache,
        timing: with_no_predictor_timing(summed_timing(runs), &references),
    }
}

#[cfg(test)]
mod tests;
