//! The benchmark end to end on the tiny CI suite: determinism across worker counts,
//! resume after a lost worker, the regression gate, and clear errors on bad input.

use std::path::Path;

use diabench_tests::support::{self, diabench, stderr, stdout};

fn suite() -> String {
    support::repo_root()
        .join("scenarios/suites/ci.toml")
        .to_string_lossy()
        .into_owned()
}

fn bench(out: &Path, extra: &[&str]) -> std::process::Output {
    let out_s = out.to_string_lossy().into_owned();
    let s = suite();
    let mut args = vec!["bench", "--suite", s.as_str(), "--out", out_s.as_str()];
    args.extend_from_slice(extra);
    diabench(&args)
}

fn report(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("report.json")).expect("report.json");
    serde_json::from_str(&text).expect("JSON")
}

/// The parts of a report that must not depend on how it was run.
fn stable(
    r: &serde_json::Value,
) -> (
    serde_json::Value,
    serde_json::Value,
    serde_json::Value,
    serde_json::Value,
) {
    (
        r["results"].clone(),
        r["comparisons"].clone(),
        r["suite"].clone(),
        r["seed"].clone(),
    )
}

#[test]
fn one_and_two_workers_give_the_same_report_and_resume_completes_a_lost_scene() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    let o = bench(&a, &["--jobs", "1"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = bench(&b, &["--jobs", "2"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (ra, rb) = (report(&a), report(&b));
    assert_eq!(stable(&ra), stable(&rb));
    // Schema of the contract.
    for key in ["suite", "seed", "versions", "results", "timing"] {
        assert!(ra.get(key).is_some(), "{key}");
    }
    let row = &ra["results"][0];
    for key in [
        "predictor",
        "family",
        "regulation",
        "horizon",
        "counts",
        "metrics",
    ] {
        assert!(row.get(key).is_some(), "{key}");
    }
    for key in [
        "runs",
        "events",
        "frames",
        "dropped_frames",
        "collisions",
        "teleports",
    ] {
        assert!(row["counts"].get(key).is_some(), "{key}");
    }
    for metric in [
        "accuracy",
        "top2_accuracy",
        "nll_class",
        "brier",
        "ece",
        "rmse_t",
        "std_t",
        "rmse_s1",
        "std_s1",
        "rmse_s2",
        "std_s2",
        "nll_gmm",
        "coverage_50",
        "coverage_90",
        "anticipation_s",
        "flip_rate",
    ] {
        assert!(
            row["metrics"][metric]["ci"]
                .as_array()
                .is_some_and(|c| c.len() == 2),
            "{metric}"
        );
    }
    assert!(
        std::fs::read_to_string(a.join("report.md"))
            .expect("md")
            .contains("## Reading")
    );
    // A worker lost its scene: its result is gone. --resume runs only that scene.
    let runs: Vec<_> = std::fs::read_dir(b.join("runs/t-intersection"))
        .expect("runs")
        .filter_map(Result::ok)
        .map(|e| e.path())
        .collect();
    assert_eq!(runs.len(), 2);
    let kept_before = std::fs::read(&runs[1]).expect("kept");
    std::fs::remove_file(&runs[0]).expect("remove");
    let o = bench(&b, &["--jobs", "2", "--resume"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("1 to run"), "{}", stderr(&o));
    assert_eq!(
        std::fs::read(&runs[1]).expect("kept"),
        kept_before,
        "the finished scene was left alone"
    );
    assert_eq!(stable(&report(&b)), stable(&ra));
}

#[test]
fn the_gate_passes_on_the_report_itself_and_fails_on_a_better_baseline() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("r");
    assert!(bench(&out, &["--jobs", "2"]).status.success());
    let report_path = out.join("report.json");
    let r = report_path.to_string_lossy().into_owned();
    let o = diabench(&["check", "--report", &r, "--baseline", &r]);
    assert_eq!(o.status.code(), Some(0), "{}", stdout(&o));
    let mut better = report(&out);
    for row in better["results"].as_array_mut().expect("rows") {
        if let Some(v) = row["metrics"]["accuracy"]["value"].as_f64() {
            row["metrics"]["accuracy"]["value"] = serde_json::json!(v + 0.1);
        }
    }
    let baseline = dir.path().join("better.json");
    std::fs::write(&baseline, serde_json::to_string(&better).expect("JSON")).expect("write");
    let o = diabench(&[
        "check",
        "--report",
        &r,
        "--baseline",
        baseline.to_str().expect("utf-8"),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stdout(&o).contains("accuracy") && stdout(&o).contains("regression"),
        "{}",
        stdout(&o)
    );
}

#[test]
fn bad_suites_predictors_and_models_fail_clearly_without_a_report() {
    let dir = tempfile::tempdir().expect("tempdir");
    let broken = dir.path().join("broken.toml");
    std::fs::write(&broken, "name = \"x\"\nseed = [\n").expect("write");
    let out = dir.path().join("out");
    let o = diabench(&[
        "bench",
        "--suite",
        broken.to_str().expect("utf-8"),
        "--out",
        out.to_str().expect("utf-8"),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("broken.toml"), "{}", stderr(&o));
    for predictors in ["oracle", "sgn:/nonexistent/model"] {
        let o = bench(&out, &["--predictors", predictors]);
        assert_eq!(o.status.code(), Some(1), "{predictors}");
        assert!(!stderr(&o).contains("panicked"), "{}", stderr(&o));
    }
    assert!(!out.join("report.json").exists(), "no half-written report");
    let o = diabench(&[
        "check",
        "--report",
        "/nonexistent.json",
        "--baseline",
        "/nonexistent.json",
    ]);
    assert_eq!(o.status.code(), Some(1));
}
