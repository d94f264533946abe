//! The CI gate: a report's metrics against a golden baseline (`diabench check`). Pure:
//! it reads two parsed report.json values.

use serde_json::Value;

use crate::metric::{Direction, Metric};

fn key(row: &Value) -> String {
    ["predictor", "family", "regulation", "horizon"]
        .map(|k| row[k].as_str().unwrap_or("?").to_owned())
        .join(" / ")
}

/// What a report's value of a metric is, where the baseline has a number.
enum Found {
    Value(f64),
    /// Missing, null (serde writes NaN as null) or not a number: a regression too.
    Broken(&'static str),
}

fn found(now: &Value, metric: &str) -> Found {
    match now["metrics"].get(metric).map(|m| &m["value"]) {
        None => Found::Broken("missing from the report"),
        Some(Value::Null) => Found::Broken("null in the report (not computed: NaN)"),
        Some(v) => v.as_f64().filter(|x| x.is_finite()).map_or(
            Found::Broken("not a finite number in the report"),
            Found::Value,
        ),
    }
}

/// Whether a baseline row rests on fewer runs than its suite's `min_runs`: such a cell
/// has no interval in the report, and the gate holds nothing to it. (A baseline without
/// `min_runs` predates the setting: every row is gated.)
fn too_few_runs(row: &Value, baseline: &Value) -> bool {
    let min_runs = baseline["min_runs"].as_u64().unwrap_or(0);
    row["counts"]["runs"]
        .as_u64()
        .is_some_and(|runs| runs < min_runs)
}

/// What makes two reports comparable — the suite, its seed, the extraction settings and
/// `--end` — where they differ: (what, `a`'s value, `b`'s value), one entry each (empty:
/// comparable). Rows of reports of different suites never pair, and a gate over them
/// would list every row as missing. The one list `check` and `compare` share.
pub fn differing(a: &Value, b: &Value) -> Vec<(&'static str, Value, Value)> {
    let fields: [(&'static str, &[&str]); 4] = [
        ("suite", &["suite"]),
        ("seed", &["seed"]),
        ("extraction settings", &["config", "extraction"]),
        ("--end", &["config", "end_s"]),
    ];
    fields
        .iter()
        .filter_map(|&(name, path)| {
            let at = |v: &Value| path.iter().fold(v.clone(), |v, k| v[*k].clone());
            let (x, y) = (at(a), at(b));
            (x != y).then_some((name, x, y))
        })
        .collect()
}

/// [`differing`] as `check` prints it, one line each (empty: comparable).
pub fn differences(report: &Value, baseline: &Value) -> Vec<String> {
    differing(report, baseline)
        .into_iter()
        .map(|(name, a, b)| format!("{name}: {a} in the report, {b} in the baseline"))
        .collect()
}

/// The regressions, worst first (by how far past its tolerance each is: a row missing or
/// a value broken counts as the worst), and the rows they fall in.
pub fn summary(regressions: &[Regression]) -> (Vec<&Regression>, usize) {
    let mut worst: Vec<&Regression> = regressions.iter().collect();
    worst.sort_by(|a, b| b.excess.total_cmp(&a.excess).then(a.text.cmp(&b.text)));
    let mut rows: Vec<&str> = regressions.iter().map(|r| r.row.as_str()).collect();
    rows.sort_unstable();
    rows.dedup();
    (worst, rows.len())
}

/// One regression: its row, what it says, and how many tolerances past the allowed
/// worsening it is (∞ for a missing row or a broken value).
#[derive(Debug, Clone, PartialEq)]
pub struct Regression {
    pub row: String,
    pub text: String,
    pub excess: f64,
}

impl std::fmt::Display for Regression {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.text)
    }
}

/// Every gated metric of every baseline row against the report: (metrics compared, the
/// regressions). A row or metric the report lacks, or a value it cannot give, fails.
pub fn regressions(report: &Value, baseline: &Value, tolerance: f64) -> (usize, Vec<String>) {
    let (n, r) = gated(report, baseline, tolerance);
    (n, r.into_iter().map(|r| r.text).collect())
}

/// [`regressions`], each as a [`Regression`].
pub fn gated(report: &Value, baseline: &Value, tolerance: f64) -> (usize, Vec<Regression>) {
    let rows: Vec<&Value> = report["results"]
        .as_array()
        .map(|v| v.iter().collect())
        .unwrap_or_default();
    let mut out = Vec::new();
    let mut compared = 0;
    for base in baseline["results"].as_array().into_iter().flatten() {
        let k = key(base);
        if too_few_runs(base, baseline) {
            continue;
        }
        let Some(now) = rows.iter().find(|r| key(r) == k) else {
            out.push(Regression {
                row: k.clone(),
                text: format!("{k}: row missing from the report"),
                excess: f64::INFINITY,
            });
            continue;
        };
        for (name, b) in base["metrics"].as_object().into_iter().flatten() {
            let Some(metric) = Metric::from_name(name) else {
                out.push(Regression {
                    row: k.clone(),
                    text: format!("{k}: the baseline's metric `{name}` is unknown"),
                    excess: f64::INFINITY,
                });
                continue;
            };
            // Nothing to hold the report to where the baseline had no number.
            let Some(bv) = b["value"].as_f64().filter(|v| v.is_finite()) else {
                continue;
            };
            if !metric.is_gated() {
                continue;
            }
            compared += 1;
            let nv = match found(now, name) {
                Found::Value(v) => v,
                Found::Broken(why) => {
                    out.push(Regression {
                        row: k.clone(),
                        text: format!("{k}: {name} {bv:.4} in the baseline, {why}"),
                        excess: f64::INFINITY,
                    });
                    continue;
                }
            };
            let allowed = if metric.is_rate() {
                tolerance
            } else {
                tolerance * bv.abs().max(1e-9)
            };
            let higher_better = metric.direction() == Direction::HigherIsBetter;
            let worse = if higher_better { bv - nv } else { nv - bv };
            if worse > allowed {
                out.push(Regression {
                    row: k.clone(),
                    text: format!(
                        "{k}: {name} {bv:.4} → {nv:.4} ({}{:.4}, tolerance {allowed:.4})",
                        if higher_better { "−" } else { "+" },
                        worse
                    ),
                    excess: worse / allowed.max(1e-12),
                });
            }
        }
    }
    (compared, out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn report(metrics: Value) -> Value {
        json!({"results": [{
            "predictor": "sgn", "family": "t", "regulation": "all", "horizon": "all",
            "metrics": metrics,
        }]})
    }

    fn baseline() -> Value {
        report(json!({
            "accuracy": {"value": 0.8, "ci": [0.7, 0.9]},
            "nll_class": {"value": 0.5, "ci": [0.4, 0.6]},
            "std_t": {"value": 1.0, "ci": [0.9, 1.1]},
        }))
    }

    fn check(now: Value) -> (usize, Vec<String>) {
        regressions(&report(now), &baseline(), 0.02)
    }

    #[test]
    fn equal_and_within_tolerance_pass() {
        let (n, r) = check(json!({
            "accuracy": {"value": 0.79, "ci": [0.7, 0.9]},
            "nll_class": {"value": 0.505, "ci": [0.4, 0.6]},
            "std_t": {"value": 9.0, "ci": [0.9, 1.1]},
        }));
        assert_eq!((n, r.len()), (2, 0), "{r:?}");
    }

    #[test]
    fn a_worse_metric_fails_naming_it() {
        let (_, r) = check(json!({
            "accuracy": {"value": 0.7, "ci": [0.6, 0.8]},
            "nll_class": {"value": 0.5, "ci": [0.4, 0.6]},
        }));
        assert_eq!(r.len(), 1, "{r:?}");
        assert!(r[0].contains("accuracy 0.8000 → 0.7000"), "{r:?}");
    }

    #[test]
    fn a_missing_null_or_non_numeric_metric_fails() {
        for (value, why) in [
            (None, "missing"),
            (Some(Value::Null), "null"),
            (Some(json!("0.8")), "not a finite number"),
        ] {
            let mut metrics = json!({"nll_class": {"value": 0.5, "ci": [0.4, 0.6]}});
            if let Some(v) = value {
                metrics["accuracy"] = json!({"value": v, "ci": [0.7, 0.9]});
            }
            let (_, r) = check(metrics);
            assert_eq!(r.len(), 1, "{why}: {r:?}");
            assert!(r[0].contains("accuracy") && r[0].contains(why), "{r:?}");
        }
    }

    #[test]
    fn a_missing_row_fails() {
        let (_, r) = regressions(&json!({"results": []}), &baseline(), 0.02);
        assert_eq!(r, ["sgn / t / all / all: row missing from the report"]);
    }

    #[test]
    fn reports_of_another_suite_seed_or_setting_are_named_not_compared_row_by_row() {
        let a =
            json!({"suite": "ci", "seed": 7, "config": {"extraction": {"h": 1}, "end_s": 3600.0}});
        assert!(differences(&a, &a).is_empty());
        let mut b = a.clone();
        b["suite"] = json!("default");
        b["config"]["end_s"] = json!(60.0);
        assert_eq!(
            differences(&a, &b),
            [
                "suite: \"ci\" in the report, \"default\" in the baseline",
                "--end: 3600.0 in the report, 60.0 in the baseline"
            ]
        );
    }

    #[test]
    fn the_summary_puts_the_worst_first_and_counts_rows() {
        let (_, r) = gated(
            &report(json!({
                "accuracy": {"value": 0.5, "ci": [0.4, 0.6]},
                "nll_class": {"value": 0.6, "ci": [0.5, 0.7]},
            })),
            &baseline(),
            0.02,
        );
        let (worst, rows) = summary(&r);
        assert_eq!(rows, 1);
        assert!(worst[0].text.contains("accuracy"), "{worst:?}");
        assert!(worst[0].excess > worst[1].excess);
    }

    #[test]
    fn an_unknown_baseline_metric_fails() {
        let base = report(json!({"acuracy": {"value": 0.8, "ci": [0.7, 0.9]}}));
        let (_, r) = regressions(&baseline(), &base, 0.02);
        assert!(
            r.len() == 1 && r[0].contains("`acuracy` is unknown"),
            "{r:?}"
        );
    }
}
