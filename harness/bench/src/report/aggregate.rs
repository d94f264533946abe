//! The report's rows: per-run sums of each (predictor, family, regulation, horizon)
//! cell, their metrics with run-bootstrap intervals, the macro rows, the paired
//! comparisons, the regulation effect, the transfer table and the summed timing.

use std::collections::{BTreeMap, BTreeSet};

use super::stats::{Resampling, cell_key, paired, resampled, total, with_interval};
use super::{
    Comparison, Counts, MetricValue, OwnGap, PRIOR, RegulationEffect, Row, TransferPair,
    TransferRow,
};
use crate::metric::Metric;
use crate::metrics::{RunResult, Sums};

/// The sums of one run's cells of `predictor` in a (regulation, horizon) slice, `all`
/// meaning every one; `interactive` `None` takes every frame.
pub(crate) fn cell_sums(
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

/// Adds `no_predictors.<key>`: the stages of the runs without predictors (the reference
/// runs) summed apart, where the harness is measured alone — in the test runs, the
/// predictors' per-step work also slows SUMO's step by evicting its data from the caches.
pub(super) fn with_no_predictor_timing(
    mut timing: BTreeMap<String, f64>,
    references: &[&RunResult],
) -> BTreeMap<String, f64> {
    if references.is_empty() {
        return timing;
    }
    let alone = summed_timing(references);
    let stages = crate::speed::STAGES.map(|(key, _)| key);
    for &key in NO_PREDICTOR_KEYS.iter().chain(&stages) {
        if let Some(v) = alone.get(key) {
            timing.insert(format!("no_predictors.{key}"), *v);
        }
    }
    timing.insert("no_predictors.runs".into(), references.len() as f64);
    timing
}

/// The keys [`with_no_predictor_timing`] keeps besides the stages
/// ([`crate::speed::STAGES`]).
const NO_PREDICTOR_KEYS: [&str; 3] = ["plain_sumo_wall_s", "vehicle_steps", "wall_s"];

/// Every (predictor, regulation, horizon) row of one family ("all" included) that has
/// frames, in report order.
pub(super) fn family_rows(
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
pub(super) fn compared_pairs<'a>(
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
pub(super) fn family_comparisons(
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
pub(super) fn macro_rows(results: &[Row], predictors: &[String]) -> Vec<Row> {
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
pub(super) fn regulation_effects(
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
pub(super) fn transfer_rows(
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
