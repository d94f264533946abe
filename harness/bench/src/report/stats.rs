//! The report's statistics: the seeded run bootstrap (one resample of run indices per
//! cell, shared by every predictor and metric), percentile intervals, paired differences
//! and the minimum detectable difference at 80 % power.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::MetricValue;
use crate::metric::Metric;
use crate::metrics::Sums;

/// Bootstrap resamples per interval.
pub const RESAMPLES: usize = 1000;

/// Nearest-rank percentile of sorted values: the value at rank round((n − 1)·q); NaN if
/// empty. The one definition behind every interval: the report's run bootstrap and
/// `shift`'s MMD² bootstrap.
pub(crate) fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((sorted.len() as f64 - 1.0) * q).round() as usize]
}

pub(super) fn seed_for(base: u64, key: &str) -> u64 {
    sim_api::Fnv1a::from_state(base ^ 0x9e37_79b9_7f4a_7c15)
        .write(key.as_bytes())
        .finish()
}

pub(crate) fn total(runs: &[Sums], picks: impl Iterator<Item = usize>) -> Sums {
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
pub(crate) fn resampled(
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
pub(crate) fn with_interval((value, draws): (f64, Option<Vec<f64>>)) -> MetricValue {
    MetricValue {
        value,
        ci: draws
            .filter(|d| !d.is_empty())
            .map(|d| [percentile(&d, 0.025), percentile(&d, 0.975)]),
    }
}

/// Paired bootstrap of metric(a) − metric(b) over the cell's resampled runs, and the
/// minimum detectable difference at 80 % power from its standard error.
pub(super) fn paired(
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
pub(crate) fn cell_key(family: &str, regulation: &str, horizon: &str) -> String {
    format!("{family}|{regulation}|{horizon}")
}

fn standard_deviation(values: &[f64]) -> f64 {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
}
