//! Rust ⇄ numpy: one step's graphs as one ragged `diabench.Batch` (the node features
//! copied once, into a buffer numpy then owns), and the answer's arrays read back.

use numpy::prelude::*;
use numpy::{PyArray1, PyArrayDyn, PyUntypedArray};
use predict_api::{Batch, Graph};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};

use super::contract::{ContractError, Layout, RawArray, RawMixture, RawOutput};

/// Why a batch cannot be laid out as `[nodes, history, features]`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LayoutError {
    #[error(
        "graph {graph} has {history} history steps × {features} features, graph 0 {history0} × {features0}: one batch needs one layout"
    )]
    Mixed {
        graph: usize,
        history: usize,
        features: usize,
        history0: usize,
        features0: usize,
    },
    #[error("graph {0} does not fit its shape: {1}")]
    Shape(usize, predict_api::ShapeError),
    #[error("{frames} frame infos for {graphs} graphs")]
    Frames { frames: usize, graphs: usize },
}

/// The batch's layout, after checking that every graph shares one history length and
/// feature count (a 3-D array needs it; the extractor always gives one).
pub fn layout(batch: &Batch<'_>) -> Result<(Layout, usize, usize), LayoutError> {
    let first = &batch.graphs[0];
    let (history, features) = (first.history, first.features_per_step);
    for (g, graph) in batch.graphs.iter().enumerate() {
        graph.check().map_err(|e| LayoutError::Shape(g, e))?;
        if (graph.history, graph.features_per_step) != (history, features) {
            return Err(LayoutError::Mixed {
                graph: g,
                history: graph.history,
                features: graph.features_per_step,
                history0: history,
                features0: features,
            });
        }
    }
    if let Some(frames) = batch.frames
        && frames.len() != batch.graphs.len()
    {
        return Err(LayoutError::Frames {
            frames: frames.len(),
            graphs: batch.graphs.len(),
        });
    }
    let layout = Layout::from_sizes(batch.graphs.iter().map(|g| g.nodes));
    Ok((layout, history, features))
}

/// The constant parts of every batch, made once per predictor.
#[derive(Debug)]
pub struct BatchParts {
    /// `diabench.protocol.Batch`.
    pub batch_type: Py<PyAny>,
    pub feature_names: Py<PyTuple>,
    pub feature_units: Py<PyTuple>,
}

impl BatchParts {
    pub fn new(py: Python<'_>, batch_type: Py<PyAny>) -> PyResult<Self> {
        let names = predict_api::FEATURES.iter().map(|f| f.name);
        let units = predict_api::FEATURES.iter().map(|f| f.unit);
        Ok(Self {
            batch_type,
            feature_names: PyTuple::new(py, names)?.unbind(),
            feature_units: PyTuple::new(py, units)?.unbind(),
        })
    }

    /// The `diabench.Batch` for one call: features `float32 [nodes, history, features]`
    /// (the one copy: the graphs' buffers concatenated), offsets `int64 [graphs + 1]`,
    /// and the frames' identity when the batch has it.
    pub fn build<'py>(
        &self,
        py: Python<'py>,
        batch: &Batch<'_>,
        layout: &Layout,
        history: usize,
        features: usize,
    ) -> PyResult<Bound<'py, PyAny>> {
        let kwargs = PyDict::new(py);
        kwargs.set_item(
            "features",
            features_array(py, batch.graphs, layout, history, features)?,
        )?;
        let offsets: Vec<i64> = layout
            .offsets()
            .iter()
            .map(|&o| i64::try_from(o).unwrap_or(i64::MAX))
            .collect();
        kwargs.set_item("offsets", PyArray1::from_vec(py, offsets))?;
        match batch.frames {
            Some(frames) => {
                let egos = frames.iter().map(|f| f.ego.as_str());
                kwargs.set_item("ego_ids", PyList::new(py, egos)?)?;
                let times: Vec<f64> = frames.iter().map(|f| f.time).collect();
                kwargs.set_item("times", PyArray1::from_vec(py, times))?;
                let ids = frames
                    .iter()
                    .flat_map(|f| f.dia_ids.iter().map(String::as_str));
                kwargs.set_item("dia_ids", PyList::new(py, ids)?)?;
            }
            None => {
                for key in ["ego_ids", "times", "dia_ids"] {
                    kwargs.set_item(key, py.None())?;
                }
            }
        }
        kwargs.set_item("feature_names", self.feature_names.bind(py))?;
        kwargs.set_item("feature_units", self.feature_units.bind(py))?;
        self.batch_type.bind(py).call((), Some(&kwargs))
    }
}

fn features_array<'py>(
    py: Python<'py>,
    graphs: &[Graph],
    layout: &Layout,
    history: usize,
    features: usize,
) -> PyResult<Bound<'py, PyAny>> {
    let mut all = Vec::with_capacity(layout.nodes() * history * features);
    for g in graphs {
        all.extend_from_slice(&g.features);
    }
    // from_vec hands the buffer to numpy without copying; reshape makes a view.
    Ok(PyArray1::from_vec(py, all)
        .reshape([layout.nodes(), history, features])?
        .into_any())
}

/// The four parts of an answer: a `diabench.Output` (or any object with a `probs`
/// attribute), a dict with those keys, or a bare probabilities array.
pub fn read_output(out: &Bound<'_, PyAny>) -> Result<RawOutput, ContractError> {
    let parts = output_parts(out)?;
    let [probs, weights, means, chol] = parts;
    let probs = probs.ok_or_else(|| ContractError::NotAnOutput {
        got: format!("{} with `probs` = None", type_name(out)),
    })?;
    let probs = read_array(&probs, "probs")?;
    let mixture = match (weights, means, chol) {
        (None, None, None) => None,
        (Some(w), Some(m), Some(c)) => Some(RawMixture {
            weights: read_array(&w, "weights")?,
            means: read_array(&m, "means")?,
            chol: read_array(&c, "chol")?,
        }),
        (w, m, c) => {
            let named = |given: bool| {
                [
                    ("weights", w.is_some()),
                    ("means", m.is_some()),
                    ("chol", c.is_some()),
                ]
                .iter()
                .filter(|(_, g)| *g == given)
                .map(|(n, _)| format!("`{n}`"))
                .collect::<Vec<_>>()
                .join(", ")
            };
            return Err(ContractError::PartialMixture {
                given: named(true),
                missing: named(false),
            });
        }
    };
    Ok(RawOutput { probs, mixture })
}

type Parts<'py> = [Option<Bound<'py, PyAny>>; 4];

const FIELDS: [&str; 4] = ["probs", "weights", "means", "chol"];

fn output_parts<'py>(out: &Bound<'py, PyAny>) -> Result<Parts<'py>, ContractError> {
    let not_none = |v: Option<Bound<'py, PyAny>>| v.filter(|v| !v.is_none());
    if out.is_instance_of::<PyUntypedArray>() {
        return Ok([Some(out.clone()), None, None, None]);
    }
    if let Ok(dict) = out.cast::<PyDict>() {
        return Ok(FIELDS.map(|k| not_none(dict.get_item(k).ok().flatten())));
    }
    if out.hasattr("probs").unwrap_or(false) {
        return Ok(FIELDS.map(|k| not_none(out.getattr_opt(k).ok().flatten())));
    }
    Err(ContractError::NotAnOutput {
        got: type_name(out),
    })
}

/// A float32 or float64 array of any shape and strides, widened to f64 row-major.
pub fn read_array(obj: &Bound<'_, PyAny>, field: &'static str) -> Result<RawArray, ContractError> {
    if let Ok(a) = obj.cast::<PyArrayDyn<f64>>()
        && let Ok(view) = a.try_readonly()
    {
        let view = view.as_array();
        return Ok(RawArray {
            shape: view.shape().to_vec(),
            data: view.iter().copied().collect(),
        });
    }
    if let Ok(a) = obj.cast::<PyArrayDyn<f32>>()
        && let Ok(view) = a.try_readonly()
    {
        let view = view.as_array();
        return Ok(RawArray {
            shape: view.shape().to_vec(),
            data: view.iter().map(|&x| f64::from(x)).collect(),
        });
    }
    match obj.cast::<PyUntypedArray>() {
        Ok(a) => Err(ContractError::Dtype {
            field,
            got: a
                .dtype()
                .str()
                .map(|s| s.to_string())
                .unwrap_or_else(|_| "?".into()),
        }),
        Err(_) => Err(ContractError::NotAnArray {
            field,
            got: type_name(obj),
        }),
    }
}

fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type()
        .name()
        .map(|n| format!("a {n}"))
        .unwrap_or_else(|_| "an object of unknown type".into())
}
