//! `diabench compare`: two or more reports side by side (README, "Comparing reports").
//!
//! Pure: it reads parsed report.json values and the run results of their folders. First
//! it checks that the reports are comparable — the suite, its seed, the extraction
//! settings and `--end` ([`crate::gate::differing`], and the runs' own
//! [`RunProvenance`](crate::RunProvenance) records) — and names what differs; other
//! differences (the predictor lists, their models, the binary) are named too but do not
//! stop the comparison.
//!
//! Two reports: every metric of every row present in both (predictor × family ×
//! regulation × horizon) as B − A, with a paired run-bootstrap interval where the cell's
//! runs pair (the same scenes in both folders). The interval is the report's own: the
//! cell's seeded [`Resampling`] of run indices (`report::stats`), each resample's sums
//! turned into B's metric minus A's, so a difference of identical runs is exactly 0. A
//! difference whose interval excludes 0 is better or worse by the metric's
//! [`Direction`]; where runs do not pair (a folder without runs/, other scenes, a macro
//! row) the difference comes without an interval, and says why.
//!
//! Three or more: leaderboards of predictors by skill over the prior (the report's
//! headline), one column per report, each value with its report's paired interval.
//!
//! Every output is a function of the inputs alone (rows in A's order, metrics in
//! [`Metric::ALL`]'s): the same reports give byte-identical Markdown, JSON and HTML.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write;

use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::metric::{Direction, Metric};
use crate::metrics::{RunResult, Sums};
use crate::report::{
    MetricValue, PRIOR, Resampling, cell_key, cell_sums, resampled, total, with_interval,
};

mod html;

/// One report to compare, as [`Input::new`] read it.
#[derive(Debug, Clone)]
pub struct Input {
    /// How the outputs name it: A, B, C, …
    pub label: String,
    /// Where it came from, as the user named it.
    pub path: String,
    /// report.json.
    pub report: Value,
    /// The run results of its folder (runs/*/*.json); `None` where it has none (a lone
    /// report file): its differences then get no interval.
    pub runs: Option<Vec<RunResult>>,
    view: View,
}

impl Input {
    /// Checks that `report` has what a comparison reads (suite, seed, results rows with
    /// their metrics); the error says what is missing or malformed.
    pub fn new(
        label: &str,
        path: &str,
        report: Value,
        runs: Option<Vec<RunResult>>,
    ) -> Result<Self, serde_json::Error> {
        let view = View::deserialize(&report)?;
        Ok(Self {
            label: label.to_owned(),
            path: path.to_owned(),
            report,
            runs,
            view,
        })
    }
}

/// What a comparison reads of report.json.
#[derive(Debug, Clone, Deserialize)]
struct View {
    suite: String,
    seed: u64,
    #[serde(default)]
    min_runs: usize,
    results: Vec<RowView>,
}

#[derive(Debug, Clone, Deserialize)]
struct RowView {
    predictor: String,
    family: String,
    regulation: String,
    horizon: String,
    metrics: BTreeMap<String, ValueView>,
}

#[derive(Debug, Clone, Deserialize)]
struct ValueView {
    /// Null where the metric is undefined (NaN).
    value: Option<f64>,
    #[serde(default)]
    ci: Option<[f64; 2]>,
}

impl ValueView {
    fn finite(&self) -> Option<f64> {
        self.value.filter(|v| v.is_finite())
    }
}

/// A report row's key.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
struct RowKey {
    predictor: String,
    family: String,
    regulation: String,
    horizon: String,
}

impl RowKey {
    fn of(row: &RowView) -> Self {
        Self {
            predictor: row.predictor.clone(),
            family: row.family.clone(),
            regulation: row.regulation.clone(),
            horizon: row.horizon.clone(),
        }
    }
}

impl std::fmt::Display for RowKey {
    /// As `check` names a row.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} / {} / {} / {}",
            self.predictor, self.family, self.regulation, self.horizon
        )
    }
}

/// One compared report, as the outputs list it.
#[derive(Debug, Clone, Serialize)]
pub struct Described {
    pub label: String,
    pub path: String,
    pub suite: String,
    pub seed: u64,
    /// Test runs in its folder (reference runs left out); `None` without runs/.
    pub runs: Option<usize>,
}

/// How one metric of one cell moved from A to B.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Change {
    /// The interval lies on the better side of 0 (by the metric's direction).
    Better,
    /// The interval lies on the worse side of 0.
    Worse,
    /// Changed, but the interval holds 0: not distinguishable at this sample size.
    Within,
    /// A spread (a std of an error, neither better nor worse) whose interval excludes 0.
    Moved,
    /// Changed, with no interval to judge it by (see `no_interval`).
    NoInterval,
}

impl Change {
    fn word(self) -> &'static str {
        match self {
            Change::Better => "better",
            Change::Worse => "worse",
            Change::Within => "within the interval",
            Change::Moved => "moved (a spread)",
            Change::NoInterval => "no interval",
        }
    }
}

/// One metric of one cell that differs between A and B.
#[derive(Debug, Clone, Serialize)]
pub struct Difference {
    pub predictor: String,
    pub family: String,
    pub regulation: String,
    pub horizon: String,
    pub metric: String,
    /// The values in A and B (null: undefined there, "n/a" in report.md).
    pub a: Option<f64>,
    pub b: Option<f64>,
    /// B − A (null where either is undefined).
    pub difference: Option<f64>,
    /// Its 95 % paired run-bootstrap interval.
    pub ci: Option<[f64; 2]>,
    /// The runs paired for the interval (0 where they do not pair).
    pub paired_runs: usize,
    /// Why there is no interval, where there is none.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub no_interval: Option<String>,
    pub change: Change,
}

impl Difference {
    fn key(&self) -> String {
        format!(
            "{} / {} / {} / {}",
            self.predictor, self.family, self.regulation, self.horizon
        )
    }
}

/// How many compared metrics moved which way.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Tally {
    pub unchanged: usize,
    pub better: usize,
    pub worse: usize,
    pub within: usize,
    pub moved: usize,
    pub no_interval: usize,
}

/// Two reports: B − A per metric and cell.
#[derive(Debug, Clone, Serialize)]
pub struct Pairwise {
    /// Rows present in both reports, and their metrics compared (defined in either).
    pub rows: usize,
    pub metrics: usize,
    pub tally: Tally,
    /// Rows whose runs pair (a paired interval), and the others with why, in row order.
    pub paired_rows: usize,
    pub unpaired_rows: Vec<Unpaired>,
    /// Every metric that differs, in A's row order and report metric order.
    pub differences: Vec<Difference>,
    pub only_in_a: Vec<String>,
    pub only_in_b: Vec<String>,
}

/// A changed row whose differences have no interval, and why its runs do not pair.
#[derive(Debug, Clone, Serialize)]
pub struct Unpaired {
    pub row: String,
    pub why: String,
}

/// One predictor's place in a leaderboard.
#[derive(Debug, Clone, Serialize)]
pub struct Standing {
    pub predictor: String,
    /// Per report, in order: the skill with its paired interval (null: no such row).
    pub values: Vec<Option<MetricValue>>,
    /// The mean over the reports that have it: the leaderboard's order.
    pub mean: Option<f64>,
}

/// Predictors of one family by one skill metric, best first.
#[derive(Debug, Clone, Serialize)]
pub struct Leaderboard {
    pub metric: String,
    pub family: String,
    pub standings: Vec<Standing>,
}

/// Everything `diabench compare` says.
#[derive(Debug, Clone, Serialize)]
pub struct Compared {
    pub reports: Vec<Described>,
    /// Whether the reports' rows pair: the same suite, seed, extraction settings and
    /// `--end`.
    pub comparable: bool,
    /// What keeps them from pairing, one line each (empty when comparable).
    pub not_comparable: Vec<String>,
    /// What else differs in how they were made (predictors, models, binary).
    pub also_different: Vec<String>,
    /// Two comparable reports.
    pub pairwise: Option<Pairwise>,
    /// Three or more comparable reports.
    pub leaderboards: Vec<Leaderboard>,
}

/// Compares the reports: A against each other for comparability, then two reports
/// difference by difference, or three and more in leaderboards.
pub fn compare(inputs: &[Input]) -> Compared {
    let (not_comparable, also_different) = making(inputs);
    let comparable = not_comparable.is_empty();
    let pairwise = match inputs {
        [a, b] if comparable => Some(pairwise(a, b)),
        _ => None,
    };
    let leaderboards = if comparable && inputs.len() >= 3 {
        leaderboards(inputs)
    } else {
        Vec::new()
    };
    Compared {
        reports: inputs
            .iter()
            .map(|i| Described {
                label: i.label.clone(),
                path: i.path.clone(),
                suite: i.view.suite.clone(),
                seed: i.view.seed,
                runs: i
                    .runs
                    .as_ref()
                    .map(|r| r.iter().filter(|r| !r.reference).count()),
            })
            .collect(),
        comparable,
        not_comparable,
        also_different,
        pairwise,
        leaderboards,
    }
}

// ---------------------------------------------------------------------------------------
// Comparability

/// A value as the outputs show it: strings bare, null as "none", the rest as JSON.
fn shown(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        Value::Null => "none".into(),
        other => other.to_string(),
    }
}

/// "what: x vs y" (two reports) or "what: x in A, y in C" (more); objects by the keys
/// that differ.
fn line(what: &str, x: &Value, y: &Value, a: &Input, other: &Input, n: usize) -> String {
    let versus = |x: &Value, y: &Value| {
        if n == 2 {
            format!("{} vs {}", shown(x), shown(y))
        } else {
            format!(
                "{} in {}, {} in {}",
                shown(x),
                a.label,
                shown(y),
                other.label
            )
        }
    };
    match (x, y) {
        (Value::Object(xs), Value::Object(ys)) => {
            let keys: BTreeSet<&String> = xs.keys().chain(ys.keys()).collect();
            let parts: Vec<String> = keys
                .into_iter()
                .filter(|k| xs.get(*k) != ys.get(*k))
                .map(|k| {
                    let get = |m: &serde_json::Map<String, Value>| {
                        m.get(k).cloned().unwrap_or(Value::Null)
                    };
                    format!("{k} {}", versus(&get(xs), &get(ys)))
                })
                .collect();
            format!("{what}: {}", parts.join("; "))
        }
        _ => format!("{what}: {}", versus(x, y)),
    }
}

/// The distinct values of one field of the runs' provenance records, as JSON text.
fn recorded(input: &Input, field: impl Fn(&crate::RunProvenance) -> Value) -> BTreeSet<String> {
    input
        .runs
        .iter()
        .flatten()
        .filter_map(|r| r.provenance.as_ref())
        .map(|p| field(p).to_string())
        .collect()
}

/// One set of recorded values as a value: the one value, or the list of them.
fn as_value(set: &BTreeSet<String>) -> Value {
    let values: Vec<Value> = set
        .iter()
        .map(|s| serde_json::from_str(s).unwrap_or(Value::Null))
        .collect();
    match <[Value; 1]>::try_from(values) {
        Ok([one]) => one,
        Err(many) => Value::Array(many),
    }
}

/// The predictor labels a report scored, in order: `config.predictors`, else the rows'.
fn predictor_list(input: &Input) -> Vec<String> {
    if let Some(list) = input.report["config"]["predictors"].as_array() {
        return list
            .iter()
            .map(|v| v.as_str().map_or_else(|| v.to_string(), str::to_owned))
            .collect();
    }
    let mut seen = Vec::new();
    for r in &input.view.results {
        if !seen.contains(&r.predictor) {
            seen.push(r.predictor.clone());
        }
    }
    seen
}

/// Each predictor's recorded digest (its model folder or file) in a report's runs.
fn digests(input: &Input) -> BTreeMap<String, BTreeSet<String>> {
    let mut out: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for p in input
        .runs
        .iter()
        .flatten()
        .filter_map(|r| r.provenance.as_ref())
    {
        for (label, digest) in &p.predictors {
            out.entry(label.clone()).or_default().insert(digest.clone());
        }
    }
    out
}

/// A digest cut to what a reader can compare at a glance.
fn short(digest: &str) -> String {
    if digest.chars().count() > 20 {
        format!("{}…", digest.chars().take(20).collect::<String>())
    } else {
        digest.to_owned()
    }
}

/// (what keeps the reports from pairing, what else differs), each against A.
fn making(inputs: &[Input]) -> (Vec<String>, Vec<String>) {
    let n = inputs.len();
    let (mut blocking, mut notes) = (Vec::new(), Vec::new());
    let Some((a, others)) = inputs.split_first() else {
        return (blocking, notes);
    };
    for b in others {
        let named = crate::gate::differing(&a.report, &b.report);
        for (what, x, y) in &named {
            blocking.push(line(what, x, y, a, b, n));
        }
        // The runs' own records, where the reports' config did not already differ.
        type Field = fn(&crate::RunProvenance) -> Value;
        let fields: [(&str, &str, Field); 2] = [
            (
                "extraction settings",
                "extraction settings (the runs' record)",
                |p| p.extraction.clone(),
            ),
            ("--end", "--end (the runs' record)", |p| {
                serde_json::json!(p.end_s)
            }),
        ];
        for (gate_name, what, field) in fields {
            let (x, y) = (recorded(a, field), recorded(b, field));
            if !x.is_empty()
                && !y.is_empty()
                && x != y
                && !named.iter().any(|(w, _, _)| *w == gate_name)
            {
                blocking.push(line(what, &as_value(&x), &as_value(&y), a, b, n));
            }
        }
        let (pa, pb) = (predictor_list(a), predictor_list(b));
        if pa != pb {
            notes.push(format!(
                "{} (rows of a predictor in one report only are listed, not compared)",
                line(
                    "predictors",
                    &Value::String(pa.join(", ")),
                    &Value::String(pb.join(", ")),
                    a,
                    b,
                    n
                )
            ));
        }
        let (da, db) = (digests(a), digests(b));
        for (label, x) in &da {
            let Some(y) = db.get(label).filter(|y| *y != x) else {
                continue;
            };
            let show = |s: &BTreeSet<String>| {
                Value::String(s.iter().map(|d| short(d)).collect::<Vec<_>>().join(", "))
            };
            notes.push(line(
                &format!("{label}'s model or file"),
                &show(x),
                &show(y),
                a,
                b,
                n,
            ));
        }
        let binary = |i: &Input| {
            recorded(i, |p| {
                Value::String(format!("{} {}", p.diabench, short(&p.binary)))
            })
        };
        let (x, y) = (binary(a), binary(b));
        if !x.is_empty() && !y.is_empty() && x != y {
            notes.push(line(
                "diabench binary",
                &as_value(&x),
                &as_value(&y),
                a,
                b,
                n,
            ));
        }
        for (what, path) in [
            ("training recipe", &["config", "training"][..]),
            ("models", &["config", "models"][..]),
            ("versions", &["versions"][..]),
            ("min_runs", &["min_runs"][..]),
        ] {
            let at = |v: &Value| path.iter().fold(v.clone(), |v, k| v[*k].clone());
            let (x, y) = (at(&a.report), at(&b.report));
            if x != y {
                notes.push(line(what, &x, &y, a, b, n));
            }
        }
    }
    (blocking, notes)
}

// ---------------------------------------------------------------------------------------
// Two reports

/// The metrics of a pair of rows, in report order: every known metric either has, then
/// unknown names alphabetically.
fn metric_names(a: &RowView, b: &RowView) -> Vec<String> {
    let present: BTreeSet<&String> = a.metrics.keys().chain(b.metrics.keys()).collect();
    let mut names: Vec<String> = Metric::ALL
        .iter()
        .map(|m| m.name().to_owned())
        .filter(|n| present.contains(n))
        .collect();
    names.extend(
        present
            .into_iter()
            .filter(|n| Metric::from_name(n).is_none())
            .cloned(),
    );
    names
}

/// The runs of a cell in both reports, paired by (family, scene) in that order; or why
/// they do not pair.
fn pair_runs<'r>(
    key: &RowKey,
    a: &'r Input,
    b: &'r Input,
) -> Result<Vec<(&'r RunResult, &'r RunResult)>, String> {
    if key.family == "macro" {
        return Err("a macro row is a mean over families, not resampled".into());
    }
    let pick = |input: &'r Input| -> Result<BTreeMap<(&'r str, &'r str), &'r RunResult>, String> {
        let runs = input
            .runs
            .as_deref()
            .ok_or_else(|| format!("{} has no runs/", input.label))?;
        Ok(runs
            .iter()
            .filter(|r| {
                !r.reference
                    && (key.family == "all" || r.family == key.family)
                    && (key.regulation == "all" || r.regulation == key.regulation)
            })
            .map(|r| ((r.family.as_str(), r.scene.as_str()), r))
            .collect())
    };
    let (ra, rb) = (pick(a)?, pick(b)?);
    let only_a = ra.keys().filter(|k| !rb.contains_key(*k)).count();
    let only_b = rb.keys().filter(|k| !ra.contains_key(*k)).count();
    if only_a + only_b > 0 {
        return Err(format!(
            "the runs differ: {only_a} only in {}, {only_b} only in {}",
            a.label, b.label
        ));
    }
    if ra.is_empty() {
        return Err("no runs in either folder".into());
    }
    Ok(ra.into_iter().map(|(k, run)| (run, rb[&k])).collect())
}

/// One side of a paired cell: per run, the predictor's interactive sums, its sums over
/// every frame, and the prior's interactive sums.
struct Side {
    own: Vec<Sums>,
    all_frames: Vec<Sums>,
    prior: Vec<Sums>,
}

impl Side {
    fn of(runs: &[&RunResult], key: &RowKey) -> Self {
        let sums = |predictor: &str, interactive| -> Vec<Sums> {
            runs.iter()
                .map(|r| cell_sums(r, predictor, &key.regulation, &key.horizon, interactive))
                .collect()
        };
        Self {
            own: sums(&key.predictor, Some(true)),
            all_frames: sums(&key.predictor, None),
            prior: sums(PRIOR, Some(true)),
        }
    }

    /// The metrics over the runs `ix` picks, as the report computes them (NaN where
    /// undefined).
    fn values(&self, metrics: &[Metric], ix: &[usize]) -> Vec<f64> {
        let own = total(&self.own, ix.iter().copied());
        let all_frames = total(&self.all_frames, ix.iter().copied());
        let prior = total(&self.prior, ix.iter().copied());
        metrics
            .iter()
            .map(|&m| match m {
                Metric::AccuracyAllFrames => all_frames.metric(m),
                Metric::SkillAccuracy | Metric::BrierSkill | Metric::SkillNll => {
                    own.skill_over(&prior, m)
                }
                _ => own.metric(m),
            })
            .collect()
    }
}

/// Whether a value computed from the runs is the report's (both undefined, or equal to
/// rounding: report.json holds the same f64).
fn reproduces(computed: f64, reported: Option<f64>) -> bool {
    match reported.filter(|v| v.is_finite()) {
        None => !computed.is_finite(),
        Some(v) => computed.is_finite() && (computed - v).abs() <= 1e-9 * v.abs().max(1.0),
    }
}

/// The paired intervals of B − A for `metrics` over the cell's paired runs, by metric
/// name; or why there are none.
fn paired_intervals(
    key: &RowKey,
    rows: (&RowView, &RowView),
    pairs: &[(&RunResult, &RunResult)],
    metrics: &[Metric],
    plan: Resampling,
) -> Result<BTreeMap<&'static str, Option<[f64; 2]>>, String> {
    let (runs_a, runs_b): (Vec<&RunResult>, Vec<&RunResult>) = pairs.iter().copied().unzip();
    let (a, b) = (Side::of(&runs_a, key), Side::of(&runs_b, key));
    let everything: Vec<usize> = (0..pairs.len()).collect();
    for (side, row, label) in [(&a, rows.0, "A"), (&b, rows.1, "B")] {
        let values = side.values(metrics, &everything);
        if let Some((m, _)) = metrics
            .iter()
            .zip(&values)
            .find(|(m, v)| !reproduces(**v, row.metrics.get(m.name()).and_then(|x| x.value)))
        {
            return Err(format!(
                "{label}'s runs do not give its report's {m} (runs/ edited, or from another run?)"
            ));
        }
    }
    let drawn = resampled(
        pairs.len(),
        plan,
        &cell_key(&key.family, &key.regulation, &key.horizon),
        |ix| {
            b.values(metrics, ix)
                .into_iter()
                .zip(a.values(metrics, ix))
                .map(|(x, y)| x - y)
                .collect()
        },
    );
    Ok(metrics
        .iter()
        .zip(drawn)
        .map(|(m, d)| (m.name(), with_interval(d).ci))
        .collect())
}

/// What moved, by the interval of B − A and the metric's direction.
fn change(ci: Option<[f64; 2]>, direction: Direction) -> Change {
    let Some([lo, hi]) = ci else {
        return Change::NoInterval;
    };
    let (up, down) = (lo > 0.0, hi < 0.0);
    if !up && !down {
        return Change::Within;
    }
    match direction {
        Direction::HigherIsBetter if up => Change::Better,
        Direction::HigherIsBetter => Change::Worse,
        Direction::LowerIsBetter if down => Change::Better,
        Direction::LowerIsBetter => Change::Worse,
        Direction::Neither => Change::Moved,
    }
}

/// One common row: (metrics compared, unchanged, the differences, why unpaired).
fn row_differences(
    key: &RowKey,
    rows: (&RowView, &RowView),
    inputs: (&Input, &Input),
    plan: Resampling,
) -> (usize, usize, Vec<Difference>, Option<String>) {
    let names = metric_names(rows.0, rows.1);
    let value = |row: &RowView, name: &str| row.metrics.get(name).and_then(ValueView::finite);
    let defined: Vec<&String> = names
        .iter()
        .filter(|n| value(rows.0, n).is_some() || value(rows.1, n).is_some())
        .collect();
    let changed: Vec<&String> = defined
        .iter()
        .copied()
        .filter(|n| value(rows.0, n) != value(rows.1, n))
        .collect();
    let unchanged = defined.len() - changed.len();
    if changed.is_empty() {
        return (defined.len(), unchanged, Vec::new(), None);
    }
    let known: Vec<Metric> = changed
        .iter()
        .filter_map(|n| Metric::from_name(n))
        .collect();
    let pairs = pair_runs(key, inputs.0, inputs.1);
    let intervals = pairs.as_ref().map_err(Clone::clone).and_then(|pairs| {
        paired_intervals(key, rows, pairs, &known, plan).map(|ci| (pairs.len(), ci))
    });
    let unpaired = intervals.as_ref().err().cloned();
    let differences = changed
        .into_iter()
        .map(|name| {
            let (a, b) = (value(rows.0, name), value(rows.1, name));
            let difference = a.zip(b).map(|(a, b)| b - a);
            let (paired_runs, ci, no_interval) = match (&intervals, difference) {
                (_, None) => (
                    0,
                    None,
                    Some(format!(
                        "undefined in {}",
                        if a.is_none() { "A" } else { "B" }
                    )),
                ),
                (Err(why), Some(_)) => (0, None, Some(why.clone())),
                (Ok((n, cis)), Some(_)) => match cis.get(name.as_str()).copied().flatten() {
                    Some(ci) => (*n, Some(ci), None),
                    None if Metric::from_name(name).is_none() => (
                        *n,
                        None,
                        Some("a metric this diabench does not know".into()),
                    ),
                    None if *n < 2 => (*n, None, Some("a single run".into())),
                    None if *n < plan.min_runs => (
                        *n,
                        None,
                        Some(format!("{n} runs, fewer than min_runs {}", plan.min_runs)),
                    ),
                    None => (*n, None, Some("undefined in every resample".into())),
                },
            };
            let direction = Metric::from_name(name).map_or(Direction::Neither, Metric::direction);
            Difference {
                predictor: key.predictor.clone(),
                family: key.family.clone(),
                regulation: key.regulation.clone(),
                horizon: key.horizon.clone(),
                metric: name.clone(),
                a,
                b,
                difference,
                ci,
                paired_runs,
                no_interval,
                change: if difference.is_some() {
                    change(ci, direction)
                } else {
                    Change::NoInterval
                },
            }
        })
        .collect();
    (defined.len(), unchanged, differences, unpaired)
}

fn pairwise(a: &Input, b: &Input) -> Pairwise {
    use rayon::prelude::*;
    let plan = Resampling {
        seed: a.view.seed,
        min_runs: a.view.min_runs.max(b.view.min_runs),
    };
    let in_b: BTreeMap<RowKey, &RowView> =
        b.view.results.iter().map(|r| (RowKey::of(r), r)).collect();
    let in_a: BTreeSet<RowKey> = a.view.results.iter().map(RowKey::of).collect();
    let mut seen = BTreeSet::new();
    let common: Vec<(RowKey, &RowView, &RowView)> = a
        .view
        .results
        .iter()
        .filter_map(|r| {
            let key = RowKey::of(r);
            let other = in_b.get(&key)?;
            seen.insert(key.clone()).then_some((key, r, *other))
        })
        .collect();
    // Rows in parallel (each is its own bootstraps); collect keeps A's order.
    let per_row: Vec<(usize, usize, Vec<Difference>, Option<String>)> = common
        .par_iter()
        .map(|(key, ra, rb)| row_differences(key, (ra, rb), (a, b), plan))
        .collect();
    let mut out = Pairwise {
        rows: common.len(),
        metrics: 0,
        tally: Tally::default(),
        paired_rows: 0,
        unpaired_rows: Vec::new(),
        differences: Vec::new(),
        only_in_a: a
            .view
            .results
            .iter()
            .map(RowKey::of)
            .filter(|k| !in_b.contains_key(k))
            .map(|k| k.to_string())
            .collect(),
        only_in_b: b
            .view
            .results
            .iter()
            .map(RowKey::of)
            .filter(|k| !in_a.contains(k))
            .map(|k| k.to_string())
            .collect(),
    };
    for ((key, _, _), (metrics, unchanged, differences, unpaired)) in common.iter().zip(per_row) {
        out.metrics += metrics;
        out.tally.unchanged += unchanged;
        if !differences.is_empty() {
            match unpaired {
                Some(why) => out.unpaired_rows.push(Unpaired {
                    row: key.to_string(),
                    why,
                }),
                None => out.paired_rows += 1,
            }
        }
        for d in &differences {
            let count = match d.change {
                Change::Better => &mut out.tally.better,
                Change::Worse => &mut out.tally.worse,
                Change::Within => &mut out.tally.within,
                Change::Moved => &mut out.tally.moved,
                Change::NoInterval => &mut out.tally.no_interval,
            };
            *count += 1;
        }
        out.differences.extend(differences);
    }
    out
}

// ---------------------------------------------------------------------------------------
// Three or more

/// The headline skill first (the accuracy gain over the prior, report.md's first
/// table's first skill), then the Brier skill and the NLL gain.
const LEADERBOARD_METRICS: [Metric; 3] = Metric::SKILL;

fn leaderboards(inputs: &[Input]) -> Vec<Leaderboard> {
    let mut families: Vec<String> = vec!["all".into()];
    let mut predictors: Vec<String> = Vec::new();
    for input in inputs {
        for r in &input.view.results {
            if !families.contains(&r.family) && r.family != "macro" {
                families.push(r.family.clone());
            }
            if !predictors.contains(&r.predictor) && r.predictor != PRIOR {
                predictors.push(r.predictor.clone());
            }
        }
    }
    families.push("macro".into());
    let mut out = Vec::new();
    for metric in LEADERBOARD_METRICS {
        for family in &families {
            let mut standings: Vec<Standing> = predictors
                .iter()
                .map(|p| {
                    let values: Vec<Option<MetricValue>> = inputs
                        .iter()
                        .map(|input| {
                            let row = input.view.results.iter().find(|r| {
                                &r.predictor == p
                                    && &r.family == family
                                    && r.regulation == "all"
                                    && r.horizon == "all"
                            })?;
                            let v = row.metrics.get(metric.name())?;
                            Some(MetricValue {
                                value: v.finite()?,
                                ci: v.ci,
                            })
                        })
                        .collect();
                    let present: Vec<f64> = values.iter().flatten().map(|v| v.value).collect();
                    Standing {
                        predictor: p.clone(),
                        mean: (!present.is_empty())
                            .then(|| present.iter().sum::<f64>() / present.len() as f64),
                        values,
                    }
                })
                .filter(|s| s.mean.is_some())
                .collect();
            if standings.is_empty() {
                continue;
            }
            standings.sort_by(|x, y| {
                let (x_mean, y_mean) = (x.mean.unwrap_or(f64::NAN), y.mean.unwrap_or(f64::NAN));
                y_mean
                    .total_cmp(&x_mean)
                    .then_with(|| x.predictor.cmp(&y.predictor))
            });
            out.push(Leaderboard {
                metric: metric.name().to_owned(),
                family: family.clone(),
                standings,
            });
        }
    }
    out
}

// ---------------------------------------------------------------------------------------
// Renderings

/// A value as report.md writes one (3 decimals; "n/a" where undefined).
fn num(v: Option<f64>) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{:.3}", x + 0.0),
        _ => "n/a".into(),
    }
}

/// A signed difference: 3 decimals, or 2 significant digits below 0.0005 so a small
/// change never reads as "+0.000".
fn signed(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else if x.abs() < 5e-4 {
        format!("{x:+.1e}")
    } else {
        format!("{x:+.3}")
    }
}

/// B − A with its interval, or "—" without one.
fn with_ci(d: &Difference) -> String {
    match (d.difference, d.ci) {
        (None, _) => "n/a".into(),
        (Some(x), Some([lo, hi])) => format!("{} [{}, {}]", signed(x), signed(lo), signed(hi)),
        (Some(x), None) => format!("{} —", signed(x)),
    }
}

/// A skill with its interval.
fn skill(v: Option<&MetricValue>) -> String {
    match v {
        None => "—".into(),
        Some(MetricValue {
            value,
            ci: Some([lo, hi]),
        }) => format!("{} [{}, {}]", signed(*value), signed(*lo), signed(*hi)),
        Some(MetricValue { value, ci: None }) => format!("{} —", signed(*value)),
    }
}

/// Markdown table cells cannot hold a bare `|`.
fn cell(text: &str) -> String {
    text.replace('|', "\\|")
}

impl Compared {
    /// compare.json.
    pub fn json(&self) -> String {
        let mut text = serde_json::to_string_pretty(self).unwrap_or_else(|e| {
            // Every field is plain data: this cannot fail; say so if it ever does.
            format!("{{\"error\": \"{e}\"}}")
        });
        text.push('\n');
        text
    }

    /// compare.html: one self-contained page (inline CSS and script, no network).
    pub fn html(&self) -> String {
        html::page(self)
    }

    /// compare.md, and what `diabench compare` prints.
    pub fn markdown(&self) -> String {
        let mut out = String::new();
        let _ = writeln!(out, "# diabench compare\n");
        let _ = writeln!(out, "| | report | suite | seed | runs |");
        let _ = writeln!(out, "|---|---|---|---|---|");
        for r in &self.reports {
            let _ = writeln!(
                out,
                "| {} | {} | {} | {} | {} |",
                r.label,
                cell(&r.path),
                cell(&r.suite),
                r.seed,
                r.runs.map_or("no runs/".into(), |n| n.to_string())
            );
        }
        out.push('\n');
        if !self.comparable {
            let _ = writeln!(
                out,
                "**Not comparable**: the reports come from different runs, so their rows do not pair and nothing is compared:\n"
            );
            for d in &self.not_comparable {
                let _ = writeln!(out, "- {}", cell(d));
            }
        } else {
            let _ = writeln!(
                out,
                "Comparable: the same suite, seed, extraction settings and `--end`."
            );
        }
        if !self.also_different.is_empty() {
            let _ = writeln!(out, "\nAlso different:\n");
            for d in &self.also_different {
                let _ = writeln!(out, "- {}", cell(d));
            }
        }
        if let Some(p) = &self.pairwise {
            pairwise_markdown(&mut out, p);
        }
        if !self.leaderboards.is_empty() {
            self.leaderboard_markdown(&mut out);
        }
        out
    }

    fn leaderboard_markdown(&self, out: &mut String) {
        let labels: Vec<&str> = self.reports.iter().map(|r| r.label.as_str()).collect();
        let _ = writeln!(
            out,
            "\n## Leaderboards: skill over the prior\n\nEach report's own value over its rows of all regulations and horizons, with its paired interval (both predictors on the same resampled runs); 0 is the prior's level, higher is better. Predictors are ranked by the mean over the reports that have them.\n"
        );
        for metric in LEADERBOARD_METRICS.map(Metric::name) {
            let boards: Vec<&Leaderboard> = self
                .leaderboards
                .iter()
                .filter(|b| b.metric == metric)
                .collect();
            if boards.is_empty() {
                continue;
            }
            let _ = writeln!(out, "### {}\n", skill_title(metric));
            let _ = writeln!(
                out,
                "| family | rank | predictor | {} | mean |",
                labels.join(" | ")
            );
            let _ = writeln!(out, "|---|---|---|{}---|", "---|".repeat(labels.len()));
            for board in boards {
                for (rank, s) in board.standings.iter().enumerate() {
                    let values: Vec<String> = s.values.iter().map(|v| skill(v.as_ref())).collect();
                    let _ = writeln!(
                        out,
                        "| {} | {} | {} | {} | {} |",
                        cell(&board.family),
                        rank + 1,
                        cell(&s.predictor),
                        values.join(" | "),
                        s.mean.map_or("—".into(), signed)
                    );
                }
            }
            out.push('\n');
        }
    }
}

/// The title of a skill metric's leaderboard.
fn skill_title(metric: &str) -> String {
    match metric {
        "skill_accuracy" => "Accuracy gain over the prior (`skill_accuracy`)".into(),
        "brier_skill" => "Brier skill score (`brier_skill`)".into(),
        "skill_nll" => "NLL gain over the prior, nats per frame (`skill_nll`)".into(),
        other => format!("`{other}`"),
    }
}

/// The headline sentence of two reports' comparison.
fn headline(p: &Pairwise) -> String {
    let t = &p.tally;
    if p.differences.is_empty() {
        return format!(
            "No differences: all {} metrics of the {} rows in both reports are equal.",
            p.metrics, p.rows
        );
    }
    format!(
        "B − A over {} metrics of {} rows in both reports: **{} better and {} worse beyond their 95 % paired intervals**, {} changed within them, {} spread(s) moved, {} changed without an interval, {} unchanged.",
        p.metrics, p.rows, t.better, t.worse, t.within, t.moved, t.no_interval, t.unchanged
    )
}

/// The most rows of one report only that compare.md lists by name.
const ROWS_LISTED: usize = 10;

fn pairwise_markdown(out: &mut String, p: &Pairwise) {
    let _ = writeln!(out, "\n## Summary\n\n{}", headline(p));
    for (change, title) in [
        (Change::Better, "Better in B"),
        (Change::Worse, "Worse in B"),
    ] {
        let listed: Vec<&Difference> = p
            .differences
            .iter()
            .filter(|d| d.change == change)
            .collect();
        if listed.is_empty() {
            continue;
        }
        // One line per row, in A's row order: each metric with B − A.
        let mut rows: Vec<(String, Vec<&Difference>)> = Vec::new();
        for d in listed.iter().copied() {
            match rows.last_mut() {
                Some((key, ds)) if *key == d.key() => ds.push(d),
                _ => rows.push((d.key(), vec![d])),
            }
        }
        let _ = writeln!(
            out,
            "\n### {title}: {} metric(s) in {} row(s)\n",
            listed.len(),
            rows.len()
        );
        for (key, ds) in rows {
            let metrics: Vec<String> = ds
                .iter()
                .map(|d| format!("{} {}", d.metric, d.difference.map_or("n/a".into(), signed)))
                .collect();
            let _ = writeln!(out, "- {}: {}", cell(&key), metrics.join(", "));
        }
    }
    if !p.unpaired_rows.is_empty() {
        let _ = writeln!(
            out,
            "\nRows whose differences have no interval because their runs do not pair ({}):\n",
            p.unpaired_rows.len()
        );
        // One line per reason, with how many rows share it and the first few.
        let mut by_reason: BTreeMap<&str, Vec<&str>> = BTreeMap::new();
        for u in &p.unpaired_rows {
            by_reason.entry(&u.why).or_default().push(&u.row);
        }
        for (why, rows) in by_reason {
            let shown: Vec<&str> = rows.iter().copied().take(3).collect();
            let more = if rows.len() > 3 {
                format!(", and {} more", rows.len() - 3)
            } else {
                String::new()
            };
            let _ = writeln!(
                out,
                "- {}: {} row(s) ({}{more})",
                cell(why),
                rows.len(),
                cell(&shown.join("; "))
            );
        }
    }
    if !p.differences.is_empty() {
        let all_horizons: Vec<&Difference> = p
            .differences
            .iter()
            .filter(|d| d.horizon == "all")
            .collect();
        let _ = writeln!(
            out,
            "\n## Changed cells over all horizons ({} of {} changed metrics; compare.json and compare.html hold every horizon)\n",
            all_horizons.len(),
            p.differences.len()
        );
        let _ = writeln!(
            out,
            "| predictor | family | regulation | metric | A | B | B − A [95 %] | change |"
        );
        let _ = writeln!(out, "|---|---|---|---|---|---|---|---|");
        for d in all_horizons {
            let change = match (&d.no_interval, d.change) {
                (Some(why), Change::NoInterval) => format!("no interval: {why}"),
                (_, c) => c.word().to_owned(),
            };
            let _ = writeln!(
                out,
                "| {} | {} | {} | {} | {} | {} | {} | {} |",
                cell(&d.predictor),
                cell(&d.family),
                cell(&d.regulation),
                d.metric,
                num(d.a),
                num(d.b),
                with_ci(d),
                cell(&change)
            );
        }
    }
    for (rows, side) in [(&p.only_in_a, "A"), (&p.only_in_b, "B")] {
        if rows.is_empty() {
            continue;
        }
        let _ = writeln!(
            out,
            "\n### Rows only in {side} ({}; not compared)\n",
            rows.len()
        );
        for r in rows.iter().take(ROWS_LISTED) {
            let _ = writeln!(out, "- {}", cell(r));
        }
        if rows.len() > ROWS_LISTED {
            let _ = writeln!(
                out,
                "- … and {} more (compare.json lists them all)",
                rows.len() - ROWS_LISTED
            );
        }
    }
}

#[cfg(test)]
mod tests;
