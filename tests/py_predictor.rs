//! Python predictors in the loop (`--predictors py:PATH.py:CLASS`): the numpy baselines
//! of the `diabench` package score exactly like the Rust `cv` and `nearest`, in process
//! on random graphs and through `bench` on the CI suite; a predictor that raises or
//! answers wrongly fails its scene with a message that names it; one that cannot be
//! imported fails before any scene runs.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use diabench_tests::support::{self, diabench, stderr};
use predict_api::{Graph, Prediction, Predictor, feature as f};
use sumo_bridge::{PyPredictor, PySource};

fn repo(path: &str) -> String {
    support::repo_root()
        .join(path)
        .to_string_lossy()
        .into_owned()
}

fn ci_suite() -> String {
    repo("scenarios/suites/ci.toml")
}

fn broken(class: &str) -> String {
    format!("py:{}:{class}", repo("tests/py_predictors/broken.py"))
}

fn bench(out: &Path, predictors: &str) -> std::process::Output {
    let out = out.to_string_lossy();
    diabench(&[
        "bench",
        "--suite",
        &ci_suite(),
        "--out",
        &out,
        "--jobs",
        "2",
        "--predictors",
        predictors,
    ])
}

fn json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).expect("JSON")
}

/// A small seeded generator (the test needs no rand dependency).
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> u64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        self.0 >> 33
    }

    /// One of `n` evenly spaced values from `lo` in steps of `step`: coarse on purpose,
    /// so ties (between candidate gaps, at zero distance) happen.
    fn pick(&mut self, lo: f32, step: f32, n: u64) -> f32 {
        lo + step * (self.next() % n) as f32
    }
}

/// Random graphs of 1–6 nodes and 2 history steps, with the features the baselines read
/// on a coarse grid around the active point.
fn random_graphs(count: usize, seed: u64) -> Vec<Graph> {
    let mut rng = Lcg(seed);
    (0..count)
        .map(|_| {
            let nodes = 1 + (rng.next() % 6) as usize;
            let mut features = vec![0f32; nodes * 2 * 10];
            for node in 0..nodes {
                for step in 0..2 {
                    let at = (node * 2 + step) * 10;
                    let row = &mut features[at..at + 10];
                    row[f::V_F] = rng.pick(0.0, 0.5, 30);
                    row[f::V_R] = rng.pick(0.0, 0.5, 30);
                    row[f::D_LON_R] = rng.pick(-60.0, 2.5, 40);
                    row[f::D_LON_F] = row[f::D_LON_R] + rng.pick(0.0, 2.5, 30);
                    row[f::L] = row[f::D_LON_F] - row[f::D_LON_R];
                }
            }
            Graph::new(nodes, 2, 10, features).expect("shape")
        })
        .collect()
}

fn assert_same(rust: &[Prediction], python: &[Prediction], what: &str) {
    assert_eq!(rust.len(), python.len(), "{what}");
    for (g, (r, p)) in rust.iter().zip(python).enumerate() {
        assert_eq!(r.probs, p.probs, "{what}: graph {g}");
        assert_eq!(r.mixtures, p.mixtures, "{what}: graph {g}");
    }
}

#[test]
fn the_numpy_baselines_answer_exactly_like_the_rust_ones_on_random_graphs() {
    let graphs = random_graphs(2000, 14);
    let module = PySource::Module("diabench.baselines".into());
    for (class, rust) in [
        (
            "ConstantVelocity",
            &sgn::baselines::ConstantVelocity as &dyn Predictor,
        ),
        ("NearestGap", &sgn::baselines::NearestGap),
    ] {
        let python = PyPredictor::load(class, &module, class, None).expect("load");
        // One batch as in the loop, and graph by graph (offsets of one graph).
        let batch = python
            .predict_batch(&predict_api::Batch::of(&graphs))
            .expect("predict");
        assert_same(&rust.predict(&graphs).expect("rust"), &batch, class);
        let one = python.predict(&graphs[..1]).expect("predict one");
        assert_same(&rust.predict(&graphs[..1]).expect("rust"), &one, class);
    }
}

/// Per (family, regulation, horizon): the row's counts, metric values, reliability and
/// own-gap shares — everything but the bootstrap intervals, which are seeded by the
/// predictor's name.
fn rows_of(report: &serde_json::Value, predictor: &str) -> BTreeMap<String, serde_json::Value> {
    report["results"]
        .as_array()
        .expect("rows")
        .iter()
        .filter(|r| r["predictor"] == predictor)
        .map(|r| {
            let key = format!("{}|{}|{}", r["family"], r["regulation"], r["horizon"]);
            let values: BTreeMap<String, serde_json::Value> = r["metrics"]
                .as_object()
                .expect("metrics")
                .iter()
                .map(|(k, v)| (k.clone(), v["value"].clone()))
                .collect();
            let kept = serde_json::json!({
                "counts": r["counts"],
                "metrics": values,
                "reliability": r["reliability"],
                "own_gap": r["own_gap"],
            });
            (key, kept)
        })
        .collect()
}

/// Every run result's cells of a predictor, keyed by scene and cell.
fn cells_of(out: &Path, predictor: &str) -> BTreeMap<String, serde_json::Value> {
    let mut cells = BTreeMap::new();
    for set in std::fs::read_dir(out.join("runs")).expect("runs").flatten() {
        for run in std::fs::read_dir(set.path()).expect("set").flatten() {
            let result = json(&run.path());
            for cell in result["cells"].as_array().expect("cells") {
                if cell[0]["predictor"] == predictor {
                    let key = format!(
                        "{}|{}|{}|{}",
                        result["scene"],
                        cell[0]["regulation"],
                        cell[0]["horizon"],
                        cell[0]["interactive"]
                    );
                    cells.insert(key, cell[1].clone());
                }
            }
        }
    }
    cells
}

#[test]
fn numpy_cv_and_nearest_through_the_plug_in_give_the_rust_rows_on_the_ci_suite() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("r");
    let predictors = format!(
        "pycv=py:{}:ConstantVelocity,pynearest=py:diabench.baselines:NearestGap,cv,nearest",
        repo("examples/python/baselines.py")
    );
    let o = bench(&out, &predictors);
    assert!(o.status.success(), "{}", stderr(&o));
    let report = json(&out.join("report.json"));
    for (python, rust) in [("pycv", "cv"), ("pynearest", "nearest")] {
        let (p, r) = (rows_of(&report, python), rows_of(&report, rust));
        assert!(!r.is_empty(), "{rust} has rows");
        assert_eq!(p, r, "{python} vs {rust}: report rows");
        let (p, r) = (cells_of(&out, python), cells_of(&out, rust));
        assert!(r.len() >= 4, "{rust}: {} cells", r.len());
        assert_eq!(p, r, "{python} vs {rust}: per-run sums");
    }
}

#[test]
fn a_predictor_slower_than_the_predict_timeout_fails_its_scenes_with_that_message() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("r");
    let o = diabench(&[
        "bench",
        "--suite",
        &ci_suite(),
        "--out",
        &out.to_string_lossy(),
        "--jobs",
        "2",
        "--predictors",
        &format!("slow={},cv", broken("Sleeps")),
        "--predict-timeout",
        "0.1",
    ]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let report = json(&out.join("report.json"));
    let failed = report["failed_runs"]
        .as_array()
        .cloned()
        .unwrap_or_default();
    assert_eq!(failed.len(), 2, "{report}");
    for f in &failed {
        let reason = f["reason"].as_str().unwrap_or_default();
        assert!(
            reason.contains("predictor `slow` took ")
                && reason.contains("over the --predict-timeout of 0.1 s"),
            "{f}"
        );
    }
}

#[test]
fn a_predictor_that_raises_fails_every_scene_and_bench_exits_3_listing_them() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("r");
    let o = bench(&out, &format!("boom={},cv", broken("Raises")));
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(3), "{err}");
    assert!(
        err.contains("broken.py:Raises: ValueError: the model exploded on purpose (at broken.py:"),
        "the failed worker's line names file, class and exception: {err}"
    );
    let report = json(&out.join("report.json"));
    assert_eq!(
        report["failed_runs"].as_array().map(Vec::len),
        Some(2),
        "{report}"
    );
    for failed in report["failed_runs"].as_array().into_iter().flatten() {
        assert!(
            failed["reason"]
                .as_str()
                .is_some_and(|r| r.contains("ValueError: the model exploded on purpose")),
            "the worker's error is kept whole: {failed}"
        );
    }
    assert_eq!(
        report["results"].as_array().map(Vec::len),
        Some(0),
        "no rows from failed scenes"
    );
    let runs = std::fs::read_dir(out.join("runs/t-intersection"))
        .map(|d| d.count())
        .unwrap_or(0);
    assert_eq!(runs, 0, "no run result from a failed scene");
}

/// The CI suite with two test scenes per regulation (four runs).
fn four_runs_suite(dir: &Path) -> PathBuf {
    let ci = std::fs::read_to_string(ci_suite()).expect("the CI suite");
    let text = ci
        .replace("spec = \"../", &format!("spec = \"{}/", repo("scenarios")))
        .replace(
            "regulations = [\"yield\", \"stop\"]\ncount = 1",
            "regulations = [\"yield\", \"stop\"]\ncount = 2",
        );
    assert!(
        text.contains("count = 2"),
        "the CI suite's test set changed"
    );
    let path = dir.join("four.toml");
    std::fs::write(&path, text).expect("write");
    path
}

#[test]
fn a_predictor_that_cannot_answer_stops_its_runs_after_the_first_two_and_says_so_once() {
    let dir = tempfile::tempdir().expect("tempdir");
    let suite = four_runs_suite(dir.path());
    let out = dir.path().join("r");
    let o = diabench(&[
        "bench",
        "--suite",
        &suite.to_string_lossy(),
        "--out",
        &out.to_string_lossy(),
        "--jobs",
        "1",
        "--predictors",
        &format!("boom={},cv", broken("Raises")),
    ]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(3), "{err}");
    let said = "error: the first 2 scene runs failed with the same error, so the other 2 are not started: ";
    assert_eq!(err.matches(said).count(), 1, "said once: {err}");
    assert!(
        err.contains("ValueError: the model exploded on purpose"),
        "{err}"
    );
    let report = json(&out.join("report.json"));
    let failed = report["failed_runs"]
        .as_array()
        .cloned()
        .unwrap_or_default();
    assert_eq!(failed.len(), 4, "{report}");
    let not_started = failed
        .iter()
        .filter(|f| {
            f["reason"].as_str().is_some_and(|r| {
                r.starts_with("not run: the first 2 scene runs failed with the same error")
            })
        })
        .count();
    assert_eq!(not_started, 2, "{failed:?}");
    // Only the workers that ran left a trace: two failed scene runs, no others started;
    // the reference run (another kind, without predictors) ran.
    assert!(err.contains("scene runs: 0 run,"), "{err}");
    assert!(out.join("runs/roundabout").is_dir(), "the reference ran");
}

/// One CI-suite-like scene (t-intersection, yield), generated once.
fn scene(dir: &Path) -> PathBuf {
    let o = diabench(&[
        "generate",
        "--family",
        "t-intersection",
        "--regulation",
        "yield",
        "--seed",
        "3",
        "--out",
        &dir.to_string_lossy(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    PathBuf::from(support::stdout(&o).lines().next().expect("a scene").trim())
}

#[test]
fn wrong_answers_fail_the_run_naming_what_was_expected_and_write_nothing() {
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = scene(&dir.path().join("scenes"));
    for (class, says) in [
        ("Raises", "Raises raised in predict(batch):\n  File "),
        ("WrongShape", "WrongShape returned `probs` of shape ["),
        ("NanProbs", "NanProbs returned `probs` with NaN at ["),
        (
            "IntProbs",
            "IntProbs returned `probs` with dtype int64; expected float32 or float64",
        ),
    ] {
        let out = dir.path().join(class);
        let o = diabench(&[
            "run",
            "--scenario",
            &scene.to_string_lossy(),
            "--out",
            &out.to_string_lossy(),
            "--end",
            "60",
            "--predictors",
            &format!("x={},cv", broken(class)),
        ]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{class}: {err}");
        assert!(err.contains(says), "{class}: {err}");
        assert!(err.contains("predictor `x` at t = "), "{class}: {err}");
        assert!(!err.contains("panicked"), "{class}: {err}");
        assert!(
            !out.join("metrics.json").exists(),
            "{class}: no half-written metrics"
        );
        assert!(
            !out.join("events.jsonl").exists(),
            "{class}: nothing written"
        );
    }
}

#[test]
fn a_class_that_cannot_be_imported_fails_before_any_scene_runs() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("r");
    let import_fails = format!("x=py:{}:Never", repo("tests/py_predictors/import_fails.py"));
    for (predictors, says) in [
        (
            import_fails.as_str(),
            "ModuleNotFoundError: No module named 'diabench_no_such_module'",
        ),
        (
            &format!("x={}", broken("RaisesInInit")),
            "RuntimeError: cannot find my weights",
        ),
        (
            &format!("x={}", broken("NoSuchClass")),
            "has no class 'NoSuchClass'",
        ),
        (
            "x=py:/nonexistent/model.py:M",
            "the file /nonexistent/model.py does not exist",
        ),
    ] {
        let o = bench(&out, predictors);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{predictors}: {err}");
        assert!(err.contains(says), "{predictors}: {err}");
        assert!(
            !out.join("scenes").exists(),
            "{predictors}: no scene was generated"
        );
        assert!(!out.join("report.json").exists(), "{predictors}: no report");
    }
}

#[test]
fn a_suite_predictor_table_passes_its_keyword_arguments_to_every_worker() {
    let dir = tempfile::tempdir().expect("tempdir");
    let ci = std::fs::read_to_string(ci_suite()).expect("ci suite");
    let scenarios = repo("scenarios");
    let suite = format!(
        "{}\n[[predictor]]\nlabel = \"own\"\nfile = \"{}\"\nclass = \"OwnGap\"\nkwargs = {{ p = 1.0 }}\n",
        ci.replace("spec = \"..", &format!("spec = \"{scenarios}")),
        repo("tests/py_predictors/with_kwargs.py")
    );
    let suite_file = dir.path().join("suite.toml");
    std::fs::write(&suite_file, suite).expect("write");
    let out = dir.path().join("r");
    let o = diabench(&[
        "bench",
        "--suite",
        &suite_file.to_string_lossy(),
        "--out",
        &out.to_string_lossy(),
        "--jobs",
        "2",
        "--predictors",
        "cv",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let report = json(&out.join("report.json"));
    let own = rows_of(&report, "own");
    assert!(!own.is_empty(), "the table's predictor was scored");
    let with_shares = own.iter().filter(|(_, row)| !row["own_gap"].is_null());
    assert!(with_shares.clone().count() >= 2, "{own:?}");
    for (key, row) in with_shares {
        // p = 1.0 reached the constructor: node 0 is always the top-1.
        assert_eq!(row["own_gap"]["top1_share"], 1.0, "{key}: {row}");
    }
    assert_eq!(
        std::fs::read_to_string(out.join("predictors/own.kwargs.json")).expect("kwargs"),
        r#"{"p":1.0}"#
    );
    // Appended after --predictors, then `prior` joins: the reference is the first, cv.
    assert_eq!(
        report["config"]["predictors"],
        serde_json::json!(["cv", "own", "prior"])
    );
    assert_eq!(report["reference"], "cv");
    // Named in --predictors, the table stands in that place (first: the reference).
    let named = dir.path().join("named");
    let o = diabench(&[
        "bench",
        "--suite",
        &suite_file.to_string_lossy(),
        "--out",
        &named.to_string_lossy(),
        "--jobs",
        "2",
        "--predictors",
        "own,cv",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let report = json(&named.join("report.json"));
    assert_eq!(
        report["config"]["predictors"],
        serde_json::json!(["own", "cv", "prior"])
    );
    assert_eq!(report["reference"], "own");
    assert!(
        report["comparisons"]
            .as_array()
            .is_some_and(|c| c.iter().any(|c| c["a"] == "own" && c["b"] == "cv")),
        "{}",
        report["comparisons"]
    );
}
