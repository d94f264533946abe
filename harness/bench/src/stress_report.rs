//! What a stress search writes (`search.json`, `search.md`): every evaluated point with
//! its parameters, seed, objective and interval; the failures ranked worst first, each
//! with the commands that replay it; and where the failures concentrate (per dimension,
//! the regulation among them: failure rates per value or bin with Wilson intervals).

use std::collections::BTreeMap;
use std::fmt::Write as _;

use search::{Domain, Space, Value};
use serde::{Deserialize, Serialize};

/// The whole search, as `search.json` holds it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SearchRecord {
    /// The space file, as given.
    pub space: String,
    pub family: String,
    pub objective: String,
    /// What the objective's value means (larger is worse for the target).
    pub objective_means: String,
    pub target: String,
    pub reference: Option<String>,
    /// Every predictor scored in the loop, the prior among them.
    pub predictors: Vec<String>,
    /// `--predictors` as given (with `py:` entries' files and classes), which `--replay`
    /// loads again; empty in records written before it was kept (then `predictors`).
    #[serde(default)]
    pub predictor_list: String,
    pub threshold: f64,
    pub sampler: String,
    pub seed: u64,
    pub budget: usize,
    pub batch: usize,
    pub seeds_per_point: u32,
    pub end_s: f64,
    pub dimensions: Vec<DimensionRecord>,
    pub evaluations: Vec<PointRecord>,
    /// Indices into `evaluations` of the failures, worst first.
    pub failures: Vec<usize>,
    /// Evaluations up to and including the first failure (None: none found).
    pub first_failure: Option<usize>,
    /// The best (largest) objective after each evaluation.
    pub best_so_far: Vec<Option<f64>>,
    pub breakdown: Vec<DimensionBreakdown>,
}

/// A searched dimension as the space file gives it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DimensionRecord {
    pub name: String,
    /// `integer`, `real` or `categorical`.
    pub kind: String,
    pub lo: Option<f64>,
    pub hi: Option<f64>,
    pub values: Vec<String>,
}

/// One evaluated point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PointRecord {
    pub index: usize,
    pub batch: usize,
    /// Dimension name → value.
    pub values: BTreeMap<String, serde_json::Value>,
    /// The seed its scenes are drawn from (in its spec file).
    pub spec_seed: u64,
    /// Its spec, relative to the search's OUT: `diabench generate --spec` replays it.
    pub spec_file: String,
    /// Its scenes' names, one per seed.
    pub scenes: Vec<String>,
    /// The objective of each scene alone (null where the scene scored no frame).
    pub per_scene: Vec<Option<f64>>,
    /// The objective over the point's scenes pooled; null when it has none (every
    /// scene failed, or no interactive frame).
    pub objective: Option<f64>,
    /// A 95 % t interval over the scenes' objectives (two or more scenes).
    pub interval: Option<(f64, f64)>,
    pub failure: bool,
    /// Why a scene produced no result, per failed scene.
    pub errors: Vec<String>,
    /// The commands that replay it: the exact objective, then the scene to look at.
    pub replay: Vec<String>,
    /// A frame the target got wrong (drawn for the worst failures).
    #[serde(default)]
    pub mispredicted: Option<crate::stress::Mispredicted>,
}

/// Failure rates per value (or bin) of one dimension.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DimensionBreakdown {
    pub dimension: String,
    pub bins: Vec<BinRate>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BinRate {
    /// The value, or `[lo, hi)` for a real dimension's bin.
    pub label: String,
    pub evaluated: usize,
    pub failures: usize,
    /// Failures / evaluated (null with none evaluated), with a 95 % Wilson interval.
    pub rate: Option<f64>,
    pub low: Option<f64>,
    pub high: Option<f64>,
}

/// Bins of a real dimension in the breakdown.
const REAL_BINS: usize = 4;

impl DimensionRecord {
    pub fn of_space(space: &Space) -> Vec<Self> {
        space
            .dimensions()
            .iter()
            .map(|d| {
                let (kind, lo, hi, values) = match &d.domain {
                    Domain::Integer { lo, hi } => {
                        ("integer", Some(*lo as f64), Some(*hi as f64), vec![])
                    }
                    Domain::Real { lo, hi } => ("real", Some(*lo), Some(*hi), vec![]),
                    Domain::Categorical { values } => ("categorical", None, None, values.clone()),
                };
                Self {
                    name: d.name.clone(),
                    kind: kind.into(),
                    lo,
                    hi,
                    values,
                }
            })
            .collect()
    }
}

/// A value as JSON (reals as they are, so that a replayed spec holds the same number).
pub fn value_json(value: &Value) -> serde_json::Value {
    match value {
        Value::Integer(i) => serde_json::Value::from(*i),
        Value::Real(x) => serde_json::Value::from(*x),
        Value::Categorical(c) => serde_json::Value::from(c.clone()),
    }
}

/// The failures ranked worst first (ties by index), the first failure's evaluation
/// count, the best-so-far curve and the per-dimension breakdown, from the evaluations.
pub fn finish(record: &mut SearchRecord) {
    let mut failures: Vec<&PointRecord> = record.evaluations.iter().filter(|p| p.failure).collect();
    failures.sort_by(|a, b| {
        b.objective
            .unwrap_or(f64::NEG_INFINITY)
            .total_cmp(&a.objective.unwrap_or(f64::NEG_INFINITY))
            .then(a.index.cmp(&b.index))
    });
    record.failures = failures.iter().map(|p| p.index).collect();
    record.first_failure = record
        .evaluations
        .iter()
        .position(|p| p.failure)
        .map(|i| i + 1);
    let mut best: Option<f64> = None;
    record.best_so_far = record
        .evaluations
        .iter()
        .map(|p| {
            if let Some(v) = p.objective {
                best = Some(best.map_or(v, |b| b.max(v)));
            }
            best
        })
        .collect();
    record.breakdown = record
        .dimensions
        .iter()
        .map(|d| breakdown(d, &record.evaluations))
        .collect();
}

fn breakdown(dimension: &DimensionRecord, points: &[PointRecord]) -> DimensionBreakdown {
    let labels: Vec<String> = match dimension.kind.as_str() {
        "categorical" => dimension.values.clone(),
        "integer" => {
            let (lo, hi) = (
                dimension.lo.unwrap_or(0.0) as i64,
                dimension.hi.unwrap_or(0.0) as i64,
            );
            (lo..=hi).map(|v| v.to_string()).collect()
        }
        _ => real_bins(dimension)
            .iter()
            .map(|(a, b)| format!("[{a:.4}, {b:.4})"))
            .collect(),
    };
    let mut counts = vec![(0usize, 0usize); labels.len()];
    for p in points.iter().filter(|p| p.objective.is_some()) {
        let Some(value) = p.values.get(&dimension.name) else {
            continue;
        };
        if let Some(bin) = bin_of(dimension, value, &labels) {
            counts[bin].0 += 1;
            counts[bin].1 += usize::from(p.failure);
        }
    }
    let bins = labels
        .into_iter()
        .zip(counts)
        .map(|(label, (evaluated, failures))| {
            let (rate, low, high) = match wilson(failures, evaluated) {
                Some((r, l, h)) => (Some(r), Some(l), Some(h)),
                None => (None, None, None),
            };
            BinRate {
                label,
                evaluated,
                failures,
                rate,
                low,
                high,
            }
        })
        .collect();
    DimensionBreakdown {
        dimension: dimension.name.clone(),
        bins,
    }
}

fn real_bins(dimension: &DimensionRecord) -> Vec<(f64, f64)> {
    let (lo, hi) = (dimension.lo.unwrap_or(0.0), dimension.hi.unwrap_or(1.0));
    let width = (hi - lo) / REAL_BINS as f64;
    (0..REAL_BINS)
        .map(|k| (lo + width * k as f64, lo + width * (k + 1) as f64))
        .collect()
}

fn bin_of(
    dimension: &DimensionRecord,
    value: &serde_json::Value,
    labels: &[String],
) -> Option<usize> {
    match dimension.kind.as_str() {
        "categorical" => labels
            .iter()
            .position(|l| Some(l.as_str()) == value.as_str()),
        "integer" => {
            let v = value.as_i64()?;
            labels.iter().position(|l| l.parse::<i64>().ok() == Some(v))
        }
        _ => {
            let v = value.as_f64()?;
            let bins = real_bins(dimension);
            let last = bins.len().checked_sub(1)?;
            Some(bins.iter().position(|&(_, b)| v < b).unwrap_or(last))
        }
    }
}

/// The 95 % Wilson score interval of `k` successes in `n` (Wilson 1927): sound at the
/// small counts and rates of 0 or 1 a search's bins have, where the normal one is not.
pub fn wilson(k: usize, n: usize) -> Option<(f64, f64, f64)> {
    if n == 0 {
        return None;
    }
    let (k, n) = (k as f64, n as f64);
    let z = 1.959_964;
    let p = k / n;
    let denom = 1.0 + z * z / n;
    let centre = (p + z * z / (2.0 * n)) / denom;
    let half = z * ((p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt()) / denom;
    Some((p, (centre - half).max(0.0), (centre + half).min(1.0)))
}

/// A chart of the best objective against evaluations: one line per `(name, values)`
/// (NaN: none yet), the failure threshold dashed as its own line.
pub fn best_so_far_svg(lines: &[(String, Vec<f64>)], threshold: f64, objective: &str) -> String {
    let n = lines.iter().map(|(_, v)| v.len()).max().unwrap_or(0);
    let x = |k: usize| {
        if n > 1 {
            k as f64 / (n - 1) as f64
        } else {
            0.0
        }
    };
    let colour = |i: usize| rgb(plot::colour(i));
    let mut series: Vec<plot::Series> = lines
        .iter()
        .enumerate()
        .map(|(i, (name, values))| plot::Series {
            name: name.clone(),
            colour: colour(i),
            points: values.iter().enumerate().map(|(k, &v)| (x(k), v)).collect(),
        })
        .collect();
    series.push(plot::Series {
        name: format!("threshold {threshold}"),
        colour: [0x99, 0x99, 0x99],
        points: vec![(0.0, threshold), (1.0, threshold)],
    });
    let title = format!("best {objective} so far");
    plot::Chart::fitting(640.0, 360.0, 48.0, &series).line_chart_svg(
        plot::Labels {
            title: &title,
            x: "evaluations",
            y: objective,
        },
        &series,
        ("1", &n.max(1).to_string()),
    )
}

/// `[r, g, b]` of the palette's `#rrggbb`.
fn rgb(hex: &str) -> [u8; 3] {
    let byte = |k: usize| {
        hex.get(1 + 2 * k..3 + 2 * k)
            .and_then(|h| u8::from_str_radix(h, 16).ok())
            .unwrap_or(0)
    };
    [byte(0), byte(1), byte(2)]
}

/// The best-so-far curve of a record with NaN for "none yet", for [`best_so_far_svg`].
pub fn best_curve(record: &SearchRecord) -> Vec<f64> {
    record
        .best_so_far
        .iter()
        .map(|b| b.unwrap_or(f64::NAN))
        .collect()
}

/// search.md: what was searched, what failed (worst first, with the replay commands) and
/// where failures concentrate.
pub fn markdown(record: &SearchRecord) -> String {
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# diabench search: {} on {}\n",
        record.target, record.space
    );
    let evaluated = record
        .evaluations
        .iter()
        .filter(|p| p.objective.is_some())
        .count();
    let _ = writeln!(
        md,
        "Objective `{}` ({}; larger is worse for `{}`{}); a failure is a value ≥ {}. Sampler `{}`, seed {}, {} points ({} evaluated, {} scene(s) per point, batches of {}), `--end {}`.\n",
        record.objective,
        record.objective_means,
        record.target,
        record
            .reference
            .as_ref()
            .map_or(String::new(), |r| format!(", reference `{r}`")),
        record.threshold,
        record.sampler,
        record.seed,
        record.evaluations.len(),
        evaluated,
        record.seeds_per_point,
        record.batch,
        record.end_s,
    );
    let _ = writeln!(
        md,
        "**{} failure(s)**{}.\n",
        record.failures.len(),
        record.first_failure.map_or(String::new(), |n| format!(
            "; the first after {n} evaluation(s)"
        ))
    );
    failures_table(&mut md, record);
    pictures(&mut md, record);
    breakdown_tables(&mut md, record);
    md
}

fn pictures(md: &mut String, record: &SearchRecord) {
    let drawn: Vec<(&PointRecord, &crate::stress::Mispredicted)> = record
        .failures
        .iter()
        .filter_map(|&i| {
            let p = &record.evaluations[i];
            p.mispredicted
                .as_ref()
                .filter(|m| m.picture.is_some())
                .map(|m| (p, m))
        })
        .collect();
    if drawn.is_empty() {
        return;
    }
    let _ = writeln!(
        md,
        "## The worst failures, one wrong frame each
"
    );
    for (p, m) in drawn {
        let _ = writeln!(
            md,
            "Point {}: {} at t = {:.1} s in {} — true DIA `{}` (green, p = {:.2}), predicted `{}` (red, p = {:.2}).\n\n![point {}]({})\n",
            p.index,
            m.vehicle,
            m.time,
            m.scene,
            m.truth,
            m.truth_probability,
            m.predicted,
            m.predicted_probability,
            p.index,
            m.picture.as_deref().unwrap_or_default(),
        );
    }
}

fn failures_table(md: &mut String, record: &SearchRecord) {
    if record.failures.is_empty() {
        return;
    }
    let _ = writeln!(md, "## Failures, worst first\n");
    let _ = writeln!(md, "| point | objective | interval | parameters | replay |");
    let _ = writeln!(md, "|---|---|---|---|---|");
    for &i in &record.failures {
        let p = &record.evaluations[i];
        let params: Vec<String> = p
            .values
            .iter()
            .map(|(k, v)| format!("{k} = {}", short(v)))
            .collect();
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | `{}` |",
            p.index,
            p.objective.map_or("—".into(), |v| format!("{v:.3}")),
            p.interval
                .map_or("—".into(), |(a, b)| format!("[{a:.3}, {b:.3}]")),
            params.join(", "),
            p.replay.first().map_or("", String::as_str),
        );
    }
    let _ = writeln!(md);
}

/// A value for reading: reals to about four significant digits (search.json keeps them
/// whole), names without quotes.
fn short(value: &serde_json::Value) -> String {
    match value {
        serde_json::Value::String(s) => s.clone(),
        serde_json::Value::Number(n) if n.is_f64() => {
            let x = n.as_f64().unwrap_or(f64::NAN);
            let decimals = match x.abs() {
                a if a >= 100.0 => 1,
                a if a >= 10.0 => 2,
                _ => 3,
            };
            format!("{x:.decimals$}")
        }
        other => other.to_string(),
    }
}

fn breakdown_tables(md: &mut String, record: &SearchRecord) {
    let _ = writeln!(md, "## Where failures concentrate\n");
    let _ = writeln!(
        md,
        "Failure rate per value (real dimensions: {REAL_BINS} equal bins) over the evaluated points, with 95 % Wilson intervals. A search samples where it expects failures, so these rates describe the points it chose, not the space uniformly.\n"
    );
    for d in &record.breakdown {
        let _ = writeln!(md, "### {}\n", d.dimension);
        let _ = writeln!(
            md,
            "| value | evaluated | failures | rate | 95 % interval |"
        );
        let _ = writeln!(md, "|---|---|---|---|---|");
        for b in &d.bins {
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | {} |",
                b.label,
                b.evaluated,
                b.failures,
                b.rate.map_or("—".into(), |r| format!("{r:.2}")),
                match (b.low, b.high) {
                    (Some(l), Some(h)) => format!("[{l:.2}, {h:.2}]"),
                    _ => "—".into(),
                }
            );
        }
        let _ = writeln!(md);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(
        index: usize,
        regulation: &str,
        rate: f64,
        objective: Option<f64>,
        failure: bool,
    ) -> PointRecord {
        PointRecord {
            index,
            batch: 0,
            values: BTreeMap::from([
                ("regulation".into(), serde_json::Value::from(regulation)),
                ("demand.major_rate".into(), serde_json::Value::from(rate)),
            ]),
            spec_seed: 1,
            spec_file: format!("points/p{index:04}.toml"),
            scenes: vec![],
            per_scene: vec![objective],
            objective,
            interval: None,
            failure,
            errors: vec![],
            replay: vec![format!("diabench search --replay OUT --point {index}")],
            mispredicted: None,
        }
    }

    fn record(points: Vec<PointRecord>) -> SearchRecord {
        SearchRecord {
            space: "s.toml".into(),
            family: "t-intersection".into(),
            objective: "error-rate".into(),
            objective_means: "1 − top-1 accuracy".into(),
            target: "sgn".into(),
            reference: None,
            predictors: vec!["sgn".into(), "prior".into()],
            predictor_list: "sgn".into(),
            threshold: 0.5,
            sampler: "gp".into(),
            seed: 1,
            budget: points.len(),
            batch: 2,
            seeds_per_point: 1,
            end_s: 120.0,
            dimensions: vec![
                DimensionRecord {
                    name: "regulation".into(),
                    kind: "categorical".into(),
                    lo: None,
                    hi: None,
                    values: vec!["yield".into(), "stop".into()],
                },
                DimensionRecord {
                    name: "demand.major_rate".into(),
                    kind: "real".into(),
                    lo: Some(200.0),
                    hi: Some(600.0),
                    values: vec![],
                },
            ],
            evaluations: points,
            failures: vec![],
            first_failure: None,
            best_so_far: vec![],
            breakdown: vec![],
        }
    }

    #[test]
    fn failures_rank_worst_first_and_the_breakdown_counts_them_where_they_are() {
        let mut r = record(vec![
            point(0, "yield", 250.0, Some(0.2), false),
            point(1, "stop", 590.0, Some(0.7), true),
            point(2, "stop", 450.0, Some(0.9), true),
            point(3, "yield", 600.0, None, false),
        ]);
        finish(&mut r);
        assert_eq!(r.failures, [2, 1]);
        assert_eq!(r.first_failure, Some(2));
        assert_eq!(r.best_so_far, [Some(0.2), Some(0.7), Some(0.9), Some(0.9)]);
        let regulation = &r.breakdown[0];
        assert_eq!(regulation.bins[0].label, "yield");
        // The point without an objective is not counted as evaluated.
        assert_eq!(
            (regulation.bins[0].evaluated, regulation.bins[0].failures),
            (1, 0)
        );
        assert_eq!(
            (regulation.bins[1].evaluated, regulation.bins[1].failures),
            (2, 2)
        );
        let rate = &r.breakdown[1];
        assert_eq!(rate.bins.len(), REAL_BINS);
        // 250 → [200, 300); 450 → [400, 500); 590 → [500, 600].
        let counts: Vec<(usize, usize)> = rate
            .bins
            .iter()
            .map(|b| (b.evaluated, b.failures))
            .collect();
        assert_eq!(counts, [(1, 0), (0, 0), (1, 1), (1, 1)]);
        let md = markdown(&r);
        assert!(
            md.contains("**2 failure(s)**; the first after 2 evaluation(s)"),
            "{md}"
        );
        assert!(
            md.contains("demand.major_rate = 450.0, regulation = stop"),
            "{md}"
        );
        let worst = md.find("| 2 | 0.900").expect("point 2 listed");
        let next = md.find("| 1 | 0.700").expect("point 1 listed");
        assert!(worst < next, "{md}");
    }

    #[test]
    fn wilson_intervals_stay_inside_0_1_and_cover_the_rate() {
        assert_eq!(wilson(0, 0), None);
        let (p, l, h) = wilson(0, 5).expect("n > 0");
        assert_eq!((p, l), (0.0, 0.0));
        assert!(h > 0.4 && h < 0.5, "{h}");
        let (p, l, h) = wilson(5, 5).expect("n > 0");
        assert_eq!((p, h), (1.0, 1.0));
        assert!(l > 0.5 && l < 0.6, "{l}");
        let (p, l, h) = wilson(30, 100).expect("n > 0");
        assert!(l < p && p < h && (h - l) < 0.2);
    }
}
