//! Training and scoring through the binary on real extracted samples.

use std::path::PathBuf;

use diabench_tests::support::{self, diabench, stderr, stdout};

fn path(p: &std::path::Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// Samples of the three roundabout scenes (three runs), 120 s each.
fn roundabout_samples(dir: &std::path::Path) -> PathBuf {
    let scenes: Vec<&PathBuf> = support::scenes()
        .iter()
        .filter(|s| s.to_string_lossy().contains("/roundabout-"))
        .collect();
    assert_eq!(scenes.len(), 3);
    let out = dir.join("rb.diab");
    let mut args = vec!["extract".to_owned()];
    for s in &scenes {
        args.extend(["--scenario".to_owned(), path(s).to_owned()]);
    }
    args.extend([
        "--out".to_owned(),
        path(&out).to_owned(),
        "--end".to_owned(),
        "120".to_owned(),
    ]);
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    let o = diabench(&refs);
    assert!(o.status.success(), "{}", stderr(&o));
    out
}

#[test]
fn train_then_score_with_the_model_and_the_baselines() {
    let dir = tempfile::tempdir().expect("tempdir");
    let data = roundabout_samples(dir.path());
    let model = dir.path().join("model");
    let o = diabench(&[
        "train",
        "--data",
        path(&data),
        "--out",
        path(&model),
        "--epochs",
        "1",
        "--stride",
        "8",
        "--interactive-only",
        "--seed",
        "3",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    for file in ["config.json", "model.bpk", "loss.csv", "loss.svg"] {
        assert!(model.join(file).is_file(), "{file} missing");
    }
    let card: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(model.join("config.json")).expect("card"))
            .expect("JSON");
    assert!(
        card["provenance"]["data"][0]["fnv1a"]
            .as_str()
            .is_some_and(|h| h.len() == 16)
    );
    assert!(!card["validation_runs"].as_array().expect("runs").is_empty());
    let spec = format!("sgn:{},cv,nearest", path(&model));
    let o = diabench(&["score", "--data", path(&data), "--predictors", &spec]);
    assert!(o.status.success(), "{}", stderr(&o));
    let table = stdout(&o);
    for name in [
        "| sgn (interactive)",
        "| cv (interactive)",
        "| nearest (all)",
    ] {
        assert!(table.contains(name), "{table}");
    }
}

#[test]
fn bad_model_inputs_exit_1_with_a_clear_message() {
    let o = diabench(&["score", "--data", "/nonexistent.diab", "--predictors", "cv"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("/nonexistent.diab"), "{}", stderr(&o));
    let dir = tempfile::tempdir().expect("tempdir");
    let junk = dir.path().join("junk.diab");
    std::fs::write(&junk, b"not samples").expect("write");
    let o = diabench(&["score", "--data", path(&junk), "--predictors", "oracle"]);
    assert_eq!(o.status.code(), Some(1));
    let o = diabench(&["score", "--data", path(&junk), "--predictors", "cv"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("magic"), "{}", stderr(&o));
    let o = diabench(&[
        "score",
        "--data",
        path(&junk),
        "--predictors",
        "sgn:/nonexistent/model",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(!stderr(&o).contains("panicked"), "{}", stderr(&o));
}
