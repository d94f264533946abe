//! The report's unit tests: rows, intervals, comparisons, renderings.

use super::*;
use crate::metric::Metric;
use crate::metrics::{Cell, FrameInput, FrameScore, Sums};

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
