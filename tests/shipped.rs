//! The shipped models stay honest: their training set, regenerated and extracted with
//! this code, has the samples they record (`samples_digest` in their provenance), and the
//! prior refits from it exactly. Retraining the SGN and mlp3 byte for byte takes minutes:
//! `make reproduce-models`, which CI runs after `make test`.

use std::path::{Path, PathBuf};

use diabench_tests::support::{diabench, repo_root, stderr};

/// Regenerates the default suite's `roundabout-3to5` set and extracts it into one file,
/// as the shipped models' READMEs do; the file and the digest `extract` printed.
fn regenerated_training_set(dir: &Path) -> (PathBuf, String) {
    let suite = repo_root().join("scenarios/suites/default.toml");
    let scenes = dir.join("scenes");
    let o = diabench(&[
        "generate",
        "--suite",
        suite.to_str().expect("utf-8"),
        "--set",
        "roundabout-3to5",
        "--out",
        scenes.to_str().expect("utf-8"),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let listed = String::from_utf8_lossy(&o.stdout).into_owned();
    let data = dir.join("train-roundabout.diab");
    let mut args = vec!["extract".to_owned()];
    for scene in listed.lines().filter(|l| !l.trim().is_empty()) {
        args.extend(["--scenario".to_owned(), scene.trim().to_owned()]);
    }
    args.extend(["--out".to_owned(), data.to_string_lossy().into_owned()]);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let o = diabench(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    let printed = stderr(&o)
        .lines()
        .find_map(|l| {
            l.strip_prefix("samples digest ")
                .map(|r| r[..32].to_owned())
        })
        .expect("extract prints the samples digest");
    (data, printed)
}

/// The samples digest a shipped model folder records.
fn recorded_digest(file: &str) -> String {
    let path = repo_root().join(file);
    let text = std::fs::read_to_string(&path).expect("shipped model file");
    let json: serde_json::Value = serde_json::from_str(&text).expect("JSON");
    json["provenance"]["samples_digest"]
        .as_str()
        .unwrap_or_else(|| panic!("{}: records no samples_digest", path.display()))
        .to_owned()
}

#[test]
fn the_shipped_models_training_samples_reproduce_and_the_prior_refits_exactly() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (data, printed) = regenerated_training_set(dir.path());
    // The digest extract printed is the samples' own, whatever the file's paths.
    let (header, read) = samples::read(&data).expect("samples");
    let mut digest = samples::ContentDigest::default();
    digest.add(&header, &read);
    assert_eq!(digest.hex(), printed);
    for file in [
        "models/sgn-roundabout/config.json",
        "models/mlp3-roundabout/config.json",
        "models/prior-roundabout/prior.json",
    ] {
        assert_eq!(
            recorded_digest(file),
            printed,
            "generation or extraction moved the shipped models' training samples: retrain \
             models/sgn-roundabout, models/mlp3-roundabout and models/prior-roundabout with \
             the commands in their READMEs (`make reproduce-models` checks them), then commit \
             the new models with the change"
        );
    }
    let refit = dir.path().join("prior");
    let o = diabench(&[
        "train",
        "--data",
        data.to_str().expect("utf-8"),
        "--out",
        refit.to_str().expect("utf-8"),
        "--variant",
        "prior",
        "--interactive-only",
        "--stride",
        "4",
        "--seed",
        "1",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let load = |dir: &Path| sgn::prior::PositionPrior::load(dir).expect("prior");
    let (shipped, again) = (
        load(&repo_root().join("models/prior-roundabout")),
        load(&refit),
    );
    assert_eq!(shipped.counts, again.counts);
    assert_eq!(shipped.train_runs, again.train_runs);
    assert_eq!(shipped.strength.to_bits(), again.strength.to_bits());
}
