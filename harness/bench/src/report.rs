//! Aggregation over runs with seeded run-bootstrap CIs, paired comparisons, and the
//! report.json / report.md renderings.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::domain::DomainShift;
use crate::metric::Metric;
use crate::metrics::{RunResult, Sums};

/// Bootstrap resamples per interval.
pub const RESAMPLES: usize = 1000;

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

fn cell_sums(
    run: &RunResult,
    predictor: &str,
    regulation: &str,
    horizon: &str,
    interactive: Option<bool>,
) -> Sums {
    let mut s = Sums::default();
    for (cell, sums) in &run.cells {
        if cell.predictor == predictor
            && (regulation == "all" || cell.regulation == regulation)
            && (horizon == "all" || cell.horizon == horizon)
            && interactive.is_none_or(|i| cell.interactive == i)
        {
            s.merge(sums);
        }
    }
    s
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((sorted.len() as f64 - 1.0) * q).round() as usize]
}

fn seed_for(base: u64, key: &str) -> u64 {
    sim_api::Fnv1a::from_state(base ^ 0x9e37_79b9_7f4a_7c15)
        .write(key.as_bytes())
        .finish()
}

fn total(runs: &[Sums], picks: impl Iterator<Item = usize>) -> Sums {
    let mut s = Sums::default();
    for k in picks {
        s.merge(&runs[k]);
    }
    s
}

/// How intervals are drawn: the seed of every resample, and the fewest runs a cell needs
/// for an interval (a suite setting, `[report] min_runs`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Resampling {
    pub seed: u64,
    pub min_runs: usize,
}

/// z₀.₉₇₅ + z₀.₈: a two-sided 5 % test detects a true difference of this many standard
/// errors 80 % of the time.
const POWER_80_Z: f64 = 1.959_964 + 0.841_621;

/// The run indices of every resample of one cell: `RESAMPLES` draws of `n` runs with
/// replacement, seeded by the suite seed and the cell's key alone — (family, regulation,
/// horizon), never the predictor or the metric — so every predictor, every metric and
/// every paired comparison of the cell resamples the same runs, and identical per-run
/// values get identical intervals. None below `min_runs`.
fn resamples(n: usize, plan: Resampling, cell: &str) -> Option<Vec<Vec<usize>>> {
    if n < plan.min_runs.max(2) {
        return None;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed_for(plan.seed, cell));
    Some(
        (0..RESAMPLES)
            .map(|_| (0..n).map(|_| rng.random_range(0..n)).collect())
            .collect(),
    )
}

/// Each of `stats` over all `n` runs, and its values over the cell's resamples (sorted,
/// the undefined ones left out) — none below `min_runs` or for an undefined value.
fn resampled(
    n: usize,
    plan: Resampling,
    cell: &str,
    stats: impl Fn(&[usize]) -> Vec<f64>,
) -> Vec<(f64, Option<Vec<f64>>)> {
    let values = stats(&(0..n).collect::<Vec<_>>());
    let Some(picks) = resamples(n, plan, cell) else {
        return values.into_iter().map(|v| (v, None)).collect();
    };
    let mut draws: Vec<Vec<f64>> = vec![Vec::with_capacity(RESAMPLES); values.len()];
    for pick in &picks {
        for (column, v) in draws.iter_mut().zip(stats(pick)) {
            if v.is_finite() {
                column.push(v);
            }
        }
    }
    values
        .into_iter()
        .zip(draws)
        .map(|(value, mut column)| {
            if !value.is_finite() {
                return (value, None);
            }
            column.sort_by(f64::total_cmp);
            (value, Some(column))
        })
        .collect()
}

/// The value and the 95 % percentile interval of resampled draws.
fn with_interval((value, draws): (f64, Option<Vec<f64>>)) -> MetricValue {
    MetricValue {
        value,
        ci: draws
            .filter(|d| !d.is_empty())
            .map(|d| [percentile(&d, 0.025), percentile(&d, 0.975)]),
    }
}

/// Paired bootstrap of metric(a) − metric(b) over the cell's resampled runs, and the
/// minimum detectable difference at 80 % power from its standard error.
fn paired(
    a: &[Sums],
    b: &[Sums],
    metric: Metric,
    plan: Resampling,
    cell: &str,
) -> (MetricValue, Option<f64>) {
    let mut out = resampled(a.len(), plan, cell, |ix| {
        vec![
            total(a, ix.iter().copied()).metric(metric)
                - total(b, ix.iter().copied()).metric(metric),
        ]
    });
    let (value, draws) = out.swap_remove(0);
    let mde = draws
        .as_deref()
        .filter(|d| d.len() >= 2)
        .map(|d| POWER_80_Z * standard_deviation(d));
    (with_interval((value, draws)), mde)
}

/// The bootstrap key of a (family, regulation, horizon) cell.
fn cell_key(family: &str, regulation: &str, horizon: &str) -> String {
    format!("{family}|{regulation}|{horizon}")
}

fn standard_deviation(values: &[f64]) -> f64 {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
}

fn counts(runs: &[&RunResult], regulation: &str, frames: u64) -> Counts {
    let chosen: Vec<&&RunResult> = runs
        .iter()
        .filter(|r| regulation == "all" || r.regulation == regulation)
        .collect();
    Counts {
        runs: chosen.len() as u64,
        events: chosen.iter().map(|r| r.events).sum(),
        frames,
        dropped_frames: chosen.iter().map(|r| r.dropped_frames).sum(),
        collisions: chosen.iter().map(|r| r.collisions).sum(),
        teleports: chosen.iter().map(|r| r.teleports).sum(),
    }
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

/// Adds `no_predictors.<key>`: the stages of the runs without predictors (the reference
/// runs) summed apart, where the harness is measured alone — in the test runs, the
/// predictors' per-step work also slows SUMO's step by evicting its data from the caches.
fn with_no_predictor_timing(
    mut timing: BTreeMap<String, f64>,
    references: &[&RunResult],
) -> BTreeMap<String, f64> {
    if references.is_empty() {
        return timing;
    }
    let alone = summed_timing(references);
    for key in NO_PREDICTOR_KEYS {
        if let Some(v) = alone.get(key) {
            timing.insert(format!("no_predictors.{key}"), *v);
        }
    }
    timing.insert("no_predictors.runs".into(), references.len() as f64);
    timing
}

/// The stages [`with_no_predictor_timing`] keeps.
const NO_PREDICTOR_KEYS: [&str; 6] = [
    "sumo_step_s",
    "state_read_s",
    "extraction_s",
    "plain_sumo_wall_s",
    "vehicle_steps",
    "wall_s",
];

/// Every (predictor, regulation, horizon) row of one family ("all" included) that has
/// frames, in report order.
fn family_rows(
    family: &str,
    fam_runs: &[&RunResult],
    predictors: &[String],
    plan: Resampling,
) -> Vec<Row> {
    use rayon::prelude::*;
    let regulations: BTreeSet<&str> = fam_runs.iter().map(|r| r.regulation.as_str()).collect();
    let mut cells = Vec::new();
    for predictor in predictors {
        for regulation in std::iter::once("all").chain(regulations.iter().copied()) {
            for horizon in std::iter::once("all").chain(crate::metrics::HORIZON_BINS) {
                cells.push(Cell {
                    predictor,
                    family,
                    regulation,
                    horizon,
                });
            }
        }
    }
    // Rows in parallel (the bootstraps are most of a large report's time); each row's
    // resampling is seeded by its cell's key and the collect keeps the order, so the
    // report does not depend on the thread count.
    let prior = predictors
        .iter()
        .find(|p| p.as_str() == PRIOR)
        .map(String::as_str);
    cells
        .into_par_iter()
        .filter_map(|cell| cell_row(cell, fam_runs, prior, plan))
        .collect()
}

/// Which slice of the runs a row describes.
#[derive(Debug, Clone, Copy)]
struct Cell<'a> {
    predictor: &'a str,
    family: &'a str,
    regulation: &'a str,
    horizon: &'a str,
}

/// One row: every metric with its run-bootstrap interval, the skill scores over `prior`
/// (when it was scored) with paired intervals on the same resamples, plus the
/// reliability diagram and own-gap shares where the cell spans all regulations /
/// horizons; `None` without frames.
fn cell_row(
    cell: Cell<'_>,
    fam_runs: &[&RunResult],
    prior: Option<&str>,
    plan: Resampling,
) -> Option<Row> {
    let Cell {
        predictor,
        family,
        regulation,
        horizon,
    } = cell;
    let in_cell = |predictor: &str, interactive: Option<bool>| -> Vec<Sums> {
        fam_runs
            .iter()
            .filter(|r| regulation == "all" || r.regulation == regulation)
            .map(|r| cell_sums(r, predictor, regulation, horizon, interactive))
            .collect()
    };
    let per_run = in_cell(predictor, Some(true));
    let frames: u64 = per_run.iter().map(|s| s.frames).sum();
    if frames == 0 {
        return None;
    }
    let all_frames = in_cell(predictor, None);
    let prior_runs = prior.map(|p| in_cell(p, Some(true)));
    let stats = |ix: &[usize]| -> Vec<f64> {
        let own = total(&per_run, ix.iter().copied());
        let mut values: Vec<f64> = Metric::PER_CELL.iter().map(|&m| own.metric(m)).collect();
        values.push(total(&all_frames, ix.iter().copied()).metric(Metric::AccuracyAllFrames));
        if let Some(prior_runs) = &prior_runs {
            let base = total(prior_runs, ix.iter().copied());
            values.extend(Metric::SKILL.iter().map(|&m| own.skill_over(&base, m)));
        }
        values
    };
    let names = Metric::PER_CELL
        .iter()
        .chain([&Metric::AccuracyAllFrames])
        .chain(
            prior_runs
                .is_some()
                .then_some(&Metric::SKILL)
                .into_iter()
                .flatten(),
        );
    let metrics: BTreeMap<String, MetricValue> = names
        .zip(resampled(
            per_run.len(),
            plan,
            &cell_key(family, regulation, horizon),
            stats,
        ))
        .map(|(m, drawn)| (m.name().to_owned(), with_interval(drawn)))
        .collect();
    let pooled = total(&per_run, 0..per_run.len());
    let reliability = if regulation == "all" && horizon == "all" {
        pooled
            .ece
            .iter()
            .filter(|b| b.0 > 0.0)
            .map(|(n, conf, ok)| [conf / n, ok / n, *n])
            .collect()
    } else {
        Vec::new()
    };
    let own_gap = (horizon == "all").then(|| OwnGap {
        top1_share: pooled.top1_own_gap / frames as f64,
        truth_share: pooled.truth_own_gap / frames as f64,
    });
    Some(Row {
        predictor: predictor.to_owned(),
        family: family.to_owned(),
        regulation: regulation.to_owned(),
        horizon: horizon.to_owned(),
        counts: counts(fam_runs, regulation, frames),
        metrics,
        reliability,
        own_gap,
    })
}

/// The pairs a report compares: the reference against every other predictor, then every
/// other predictor against `prior` (a − b; the reference against the prior once).
fn compared_pairs<'a>(
    predictors: &'a [String],
    reference: Option<&'a str>,
) -> Vec<(&'a str, &'a str)> {
    let mut pairs = Vec::new();
    if let Some(reference) = reference {
        pairs.extend(
            predictors
                .iter()
                .filter(|p| p.as_str() != reference)
                .map(|p| (reference, p.as_str())),
        );
    }
    if predictors.iter().any(|p| p == PRIOR) {
        pairs.extend(
            predictors
                .iter()
                .map(String::as_str)
                .filter(|&p| p != PRIOR && Some(p) != reference)
                .map(|p| (p, PRIOR)),
        );
    }
    pairs
}

/// Paired comparisons on one family's runs ([`compared_pairs`]), each over the family's
/// resamples.
fn family_comparisons(
    family: &str,
    fam_runs: &[&RunResult],
    pairs: &[(&str, &str)],
    plan: Resampling,
) -> Vec<Comparison> {
    let sums = |predictor: &str| -> Vec<Sums> {
        fam_runs
            .iter()
            .map(|r| cell_sums(r, predictor, "all", "all", Some(true)))
            .collect()
    };
    let mut out = Vec::new();
    for &(a_name, b_name) in pairs {
        let (a, b) = (sums(a_name), sums(b_name));
        for metric in [Metric::Accuracy, Metric::NllClass] {
            let (difference, minimum_detectable) =
                paired(&a, &b, metric, plan, &cell_key(family, "all", "all"));
            out.push(Comparison {
                family: family.to_owned(),
                metric: metric.name().into(),
                a: a_name.to_owned(),
                b: b_name.to_owned(),
                difference,
                minimum_detectable,
            });
        }
    }
    out
}

/// Macro average over families (each family weighs the same), all regulations and
/// horizons: the mean of the family values and of their intervals' ends (a
/// conservative, not a resampled, band).
fn macro_rows(results: &[Row], predictors: &[String]) -> Vec<Row> {
    let mut out = Vec::new();
    for predictor in predictors {
        let rows: Vec<&Row> = results
            .iter()
            .filter(|r| {
                &r.predictor == predictor
                    && r.family != "all"
                    && r.regulation == "all"
                    && r.horizon == "all"
            })
            .collect();
        if rows.is_empty() {
            continue;
        }
        let mean_of = |name: &str, part: &dyn Fn(&MetricValue) -> f64| {
            let v: Vec<f64> = rows
                .iter()
                .filter_map(|r| r.metrics.get(name))
                .map(part)
                .filter(|v| v.is_finite())
                .collect();
            if v.is_empty() {
                f64::NAN
            } else {
                v.iter().sum::<f64>() / v.len() as f64
            }
        };
        let metrics = Metric::ALL
            .map(Metric::name)
            .into_iter()
            .map(|name| {
                // An interval only when every family has one.
                let every_family_has_one = rows
                    .iter()
                    .filter_map(|r| r.metrics.get(name))
                    .all(|m| m.ci.is_some() || !m.value.is_finite());
                let end = |k: usize| mean_of(name, &|m| m.ci.map_or(f64::NAN, |c| c[k]));
                let value = MetricValue {
                    value: mean_of(name, &|m| m.value),
                    ci: every_family_has_one
                        .then(|| [end(0), end(1)])
                        .filter(|c| c.iter().all(|v| v.is_finite())),
                };
                (name.to_owned(), value)
            })
            .collect();
        let mut c = Counts::default();
        for r in &rows {
            c.runs += r.counts.runs;
            c.events += r.counts.events;
            c.frames += r.counts.frames;
            c.dropped_frames += r.counts.dropped_frames;
            c.collisions += r.counts.collisions;
            c.teleports += r.counts.teleports;
        }
        out.push(Row {
            predictor: predictor.clone(),
            family: "macro".into(),
            regulation: "all".into(),
            horizon: "all".into(),
            counts: c,
            metrics,
            reliability: Vec::new(),
            own_gap: None,
        });
    }
    out
}

/// Stage seconds summed over runs; percentiles (which do not add) averaged; and the
/// in-the-loop ratio to plain SUMO and the real-time factor.
pub fn summed_timing(runs: &[&RunResult]) -> BTreeMap<String, f64> {
    let mut timing = BTreeMap::new();
    for r in runs {
        for (k, v) in &r.timing {
            *timing.entry(k.clone()).or_insert(0.0) += v;
        }
    }
    let n = runs.len().max(1) as f64;
    for k in ["step_p50_ms", "step_p99_ms"] {
        if let Some(v) = timing.get_mut(k) {
            *v /= n;
        }
    }
    if let (Some(wall), Some(plain)) = (
        timing.get("wall_s").copied(),
        timing.get("plain_sumo_wall_s").copied(),
    ) && plain > 0.0
    {
        timing.insert("ratio_to_plain_sumo".into(), wall / plain);
    }
    if let (Some(sim), Some(wall)) = (
        timing.get("simulated_s").copied(),
        timing.get("wall_s").copied(),
    ) && wall > 0.0
    {
        timing.insert("real_time_factor".into(), sim / wall);
    }
    // Each stage per vehicle-step (µs): the figures the speed targets are stated in.
    if let Some(vs) = timing.get("vehicle_steps").copied().filter(|&v| v > 0.0) {
        let stages: Vec<(String, f64)> = timing
            .iter()
            .filter(|(k, _)| {
                k.ends_with("_s") && !k.contains('.') && k.as_str() != "simulated_s"
                    || k.starts_with("prediction_s.")
            })
            .map(|(k, v)| (k.clone(), *v))
            .collect();
        for (k, v) in stages {
            let stage = k.replace("_s.", ".").trim_end_matches("_s").to_owned();
            timing.insert(format!("us_per_vehicle_step.{stage}"), v * 1e6 / vs);
        }
    }
    timing
}

/// The regulation effect of one family: each regulation against the first (in `order`,
/// else alphabetically), per predictor, over the scene pairs with equal layout seeds.
fn regulation_effects(
    family: &str,
    runs: &[&RunResult],
    order: &[String],
    predictors: &[String],
    plan: Resampling,
) -> Vec<RegulationEffect> {
    let fam_runs: Vec<&RunResult> = runs
        .iter()
        .copied()
        .filter(|r| r.family == family)
        .collect();
    let mut regulations: Vec<&str> = order.iter().map(String::as_str).collect();
    let present: BTreeSet<&str> = fam_runs.iter().map(|r| r.regulation.as_str()).collect();
    regulations.retain(|r| present.contains(r));
    regulations.extend(present.iter().filter(|r| !order.iter().any(|o| o == *r)));
    let Some((&against, others)) = regulations.split_first() else {
        return Vec::new();
    };
    let by_seed = |regulation: &str| -> BTreeMap<u64, &RunResult> {
        fam_runs
            .iter()
            .filter(|r| r.regulation == regulation)
            .filter_map(|r| r.layout_seed.map(|s| (s, *r)))
            .collect()
    };
    let base = by_seed(against);
    let mut out = Vec::new();
    for &regulation in others {
        let pairs: Vec<(&RunResult, &RunResult)> = by_seed(regulation)
            .into_iter()
            .filter_map(|(seed, r)| base.get(&seed).map(|b| (r, *b)))
            .collect();
        if pairs.is_empty() {
            continue;
        }
        for predictor in predictors {
            let sums = |side: usize| -> Vec<Sums> {
                pairs
                    .iter()
                    .map(|p| {
                        let run = if side == 0 { p.0 } else { p.1 };
                        cell_sums(run, predictor, "all", "all", Some(true))
                    })
                    .collect()
            };
            let (a, b) = (sums(0), sums(1));
            for metric in [Metric::Accuracy, Metric::NllClass] {
                // One resample of the pairs for every predictor and metric.
                let key = format!("regulation-effect|{family}|{regulation}|{against}");
                out.push(RegulationEffect {
                    family: family.to_owned(),
                    predictor: predictor.clone(),
                    regulation: regulation.to_owned(),
                    against: against.to_owned(),
                    metric: metric.name().to_owned(),
                    pairs: pairs.len(),
                    difference: paired(&a, &b, metric, plan, &key).0,
                });
            }
        }
    }
    out
}

/// Transfer rows for every family where both models were scored (on the same runs).
fn transfer_rows(
    runs: &[&RunResult],
    families: &BTreeSet<&str>,
    results: &[Row],
    pair: TransferPair<'_>,
    plan: Resampling,
) -> Vec<TransferRow> {
    let pooled = |predictor: &str, family: &str, metric: Metric| {
        results
            .iter()
            .find(|r| {
                r.predictor == predictor
                    && r.family == family
                    && r.regulation == "all"
                    && r.horizon == "all"
            })
            .and_then(|r| r.metrics.get(metric.name()))
            .cloned()
    };
    let mut rows = Vec::new();
    for family in families.iter().copied() {
        let fam_runs: Vec<&RunResult> = runs
            .iter()
            .copied()
            .filter(|r| r.family == family)
            .collect();
        let sums = |p: &str| -> Vec<Sums> {
            fam_runs
                .iter()
                .map(|r| cell_sums(r, p, "all", "all", Some(true)))
                .collect()
        };
        let (a, b) = (sums(pair.zero_shot), sums(pair.in_domain));
        if b.iter().all(|s| s.frames == 0) {
            continue;
        }
        for metric in Metric::TRANSFER {
            let (Some(zero_shot), Some(in_domain)) = (
                pooled(pair.zero_shot, family, metric),
                pooled(pair.in_domain, family, metric),
            ) else {
                continue;
            };
            rows.push(TransferRow {
                family: family.to_owned(),
                metric: metric.name().to_owned(),
                zero_shot,
                in_domain,
                // The family's resamples: the same difference gets the same interval
                // here and among the comparisons.
                gap: paired(&a, &b, metric, plan, &cell_key(family, "all", "all")).0,
            });
        }
    }
    rows
}

/// A value with its interval; "n/a" where the metric is undefined (no frames, or a
/// mixture metric of a predictor that gives no mixtures).
/// "—" in place of the interval where the cell has too few runs for one.
fn fmt(m: Option<&MetricValue>) -> String {
    match m {
        Some(MetricValue {
            value,
            ci: Some([lo, hi]),
        }) if value.is_finite() => format!("{value:.3} [{lo:.3}, {hi:.3}]"),
        Some(MetricValue { value, ci: None }) if value.is_finite() => format!("{value:.3} —"),
        _ => "n/a".into(),
    }
}

/// A signed difference with its interval, or "—" without one.
fn fmt_signed(d: &MetricValue) -> String {
    if !d.value.is_finite() {
        return "n/a".into();
    }
    match d.ci {
        Some([lo, hi]) => format!("{:+.3} [{lo:+.3}, {hi:+.3}]", d.value),
        None => format!("{:+.3} —", d.value),
    }
}

/// Words for a paired difference a − b of a higher-is-better metric.
fn verdict(d: &MetricValue, a: &str, b: &str) -> String {
    match d.ci {
        None => "too few runs for an interval".into(),
        Some([lo, _]) if lo > 0.0 => format!("{a} is better (the interval excludes zero)"),
        Some([_, hi]) if hi < 0.0 => format!("{b} is better (the interval excludes zero)"),
        Some(_) => "not distinguishable at this sample size (the interval contains zero)".into(),
    }
}

impl Report {
    /// Scenario runs of a family (all regulations), as the report's rows count them.
    fn runs_of(&self, family: &str) -> u64 {
        self.results
            .iter()
            .find(|r| r.family == family && r.regulation == "all" && r.horizon == "all")
            .map_or(0, |r| r.counts.runs)
    }

    /// results.csv: one metric of one row a line, quoted where a field needs it (a
    /// predictor label or family name may hold a comma).
    pub fn to_csv(&self) -> Result<Vec<u8>, csv::Error> {
        let mut w = csv::Writer::from_writer(Vec::new());
        w.write_record([
            "predictor",
            "family",
            "regulation",
            "horizon",
            "runs",
            "events",
            "frames",
            "metric",
            "value",
            "ci_lo",
            "ci_hi",
        ])?;
        for r in &self.results {
            for (name, m) in &r.metrics {
                let c = &r.counts;
                w.write_record([
                    r.predictor.clone(),
                    r.family.clone(),
                    r.regulation.clone(),
                    r.horizon.clone(),
                    c.runs.to_string(),
                    c.events.to_string(),
                    c.frames.to_string(),
                    name.clone(),
                    m.value.to_string(),
                    m.ci.map_or(String::new(), |c| c[0].to_string()),
                    m.ci.map_or(String::new(), |c| c[1].to_string()),
                ])?;
            }
        }
        w.into_inner().map_err(|e| csv::Error::from(e.into_error()))
    }

    /// The domain-shift table: MMD² from the training family in both representations,
    /// beside the transfer gap, and their rank correlation.
    fn domain_shift_markdown(&self, out: &mut String) {
        let Some(shift) = &self.domain_shift else {
            return;
        };
        let _ = writeln!(
            out,
            "\n## Domain shift from the training family ({})\n",
            shift.reference.join(", ")
        );
        let _ = writeln!(
            out,
            "MMD² (unbiased, RBF kernel, median-heuristic bandwidth on the pooled standardised sample) between the training family's sampled nodes and each test family's, in the SGN's generic features (Table I) and in plain Cartesian coordinates of the same DIAs (boundary positions and velocities relative to the ego in x, y); brackets: bootstrap 95 % interval, p: permutation test ({} permutations). The paper argues the generic representation makes domains look alike: its MMD² should be the smaller.\n",
            crate::domain::PERMUTATIONS
        );
        let _ = writeln!(
            out,
            "| family | nodes (train / test) | MMD² generic | MMD² Cartesian | transfer gap (top-1) |"
        );
        let _ = writeln!(out, "|---|---|---|---|---|");
        let mmd = |m: &Option<crate::shift::MmdResult>| {
            m.map_or("n/a".into(), |m| {
                format!(
                    "{:.4} [{:.4}, {:.4}] (p {:.3})",
                    m.mmd2, m.ci_low, m.ci_high, m.p_value
                )
            })
        };
        for f in &shift.families {
            let _ = writeln!(
                out,
                "| {} | {} / {} | {} | {} | {} |",
                f.family,
                f.rows[0],
                f.rows[1],
                mmd(&f.generic),
                mmd(&f.cartesian),
                f.transfer_gap.map_or("n/a".into(), |g| format!("{g:+.3}"))
            );
        }
        let compared: Vec<(f64, f64)> = shift
            .families
            .iter()
            .filter_map(|f| Some((f.generic?.mmd2, f.cartesian?.mmd2)))
            .collect();
        let smaller = compared.iter().filter(|(g, c)| g < c).count();
        let _ = writeln!(
            out,
            "\nHere the generic MMD² is the smaller in {smaller} of {} families (MMD² is not comparable across representations in absolute terms — each is computed in its own standardised space — so this reads as a ranking, not a ratio).",
            compared.len()
        );
        let rho = |name: &str| {
            shift
                .rank_correlation
                .get(name)
                .copied()
                .flatten()
                .map_or("n/a (fewer than 3 families with a gap)".into(), |r| {
                    format!("{r:+.2}")
                })
        };
        let _ = writeln!(
            out,
            "\nSpearman's ρ between shift and transfer gap across {} families: generic {}, Cartesian {} — with so few families a rank correlation is a hint, not a test (a gap more negative with more shift gives ρ < 0).",
            shift.families.len(),
            rho("generic"),
            rho("cartesian")
        );
    }

    /// The paired regulation effect: each regulation minus the family's first, on the
    /// same layouts and demand.
    fn regulation_effect_markdown(&self, out: &mut String) {
        if self.regulation_effects.is_empty() {
            return;
        }
        let _ = writeln!(
            out,
            "\n## Regulation effect (paired: the same layouts and demand, only the rule swapped)\n"
        );
        let _ = writeln!(
            out,
            "Each regulation minus the family's first, over scene pairs that share their layout and demand (paired run bootstrap over the pairs; positive Δ accuracy = better under that regulation, positive Δ NLL = worse).\n"
        );
        let _ = writeln!(
            out,
            "| family | predictor | regulation − first | pairs | Δ accuracy | Δ NLL class |"
        );
        let _ = writeln!(out, "|---|---|---|---|---|---|");
        let find = |e: &RegulationEffect, metric: Metric| {
            self.regulation_effects.iter().find(|x| {
                x.family == e.family
                    && x.predictor == e.predictor
                    && x.regulation == e.regulation
                    && x.metric == metric.name()
            })
        };
        for e in self
            .regulation_effects
            .iter()
            .filter(|e| e.metric == Metric::Accuracy.name())
        {
            let cell = |m: Metric| find(e, m).map_or("n/a".into(), |x| fmt_signed(&x.difference));
            let _ = writeln!(
                out,
                "| {} | {} | {} − {} | {} | {} | {} |",
                e.family,
                e.predictor,
                e.regulation,
                e.against,
                e.pairs,
                cell(Metric::Accuracy),
                cell(Metric::NllClass)
            );
        }
    }

    /// The transfer table (paper Table tab:transfer): zero-shot vs in-domain per family.
    fn transfer_markdown(&self, out: &mut String) {
        if self.transfer.is_empty() {
            return;
        }
        let _ = writeln!(
            out,
            "\n## Transfer: zero-shot vs in-domain (conventional) training\n"
        );
        let _ = writeln!(
            out,
            "The in-domain model is the same SGN, trained with the same recipe on this family's own training set; the gap is zero-shot − in-domain on the same runs (paired run bootstrap)."
        );
        let samples = &self.config["models"]["training_samples"];
        if !samples.is_null() {
            let _ = writeln!(
                out,
                "Training samples — zero-shot: {}; in-domain: {}.",
                samples["zero_shot"], samples["in_domain"]
            );
        }
        let _ = writeln!(out);
        let _ = writeln!(out, "| family | metric | zero-shot | in-domain | gap |");
        let _ = writeln!(out, "|---|---|---|---|---|");
        for t in &self.transfer {
            let _ = writeln!(
                out,
                "| {} | {} | {} | {} | {} |",
                t.family,
                t.metric,
                fmt(Some(&t.zero_shot)),
                fmt(Some(&t.in_domain)),
                fmt(Some(&t.gap))
            );
        }
    }

    fn row(&self, predictor: &str, family: &str, regulation: &str, horizon: &str) -> Option<&Row> {
        self.results.iter().find(|r| {
            r.predictor == predictor
                && r.family == family
                && r.regulation == regulation
                && r.horizon == horizon
        })
    }

    /// Where a predictor's top choice is the ego's own front gap (node 0) far more often
    /// than that gap is the true DIA, the reading says so: such a model treats the scene
    /// as "keep following", which is wrong where vehicles must merge or change lanes.
    fn own_gap_reading(&self, out: &mut String) {
        // The prior picks the own gap by construction wherever it is the likeliest
        // position: saying so for it would be noise.
        for r in self.results.iter().filter(|r| {
            r.horizon == "all"
                && r.regulation != "all"
                && r.family != "all"
                && r.family != "macro"
                && r.predictor != PRIOR
        }) {
            let Some(g) = r.own_gap else { continue };
            if g.top1_share - g.truth_share >= 0.15 {
                // Where the own gap is never the answer, every insertion is a lane change
                // onto another path (ARCHITECTURE.md, "Decisions"): those frames are lost
                // to treating the scene as car-following.
                let why = if g.truth_share < 0.005 {
                    " — every insertion there is a lane change onto the target lane, so each of those frames treats the merge as car-following and is wrong"
                } else {
                    ""
                };
                let _ = writeln!(
                    out,
                    "- {} / {}: {} puts its top choice on the ego's own front gap in {:.0} % of interactive frames; that gap is the true DIA in {:.0} %{why}.",
                    r.family,
                    r.regulation,
                    r.predictor,
                    100.0 * g.top1_share,
                    100.0 * g.truth_share
                );
            }
        }
    }

    /// The human-readable report: tables like the paper's Table III and the transfer
    /// table, a per-regulation stress table, accuracy by horizon, and a short reading.
    pub fn markdown(&self) -> String {
        let mut out = String::new();
        let predictors: Vec<String> = {
            let mut seen = Vec::new();
            for r in &self.results {
                if !seen.contains(&r.predictor) {
                    seen.push(r.predictor.clone());
                }
            }
            seen
        };
        let families: Vec<String> = {
            let mut seen = Vec::new();
            for r in &self.results {
                if r.family != "all" && r.family != "macro" && !seen.contains(&r.family) {
                    seen.push(r.family.clone());
                }
            }
            seen
        };
        let _ = writeln!(
            out,
            "# diabench report — suite `{}` (seed {})\n",
            self.suite, self.seed
        );
        if self.stopped {
            let _ = writeln!(
                out,
                "**Partial: the run was stopped by a signal before every scene ran** (the scenes not run are listed under \"Failed runs\"; `bench --resume` completes it).\n"
            );
        }
        let _ = writeln!(
            out,
            "Values are over interactive frames (≥ 2 candidate DIAs) unless named otherwise; brackets are 95 % intervals from a seeded bootstrap over scenario runs ({RESAMPLES} resamples); \"—\" stands where a cell rests on fewer than {} runs, too few for an interval to mean anything (suite setting `[report] min_runs`; report.json has `ci: null` there and `check` does not gate such cells).\n",
            self.min_runs
        );
        self.skill_markdown(&mut out, &predictors, &families);
        let _ = writeln!(out, "\n## Zero-shot results by family\n");
        let _ = writeln!(
            out,
            "| family | predictor | runs | events | frames | accuracy | top-2 | NLL class | Brier | ECE | RMSE t (s) | NLL mixture | anticipation (s) | flip rate |"
        );
        let _ = writeln!(
            out,
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
        );
        for family in families.iter().map(String::as_str).chain(["all", "macro"]) {
            for p in &predictors {
                if let Some(r) = self.row(p, family, "all", "all") {
                    let m = |k: Metric| fmt(r.metrics.get(k.name()));
                    let _ = writeln!(
                        out,
                        "| {family} | {p} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                        r.counts.runs,
                        r.counts.events,
                        r.counts.frames,
                        m(Metric::Accuracy),
                        m(Metric::Top2Accuracy),
                        m(Metric::NllClass),
                        m(Metric::Brier),
                        m(Metric::Ece),
                        m(Metric::RmseT),
                        m(Metric::NllGmm),
                        m(Metric::AnticipationS),
                        m(Metric::FlipRate)
                    );
                }
            }
        }
        self.transfer_markdown(&mut out);
        self.regulation_effect_markdown(&mut out);
        self.domain_shift_markdown(&mut out);
        self.stress_markdown(&mut out, &predictors, &families);
        self.horizon_markdown(&mut out, &predictors, &families);
        self.comparisons_markdown(&mut out);
        let _ = writeln!(out, "\n## Reading\n");
        self.prior_reading(&mut out, &families);
        self.comparisons_reading(&mut out);
        for t in self
            .transfer
            .iter()
            .filter(|t| t.metric == Metric::Accuracy.name())
        {
            let g = &t.gap;
            let _ = writeln!(
                out,
                "- {}: the transfer gap (zero-shot − in-domain top-1) is {}: {}.",
                t.family,
                fmt_signed(g),
                verdict(g, "zero-shot", "in-domain")
            );
        }
        self.own_gap_reading(&mut out);
        self.failed_markdown(&mut out);
        self.deadlocked_markdown(&mut out);
        let _ = writeln!(out, "\n## Timing\n");
        let _ = writeln!(out, "| what | value |");
        let _ = writeln!(out, "|---|---|");
        for (k, v) in &self.timing {
            let _ = writeln!(out, "| {k} | {v:.3} |");
        }
        out
    }

    /// The stress table: per family and regulation, each predictor's accuracy gain over
    /// the prior (with the prior's own accuracy), or plain accuracy without a prior.
    fn stress_markdown(&self, out: &mut String, predictors: &[String], families: &[String]) {
        let has_prior = predictors.iter().any(|p| p == PRIOR);
        let shown: Vec<&String> = predictors
            .iter()
            .filter(|p| !has_prior || p.as_str() != PRIOR)
            .collect();
        if has_prior {
            let _ = writeln!(
                out,
                "\n## Regulation stress table (top-1 accuracy gain over the prior)\n"
            );
            let _ = writeln!(
                out,
                "Each cell is accuracy − the prior's accuracy on the same frames, with a paired run-bootstrap interval; an interval above zero beats the prior.\n"
            );
        } else {
            let _ = writeln!(out, "\n## Regulation stress table (accuracy)\n");
        }
        let names: Vec<&str> = shown.iter().map(|p| p.as_str()).collect();
        let prior_column = if has_prior { "prior accuracy | " } else { "" };
        let _ = writeln!(
            out,
            "| family | regulation | {prior_column}{} |",
            names.join(" | ")
        );
        let columns = names.len() + usize::from(has_prior);
        let _ = writeln!(out, "|---|---|{}", "---|".repeat(columns));
        let shown_metric = if has_prior {
            Metric::SkillAccuracy
        } else {
            Metric::Accuracy
        };
        for family in families {
            let regs: BTreeSet<&str> = self
                .results
                .iter()
                .filter(|r| &r.family == family && r.regulation != "all")
                .map(|r| r.regulation.as_str())
                .collect();
            for reg in regs {
                let mut cells: Vec<String> = Vec::new();
                if has_prior {
                    cells.push(fmt(self
                        .row(PRIOR, family, reg, "all")
                        .and_then(|r| r.metrics.get(Metric::Accuracy.name()))));
                }
                cells.extend(shown.iter().map(|p| {
                    let value = self
                        .row(p, family, reg, "all")
                        .and_then(|r| r.metrics.get(shown_metric.name()));
                    if has_prior {
                        value.map_or("n/a".into(), fmt_signed)
                    } else {
                        fmt(value)
                    }
                }));
                let _ = writeln!(out, "| {family} | {reg} | {} |", cells.join(" | "));
            }
        }
    }

    /// Accuracy by the time left to the event.
    fn horizon_markdown(&self, out: &mut String, predictors: &[String], families: &[String]) {
        let _ = writeln!(out, "\n## Accuracy by horizon to the event\n");
        let _ = writeln!(
            out,
            "| family | predictor | {} |",
            crate::metrics::HORIZON_BINS
                .map(|h| format!("{h} s"))
                .join(" | ")
        );
        let _ = writeln!(
            out,
            "|---|---|{}",
            "---|".repeat(crate::metrics::HORIZON_BINS.len())
        );
        for family in families.iter().map(String::as_str).chain(["all"]) {
            for p in predictors {
                let cells: Vec<String> = crate::metrics::HORIZON_BINS
                    .iter()
                    .map(|h| {
                        self.row(p, family, "all", h)
                            .and_then(|r| r.metrics.get(Metric::Accuracy.name()))
                            .map_or("–".into(), |m| format!("{:.3}", m.value))
                    })
                    .collect();
                let _ = writeln!(out, "| {family} | {p} | {} |", cells.join(" | "));
            }
        }
    }

    /// The paired comparisons table.
    fn comparisons_markdown(&self, out: &mut String) {
        if self.comparisons.is_empty() {
            return;
        }
        let reference = self.reference.as_deref().unwrap_or("—");
        let _ = writeln!(
            out,
            "\n## Paired comparisons (difference a − b, paired run bootstrap)\n"
        );
        let _ = writeln!(
            out,
            "The reference `{reference}` against every other predictor, then every other predictor against `{PRIOR}`.\n"
        );
        let _ = writeln!(
            out,
            "| family | metric | a | b | a − b | detectable at 80 % power |"
        );
        let _ = writeln!(out, "|---|---|---|---|---|---|");
        for c in &self.comparisons {
            let _ = writeln!(
                out,
                "| {} | {} | {} | {} | {} | {} |",
                c.family,
                c.metric,
                c.a,
                c.b,
                fmt(Some(&c.difference)),
                c.minimum_detectable
                    .map_or("—".to_owned(), |m| format!("±{m:.3}"))
            );
        }
    }

    /// The reference against each other predictor on top-1 accuracy, per family.
    fn comparisons_reading(&self, out: &mut String) {
        for c in self.comparisons.iter().filter(|c| {
            c.metric == Metric::Accuracy.name()
                && c.family != "all"
                && Some(c.a.as_str()) == self.reference.as_deref()
                && c.b != PRIOR
        }) {
            let d = &c.difference;
            let _ = writeln!(
                out,
                "- {}: {} − {} on top-1 accuracy is {}: {}{}.",
                c.family,
                c.a,
                c.b,
                fmt_signed(d),
                verdict(d, &c.a, &c.b),
                c.minimum_detectable.map_or(String::new(), |m| format!(
                    "; {} runs detect a difference of {m:.3} with 80 % power",
                    self.runs_of(&c.family)
                ))
            );
        }
    }

    /// The first table: per family, each predictor's skill over the prior (accuracy
    /// gain, Brier skill score, NLL gain) with paired intervals.
    fn skill_markdown(&self, out: &mut String, predictors: &[String], families: &[String]) {
        let _ = writeln!(out, "## Skill over the prior by family\n");
        if !predictors.iter().any(|p| p == PRIOR) {
            let _ = writeln!(
                out,
                "No `{PRIOR}` was scored, so there is no skill to show: add `{PRIOR}` to `--predictors`.\n"
            );
            return;
        }
        let _ = writeln!(
            out,
            "`{PRIOR}` knows only how often the inserted DIA sits at each position of a graph of each size, counted on the zero-shot model's training samples; a predictor that does not beat it has learnt nothing from the scene. Skill: accuracy gain (accuracy − the prior's), Brier skill score (1 − Brier / the prior's Brier) and NLL gain (the prior's class NLL − this one, nats per frame); 0 is the prior's level, higher is better, and an interval above 0 beats the prior. Intervals are paired: both predictors on the same resampled runs.\n"
        );
        let _ = writeln!(
            out,
            "| family | predictor | runs | frames | accuracy | accuracy gain | Brier skill | NLL gain |"
        );
        let _ = writeln!(out, "|---|---|---|---|---|---|---|---|");
        for family in families.iter().map(String::as_str).chain(["all", "macro"]) {
            for p in predictors {
                let Some(r) = self.row(p, family, "all", "all") else {
                    continue;
                };
                let signed = |m: Metric| r.metrics.get(m.name()).map_or("n/a".into(), fmt_signed);
                let _ = writeln!(
                    out,
                    "| {family} | {p} | {} | {} | {} | {} | {} | {} |",
                    r.counts.runs,
                    r.counts.frames,
                    fmt(r.metrics.get(Metric::Accuracy.name())),
                    signed(Metric::SkillAccuracy),
                    signed(Metric::BrierSkill),
                    signed(Metric::SkillNll)
                );
            }
        }
    }

    /// Names every (family, regulation) cell where no predictor's accuracy gain over the
    /// prior has an interval above zero: there nothing beats the prior.
    fn prior_reading(&self, out: &mut String, families: &[String]) {
        let beaten = |r: &Row| {
            r.metrics
                .get(Metric::SkillAccuracy.name())
                .and_then(|m| m.ci)
                .is_some_and(|[lo, _]| lo > 0.0)
        };
        let mut unbeaten = Vec::new();
        for family in families {
            let cells: BTreeSet<&str> = self
                .results
                .iter()
                .filter(|r| &r.family == family && r.horizon == "all")
                .map(|r| r.regulation.as_str())
                .collect();
            for regulation in cells {
                let rows: Vec<&Row> = self
                    .results
                    .iter()
                    .filter(|r| {
                        &r.family == family
                            && r.regulation == regulation
                            && r.horizon == "all"
                            && r.predictor != PRIOR
                            && r.metrics.contains_key(Metric::SkillAccuracy.name())
                    })
                    .collect();
                if rows.is_empty() || rows.iter().any(|r| beaten(r)) {
                    continue;
                }
                let best = rows
                    .iter()
                    .filter_map(|r| {
                        let m = r.metrics.get(Metric::SkillAccuracy.name())?;
                        m.value.is_finite().then_some((r.predictor.as_str(), m))
                    })
                    .max_by(|a, b| a.1.value.total_cmp(&b.1.value));
                unbeaten.push(match best {
                    Some((p, m)) => format!(
                        "{family} / {regulation} (best: {p}, accuracy gain {})",
                        fmt_signed(m)
                    ),
                    None => format!("{family} / {regulation}"),
                });
            }
        }
        self.reference_against_prior_reading(out, families);
        if unbeaten.is_empty() {
            if self.results.iter().any(|r| r.predictor == PRIOR) {
                let _ = writeln!(
                    out,
                    "- In every family and regulation some predictor beats the prior on top-1 accuracy (its accuracy gain's interval lies above zero)."
                );
            }
            return;
        }
        let _ = writeln!(
            out,
            "- Nothing beats the prior on top-1 accuracy (no accuracy gain's interval lies above zero) in {}: {}.",
            if unbeaten.len() == 1 {
                "one cell".to_owned()
            } else {
                format!("{} cells", unbeaten.len())
            },
            unbeaten.join("; ")
        );
    }

    /// The runs that ended early on a deadlock.
    fn deadlocked_markdown(&self, out: &mut String) {
        if self.deadlocked_runs.is_empty() {
            return;
        }
        let _ = writeln!(
            out,
            "\n## Runs that ended on a deadlock (scored up to then)\n"
        );
        let _ = writeln!(
            out,
            "| family | scene | ended at (s) | vehicles standing | still for (s) |"
        );
        let _ = writeln!(out, "|---|---|---|---|---|");
        for d in &self.deadlocked_runs {
            let _ = writeln!(
                out,
                "| {} | {} | {:.1} | {} | {:.1} |",
                d.family, d.scene, d.deadlock.at_s, d.deadlock.vehicles, d.deadlock.still_s
            );
        }
    }

    /// Names the (family, regulation) cells where the reference's accuracy gain over the
    /// prior has no interval above zero: there the model under test has not shown that it
    /// reads the scene, whatever other predictors do.
    fn reference_against_prior_reading(&self, out: &mut String, families: &[String]) {
        let Some(reference) = self.reference.as_deref().filter(|r| *r != PRIOR) else {
            return;
        };
        let cells: Vec<String> = self
            .results
            .iter()
            .filter(|r| {
                r.predictor == reference
                    && r.horizon == "all"
                    && r.regulation != "all"
                    && families.contains(&r.family)
            })
            .filter_map(|r| {
                let m = r.metrics.get(Metric::SkillAccuracy.name())?;
                let beats = m.ci.is_some_and(|[lo, _]| lo > 0.0);
                (!beats).then(|| format!("{} / {} ({})", r.family, r.regulation, fmt_signed(m)))
            })
            .collect();
        if !cells.is_empty() {
            let _ = writeln!(
                out,
                "- The reference `{reference}` does not beat the prior on top-1 accuracy (its accuracy gain's interval does not lie above zero) in {}: {}.",
                if cells.len() == 1 {
                    "one cell".to_owned()
                } else {
                    format!("{} cells", cells.len())
                },
                cells.join("; ")
            );
        }
    }

    /// The scenes without a result, each with the worker's error.
    fn failed_markdown(&self, out: &mut String) {
        if self.failed_runs.is_empty() {
            return;
        }
        let _ = writeln!(out, "\n## Failed runs (excluded from every table)\n");
        let _ = writeln!(out, "| scene | reason |");
        let _ = writeln!(out, "|---|---|");
        for f in &self.failed_runs {
            let reason = f.reason.replace('|', "\\|").replace('\n', " ");
            let _ = writeln!(out, "| {} | {reason} |", f.scene);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::{Cell, FrameInput, FrameScore};

    /// One run of one predictor with two scored frames.
    fn run(predictor: &str, family: &str) -> RunResult {
        let mut sums = Sums::default();
        for class in [0, 1] {
            sums.add(&FrameScore::of(&FrameInput {
                probs: &[0.7, 0.3],
                mixture: &[],
                class,
                y: [1.0, 2.0, 3.0],
            }));
        }
        RunResult {
            cells: vec![(
                Cell {
                    predictor: predictor.into(),
                    regulation: "yield".into(),
                    horizon: "0-1".into(),
                    interactive: true,
                },
                sums,
            )],
            events: 1,
            frames: 2,
            ..RunResult::empty("s", family, "yield")
        }
    }

    #[test]
    fn csv_quotes_fields_that_hold_commas() {
        let report = report_of(&[run("mine,v2", "fam")], &["mine,v2"]);
        let text = String::from_utf8(report.to_csv().expect("csv")).expect("utf-8");
        let mut lines = text.lines();
        assert_eq!(
            lines.next(),
            Some("predictor,family,regulation,horizon,runs,events,frames,metric,value,ci_lo,ci_hi")
        );
        let accuracy = text
            .lines()
            .find(|l| l.starts_with("\"mine,v2\",fam,all,all,") && l.contains(",accuracy,"))
            .unwrap_or_else(|| panic!("{text}"));
        assert!(accuracy.contains(",accuracy,0.5,"), "{accuracy}");
    }

    /// Run `k` of a family: one predictor whose confidence in the true node varies by run.
    fn varied_run(predictor: &str, family: &str, k: usize) -> RunResult {
        let mut r = run(predictor, family);
        let p = 0.5 + 0.08 * k as f64;
        let mut sums = Sums::default();
        for class in [0, 0, 1] {
            sums.add(&FrameScore::of(&FrameInput {
                probs: &[p, 1.0 - p],
                mixture: &[],
                class,
                y: [1.0, 2.0, 3.0],
            }));
        }
        r.cells[0].1 = sums;
        r.scene = format!("{family}-{k}");
        r
    }

    fn report_of(runs: &[RunResult], predictors: &[&str]) -> Report {
        build_report(
            ReportContext {
                suite: "t",
                seed: 1,
                min_runs: 5,
                regulation_order: BTreeMap::new(),
                cache: serde_json::Value::Null,
                versions: BTreeMap::new(),
                config: serde_json::json!({}),
                failed: vec![FailedRun {
                    scene: "broken-000".into(),
                    reason: "error: SUMO did not start the scene: the edge 'X' is not known".into(),
                }],
                reference: reference_of(None, &names(predictors)),
                stopped: false,
                transfer: None,
            },
            runs,
            &names(predictors),
        )
    }

    fn names(predictors: &[&str]) -> Vec<String> {
        predictors.iter().map(|p| (*p).to_owned()).collect()
    }

    /// Run `k` of a family scored for every label in `labels`, each label with the same
    /// sums as `varied_run`'s, and `prior` (when listed) with other sums.
    fn run_for(labels: &[&str], family: &str, k: usize) -> RunResult {
        let mut r = varied_run(labels[0], family, k);
        let (cell, sums) = r.cells[0].clone();
        r.cells = labels
            .iter()
            .map(|label| {
                let mut sums = sums.clone();
                if *label == PRIOR {
                    sums = Sums::default();
                    for class in [0, 1, 1] {
                        sums.add(&FrameScore::of(&FrameInput {
                            probs: &[0.6, 0.4],
                            mixture: &[],
                            class,
                            y: [1.0, 2.0, 3.0],
                        }));
                    }
                }
                (
                    Cell {
                        predictor: (*label).into(),
                        ..cell.clone()
                    },
                    sums,
                )
            })
            .collect();
        r
    }

    fn row_json(json: &serde_json::Value, predictor: &str, family: &str) -> serde_json::Value {
        json["results"]
            .as_array()
            .and_then(|rows| {
                rows.iter().find(|r| {
                    r["predictor"] == predictor
                        && r["family"] == family
                        && r["regulation"] == "all"
                        && r["horizon"] == "all"
                })
            })
            .cloned()
            .unwrap_or_default()
    }

    #[test]
    fn one_predictor_under_two_labels_gets_identical_rows_and_a_zero_difference() {
        let labels = ["a", "b", PRIOR];
        let runs: Vec<RunResult> = (0..7).map(|k| run_for(&labels, "f", k)).collect();
        let report = report_of(&runs, &labels);
        let json = serde_json::to_value(&report).expect("json");
        let (a, b) = (row_json(&json, "a", "f"), row_json(&json, "b", "f"));
        assert!(a["metrics"]["accuracy"]["ci"].is_array(), "{a}");
        assert_eq!(a["metrics"], b["metrics"]);
        assert_eq!(a["counts"], b["counts"]);
        // The reference is the first predictor here (no `sgn`): a against b is exactly 0.
        assert_eq!(report.reference.as_deref(), Some("a"));
        let ab: Vec<&Comparison> = report
            .comparisons
            .iter()
            .filter(|c| c.family == "f" && c.a == "a" && c.b == "b")
            .collect();
        assert_eq!(ab.len(), 2);
        for c in ab {
            assert_eq!(c.difference.value, 0.0);
            assert_eq!(c.difference.ci, Some([0.0, 0.0]));
        }
        // Both are compared with the prior too, with equal results.
        let against_prior = |p: &str| {
            report
                .comparisons
                .iter()
                .find(|c| c.family == "f" && c.a == p && c.b == PRIOR && c.metric == "accuracy")
                .map(|c| (c.difference.value, c.difference.ci))
        };
        assert!(against_prior("b").is_some());
        assert_eq!(
            against_prior("b"),
            report
                .comparisons
                .iter()
                .find(|c| c.family == "f" && c.a == "a" && c.b == PRIOR && c.metric == "accuracy")
                .map(|c| (c.difference.value, c.difference.ci))
        );
    }

    #[test]
    fn the_priors_skill_over_itself_is_exactly_zero_and_others_carry_skill() {
        let labels = ["a", PRIOR];
        let runs: Vec<RunResult> = (0..6).map(|k| run_for(&labels, "f", k)).collect();
        let report = report_of(&runs, &labels);
        let json = serde_json::to_value(&report).expect("json");
        let prior = row_json(&json, PRIOR, "f");
        for m in Metric::SKILL {
            assert_eq!(prior["metrics"][m.name()]["value"], 0.0, "{m}");
            assert_eq!(
                prior["metrics"][m.name()]["ci"],
                serde_json::json!([0.0, 0.0]),
                "{m}"
            );
        }
        let a = row_json(&json, "a", "f");
        let gain = a["metrics"]["skill_accuracy"]["value"]
            .as_f64()
            .expect("gain");
        let accuracy = |r: &serde_json::Value| {
            r["metrics"]["accuracy"]["value"]
                .as_f64()
                .unwrap_or(f64::NAN)
        };
        assert!((gain - (accuracy(&a) - accuracy(&prior))).abs() < 1e-12);
        // The first table is the skill table; the reading says whether the prior is beaten.
        let md = report.markdown();
        let first = md.find("## ").map(|i| &md[i..]).unwrap_or_default();
        assert!(
            first.starts_with("## Skill over the prior by family"),
            "{md}"
        );
        assert!(md.contains("prior"), "{md}");
    }

    #[test]
    fn the_reference_is_the_suites_else_sgn_else_the_first_predictor() {
        let listed = names(&["cv", "sgn", PRIOR]);
        assert_eq!(reference_of(Some("cv"), &listed).as_deref(), Some("cv"));
        assert_eq!(reference_of(None, &listed).as_deref(), Some("sgn"));
        assert_eq!(
            reference_of(None, &names(&["mine", "cv"])).as_deref(),
            Some("mine")
        );
        assert_eq!(reference_of(None, &[]), None);
        // The pairs: the reference against every other, then the rest against the prior.
        assert_eq!(
            compared_pairs(&listed, Some("sgn")),
            [("sgn", "cv"), ("sgn", PRIOR), ("cv", PRIOR)]
        );
    }

    #[test]
    fn a_run_that_deadlocked_is_listed_in_the_report() {
        let mut stuck = varied_run("p", "f", 0);
        stuck.deadlock = Some(crate::metrics::Deadlock {
            at_s: 438.4,
            vehicles: 41,
            still_s: 120.0,
        });
        let report = report_of(&[stuck, varied_run("p", "f", 1)], &["p"]);
        let json = serde_json::to_value(&report).expect("json");
        assert_eq!(json["deadlocked_runs"][0]["scene"], "f-0");
        assert_eq!(json["deadlocked_runs"][0]["vehicles"], 41);
        assert_eq!(json["deadlocked_runs"].as_array().map(Vec::len), Some(1));
        assert!(
            report
                .markdown()
                .contains("| f | f-0 | 438.4 | 41 | 120.0 |")
        );
    }

    #[test]
    fn a_failed_runs_reason_is_in_the_report() {
        let report = report_of(&[varied_run("p", "f", 0)], &["p"]);
        let json = serde_json::to_value(&report).expect("json");
        assert_eq!(json["failed_runs"][0]["scene"], "broken-000");
        assert!(
            json["failed_runs"][0]["reason"]
                .as_str()
                .is_some_and(|r| r.contains("the edge 'X' is not known")),
            "{json}"
        );
        assert!(
            report
                .markdown()
                .contains("| broken-000 | error: SUMO did not start the scene")
        );
    }

    #[test]
    fn a_cell_with_fewer_runs_than_min_runs_has_no_interval_and_is_not_gated() {
        let mut runs = vec![varied_run("p", "few", 0)];
        runs.extend((0..5).map(|k| varied_run("p", "many", k)));
        let report = report_of(&runs, &["p"]);
        let json = serde_json::to_value(&report).expect("json");
        let accuracy = |family: &str| {
            json["results"]
                .as_array()
                .and_then(|rows| {
                    rows.iter().find(|r| {
                        r["family"] == family && r["regulation"] == "all" && r["horizon"] == "all"
                    })
                })
                .map(|r| r["metrics"]["accuracy"].clone())
                .unwrap_or_default()
        };
        assert!(accuracy("few")["ci"].is_null(), "{}", accuracy("few"));
        assert!(accuracy("many")["ci"].is_array(), "{}", accuracy("many"));
        // The macro row averages a family without an interval: it has none either.
        assert!(accuracy("macro")["ci"].is_null());
        let md = report.markdown();
        let line = |family: &str| {
            md.lines()
                .find(|l| l.starts_with(&format!("| {family} | p | ")))
                .unwrap_or_default()
                .to_owned()
        };
        assert!(line("few").contains(" — |"), "{}", line("few"));
        assert!(!line("few").contains('['), "{}", line("few"));
        assert!(line("many").contains(" ["), "{}", line("many"));

        // The gate: a changed value in the 1-run cell passes, in the 5-run cell fails.
        let baseline = json.clone();
        let changed = |family: &str| {
            let mut now = json.clone();
            for row in now["results"].as_array_mut().into_iter().flatten() {
                if row["family"] == family {
                    row["metrics"]["accuracy"]["value"] = serde_json::json!(0.0);
                }
            }
            now
        };
        let (_, few) = crate::gate::regressions(&changed("few"), &baseline, 0.01);
        assert!(few.is_empty(), "{few:?}");
        let (_, many) = crate::gate::regressions(&changed("many"), &baseline, 0.01);
        assert!(
            many.iter()
                .any(|m| m.starts_with("p / many / all / all: accuracy")),
            "{many:?}"
        );
    }

    #[test]
    fn comparisons_report_the_difference_detectable_at_80_percent_power() {
        let mut runs: Vec<RunResult> = (0..6).map(|k| varied_run("a", "fam", k)).collect();
        runs.extend((0..6).map(|k| varied_run("b", "fam", 5 - k)));
        // Scenes pair up by index: a's run k with b's run k.
        let paired: Vec<RunResult> = (0..6)
            .map(|k| {
                let mut r = runs[k].clone();
                r.cells.push(runs[6 + k].cells[0].clone());
                r
            })
            .collect();
        let report = report_of(&paired, &["a", "b"]);
        let c = report
            .comparisons
            .iter()
            .find(|c| c.family == "fam" && c.metric == "nll_class")
            .expect("a comparison");
        let ci = c.difference.ci.expect("6 runs give an interval");
        let mde = c.minimum_detectable.expect("and a detectable difference");
        // 2.8 standard errors ≈ 1.43 × the half-width of a 95 % interval (1.96 SE).
        let half = 0.5 * (ci[1] - ci[0]);
        assert!(
            mde > half && mde < 2.0 * half,
            "mde {mde} vs half-width {half}"
        );
        let few = report_of(&paired[..2], &["a", "b"]);
        assert!(
            few.comparisons
                .iter()
                .all(|c| c.minimum_detectable.is_none())
        );
    }

    #[test]
    fn the_regulation_effect_pairs_scenes_by_layout_and_compares_with_the_first_rule() {
        // Every frame's truth is node 0: NLL = −ln p falls as the confidence p rises.
        let at = |regulation: &str, seed: u64, k: usize| {
            let mut r = varied_run("p", "fam", k);
            let p = 0.5 + 0.08 * k as f64;
            let mut sums = Sums::default();
            for _ in 0..3 {
                sums.add(&FrameScore::of(&FrameInput {
                    probs: &[p, 1.0 - p],
                    mixture: &[],
                    class: 0,
                    y: [1.0, 2.0, 3.0],
                }));
            }
            r.cells[0].1 = sums;
            r.regulation = regulation.into();
            r.cells[0].0.regulation = regulation.into();
            r.layout_seed = Some(seed);
            r.scene = format!("{regulation}-{seed}");
            r
        };
        // Five layouts under both rules; "stop" is worse on each by construction (its run
        // uses a lower confidence index); one stop scene has no yield twin.
        let mut runs: Vec<RunResult> = (0..5).map(|k| at("yield", k as u64, k + 1)).collect();
        runs.extend((0..5).map(|k| at("stop", k as u64, k)));
        runs.push(at("stop", 99, 0));
        // Without an order the reference is the alphabetically first rule …
        let mut report = report_of(&runs, &["p"]);
        assert_eq!(report.regulation_effects[0].against, "stop");
        // … with the suite's order, its first (yield).
        let ctx = ReportContext {
            suite: "t",
            seed: 1,
            min_runs: 5,
            regulation_order: [(
                "fam".to_owned(),
                vec!["yield".to_owned(), "stop".to_owned()],
            )]
            .into(),
            cache: serde_json::Value::Null,
            versions: BTreeMap::new(),
            config: serde_json::json!({}),
            failed: Vec::new(),
            reference: None,
            stopped: false,
            transfer: None,
        };
        report = build_report(ctx, &runs, &["p".to_owned()]);
        let nll = report
            .regulation_effects
            .iter()
            .find(|e| e.metric == "nll_class")
            .expect("an effect");
        assert_eq!(
            (nll.regulation.as_str(), nll.against.as_str()),
            ("stop", "yield")
        );
        assert_eq!(nll.pairs, 5, "the twinless scene is left out");
        // Lower confidence in the (mostly) true node 0: a higher NLL under stop.
        assert!(nll.difference.value > 0.0, "{:?}", nll.difference);
        assert!(nll.difference.ci.is_some(), "5 pairs give an interval");
        assert!(report.markdown().contains("| fam | p | stop − yield | 5 |"));
    }
}
