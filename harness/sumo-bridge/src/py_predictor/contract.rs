//! What a Python predictor's answer must be, checked without Python: the arrays read back
//! (widened to f64) against the batch's layout, into one [`Prediction`] per graph. Each
//! error names what was expected and what came back, so a user can fix their code from
//! the message alone.

use predict_api::{Gaussian3, Prediction};

/// How far a graph's probabilities, and a node's mixture weights, may sum from 1.
pub const SUM_TOLERANCE: f64 = 1e-4;

/// An array read back from Python: its shape and its values in row-major order.
#[derive(Debug, Clone, PartialEq)]
pub struct RawArray {
    pub shape: Vec<usize>,
    pub data: Vec<f64>,
}

/// The three arrays of a mixture answer.
#[derive(Debug, Clone, PartialEq)]
pub struct RawMixture {
    /// `[nodes, K]`
    pub weights: RawArray,
    /// `[nodes, K, 3]`
    pub means: RawArray,
    /// `[nodes, K, 3, 3]`, lower-triangular Cholesky factors of the covariances.
    pub chol: RawArray,
}

/// A predictor's answer for one batch, before checking.
#[derive(Debug, Clone, PartialEq)]
pub struct RawOutput {
    /// `[nodes]`
    pub probs: RawArray,
    pub mixture: Option<RawMixture>,
}

/// How an answer breaks the contract.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ContractError {
    #[error(
        "returned {got}; expected a diabench.Output, a dict with `probs` (and optionally `weights`, `means`, `chol`), or a probs array"
    )]
    NotAnOutput { got: String },
    #[error("returned `{field}` as {got}; expected a numpy array of float32 or float64")]
    NotAnArray { field: &'static str, got: String },
    #[error("returned `{field}` with dtype {got}; expected float32 or float64")]
    Dtype { field: &'static str, got: String },
    #[error("returned `{field}` of shape {got:?}; expected {expected}")]
    Shape {
        field: &'static str,
        expected: String,
        got: Vec<usize>,
    },
    #[error("returned `{field}` with {value} at {index:?}; expected finite values")]
    NotFinite {
        field: &'static str,
        index: Vec<usize>,
        value: f64,
        graph: usize,
    },
    #[error(
        "returned probs[{node}] = {value} (node {local} of graph {graph}); expected probabilities >= 0"
    )]
    Negative {
        graph: usize,
        node: usize,
        local: usize,
        value: f64,
    },
    #[error(
        "returned probabilities for graph {graph} (probs[{start}..{end}]) that sum to {sum}; expected 1 within {SUM_TOLERANCE}"
    )]
    Sum {
        graph: usize,
        start: usize,
        end: usize,
        sum: f64,
    },
    #[error(
        "returned part of a mixture ({given} without {missing}); expected `weights`, `means` and `chol` together, or none of them"
    )]
    PartialMixture { given: String, missing: String },
    #[error(
        "returned weights[{node}] = {weights:?} (node {local} of graph {graph}); expected weights >= 0 that sum to 1 within {SUM_TOLERANCE}"
    )]
    Weights {
        graph: usize,
        node: usize,
        local: usize,
        weights: Vec<f64>,
    },
    #[error(
        "returned chol[{node}, {component}] with {value} at ({row}, {col}), above the diagonal; expected a lower-triangular Cholesky factor (zeros above the diagonal)"
    )]
    NotLower {
        graph: usize,
        node: usize,
        component: usize,
        row: usize,
        col: usize,
        value: f64,
    },
    #[error(
        "returned chol[{node}, {component}] with diagonal entry {value} at ({d}, {d}); expected a positive diagonal"
    )]
    Diagonal {
        graph: usize,
        node: usize,
        component: usize,
        d: usize,
        value: f64,
    },
}

impl ContractError {
    /// The graph the error is about, when it is about one (to name its vehicle and time).
    pub fn graph(&self) -> Option<usize> {
        match self {
            Self::NotFinite { graph, .. }
            | Self::Negative { graph, .. }
            | Self::Sum { graph, .. }
            | Self::Weights { graph, .. }
            | Self::NotLower { graph, .. }
            | Self::Diagonal { graph, .. } => Some(*graph),
            _ => None,
        }
    }
}

/// Where each graph's nodes are in the batch: `offsets[g]..offsets[g + 1]`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Layout {
    offsets: Vec<usize>,
}

impl Layout {
    /// From nodes per graph.
    pub fn from_sizes(sizes: impl IntoIterator<Item = usize>) -> Self {
        let mut offsets = vec![0];
        for n in sizes {
            offsets.push(offsets.last().copied().unwrap_or(0) + n);
        }
        Self { offsets }
    }

    pub fn offsets(&self) -> &[usize] {
        &self.offsets
    }

    pub fn graphs(&self) -> usize {
        self.offsets.len() - 1
    }

    pub fn nodes(&self) -> usize {
        self.offsets.last().copied().unwrap_or(0)
    }

    /// The graph of a node row, and the node's index within it.
    fn locate(&self, node: usize) -> (usize, usize) {
        let graph = self
            .offsets
            .partition_point(|&o| o <= node)
            .saturating_sub(1);
        (graph, node - self.offsets[graph])
    }
}

/// Checks an answer and splits it into one prediction per graph.
pub fn into_predictions(
    raw: &RawOutput,
    layout: &Layout,
) -> Result<Vec<Prediction>, ContractError> {
    check_probs(&raw.probs, layout)?;
    let components = match &raw.mixture {
        Some(m) => Some(check_mixture(m, layout)?),
        None => None,
    };
    Ok((0..layout.graphs())
        .map(|g| {
            let nodes = layout.offsets[g]..layout.offsets[g + 1];
            Prediction {
                probs: raw.probs.data[nodes.clone()].to_vec(),
                mixtures: match (&raw.mixture, components) {
                    (Some(m), Some(k)) => nodes.map(|n| node_mixture(m, n, k)).collect(),
                    _ => Vec::new(),
                },
            }
        })
        .collect())
}

fn check_probs(probs: &RawArray, layout: &Layout) -> Result<(), ContractError> {
    expect_shape("probs", probs, &[layout.nodes()], || {
        format!(
            "[{}] (one per node of the step's {} graphs)",
            layout.nodes(),
            layout.graphs()
        )
    })?;
    check_finite("probs", probs, layout, 1)?;
    if let Some((node, &value)) = probs.data.iter().enumerate().find(|(_, p)| **p < 0.0) {
        let (graph, local) = layout.locate(node);
        return Err(ContractError::Negative {
            graph,
            node,
            local,
            value,
        });
    }
    for g in 0..layout.graphs() {
        let (start, end) = (layout.offsets[g], layout.offsets[g + 1]);
        let sum: f64 = probs.data[start..end].iter().sum();
        if (sum - 1.0).abs() > SUM_TOLERANCE {
            return Err(ContractError::Sum {
                graph: g,
                start,
                end,
                sum,
            });
        }
    }
    Ok(())
}

/// Checks the three mixture arrays; returns the number of components K.
fn check_mixture(m: &RawMixture, layout: &Layout) -> Result<usize, ContractError> {
    let n = layout.nodes();
    let k = match m.weights.shape.as_slice() {
        [rows, k] if *rows == n && *k >= 1 => *k,
        _ => {
            return Err(ContractError::Shape {
                field: "weights",
                expected: format!("[{n}, K] with K >= 1 components"),
                got: m.weights.shape.clone(),
            });
        }
    };
    expect_shape("means", &m.means, &[n, k, 3], || format!("[{n}, {k}, 3]"))?;
    expect_shape("chol", &m.chol, &[n, k, 3, 3], || {
        format!("[{n}, {k}, 3, 3]")
    })?;
    check_finite("weights", &m.weights, layout, k)?;
    check_finite("means", &m.means, layout, k * 3)?;
    check_finite("chol", &m.chol, layout, k * 9)?;
    for node in 0..n {
        let w = &m.weights.data[node * k..(node + 1) * k];
        let sum: f64 = w.iter().sum();
        if w.iter().any(|&x| x < 0.0) || (sum - 1.0).abs() > SUM_TOLERANCE {
            let (graph, local) = layout.locate(node);
            return Err(ContractError::Weights {
                graph,
                node,
                local,
                weights: w.to_vec(),
            });
        }
        for component in 0..k {
            check_factor(m, layout, node, k, component)?;
        }
    }
    Ok(k)
}

/// A Cholesky factor: zeros above the diagonal (a transposed, upper factor is the usual
/// slip) and a positive diagonal (else the covariance is singular).
fn check_factor(
    m: &RawMixture,
    layout: &Layout,
    node: usize,
    k: usize,
    component: usize,
) -> Result<(), ContractError> {
    let l = factor(m, node, k, component);
    let (graph, _) = layout.locate(node);
    for (row, entries) in l.iter().enumerate() {
        if let Some((col, &value)) = entries
            .iter()
            .enumerate()
            .skip(row + 1)
            .find(|(_, v)| **v != 0.0)
        {
            return Err(ContractError::NotLower {
                graph,
                node,
                component,
                row,
                col,
                value,
            });
        }
        if entries[row] <= 0.0 {
            return Err(ContractError::Diagonal {
                graph,
                node,
                component,
                d: row,
                value: entries[row],
            });
        }
    }
    Ok(())
}

fn factor(m: &RawMixture, node: usize, k: usize, component: usize) -> [[f64; 3]; 3] {
    let start = (node * k + component) * 9;
    let v = &m.chol.data[start..start + 9];
    [[v[0], v[1], v[2]], [v[3], v[4], v[5]], [v[6], v[7], v[8]]]
}

/// Node `node`'s K components, covariance `L·Lᵀ`.
fn node_mixture(m: &RawMixture, node: usize, k: usize) -> Vec<Gaussian3> {
    (0..k)
        .map(|c| {
            let l = factor(m, node, k, c);
            let mean_at = (node * k + c) * 3;
            let mean = &m.means.data[mean_at..mean_at + 3];
            let mut cov = [[0.0; 3]; 3];
            for (i, row) in cov.iter_mut().enumerate() {
                for (j, entry) in row.iter_mut().enumerate() {
                    *entry = (0..3).map(|q| l[i][q] * l[j][q]).sum();
                }
            }
            Gaussian3 {
                weight: m.weights.data[node * k + c],
                mean: [mean[0], mean[1], mean[2]],
                cov,
            }
        })
        .collect()
}

fn expect_shape(
    field: &'static str,
    array: &RawArray,
    want: &[usize],
    expected: impl FnOnce() -> String,
) -> Result<(), ContractError> {
    if array.shape == want {
        Ok(())
    } else {
        Err(ContractError::Shape {
            field,
            expected: expected(),
            got: array.shape.clone(),
        })
    }
}

/// The first NaN or infinity, with its index; `per_node` values per node row.
fn check_finite(
    field: &'static str,
    array: &RawArray,
    layout: &Layout,
    per_node: usize,
) -> Result<(), ContractError> {
    match array.data.iter().position(|x| !x.is_finite()) {
        None => Ok(()),
        Some(flat) => Err(ContractError::NotFinite {
            field,
            index: unravel(flat, &array.shape),
            value: array.data[flat],
            graph: layout.locate(flat / per_node.max(1)).0,
        }),
    }
}

fn unravel(mut flat: usize, shape: &[usize]) -> Vec<usize> {
    let mut index = vec![0; shape.len()];
    for (i, &n) in shape.iter().enumerate().rev() {
        if n > 0 {
            index[i] = flat % n;
            flat /= n;
        }
    }
    index
}

#[cfg(test)]
mod tests {
    use super::*;

    fn array(shape: &[usize], data: Vec<f64>) -> RawArray {
        RawArray {
            shape: shape.to_vec(),
            data,
        }
    }

    /// Two graphs of 2 and 1 nodes.
    fn layout() -> Layout {
        Layout::from_sizes([2, 1])
    }

    fn probs(data: Vec<f64>) -> RawOutput {
        RawOutput {
            probs: array(&[data.len()], data),
            mixture: None,
        }
    }

    /// One diagonal component per node: std (1, 2, 3), so cov = diag(1, 4, 9).
    fn mixture(nodes: usize) -> RawMixture {
        let mut chol = Vec::new();
        for _ in 0..nodes {
            chol.extend([1.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 3.0]);
        }
        RawMixture {
            weights: array(&[nodes, 1], vec![1.0; nodes]),
            means: array(&[nodes, 1, 3], (0..nodes * 3).map(|x| x as f64).collect()),
            chol: array(&[nodes, 1, 3, 3], chol),
        }
    }

    #[test]
    fn a_good_answer_splits_per_graph_and_squares_the_factor() {
        let mut raw = probs(vec![0.25, 0.75, 1.0]);
        raw.mixture = Some(mixture(3));
        let p = into_predictions(&raw, &layout()).expect("valid");
        assert_eq!(p.len(), 2);
        assert_eq!(p[0].probs, vec![0.25, 0.75]);
        assert_eq!(p[1].probs, vec![1.0]);
        assert_eq!(p[1].mixtures[0][0].mean, [6.0, 7.0, 8.0]);
        assert_eq!(
            p[0].mixtures[1][0].cov,
            [[1.0, 0.0, 0.0], [0.0, 4.0, 0.0], [0.0, 0.0, 9.0]]
        );
        assert!(p[0].has_mixtures());
    }

    #[test]
    fn no_mixture_gives_empty_mixtures() {
        let p = into_predictions(&probs(vec![0.5, 0.5, 1.0]), &layout()).expect("valid");
        assert!(p.iter().all(|p| !p.has_mixtures()));
    }

    #[test]
    fn a_full_factor_becomes_l_times_l_transposed() {
        let mut m = mixture(1);
        m.chol.data = vec![2.0, 0.0, 0.0, 1.0, 3.0, 0.0, 0.5, -1.0, 1.5];
        let raw = RawOutput {
            probs: array(&[1], vec![1.0]),
            mixture: Some(m),
        };
        let p = into_predictions(&raw, &Layout::from_sizes([1])).expect("valid");
        let cov = p[0].mixtures[0][0].cov;
        assert_eq!(cov[0], [4.0, 2.0, 1.0]);
        assert_eq!(cov[1], [2.0, 10.0, -2.5]);
        assert_eq!(cov[2], [1.0, -2.5, 3.5]);
    }

    #[test]
    fn wrong_shapes_name_what_was_expected() {
        let e = into_predictions(&probs(vec![0.5, 0.5, 1.0, 0.0]), &layout())
            .expect_err("4 for 3 nodes");
        assert_eq!(
            e.to_string(),
            "returned `probs` of shape [4]; expected [3] (one per node of the step's 2 graphs)"
        );
        let mut raw = probs(vec![0.5, 0.5, 1.0]);
        let mut m = mixture(3);
        m.means.shape = vec![3, 3];
        raw.mixture = Some(m);
        let e = into_predictions(&raw, &layout()).expect_err("means");
        assert!(
            e.to_string()
                .contains("`means` of shape [3, 3]; expected [3, 1, 3]"),
            "{e}"
        );
    }

    #[test]
    fn nan_negative_and_unnormalised_probabilities_are_refused() {
        let e = into_predictions(&probs(vec![0.5, 0.5, f64::NAN]), &layout()).expect_err("nan");
        assert_eq!(e.graph(), Some(1));
        assert!(e.to_string().contains("NaN at [2]"), "{e}");
        let e = into_predictions(&probs(vec![1.5, -0.5, 1.0]), &layout()).expect_err("neg");
        assert!(
            e.to_string()
                .contains("probs[1] = -0.5 (node 1 of graph 0)"),
            "{e}"
        );
        let e = into_predictions(&probs(vec![0.5, 0.4, 1.0]), &layout()).expect_err("sum");
        assert!(e.to_string().contains("sum to 0.9"), "{e}");
        // Within the tolerance is fine.
        assert!(into_predictions(&probs(vec![0.5, 0.50005, 1.0]), &layout()).is_ok());
    }

    #[test]
    fn bad_mixtures_are_refused() {
        let with = |edit: fn(&mut RawMixture)| {
            let mut m = mixture(3);
            edit(&mut m);
            let mut raw = probs(vec![0.5, 0.5, 1.0]);
            raw.mixture = Some(m);
            into_predictions(&raw, &layout())
                .expect_err("bad mixture")
                .to_string()
        };
        let e = with(|m| m.chol.data[1] = 0.3);
        assert!(
            e.contains("chol[0, 0] with 0.3 at (0, 1), above the diagonal"),
            "{e}"
        );
        let e = with(|m| m.chol.data[9 + 4] = -2.0);
        assert!(
            e.contains("chol[1, 0] with diagonal entry -2 at (1, 1)"),
            "{e}"
        );
        let e = with(|m| m.weights.data[2] = 0.5);
        assert!(e.contains("weights[2] = [0.5] (node 0 of graph 1)"), "{e}");
        let e = with(|m| m.means.data[4] = f64::INFINITY);
        assert!(e.contains("`means` with inf at [1, 0, 1]"), "{e}");
        let e = with(|m| m.weights.shape = vec![3, 0]);
        assert!(e.contains("expected [3, K] with K >= 1"), "{e}");
    }

    #[test]
    fn nodes_are_located_in_their_graphs() {
        let l = Layout::from_sizes([2, 1, 3]);
        assert_eq!(l.locate(0), (0, 0));
        assert_eq!(l.locate(1), (0, 1));
        assert_eq!(l.locate(2), (1, 0));
        assert_eq!(l.locate(5), (2, 2));
        assert_eq!(unravel(7, &[2, 2, 3]), vec![1, 0, 1]);
    }
}
