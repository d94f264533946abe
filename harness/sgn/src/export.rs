//! A trained SGN's weights for PyTorch, as one safetensors file (`diabench export-model`
//! writes it; `examples/torch-sgn/sgn_torch.py` loads it into the same network and
//! reproduces the harness's `sgn` in the loop).
//!
//! The file is safetensors as the `safetensors` package writes it: an 8-byte
//! little-endian header length, a JSON header (padded with spaces to a multiple of 8
//! bytes) mapping each tensor name to `{dtype: "F32", shape, data_offsets: [begin, end]}`
//! plus `__metadata__`, then the raw little-endian f32 data, tensors in name order, each
//! C-contiguous (row-major). Keys are sorted, so the same model gives the same bytes.
//!
//! Every weight is stored the way PyTorch's modules hold it, so the names are
//! `state_dict` keys of `sgn_torch.Sgn` and load 1:1 (`load_state_dict(strict=True)`):
//! an `nn.Linear` weight is `[out, in]` (burn stores `[in, out]`: transposed here), and
//! an `nn.GRU` (`batch_first`, one layer) holds its three gates stacked in PyTorch's
//! order (r, z, n): burn's `reset_gate`, `update_gate`, `new_gate`. Both GRUs are the
//! reset-after kind (n = tanh(W_in·x + b_in + r ⊙ (W_hn·h + b_hn))), PyTorch's own.
//! `F` features, `R` relative width, `G` GRU width, `E` encoding, `A` attention width,
//! `M` mixture components (the model's config.json):
//!
//! | name | shape | burn module (eq.) |
//! |---|---|---|
//! | `relative.weight`, `relative.bias` | `[R, 2F]`, `[R]` | `relative` (1): x_{j→i} from [x_i; x_j] |
//! | `gru_relative.weight_ih_l0`, `.weight_hh_l0` | `[3G, R]`, `[3G, G]` | `gru_relative` (2) |
//! | `gru_relative.bias_ih_l0`, `.bias_hh_l0` | `[3G]`, `[3G]` | its gates' input and hidden biases |
//! | `gru_reference.weight_ih_l0`, `.weight_hh_l0` | `[3G, F]`, `[3G, G]` | `gru_reference` (3) |
//! | `gru_reference.bias_ih_l0`, `.bias_hh_l0` | `[3G]`, `[3G]` | |
//! | `enc1.weight`, `enc1.bias` | `[E, G]`, `[E]` | `enc1` (4) |
//! | `att_left.weight`, `att_left.bias` | `[A, E]`, `[A]` | `att_left` (5) |
//! | `att_right.weight` | `[A, E]` | `att_right` (5, no bias) |
//! | `att_out.weight` | `[1, A]` | `att_out` (5, no bias) |
//! | `enc2.weight`, `enc2.bias` | `[E, 2G]` (`[E, G]` for `no-concat`), `[E]` | `enc2` (9): input [ĥ_{j→i}; ĥ_i] |
//! | `pred.weight`, `pred.bias` | `[E, E]`, `[E]` | `pred` (10) |
//! | `mixture.weight`, `mixture.bias` | `[10M, E]`, `[10M]` | `mixture` (11–14): per component logit, mean ×3, Cholesky ×6 |
//! | `insertion.weight`, `insertion.bias` | `[1, E]`, `[1]` | `insertion` (15) |
//! | `epsilon` | `[1]` | ε of eq. 10 |
//!
//! `__metadata__` (safetensors allows strings only; the JSON ones are JSON text):
//! `format` = `diabench-sgn`, `format_version` = `1`, `layout` = `pytorch`, `config`
//! (the model's `SgnConfig`: variant, features, relative, hidden, encoding, attention,
//! mixtures, dropout, covariance_floor), `history` (steps the model was trained on),
//! `normalizer` (feature_mean, feature_std, target_mean, target_std: inputs are
//! standardised as (x − mean)/std in f32, outputs de-standardised in f64),
//! `feature_names` (the Table I order of the inputs' last axis), `samples` (training
//! samples). Every parameter of the burn model is exported exactly once: one the table
//! does not name, or a missing one, is an error.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use burn::module::{Module, ModuleVisitor, Param};
use burn::prelude::{Device, Tensor};

use crate::training::TrainError;
use crate::{SgnConfig, Variant};

/// Bumped when a tensor's name, shape or meaning, or a metadata key, changes.
pub const FORMAT_VERSION: u32 = 1;

/// Why a model could not be exported.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    #[error(
        "{}: no such model directory (expected a folder with config.json and model.bpk, as `diabench train` writes)",
        .0.display()
    )]
    NoModel(PathBuf),
    #[error("cannot load the SGN model (config.json and model.bpk, as `diabench train` writes)")]
    Load(#[source] TrainError),
    #[error("{}: model.bpk does not match config.json", path.display())]
    Mismatch {
        path: PathBuf,
        #[source]
        source: TensorError,
    },
    #[error(transparent)]
    Tensor(#[from] TensorError),
    #[error(transparent)]
    Json(#[from] serde_json::Error),
}

/// A parameter or tensor that cannot be laid out as the file needs it.
#[derive(Debug, thiserror::Error)]
pub enum TensorError {
    #[error("the parameter `{0}` is missing")]
    Missing(String),
    #[error("the parameter `{path}` has shape {got:?} ({values} values), expected {expected:?}")]
    ParameterShape {
        path: String,
        got: Vec<usize>,
        values: usize,
        expected: Vec<usize>,
    },
    #[error("the parameter `{name}` has no PyTorch name (of {left} unexported)")]
    Unexported { name: String, left: usize },
    #[error("the tensor `{0}` is given twice")]
    Twice(String),
    #[error("`{0}` is not a tensor name")]
    BadName(String),
    #[error("the tensor `{name}` has {values} values for shape {shape:?}")]
    TensorShape {
        name: String,
        values: usize,
        shape: Vec<usize>,
    },
}

/// One tensor to write: row-major f32 values of `shape`.
#[derive(Debug, Clone, PartialEq)]
pub struct NamedTensor {
    pub name: String,
    pub shape: Vec<usize>,
    pub data: Vec<f32>,
}

/// The PyTorch-named tensors and the metadata of a model directory, loaded on `device`.
pub fn export(
    dir: &Path,
    device: &Device,
) -> Result<(Vec<NamedTensor>, BTreeMap<String, String>), ExportError> {
    if !dir.is_dir() {
        return Err(ExportError::NoModel(dir.to_path_buf()));
    }
    let trained = crate::training::load(dir, device).map_err(ExportError::Load)?;
    let mut collect = Collect::default();
    trained.model.visit(&mut collect);
    let card = &trained.card;
    let tensors =
        torch_tensors(collect.params, &card.model).map_err(|source| ExportError::Mismatch {
            path: dir.to_path_buf(),
            source,
        })?;
    let feature_names: Vec<&str> = predict_api::FEATURES.iter().map(|f| f.name).collect();
    let metadata = BTreeMap::from([
        ("format".to_owned(), "diabench-sgn".to_owned()),
        ("format_version".to_owned(), FORMAT_VERSION.to_string()),
        ("layout".to_owned(), "pytorch".to_owned()),
        ("config".to_owned(), json(&card.model)?),
        ("history".to_owned(), card.history.to_string()),
        ("normalizer".to_owned(), json(&card.normalizer)?),
        ("feature_names".to_owned(), json(&feature_names)?),
        ("samples".to_owned(), card.samples.to_string()),
    ]);
    Ok((tensors, metadata))
}

/// A metadata value as JSON text.
fn json(value: &impl serde::Serialize) -> Result<String, serde_json::Error> {
    serde_json::to_string(value)
}

/// A burn parameter: its shape and row-major values.
type Raw = (Vec<usize>, Vec<f32>);

/// Every float parameter of a module, by its path (`gru_relative.update_gate.input_transform.weight`).
#[derive(Debug, Default)]
struct Collect {
    path: Vec<String>,
    params: BTreeMap<String, Raw>,
}

impl ModuleVisitor for Collect {
    fn enter_module(&mut self, name: &str, _container_type: &str) {
        self.path.push(name.to_owned());
    }

    fn exit_module(&mut self, _name: &str, _container_type: &str) {
        self.path.pop();
    }

    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let tensor = param.val();
        let shape = tensor.dims().to_vec();
        let data = tensor
            .into_data()
            .convert::<f32>()
            .try_to_vec::<f32>()
            .unwrap_or_default();
        self.params.insert(self.path.join("."), (shape, data));
    }
}

/// Takes burn's parameters out of `params` by path and lays them out as PyTorch's
/// modules hold them; fails on a missing, misshapen or left-over parameter.
fn torch_tensors(
    mut params: BTreeMap<String, Raw>,
    config: &SgnConfig,
) -> Result<Vec<NamedTensor>, TensorError> {
    let (f, r, g, e, a, m) = (
        config.features,
        config.relative,
        config.hidden,
        config.encoding,
        config.attention,
        config.mixtures,
    );
    let enc2_in = if config.variant == Variant::NoConcat {
        g
    } else {
        2 * g
    };
    let mut out = Vec::new();
    let mut take = |path: &str, shape: &[usize]| -> Result<Vec<f32>, TensorError> {
        let (got, data) = params
            .remove(path)
            .ok_or_else(|| TensorError::Missing(path.to_owned()))?;
        if got != shape || data.len() != shape.iter().product::<usize>() {
            return Err(TensorError::ParameterShape {
                path: path.to_owned(),
                got,
                values: data.len(),
                expected: shape.to_vec(),
            });
        }
        Ok(data)
    };
    // nn.Linear: weight [out, in] (burn's [in, out] transposed), bias [out].
    let linears: [(&str, usize, usize, bool); 9] = [
        ("relative", 2 * f, r, true),
        ("enc1", g, e, true),
        ("att_left", e, a, true),
        ("att_right", e, a, false),
        ("att_out", a, 1, false),
        ("enc2", enc2_in, e, true),
        ("pred", e, e, true),
        ("mixture", e, 10 * m, true),
        ("insertion", e, 1, true),
    ];
    for (name, input, output, bias) in linears {
        let w = take(&format!("{name}.weight"), &[input, output])?;
        out.push(NamedTensor {
            name: format!("{name}.weight"),
            shape: vec![output, input],
            data: transpose(&w, input, output),
        });
        if bias {
            out.push(NamedTensor {
                name: format!("{name}.bias"),
                shape: vec![output],
                data: take(&format!("{name}.bias"), &[output])?,
            });
        }
    }
    // nn.GRU: the gates stacked in PyTorch's order (r, z, n), each weight [out, in].
    for (name, input) in [("gru_relative", r), ("gru_reference", f)] {
        let mut weight_ih = Vec::with_capacity(3 * g * input);
        let mut weight_hh = Vec::with_capacity(3 * g * g);
        let mut bias_ih = Vec::with_capacity(3 * g);
        let mut bias_hh = Vec::with_capacity(3 * g);
        for gate in ["reset_gate", "update_gate", "new_gate"] {
            let p = |part: &str, leaf: &str| format!("{name}.{gate}.{part}.{leaf}");
            let w = take(&p("input_transform", "weight"), &[input, g])?;
            weight_ih.extend(transpose(&w, input, g));
            let w = take(&p("hidden_transform", "weight"), &[g, g])?;
            weight_hh.extend(transpose(&w, g, g));
            bias_ih.extend(take(&p("input_transform", "bias"), &[g])?);
            bias_hh.extend(take(&p("hidden_transform", "bias"), &[g])?);
        }
        for (leaf, shape, data) in [
            ("weight_ih_l0", vec![3 * g, input], weight_ih),
            ("weight_hh_l0", vec![3 * g, g], weight_hh),
            ("bias_ih_l0", vec![3 * g], bias_ih),
            ("bias_hh_l0", vec![3 * g], bias_hh),
        ] {
            out.push(NamedTensor {
                name: format!("{name}.{leaf}"),
                shape,
                data,
            });
        }
    }
    out.push(NamedTensor {
        name: "epsilon".into(),
        shape: vec![1],
        data: take("epsilon", &[1])?,
    });
    if let Some(left) = params.keys().next() {
        return Err(TensorError::Unexported {
            name: left.clone(),
            left: params.len(),
        });
    }
    out.sort_by(|x, y| x.name.cmp(&y.name));
    Ok(out)
}

/// A row-major `[rows, cols]` matrix as row-major `[cols, rows]`.
fn transpose(m: &[f32], rows: usize, cols: usize) -> Vec<f32> {
    (0..cols)
        .flat_map(|c| (0..rows).map(move |r| m[r * cols + c]))
        .collect()
}

/// The safetensors bytes of `tensors` (any order: written sorted by name) and string
/// metadata.
pub fn safetensors(
    tensors: &[NamedTensor],
    metadata: &BTreeMap<String, String>,
) -> Result<Vec<u8>, ExportError> {
    let mut sorted: Vec<&NamedTensor> = tensors.iter().collect();
    sorted.sort_by(|a, b| a.name.cmp(&b.name));
    if let Some(w) = sorted.windows(2).find(|w| w[0].name == w[1].name) {
        return Err(TensorError::Twice(w[0].name.clone()).into());
    }
    let mut header: BTreeMap<String, serde_json::Value> = BTreeMap::new();
    let mut offset = 0usize;
    for t in &sorted {
        if t.name == "__metadata__" || t.name.is_empty() {
            return Err(TensorError::BadName(t.name.clone()).into());
        }
        if t.data.len() != t.shape.iter().product::<usize>() {
            return Err(TensorError::TensorShape {
                name: t.name.clone(),
                values: t.data.len(),
                shape: t.shape.clone(),
            }
            .into());
        }
        let end = offset + 4 * t.data.len();
        header.insert(
            t.name.clone(),
            serde_json::json!({"dtype": "F32", "shape": t.shape, "data_offsets": [offset, end]}),
        );
        offset = end;
    }
    header.insert("__metadata__".into(), serde_json::to_value(metadata)?);
    let mut json = serde_json::to_string(&header)?.into_bytes();
    // The data then starts 8-byte aligned (as the safetensors package writes it).
    while json.len() % 8 != 0 {
        json.push(b' ');
    }
    let mut bytes = Vec::with_capacity(8 + json.len() + offset);
    bytes.extend_from_slice(&(json.len() as u64).to_le_bytes());
    bytes.extend_from_slice(&json);
    for t in &sorted {
        for v in &t.data {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
    }
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Reads the header back: (header length, the JSON header).
    fn header(bytes: &[u8]) -> (usize, serde_json::Map<String, serde_json::Value>) {
        let n = u64::from_le_bytes(bytes[..8].try_into().expect("8 bytes")) as usize;
        let text = std::str::from_utf8(&bytes[8..8 + n]).expect("utf-8 header");
        let value: serde_json::Value = serde_json::from_str(text).expect("the header is JSON");
        (n, value.as_object().expect("an object").clone())
    }

    #[test]
    fn the_writer_lays_out_a_parseable_header_and_contiguous_data() {
        let tensors = vec![
            NamedTensor {
                name: "b.weight".into(),
                shape: vec![2, 3],
                data: vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
            },
            NamedTensor {
                name: "a".into(),
                shape: vec![1],
                data: vec![-0.5],
            },
            NamedTensor {
                name: "c.bias".into(),
                shape: vec![3],
                data: vec![f32::MIN_POSITIVE, 0.0, 7.25],
            },
        ];
        let metadata = BTreeMap::from([("config".to_owned(), r#"{"hidden":4}"#.to_owned())]);
        let bytes = safetensors(&tensors, &metadata).expect("write");
        let (n, head) = header(&bytes);
        assert_eq!(n % 8, 0, "the data starts 8-byte aligned");
        assert_eq!(head["__metadata__"]["config"], r#"{"hidden":4}"#);
        // Sorted names, contiguous offsets from 0, the file ends with the last tensor.
        let mut end = 0;
        for (name, want) in [
            ("a", &tensors[1]),
            ("b.weight", &tensors[0]),
            ("c.bias", &tensors[2]),
        ] {
            let t = &head[name];
            assert_eq!(t["dtype"], "F32");
            let shape: Vec<usize> = serde_json::from_value(t["shape"].clone()).expect("shape");
            assert_eq!(shape, want.shape);
            let [a, b]: [usize; 2] =
                serde_json::from_value(t["data_offsets"].clone()).expect("offsets");
            assert_eq!(a, end, "{name} starts where the previous tensor ended");
            assert_eq!(b - a, 4 * want.data.len());
            let values: Vec<f32> = bytes[8 + n + a..8 + n + b]
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes")))
                .collect();
            assert_eq!(values, want.data);
            end = b;
        }
        assert_eq!(bytes.len(), 8 + n + end, "no byte past the last tensor");
        assert_eq!(head.len(), 4);
        // The same tensors in another order give the same bytes.
        let mut reversed = tensors.clone();
        reversed.reverse();
        assert_eq!(safetensors(&reversed, &metadata).expect("write"), bytes);
    }

    #[test]
    fn the_writer_refuses_bad_tensors() {
        let t = |name: &str, shape: Vec<usize>, n: usize| NamedTensor {
            name: name.into(),
            shape,
            data: vec![0.0; n],
        };
        let none = BTreeMap::new();
        let e = safetensors(&[t("x", vec![2, 2], 3)], &none).expect_err("short");
        assert!(e.to_string().contains("3 values for shape [2, 2]"), "{e}");
        let e = safetensors(&[t("x", vec![1], 1), t("x", vec![1], 1)], &none).expect_err("twice");
        assert!(e.to_string().contains("twice"), "{e}");
        let e = safetensors(&[t("__metadata__", vec![1], 1)], &none).expect_err("reserved");
        assert!(e.to_string().contains("not a tensor name"), "{e}");
    }

    /// The shipped models (the repository's models/ folder).
    const SHIPPED_MODEL: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/sgn-roundabout");
    const SHIPPED_MLP3: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/mlp3-roundabout");

    #[test]
    fn the_shipped_model_exports_every_parameter_under_its_pytorch_name() {
        let dir = Path::new(SHIPPED_MODEL);
        let device = Device::flex();
        let (tensors, metadata) = export(dir, &device).expect("export the shipped model");
        let config: SgnConfig =
            serde_json::from_str(&metadata["config"]).expect("config is an SgnConfig");
        let (f, r, g, e, a, m) = (
            config.features,
            config.relative,
            config.hidden,
            config.encoding,
            config.attention,
            config.mixtures,
        );
        let want: Vec<(&str, Vec<usize>)> = vec![
            ("att_left.bias", vec![a]),
            ("att_left.weight", vec![a, e]),
            ("att_out.weight", vec![1, a]),
            ("att_right.weight", vec![a, e]),
            ("enc1.bias", vec![e]),
            ("enc1.weight", vec![e, g]),
            ("enc2.bias", vec![e]),
            ("enc2.weight", vec![e, 2 * g]),
            ("epsilon", vec![1]),
            ("gru_reference.bias_hh_l0", vec![3 * g]),
            ("gru_reference.bias_ih_l0", vec![3 * g]),
            ("gru_reference.weight_hh_l0", vec![3 * g, g]),
            ("gru_reference.weight_ih_l0", vec![3 * g, f]),
            ("gru_relative.bias_hh_l0", vec![3 * g]),
            ("gru_relative.bias_ih_l0", vec![3 * g]),
            ("gru_relative.weight_hh_l0", vec![3 * g, g]),
            ("gru_relative.weight_ih_l0", vec![3 * g, r]),
            ("insertion.bias", vec![1]),
            ("insertion.weight", vec![1, e]),
            ("mixture.bias", vec![10 * m]),
            ("mixture.weight", vec![10 * m, e]),
            ("pred.bias", vec![e]),
            ("pred.weight", vec![e, e]),
            ("relative.bias", vec![r]),
            ("relative.weight", vec![r, 2 * f]),
        ];
        let got: Vec<(&str, Vec<usize>)> = tensors
            .iter()
            .map(|t| (t.name.as_str(), t.shape.clone()))
            .collect();
        assert_eq!(got, want);
        assert_eq!(metadata["history"], "2");
        let norm: crate::data::Normalizer =
            serde_json::from_str(&metadata["normalizer"]).expect("normalizer");
        assert_eq!(norm.feature_mean.len(), f);

        // The layout: PyTorch's GRU gate z is rows G..2G, burn's update gate transposed.
        let trained = crate::training::load(dir, &device).expect("load");
        let mut collect = Collect::default();
        trained.model.visit(&mut collect);
        let (_, burn_z) = &collect.params["gru_relative.update_gate.input_transform.weight"];
        let torch = &tensors
            .iter()
            .find(|t| t.name == "gru_relative.weight_ih_l0")
            .expect("weight_ih")
            .data;
        for (row, col) in [(0, 0), (5, 17), (g - 1, r - 1)] {
            // torch[g + row, col] = burn_z[col, row]
            assert_eq!(torch[(g + row) * r + col], burn_z[col * g + row]);
        }
        let bytes = safetensors(&tensors, &metadata).expect("write");
        let (n, head) = header(&bytes);
        assert_eq!(head.len(), want.len() + 1);
        let params: usize = tensors.iter().map(|t| t.data.len()).sum();
        assert_eq!(bytes.len(), 8 + n + 4 * params);
    }

    #[test]
    fn a_missing_or_malformed_model_directory_is_named() {
        let root =
            std::env::temp_dir().join(format!("diabench-export-model-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let device = Device::flex();
        // The whole chain, as `diabench` prints it (`{:#}`).
        let chain = |e: ExportError| {
            let mut text = e.to_string();
            let mut source = std::error::Error::source(&e);
            while let Some(s) = source {
                text.push_str(&format!(": {s}"));
                source = s.source();
            }
            text
        };
        let e = chain(export(&root, &device).expect_err("missing"));
        assert!(e.contains("no such model directory"), "{e}");
        std::fs::create_dir_all(&root).expect("mkdir");
        let e = chain(export(&root, &device).expect_err("empty"));
        assert!(e.contains("cannot load the SGN model"), "{e}");
        std::fs::write(root.join("config.json"), "{not json").expect("write");
        let e = chain(export(&root, &device).expect_err("malformed"));
        assert!(e.contains("config.json"), "{e}");
        let mlp3 = Path::new(SHIPPED_MLP3);
        let e = chain(export(mlp3, &device).expect_err("mlp3"));
        assert!(e.contains("mlp3"), "{e}");
        let _ = std::fs::remove_dir_all(&root);
    }
}
