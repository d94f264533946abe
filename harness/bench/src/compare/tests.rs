//! compare's unit tests on hand-built runs and the reports `build_report` makes of them.

use std::collections::BTreeMap;

use serde_json::{Value, json};

use super::*;
use crate::metrics::{Cell, FrameInput, FrameScore};
use crate::report::{ReportContext, build_report};

/// Sums of frames that each give the true node (node 0 of two) probability `p`.
fn frames(ps: &[f64]) -> Sums {
    let mut sums = Sums::default();
    for &p in ps {
        sums.add(&FrameScore::of(&FrameInput {
            probs: &[p, 1.0 - p],
            mixture: &[],
            class: 0,
            y: [1.0, 2.0, 3.0],
        }));
    }
    sums
}

/// Run `k` (of regulation `yield` or `stop` by parity) scored for each (label, the true
/// node's probability in its frames).
fn run(k: usize, scored: &[(&str, Vec<f64>)]) -> RunResult {
    let regulation = if k.is_multiple_of(2) { "yield" } else { "stop" };
    RunResult {
        cells: scored
            .iter()
            .map(|(label, ps)| {
                (
                    Cell {
                        predictor: (*label).into(),
                        regulation: regulation.into(),
                        horizon: "0-1".into(),
                        interactive: true,
                    },
                    frames(ps),
                )
            })
            .collect(),
        events: 1,
        frames: 3,
        ..RunResult::empty(&format!("scene-{k:03}"), "fam", regulation)
    }
}

/// Six runs: `sgn` with its true-node probabilities shifted by `shift`, `cv` at 0.45
/// and `prior` at 0.5, varied by run.
fn runs(shift: f64) -> Vec<RunResult> {
    (0..6)
        .map(|k| {
            let base = 0.35 + 0.05 * k as f64;
            run(
                k,
                &[
                    (
                        "sgn",
                        vec![base + shift, base + 0.2 + shift, base + 0.1 + shift],
                    ),
                    ("cv", vec![0.45 - 0.02 * k as f64, 0.4, 0.55]),
                    ("prior", vec![0.5, 0.5 - 0.01 * k as f64, 0.52]),
                ],
            )
        })
        .collect()
}

const PREDICTORS: [&str; 3] = ["sgn", "cv", "prior"];

fn report(runs: &[RunResult]) -> Value {
    let predictors: Vec<String> = PREDICTORS.iter().map(|p| (*p).to_owned()).collect();
    let report = build_report(
        ReportContext {
            suite: "s",
            seed: 7,
            min_runs: 2,
            regulation_order: BTreeMap::new(),
            cache: Value::Null,
            versions: BTreeMap::new(),
            config: json!({"extraction": {"h": 1, "range": 50.0}, "end_s": 60.0, "predictors": PREDICTORS}),
            failed: Vec::new(),
            reference: Some("sgn".into()),
            stopped: false,
            transfer: None,
        },
        runs,
        &predictors,
    );
    serde_json::to_value(&report).expect("a report is JSON")
}

fn input(label: &str, runs: Vec<RunResult>) -> Input {
    let r = report(&runs);
    Input::new(label, &format!("/out/{label}"), r, Some(runs)).expect("a report")
}

fn find<'a>(p: &'a Pairwise, predictor: &str, regulation: &str, metric: &str) -> &'a Difference {
    p.differences
        .iter()
        .find(|d| {
            d.predictor == predictor
                && d.family == "fam"
                && d.regulation == regulation
                && d.horizon == "all"
                && d.metric == metric
        })
        .unwrap_or_else(|| panic!("no {predictor} {regulation} {metric} among the differences"))
}

#[test]
fn a_report_against_itself_has_no_differences_and_the_outputs_are_byte_identical() {
    let inputs = [input("A", runs(0.0)), input("B", runs(0.0))];
    let c = compare(&inputs);
    assert!(c.comparable && c.not_comparable.is_empty() && c.also_different.is_empty());
    let p = c.pairwise.as_ref().expect("two comparable reports");
    assert!(p.differences.is_empty(), "{:?}", p.differences);
    assert!(
        p.rows > 20 && p.metrics > 100,
        "{} rows, {} metrics",
        p.rows,
        p.metrics
    );
    assert_eq!(p.tally.unchanged, p.metrics);
    assert!(p.only_in_a.is_empty() && p.only_in_b.is_empty());
    let md = c.markdown();
    assert!(md.contains("No differences: all "), "{md}");
    let again = compare(&inputs);
    assert_eq!(c.markdown(), again.markdown());
    assert_eq!(c.json(), again.json());
    assert_eq!(c.html(), again.html());
}

#[test]
fn a_better_model_is_better_beyond_its_paired_interval_by_each_metrics_direction() {
    let (a, b) = (input("A", runs(0.0)), input("B", runs(0.15)));
    let c = compare(&[a.clone(), b.clone()]);
    let p = c.pairwise.as_ref().expect("pairwise");
    // Higher is better: the accuracy gain over the prior rises on every run.
    let gain = find(p, "sgn", "all", "skill_accuracy");
    assert_eq!(gain.change, Change::Better, "{gain:?}");
    assert!(gain.ci.is_some_and(|[lo, _]| lo > 0.0), "{gain:?}");
    assert_eq!(gain.paired_runs, 6);
    // Lower is better: the class NLL falls, and that is better too.
    let nll = find(p, "sgn", "all", "nll_class");
    assert!(nll.difference.is_some_and(|d| d < 0.0), "{nll:?}");
    assert_eq!(nll.change, Change::Better, "{nll:?}");
    // The difference is B's value minus A's, as the reports give them.
    let value = |input: &Input, metric: &str| {
        input
            .view
            .results
            .iter()
            .find(|r| {
                r.predictor == "sgn"
                    && r.family == "fam"
                    && r.regulation == "all"
                    && r.horizon == "all"
            })
            .and_then(|r| r.metrics[metric].value)
            .expect("a value")
    };
    let expected = value(&b, "nll_class") - value(&a, "nll_class");
    assert!((nll.difference.expect("d") - expected).abs() < 1e-12);
    // Nothing of cv or the prior moved.
    assert!(
        p.differences.iter().all(|d| d.predictor == "sgn"),
        "{:?}",
        p.differences
    );
    assert!(p.tally.better > 0 && p.tally.worse == 0, "{:?}", p.tally);
    // A regulation cell of three runs resamples its own runs; the macro row has none.
    assert_eq!(find(p, "sgn", "yield", "nll_class").paired_runs, 3);
    let macro_row = p
        .differences
        .iter()
        .find(|d| d.family == "macro" && d.metric == "nll_class")
        .expect("macro");
    assert!(
        macro_row.ci.is_none()
            && macro_row
                .no_interval
                .as_deref()
                .is_some_and(|w| w.contains("mean over families"))
    );
    let md = c.markdown();
    assert!(md.contains("### Better in B"), "{md}");
    let line = md
        .lines()
        .find(|l| l.starts_with("- sgn / fam / all / all: "))
        .unwrap_or_else(|| panic!("the row is listed: {md}"));
    assert!(
        line.contains("nll_class -0.") && line.contains("skill_accuracy +0."),
        "{line}"
    );
    assert!(!md.contains("### Worse in B"), "{md}");
    // The other way round, the same differences are worse.
    let back = compare(&[b, a]);
    let nll = find(
        back.pairwise.as_ref().expect("pairwise"),
        "sgn",
        "all",
        "nll_class",
    );
    assert_eq!(nll.change, Change::Worse, "{nll:?}");
    assert!(back.markdown().contains("### Worse in B"));
}

#[test]
fn runs_that_do_not_pair_give_the_difference_without_an_interval_and_say_why() {
    let a = input("A", runs(0.0));
    let mut lone = input("B", runs(0.15));
    lone.runs = None;
    let c = compare(&[a.clone(), lone]);
    let p = c.pairwise.as_ref().expect("pairwise");
    assert!(!p.differences.is_empty());
    for d in &p.differences {
        assert!(d.ci.is_none() && d.change == Change::NoInterval, "{d:?}");
        assert_eq!(d.paired_runs, 0);
    }
    let nll = find(p, "sgn", "all", "nll_class");
    assert_eq!(nll.no_interval.as_deref(), Some("B has no runs/"));
    assert!(nll.difference.is_some_and(|d| d < 0.0));
    assert!(c.markdown().contains("B has no runs/"), "{}", c.markdown());
    // Other scenes in B: the runs differ, counted on both sides.
    let mut renamed = runs(0.15);
    renamed[0].scene = "elsewhere".into();
    let c = compare(&[a.clone(), input("B", renamed)]);
    let nll = find(
        c.pairwise.as_ref().expect("pairwise"),
        "sgn",
        "all",
        "nll_class",
    );
    assert_eq!(
        nll.no_interval.as_deref(),
        Some("the runs differ: 1 only in A, 1 only in B")
    );
    // The yield cell still pairs: scene 0 was a yield run, the stop runs are all there.
    let stop = find(
        c.pairwise.as_ref().expect("pairwise"),
        "sgn",
        "stop",
        "nll_class",
    );
    assert_eq!(stop.paired_runs, 3, "{stop:?}");
}

#[test]
fn runs_that_do_not_give_their_reports_values_are_not_paired() {
    let a = input("A", runs(0.0));
    let mut b = input("B", runs(0.15));
    // B's runs edited after its report was made.
    if let Some(runs) = b.runs.as_mut() {
        runs[1].cells[0].1 = frames(&[0.9, 0.9, 0.9]);
    }
    let c = compare(&[a, b]);
    let nll = find(
        c.pairwise.as_ref().expect("pairwise"),
        "sgn",
        "all",
        "nll_class",
    );
    assert!(nll.ci.is_none());
    assert!(
        nll.no_interval
            .as_deref()
            .is_some_and(|w| w.starts_with("B's runs do not give its report's")),
        "{nll:?}"
    );
}

#[test]
fn reports_of_another_suite_seed_extraction_or_end_are_not_comparable_naming_each() {
    let a = input("A", runs(0.0));
    let mut other = report(&runs(0.0));
    other["suite"] = json!("default");
    other["seed"] = json!(8);
    other["config"]["extraction"]["h"] = json!(2);
    other["config"]["end_s"] = json!(30.0);
    let b = Input::new("B", "/out/B", other, Some(runs(0.0))).expect("a report");
    let c = compare(&[a.clone(), b.clone()]);
    assert!(!c.comparable && c.pairwise.is_none());
    assert_eq!(
        c.not_comparable,
        [
            "suite: s vs default",
            "seed: 7 vs 8",
            "extraction settings: h 1 vs 2",
            "--end: 60.0 vs 30.0"
        ]
    );
    let md = c.markdown();
    assert!(
        md.contains("**Not comparable**") && md.contains("- seed: 7 vs 8"),
        "{md}"
    );
    assert!(!md.contains("## Summary"), "{md}");
    // Three reports: each difference says which report it is in.
    let mut c_input = b;
    c_input.label = "C".into();
    let c = compare(&[a.clone(), a.clone(), c_input]);
    assert!(!c.comparable && c.leaderboards.is_empty());
    assert!(
        c.not_comparable
            .contains(&"seed: 7 in A, 8 in C".to_owned()),
        "{:?}",
        c.not_comparable
    );
    // Another predictor list is named, and the reports still compare.
    let mut fewer = report(&runs(0.0));
    fewer["config"]["predictors"] = json!(["sgn", "prior"]);
    let c = compare(&[
        a,
        Input::new("B", "/out/B", fewer, Some(runs(0.0))).expect("report"),
    ]);
    assert!(c.comparable);
    assert_eq!(
        c.also_different,
        [
            "predictors: sgn, cv, prior vs sgn, prior (rows of a predictor in one report only are listed, not compared)"
        ]
    );
}

fn provenance(extraction: Value, digest: &str) -> crate::RunProvenance {
    crate::RunProvenance {
        predictors: vec![
            ("sgn".into(), digest.into()),
            ("prior".into(), "prior:p".into()),
        ],
        extraction,
        end_s: 60.0,
        diabench: "0.1.0".into(),
        binary: "bin".into(),
    }
}

#[test]
fn the_runs_records_name_other_extraction_settings_and_other_models() {
    let with = |extraction: Value, digest: &str| {
        let mut rs = runs(0.0);
        for r in &mut rs {
            r.provenance = Some(provenance(extraction.clone(), digest));
        }
        input("X", rs)
    };
    let a = with(json!({"h": 1}), "sgn:aaaa");
    let c = compare(&[a.clone(), with(json!({"h": 3}), "sgn:aaaa")]);
    assert_eq!(
        c.not_comparable,
        ["extraction settings (the runs' record): h 1 vs 3"]
    );
    // Another model under the same label compares, named.
    let c = compare(&[a, with(json!({"h": 1}), "sgn:bbbb")]);
    assert!(c.comparable);
    assert_eq!(
        c.also_different,
        ["sgn's model or file: sgn:aaaa vs sgn:bbbb"]
    );
}

#[test]
fn three_reports_rank_predictors_by_skill_with_one_column_per_report() {
    let inputs = [
        input("A", runs(0.0)),
        input("B", runs(0.15)),
        input("C", runs(-0.05)),
    ];
    let c = compare(&inputs);
    assert!(c.comparable && c.pairwise.is_none());
    let board = c
        .leaderboards
        .iter()
        .find(|b| b.metric == "skill_accuracy" && b.family == "all")
        .expect("the headline leaderboard");
    let order: Vec<&str> = board
        .standings
        .iter()
        .map(|s| s.predictor.as_str())
        .collect();
    assert_eq!(
        order,
        ["sgn", "cv"],
        "the prior is the bar, not a contestant"
    );
    let sgn = &board.standings[0];
    assert_eq!(sgn.values.len(), 3);
    let values: Vec<f64> = sgn.values.iter().flatten().map(|v| v.value).collect();
    assert!(values[1] > values[0] && values[0] > values[2], "{values:?}");
    assert!(sgn.values.iter().flatten().all(|v| v.ci.is_some()));
    let md = c.markdown();
    assert!(md.contains("### Accuracy gain over the prior"), "{md}");
    assert!(
        md.contains("| family | rank | predictor | A | B | C | mean |"),
        "{md}"
    );
    assert!(md.contains("| all | 1 | sgn | "), "{md}");
    assert!(c.html().contains("leaderboard-skill_accuracy"));
}

#[test]
fn the_page_is_self_contained_and_escapes_every_text() {
    let mut odd = runs(0.0);
    for r in &mut odd {
        r.family = "<b>fam&co</b>".into();
    }
    let mut better = odd.clone();
    for r in &mut better {
        r.cells[0].1 = frames(&[0.9, 0.8, 0.95]);
    }
    let c = compare(&[input("A", odd), input("B", better)]);
    let html = c.html();
    assert!(html.contains("&lt;b&gt;fam&amp;co&lt;/b&gt;"), "escaped");
    assert!(!html.contains("<b>fam"), "never raw");
    for network in ["http://", "https://", " src=", "<link", "@import"] {
        assert!(!html.contains(network), "{network}");
    }
    assert!(html.contains("<table class=\"sortable\" id=\"changed\">"));
    assert!(html.starts_with("<!DOCTYPE html>") && html.trim_end().ends_with("</html>"));
}

#[test]
fn a_spread_moves_without_a_direction_and_intervals_holding_zero_are_within() {
    assert_eq!(
        change(Some([0.1, 0.2]), Direction::HigherIsBetter),
        Change::Better
    );
    assert_eq!(
        change(Some([0.1, 0.2]), Direction::LowerIsBetter),
        Change::Worse
    );
    assert_eq!(
        change(Some([-0.2, -0.1]), Direction::LowerIsBetter),
        Change::Better
    );
    assert_eq!(change(Some([0.1, 0.2]), Direction::Neither), Change::Moved);
    assert_eq!(
        change(Some([0.0, 0.2]), Direction::HigherIsBetter),
        Change::Within
    );
    assert_eq!(change(None, Direction::HigherIsBetter), Change::NoInterval);
    assert_eq!(signed(0.0001), "+1.0e-4");
    assert_eq!(signed(-0.0), "0");
    assert_eq!(num(Some(-0.0)), "0.000");
}

#[test]
fn a_file_that_is_not_a_report_is_refused() {
    for bad in [
        json!({"results": 3}),
        json!({"suite": "s", "seed": 1}),
        json!([1, 2]),
    ] {
        assert!(
            Input::new("A", "a.json", bad.clone(), None).is_err(),
            "{bad}"
        );
    }
}
