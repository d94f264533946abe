//! `diabench compare` on real reports of the CI suite: a report against itself, against
//! a report of another suite, after a model change, against the golden baseline, three
//! at once, and bad inputs.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use diabench_tests::support::{self, diabench, stderr, stdout};
use serde_json::Value;

use crate::bench::{bench_suite, suite};

/// One bench run of the CI suite, shared by this file's tests (under
/// target/test-compare/, made once per test run).
fn ci_run() -> &'static Path {
    static RUN: OnceLock<PathBuf> = OnceLock::new();
    RUN.get_or_init(|| {
        let out = support::repo_root().join("target/test-compare/ci");
        let _ = std::fs::remove_dir_all(&out);
        let o = bench_suite(Path::new(&suite()), &out, &["--jobs", "2"]);
        assert!(o.status.success(), "{}", stderr(&o));
        out
    })
}

fn text(path: &Path) -> String {
    path.to_str().expect("utf-8").to_owned()
}

fn compare(args: &[&str]) -> std::process::Output {
    let mut all = vec!["compare"];
    all.extend_from_slice(args);
    diabench(&all)
}

fn json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).expect("read")).expect("JSON")
}

#[test]
fn compare_of_a_report_with_itself_finds_no_differences_and_writes_the_same_bytes_twice() {
    let run = ci_run();
    let dir = tempfile::tempdir().expect("tempdir");
    let (first, second) = (dir.path().join("first"), dir.path().join("second"));
    // A folder against its own report.json (a file named report.json brings its runs/).
    let report = run.join("report.json");
    for out in [&first, &second] {
        let o = compare(&[&text(run), &text(&report), "--out", &text(out)]);
        assert_eq!(o.status.code(), Some(0), "{}{}", stdout(&o), stderr(&o));
        assert!(
            stdout(&o).contains("No differences: all "),
            "{}",
            stdout(&o)
        );
        assert!(
            stdout(&o).contains("Comparable: the same suite"),
            "{}",
            stdout(&o)
        );
    }
    let c = json(&first.join("compare.json"));
    assert_eq!(c["comparable"], true);
    assert_eq!(c["reports"][1]["runs"], 2, "B's runs were read: {c}");
    assert!(
        c["pairwise"]["differences"]
            .as_array()
            .is_some_and(Vec::is_empty)
    );
    assert!(
        c["pairwise"]["metrics"].as_u64().is_some_and(|n| n > 1000),
        "{c}"
    );
    for file in ["compare.md", "compare.json", "compare.html"] {
        assert_eq!(
            std::fs::read(first.join(file)).expect("first"),
            std::fs::read(second.join(file)).expect("second"),
            "{file} differs between two runs"
        );
    }
    let html = std::fs::read_to_string(first.join("compare.html")).expect("html");
    assert!(html.starts_with("<!DOCTYPE html>") && html.contains("<style>"));
    assert!(
        !html.contains("http://") && !html.contains("https://"),
        "no network"
    );
    assert_eq!(
        std::fs::read_to_string(first.join("compare.md")).expect("md"),
        stdout(&compare(&[&text(run), &text(&report)])),
        "compare.md is what it prints"
    );
}

#[test]
fn compare_with_a_report_of_another_suite_exits_1_naming_what_differs() {
    let run = ci_run();
    let dir = tempfile::tempdir().expect("tempdir");
    let mut other = json(&run.join("report.json"));
    other["suite"] = serde_json::json!("default");
    other["seed"] = serde_json::json!(8);
    let other_dir = dir.path().join("other");
    std::fs::create_dir_all(&other_dir).expect("mkdir");
    std::fs::write(
        other_dir.join("report.json"),
        serde_json::to_string(&other).expect("JSON"),
    )
    .expect("write");
    let out = dir.path().join("cmp");
    let o = compare(&[&text(run), &text(&other_dir), "--out", &text(&out)]);
    assert_eq!(o.status.code(), Some(1), "{}{}", stdout(&o), stderr(&o));
    let printed = stdout(&o);
    assert!(printed.contains("**Not comparable**"), "{printed}");
    assert!(printed.contains("- suite: ci vs default"), "{printed}");
    assert!(printed.contains("- seed: 7 vs 8"), "{printed}");
    assert!(
        !printed.contains("## Summary") && !printed.contains("row missing"),
        "{printed}"
    );
    let c = json(&out.join("compare.json"));
    assert_eq!(c["comparable"], false);
    assert_eq!(c["not_comparable"][0], "suite: ci vs default");
}

#[test]
fn compare_after_a_model_change_lists_the_changed_rows_and_three_reports_a_leaderboard() {
    let run = ci_run();
    let dir = tempfile::tempdir().expect("tempdir");
    // The label `sgn` now names the shipped mlp3: only sgn's rows can change.
    let changed = dir.path().join("changed");
    let o = bench_suite(
        Path::new(&suite()),
        &changed,
        &["--jobs", "2", "--predictors", "sgn=mlp3,mlp3,cv,nearest"],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let out = dir.path().join("cmp");
    let o = compare(&[&text(run), &text(&changed), "--out", &text(&out)]);
    assert_eq!(o.status.code(), Some(0), "{}{}", stdout(&o), stderr(&o));
    let printed = stdout(&o);
    assert!(printed.contains("- sgn's model or file: sgn:"), "{printed}");
    assert!(
        printed.contains("## Changed cells over all horizons"),
        "{printed}"
    );
    let c = json(&out.join("compare.json"));
    let differences = c["pairwise"]["differences"]
        .as_array()
        .expect("differences");
    assert!(!differences.is_empty(), "{c}");
    for d in differences {
        assert_eq!(d["predictor"], "sgn", "another predictor's row moved: {d}");
    }
    let headline = differences
        .iter()
        .find(|d| {
            d["family"] == "t-intersection"
                && d["regulation"] == "all"
                && d["horizon"] == "all"
                && d["metric"] == "skill_accuracy"
        })
        .expect("the accuracy gain of sgn changed");
    assert_eq!(headline["paired_runs"], 2, "{headline}");
    assert!(headline["ci"].is_array(), "{headline}");
    let change = headline["change"].as_str().expect("change");
    assert!(
        ["better", "worse"].contains(&change),
        "another model moves the gain beyond its interval: {headline}"
    );
    let section = if change == "better" {
        "### Better in B"
    } else {
        "### Worse in B"
    };
    let listed = printed.split(section).nth(1).expect("the summary lists it");
    assert!(
        listed.contains("- sgn / t-intersection / all / all: ")
            && listed.contains("skill_accuracy "),
        "{printed}"
    );
    // A cell of one run pairs but has no interval, and says so.
    let single = differences
        .iter()
        .find(|d| {
            d["regulation"] == "yield"
                && d["family"] == "t-intersection"
                && d["metric"] == "accuracy"
        })
        .expect("a yield cell");
    assert_eq!(single["no_interval"], "a single run", "{single}");
    // Three reports: a leaderboard by the accuracy gain, one column each.
    let o = compare(&[&text(run), &text(&changed), &text(run)]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let printed = stdout(&o);
    assert!(
        printed.contains("### Accuracy gain over the prior")
            && printed.contains("| family | rank | predictor | A | B | C | mean |")
            && printed.contains("| all | 1 | "),
        "{printed}"
    );
}

#[test]
fn compare_with_the_golden_baseline_gives_every_difference_without_an_interval() {
    let baseline = support::repo_root().join("scenarios/suites/ci.baseline.json");
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("cmp");
    let o = compare(&[&text(ci_run()), &text(&baseline), "--out", &text(&out)]);
    assert_eq!(o.status.code(), Some(0), "{}{}", stdout(&o), stderr(&o));
    assert!(stdout(&o).contains("| no runs/ |"), "{}", stdout(&o));
    // The baseline is a lone file: whatever differs comes without an interval.
    let c = json(&out.join("compare.json"));
    assert_eq!(c["reports"][1]["runs"], Value::Null);
    for d in c["pairwise"]["differences"]
        .as_array()
        .expect("differences")
    {
        assert!(d["ci"].is_null(), "{d}");
        assert!(
            d["no_interval"] == "B has no runs/" || d["family"] == "macro",
            "{d}"
        );
    }
}

#[test]
fn compare_refuses_missing_malformed_and_non_report_inputs_naming_the_file() {
    let dir = tempfile::tempdir().expect("tempdir");
    let run = ci_run();
    let o = compare(&[&text(run), "/nonexistent/out"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("/nonexistent/out/report.json: cannot read"),
        "{}",
        stderr(&o)
    );
    let broken = dir.path().join("broken.json");
    std::fs::write(&broken, "{\"suite\": ").expect("write");
    let not_a_report = dir.path().join("other.json");
    std::fs::write(&not_a_report, "{\"suite\": \"ci\", \"results\": 3}").expect("write");
    for (file, says) in [(&broken, "bad JSON"), (&not_a_report, "not a report")] {
        let o = compare(&[&text(run), &text(file)]);
        assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
        let err = stderr(&o);
        assert!(err.contains(&text(file)) && err.contains(says), "{err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    // A run result that is not one names its file.
    let copy = dir.path().join("copy");
    std::fs::create_dir_all(copy.join("runs/t-intersection")).expect("mkdir");
    std::fs::copy(run.join("report.json"), copy.join("report.json")).expect("copy");
    std::fs::write(copy.join("runs/t-intersection/x.json"), "[]").expect("write");
    let o = compare(&[&text(run), &text(&copy)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("x.json: not a run result"),
        "{}",
        stderr(&o)
    );
    // One report is not a comparison.
    let o = compare(&[&text(run)]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
}
