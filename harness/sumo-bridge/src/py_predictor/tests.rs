//! The bridge against the embedded interpreter (the venv's numpy and `diabench` package,
//! which `make build` installs), without SUMO: small predictor files written per test.

use super::*;
use predict_api::FrameInfo;

/// A file holding `code` (after the usual imports) in a fresh temp folder.
fn predictor_file(code: &str) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("user_predictor.py");
    let text = format!("import numpy as np\nfrom diabench import Batch, Output\n\n{code}\n");
    std::fs::write(&path, text).expect("write");
    (dir, path)
}

fn load(code: &str, class: &str) -> (tempfile::TempDir, Result<PyPredictor, PyPredictorError>) {
    let (dir, path) = predictor_file(code);
    let loaded = PyPredictor::load("user", &PySource::File(path), class, None);
    (dir, loaded)
}

/// Graphs of `sizes` nodes, 2 history steps; feature k of node n at step s is
/// `100 n + 10 s + k` (n counted over the whole batch), so a layout slip shows.
fn graphs(sizes: &[usize]) -> Vec<Graph> {
    let mut base = 0;
    sizes
        .iter()
        .map(|&nodes| {
            let mut features = Vec::new();
            for n in 0..nodes {
                for s in 0..2 {
                    for k in 0..10 {
                        features.push((100 * (base + n) + 10 * s + k) as f32);
                    }
                }
            }
            base += nodes;
            Graph::new(nodes, 2, 10, features).expect("shape")
        })
        .collect()
}

fn infos(sizes: &[usize]) -> Vec<FrameInfo> {
    sizes
        .iter()
        .enumerate()
        .map(|(g, &n)| FrameInfo {
            ego: format!("veh{g}"),
            time: 1.5 + g as f64,
            dia_ids: (0..n).map(|j| format!("p{g}|{j}")).collect(),
        })
        .collect()
}

const UNIFORM: &str = "
def uniform(batch):
    sizes = batch.sizes()
    return np.repeat(1.0 / sizes, sizes)
";

#[test]
fn the_batch_is_one_ragged_array_with_the_frames_identity() {
    let code = format!(
        "{UNIFORM}
class Check:
    def predict(self, batch: Batch) -> Output:
        assert batch.features.dtype == np.float32, batch.features.dtype
        assert batch.features.shape == (3, 2, 10), batch.features.shape
        assert batch.features[2, 1, 3] == 213.0
        assert batch.offsets.dtype == np.int64 and list(batch.offsets) == [0, 2, 3]
        assert batch.ego_ids == ['veh0', 'veh1'], batch.ego_ids
        assert list(batch.times) == [1.5, 2.5]
        assert batch.dia_ids == ['p0|0', 'p0|1', 'p1|0'], batch.dia_ids
        assert batch.feature_names[6] == 'd_lon_f' and batch.feature_units[2] == 'm/s'
        return Output(probs=uniform(batch))
"
    );
    let (_dir, p) = load(&code, "Check");
    let p = p.expect("load");
    let (g, i) = (graphs(&[2, 1]), infos(&[2, 1]));
    let out = p
        .predict_batch(&Batch {
            graphs: &g,
            frames: Some(&i),
        })
        .expect("predict");
    assert_eq!(out[0].probs, vec![0.5, 0.5]);
    assert_eq!(out[1].probs, vec![1.0]);
    assert!(out.iter().all(|p| !p.has_mixtures()));
}

#[test]
fn answers_come_as_output_dict_or_bare_array_in_float32_or_float64() {
    let code = format!(
        "{UNIFORM}
class AsDict:
    def predict(self, batch):
        return {{'probs': uniform(batch).astype(np.float32)}}

class Bare:
    def predict(self, batch):
        return uniform(batch)

class WithMixture:
    def predict(self, batch):
        n = batch.nodes
        chol = np.zeros((n, 2, 3, 3))
        chol[:, :, [0, 1, 2], [0, 1, 2]] = 2.0
        means = np.arange(n * 6, dtype=np.float64).reshape(n, 2, 3)
        return Output(probs=uniform(batch), weights=np.full((n, 2), 0.5), means=means,
                      chol=np.asfortranarray(chol))
"
    );
    let g = graphs(&[2, 1]);
    for class in ["AsDict", "Bare"] {
        let (_dir, p) = load(&code, class);
        let out = p.expect("load").predict(&g).expect("predict");
        assert_eq!(out[0].probs, vec![0.5, 0.5], "{class}");
    }
    let (_dir, p) = load(&code, "WithMixture");
    let out = p.expect("load").predict(&g).expect("predict");
    let m = &out[1].mixtures[0];
    assert_eq!(m.len(), 2);
    assert_eq!(m[1].mean, [15.0, 16.0, 17.0]);
    assert_eq!(m[1].cov[2], [0.0, 0.0, 4.0]);
    assert_eq!(m[0].weight, 0.5);
}

#[test]
fn an_exception_names_the_class_and_shows_the_user_frames() {
    let code = "
def helper():
    raise KeyError('no such weight')

class Boom:
    def predict(self, batch):
        helper()
";
    let (_dir, p) = load(code, "Boom");
    let p = p.expect("load");
    let g = graphs(&[1]);
    let e = p.predict_batch(&Batch::of(&g)).expect_err("raises").message;
    assert!(
        e.contains("user_predictor.py:Boom raised in predict(batch):"),
        "{e}"
    );
    assert!(
        e.contains("in helper\n    raise KeyError('no such weight')"),
        "{e}"
    );
    let last = e.lines().last().unwrap_or_default();
    assert!(
        last.contains(":Boom: KeyError: 'no such weight' (at user_predictor.py:"),
        "{e}"
    );
    assert!(
        !e.contains("diabench_predictor.py"),
        "loader frames are hidden: {e}"
    );
    assert!(
        p.predict(&g).is_err_and(|e| e.message.contains("KeyError")),
        "predict without frames reports the same error"
    );
}

#[test]
fn malformed_answers_say_what_was_expected() {
    let code = format!(
        "{UNIFORM}
class Ints:
    def predict(self, batch):
        return np.zeros(batch.nodes, dtype=np.int64)

class Listy:
    def predict(self, batch):
        return Output(probs=list(uniform(batch)))

class Nothing:
    def predict(self, batch):
        return None

class HalfMixture:
    def predict(self, batch):
        return Output(probs=uniform(batch), weights=np.ones((batch.nodes, 1)))

class Nan:
    def predict(self, batch):
        p = uniform(batch)
        p[-1] = np.nan
        return p
"
    );
    let (g, i) = (graphs(&[2, 1]), infos(&[2, 1]));
    let batch = Batch {
        graphs: &g,
        frames: Some(&i),
    };
    for (class, wanted) in [
        (
            "Ints",
            "returned `probs` with dtype int64; expected float32 or float64",
        ),
        (
            "Listy",
            "returned `probs` as a list; expected a numpy array",
        ),
        ("Nothing", "returned a NoneType; expected a diabench.Output"),
        ("HalfMixture", "(`weights` without `means`, `chol`)"),
        (
            "Nan",
            "with NaN at [2]; expected finite values (graph 1: vehicle veh1 at 2.5 s)",
        ),
    ] {
        let (_dir, p) = load(&code, class);
        let e = p
            .expect("load")
            .predict_batch(&batch)
            .expect_err(class)
            .message;
        assert!(e.contains(wanted), "{class}: {e}");
        assert!(e.contains(&format!(":{class} returned")), "{class}: {e}");
    }
}

#[test]
fn load_failures_name_the_import_error_the_class_or_the_file() {
    let (_dir, p) = load("import diabench_no_such_module\n", "X");
    let e = p.expect_err("import").to_string();
    assert!(e.starts_with("cannot load py:"), "{e}");
    assert!(
        e.contains("No module named 'diabench_no_such_module'"),
        "{e}"
    );
    assert!(
        e.contains("import diabench_no_such_module"),
        "the line: {e}"
    );

    let (_dir, p) = load("class Other:\n    def predict(self, b): pass\n", "Mine");
    let e = p.expect_err("class").to_string();
    assert!(
        e.contains("has no class 'Mine' (its classes: Batch, Other, Output)"),
        "{e}"
    );

    let (_dir, p) = load("class NoPredict:\n    pass\n", "NoPredict");
    let e = p.expect_err("predict").to_string();
    assert!(e.contains("NoPredict has no method predict(batch)"), "{e}");

    let (_dir, p) = load(
        "class Init:\n    def __init__(self):\n        raise OSError('weights.pt missing')\n",
        "Init",
    );
    let e = p.expect_err("init").to_string();
    assert!(
        e.contains("OSError: weights.pt missing (at user_predictor.py:"),
        "{e}"
    );

    let missing = PySource::File(PathBuf::from("/nonexistent/model.py"));
    let e = PyPredictor::load("x", &missing, "M", None)
        .expect_err("file")
        .to_string();
    assert_eq!(
        e,
        "py:/nonexistent/model.py:M: the file /nonexistent/model.py does not exist"
    );
}

#[test]
fn a_module_from_the_venv_loads_by_name() {
    let p = PyPredictor::load(
        "pycv",
        &PySource::Module("diabench.baselines".into()),
        "ConstantVelocity",
        None,
    )
    .expect("the package's baseline");
    let out = p.predict(&graphs(&[3, 1])).expect("predict");
    assert_eq!(out.len(), 2);
    assert!(out.iter().all(Prediction::has_mixtures));
    let sum: f64 = out[0].probs.iter().sum();
    assert!((sum - 1.0).abs() < 1e-12);
}

#[test]
fn mixed_layouts_in_one_batch_are_refused() {
    let p = PyPredictor::load(
        "pycv",
        &PySource::Module("diabench.baselines".into()),
        "NearestGap",
        None,
    )
    .expect("load");
    let mut g = graphs(&[1]);
    g.push(Graph::new(1, 1, 10, vec![0.0; 10]).expect("shape"));
    let e = p.predict_batch(&Batch::of(&g)).expect_err("mixed").message;
    assert!(
        e.contains("graph 1 has 1 history steps × 10 features, graph 0 2 × 10"),
        "{e}"
    );
}

#[test]
fn keyword_arguments_reach_the_constructor() {
    let code = "
class Scaled:
    def __init__(self, p0, name='x'):
        self.p0, self.name = p0, name

    def predict(self, batch):
        assert self.name == 'given'
        probs = np.full(batch.nodes, (1.0 - self.p0) / max(batch.nodes - 1, 1))
        probs[0] = self.p0
        return probs
";
    let (_dir, path) = predictor_file(code);
    let source = PySource::File(path);
    let p = PyPredictor::load(
        "s",
        &source,
        "Scaled",
        Some(r#"{"p0": 0.75, "name": "given"}"#),
    )
    .expect("load");
    assert_eq!(
        p.predict(&graphs(&[2])).expect("predict")[0].probs,
        vec![0.75, 0.25]
    );
    let e = PyPredictor::load("s", &source, "Scaled", Some("[1]"))
        .expect_err("not an object")
        .to_string();
    assert!(
        e.contains("keyword arguments must be a JSON object, got list"),
        "{e}"
    );
    let e = PyPredictor::load("s", &source, "Scaled", None)
        .expect_err("p0 missing")
        .to_string();
    assert!(
        e.contains("missing 1 required positional argument: 'p0'"),
        "{e}"
    );
}
