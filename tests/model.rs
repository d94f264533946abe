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

/// Batches of one to five graphs: for products that small nalgebra runs its own loop,
/// which wrote far outside the training step's row-major views (`train --batch 4` died of
/// a segmentation fault; an epoch ending in such a batch could corrupt the heap).
#[test]
fn training_in_batches_of_a_few_graphs_works() {
    let dir = tempfile::tempdir().expect("tempdir");
    let data = roundabout_samples(dir.path());
    for batch in ["1", "4"] {
        let model = dir.path().join(format!("batch-{batch}"));
        let o = diabench(&[
            "train",
            "--data",
            path(&data),
            "--out",
            path(&model),
            "--epochs",
            "1",
            "--batch",
            batch,
            "--max-samples",
            "60",
            "--seed",
            "3",
        ]);
        assert!(o.status.success(), "--batch {batch}: {}", stderr(&o));
        let losses = std::fs::read_to_string(model.join("loss.csv")).expect("loss.csv");
        let epoch = losses.lines().nth(1).expect("one epoch");
        assert!(
            epoch
                .split(',')
                .all(|v| v.parse::<f64>().is_ok_and(f64::is_finite)),
            "--batch {batch}: {epoch}"
        );
    }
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

/// Two `diabench train` processes with one seed give the same model — the SGN and the
/// mlp3 baseline: the same loss curve, byte-identical `model.bpk` — and the two models
/// score identically.
#[test]
fn seeded_training_through_the_binary_is_reproducible_for_sgn_and_mlp3() {
    let dir = tempfile::tempdir().expect("tempdir");
    let data = roundabout_samples(dir.path());
    for variant in ["full", "mlp3"] {
        let train = |out: &std::path::Path| {
            let o = diabench(&[
                "train",
                "--data",
                path(&data),
                "--out",
                path(out),
                "--variant",
                variant,
                "--epochs",
                "2",
                "--stride",
                "8",
                "--interactive-only",
                "--seed",
                "9",
            ]);
            assert!(o.status.success(), "{}", stderr(&o));
            assert!(out.join("loss.png").is_file());
            std::fs::read_to_string(out.join("loss.csv")).expect("loss.csv")
        };
        let (a, b) = (
            dir.path().join(format!("{variant}-a")),
            dir.path().join(format!("{variant}-b")),
        );
        assert_eq!(train(&a), train(&b), "{variant}: the loss curves differ");
        let weights = |d: &std::path::Path| std::fs::read(d.join("model.bpk")).expect("model.bpk");
        assert!(
            weights(&a) == weights(&b),
            "{variant}: model.bpk differs between two seeded runs"
        );
        let kind = if variant == "mlp3" { "mlp3" } else { "sgn" };
        let spec = format!("a={kind}:{},b={kind}:{}", path(&a), path(&b));
        let o = diabench(&["score", "--data", path(&data), "--predictors", &spec]);
        assert!(o.status.success(), "{}", stderr(&o));
        let rows: Vec<String> = stdout(&o)
            .lines()
            .filter(|l| l.starts_with("| a ") || l.starts_with("| b "))
            .map(|l| l[3..].to_owned())
            .collect();
        assert_eq!(rows.len(), 4, "{}", stdout(&o));
        assert_eq!(rows[0], rows[2], "{variant}: interactive rows differ");
        assert_eq!(rows[1], rows[3], "{variant}: all-frame rows differ");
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
