//! Training SGN by a hand-written reverse pass in f32 (paper eqs. 1–16).
//!
//! Why: on burn's `flex` backend one SGN training step at batch 512 took ~170 ms (3.0 k
//! samples/s at 1 thread): a third in glibc's scalar `tanhf`/`expf` called per element,
//! much of the rest in materialised intermediate tensors. This module computes the same
//! loss as [`Sgn::forward`](crate::model::Sgn::forward) + [`loss`](crate::loss::loss) in
//! training mode, and its gradient, with backward passes derived by hand:
//! - products go to matrixmultiply through strided views, so every transpose is free;
//! - element-wise work runs in fused loops with the rational tanh of [`crate::fast`],
//!   compiled for the CPU's SIMD level at run time (pulp);
//! - graphs are ragged (no padding), and the algebraic splits of the inference path
//!   (eq. 1 and eq. 9 per graph + per node; the GRU's first hidden product is its bias)
//!   hold for the backward pass too;
//! - the loss of eq. 16 per graph and its gradient with respect to the heads come from
//!   [`crate::head_loss`] (f64; the inserted edge's mixture NLL by dual numbers over the
//!   same closed-form 3×3 Cholesky as [`crate::loss`]).
//!
//! Adam is burn's (same moments, bias corrections and ε). Parameters are read from and
//! written back into a burn [`Sgn`], so initialisation, saving and loading stay burn's.
//! `tests::backprop_matches_burn_autodiff` checks the loss and every parameter's gradient
//! against burn's autodiff for each variant.

use burn::module::Param;
use burn::prelude::*;
use nalgebra::{DMatrixView, DMatrixViewMut, Dyn};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::data::Normalizer;
use crate::fast::{
    Dense, LANES, ReadParam, Values, gates_lanes, sigmoid, standardised, tanh, thirds,
};
use crate::head_loss::{argmax_lowest, insertion_ce, mixture_nll};
use crate::model::{Sgn, SgnConfig};
use crate::predictor::Graph;
use crate::scratch::Buf;

/// A GRU's weights with the gates (z, r, n) side by side, as in [`crate::fast`].
#[derive(Debug, Clone)]
pub(crate) struct GruWeights {
    /// [I, 3G] and b_x [3G].
    input: Dense,
    /// [G, 3G] and b_h [3G].
    state: Dense,
}

/// Every SGN parameter, laid out for the passes below. The same type holds gradients
/// and Adam's moments.
#[derive(Debug, Clone)]
pub(crate) struct Params {
    /// Eq. 1: [2F, R], rows 0..F for x_i, F..2F for x_j.
    relative: Dense,
    gru_relative: GruWeights,
    gru_reference: GruWeights,
    enc1: Dense,
    /// att_left | att_right side by side: [E, 2A]; the right half of the bias stays zero
    /// (att_right has none).
    att: Dense,
    /// [A]
    att_out: Vec<f32>,
    /// [2G, E] (rows 0..G for ĥ_{j→i}, G..2G for ĥ_i), or [G, E] in the NC ablation.
    enc2: Dense,
    pred: Dense,
    /// mixture | insertion side by side: [E, M·10 + 1].
    heads: Dense,
    /// [1]
    epsilon: Vec<f32>,
    mixtures: usize,
    uniform_attention: bool,
    concat: bool,
}

fn read_gru(g: &burn::nn::Gru, reader: &impl ReadParam) -> GruWeights {
    let gates = [&g.update_gate, &g.reset_gate, &g.new_gate];
    GruWeights {
        input: Dense::side_by_side(&gates.map(|c| Dense::read(&c.input_transform, reader))),
        state: Dense::side_by_side(&gates.map(|c| Dense::read(&c.hidden_transform, reader))),
    }
}

fn set_param<const D: usize>(p: &mut Param<Tensor<D>>, values: Vec<f32>) {
    let taken = std::mem::replace(p, Param::from_tensor(p.val()));
    *p = taken.map(|t| Tensor::from_data(TensorData::new(values, t.dims()), &t.device()));
}

fn write_linear(l: &mut burn::nn::Linear, d: Dense) {
    set_param(&mut l.weight, d.weight);
    if let Some(b) = l.bias.as_mut() {
        set_param(b, d.bias);
    }
}

fn write_gru(g: &mut burn::nn::Gru, w: &GruWeights) {
    let h = w.state.input;
    let gates = [&mut g.update_gate, &mut g.reset_gate, &mut g.new_gate];
    for (k, gate) in gates.into_iter().enumerate() {
        write_linear(
            &mut gate.input_transform,
            w.input.columns(k * h, (k + 1) * h),
        );
        write_linear(
            &mut gate.hidden_transform,
            w.state.columns(k * h, (k + 1) * h),
        );
    }
}

impl Params {
    pub(crate) fn from_model(model: &Sgn) -> Self {
        Self::read(model, &Values)
    }

    /// The model's parameters as `reader` sees them (values, or gradients in tests).
    pub(crate) fn read(model: &Sgn, reader: &impl ReadParam) -> Self {
        Self {
            relative: Dense::read(&model.relative, reader),
            gru_relative: read_gru(&model.gru_relative, reader),
            gru_reference: read_gru(&model.gru_reference, reader),
            enc1: Dense::read(&model.enc1, reader),
            att: Dense::side_by_side(&[
                Dense::read(&model.att_left, reader),
                Dense::read(&model.att_right, reader),
            ]),
            att_out: reader.read(&model.att_out.weight),
            enc2: Dense::read(&model.enc2, reader),
            pred: Dense::read(&model.pred, reader),
            heads: Dense::side_by_side(&[
                Dense::read(&model.mixture, reader),
                Dense::read(&model.insertion, reader),
            ]),
            epsilon: reader.read(&model.epsilon),
            mixtures: model.mixtures,
            uniform_attention: model.uniform_attention,
            concat: model.concat,
        }
    }

    /// Writes these values into the model's parameters (ids kept).
    pub(crate) fn write_into(&self, model: &mut Sgn) {
        let a = self.att.output / 2;
        let mix = self.heads.output - 1;
        write_linear(&mut model.relative, self.relative.clone());
        write_gru(&mut model.gru_relative, &self.gru_relative);
        write_gru(&mut model.gru_reference, &self.gru_reference);
        write_linear(&mut model.enc1, self.enc1.clone());
        write_linear(&mut model.att_left, self.att.columns(0, a));
        write_linear(&mut model.att_right, self.att.columns(a, 2 * a));
        set_param(&mut model.att_out.weight, self.att_out.clone());
        write_linear(&mut model.enc2, self.enc2.clone());
        write_linear(&mut model.pred, self.pred.clone());
        write_linear(&mut model.mixture, self.heads.columns(0, mix));
        write_linear(&mut model.insertion, self.heads.columns(mix, mix + 1));
        set_param(&mut model.epsilon, self.epsilon.clone());
    }

    /// Every parameter tensor, in one fixed order (Adam walks them side by side).
    fn tensors_mut(&mut self) -> [&mut Vec<f32>; 22] {
        let Self {
            relative,
            gru_relative,
            gru_reference,
            enc1,
            att,
            att_out,
            enc2,
            pred,
            heads,
            epsilon,
            ..
        } = self;
        [
            &mut relative.weight,
            &mut relative.bias,
            &mut gru_relative.input.weight,
            &mut gru_relative.input.bias,
            &mut gru_relative.state.weight,
            &mut gru_relative.state.bias,
            &mut gru_reference.input.weight,
            &mut gru_reference.input.bias,
            &mut gru_reference.state.weight,
            &mut gru_reference.state.bias,
            &mut enc1.weight,
            &mut enc1.bias,
            &mut att.weight,
            &mut att.bias,
            att_out,
            &mut enc2.weight,
            &mut enc2.bias,
            &mut pred.weight,
            &mut pred.bias,
            &mut heads.weight,
            &mut heads.bias,
            epsilon,
        ]
    }

    /// The same layout, all zeros.
    fn zeros_like(&self) -> Self {
        let mut z = self.clone();
        for t in z.tensors_mut() {
            t.iter_mut().for_each(|v| *v = 0.0);
        }
        z
    }

    /// (name, values) of every tensor, in [`Params::tensors_mut`]'s order (for tests).
    #[cfg(test)]
    pub(crate) fn named(&mut self) -> Vec<(&'static str, Vec<f32>)> {
        const NAMES: [&str; 22] = [
            "relative.weight",
            "relative.bias",
            "gru_relative.input.weight",
            "gru_relative.input.bias",
            "gru_relative.state.weight",
            "gru_relative.state.bias",
            "gru_reference.input.weight",
            "gru_reference.input.bias",
            "gru_reference.state.weight",
            "gru_reference.state.bias",
            "enc1.weight",
            "enc1.bias",
            "att.weight",
            "att.bias",
            "att_out",
            "enc2.weight",
            "enc2.bias",
            "pred.weight",
            "pred.bias",
            "heads.weight",
            "heads.bias",
            "epsilon",
        ];
        NAMES
            .into_iter()
            .zip(self.tensors_mut())
            .map(|(n, t)| (n, t.clone()))
            .collect()
    }
}

/// SGN parameters with their Adam state and dropout stream: training one batch at a time.
#[derive(Debug, Clone)]
pub struct Trainer {
    params: Params,
    adam: Adam,
    rng: ChaCha8Rng,
    dropout: f32,
    /// β (eq. 16) and the covariance floor k.
    beta: f64,
    floor: f64,
}

impl Trainer {
    /// Starts from `model`'s parameters; `seed` fixes the dropout masks.
    pub fn new(model: &Sgn, config: &SgnConfig, learning_rate: f64, beta: f64, seed: u64) -> Self {
        let params = Params::from_model(model);
        Self {
            adam: Adam::new(&params, learning_rate),
            params,
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0xd809_0a57),
            dropout: config.dropout as f32,
            beta,
            floor: config.covariance_floor,
        }
    }

    /// One Adam step on the batch's loss; returns the loss before the step.
    pub fn step(&mut self, batch: &Batch) -> BatchLoss {
        let pass = Pass::new(&self.params, batch, (self.beta, self.floor));
        let (loss, mut grads) = pass.loss_and_grads(&mut self.rng, self.dropout);
        self.adam.step(&mut self.params, &mut grads);
        loss
    }

    /// The batch's loss in eval mode (no dropout).
    pub fn evaluate(&self, batch: &Batch) -> BatchLoss {
        Pass::new(&self.params, batch, (self.beta, self.floor)).loss()
    }

    /// Writes the current parameters into `model`.
    pub fn write_into(&self, model: &mut Sgn) {
        self.params.write_into(model);
    }
}

/// burn's Adam (`AdamConfig::new()`: β1 0.9, β2 0.999, ε 1e-5), element-wise over every
/// parameter: θ ← θ − lr · m·√(1−β2ᵗ)/(1−β1ᵗ) / (√v + ε·√(1−β2ᵗ)).
#[derive(Debug, Clone)]
pub(crate) struct Adam {
    learning_rate: f32,
    time: i32,
    moment1: Params,
    moment2: Params,
}

impl Adam {
    const BETA1: f32 = 0.9;
    const BETA2: f32 = 0.999;
    const EPSILON: f32 = 1e-5;

    pub(crate) fn new(params: &Params, learning_rate: f64) -> Self {
        Self {
            learning_rate: learning_rate as f32,
            time: 0,
            moment1: params.zeros_like(),
            moment2: params.zeros_like(),
        }
    }

    pub(crate) fn step(&mut self, params: &mut Params, grads: &mut Params) {
        self.time += 1;
        let correction2 = (1.0 - Self::BETA2.powi(self.time)).sqrt();
        let factor = correction2 / (1.0 - Self::BETA1.powi(self.time));
        let eps = Self::EPSILON * correction2;
        let lr = self.learning_rate;
        let tensors = params
            .tensors_mut()
            .into_iter()
            .zip(grads.tensors_mut())
            .zip(
                self.moment1
                    .tensors_mut()
                    .into_iter()
                    .zip(self.moment2.tensors_mut()),
            );
        for ((p, g), (m, v)) in tensors {
            for (((p, g), m), v) in p
                .iter_mut()
                .zip(g.iter())
                .zip(m.iter_mut())
                .zip(v.iter_mut())
            {
                *m = Self::BETA1 * *m + (1.0 - Self::BETA1) * g;
                *v = Self::BETA2 * *v + (1.0 - Self::BETA2) * (g * g);
                *p -= lr * (*m * factor / (v.sqrt() + eps));
            }
        }
    }
}

/// One batch of ragged graphs, standardised, with their labels.
#[derive(Debug, Clone)]
pub struct Batch {
    /// Node offsets per graph: graph b owns nodes offsets[b]..offsets[b + 1]. [B + 1]
    offsets: Vec<usize>,
    steps: usize,
    /// [ΣN, H, F]
    x: Buf,
    /// [B, H, F]
    x_ref: Buf,
    /// The inserted DIA, a node index within its graph. [B]
    class: Vec<usize>,
    /// Standardised (y_s1, y_s2, y_t). [B]
    y: Vec<[f64; 3]>,
}

impl Batch {
    pub fn new(graphs: &[&Graph], classes: &[usize], ys: &[[f32; 3]], norm: &Normalizer) -> Self {
        let steps = graphs.first().map_or(1, |g| g.history);
        let f = norm.feature_mean.len();
        let (x, x_ref) = standardised(graphs, norm, steps, f);
        let mut offsets = vec![0];
        for g in graphs {
            offsets.push(offsets[offsets.len() - 1] + g.nodes);
        }
        let y = ys
            .iter()
            .map(|t| {
                std::array::from_fn(|d| {
                    f64::from((t[d] - norm.target_mean[d]) / norm.target_std[d])
                })
            })
            .collect();
        Self {
            offsets,
            steps,
            x,
            x_ref,
            class: classes.to_vec(),
            y,
        }
    }

    fn graphs(&self) -> usize {
        self.offsets.len() - 1
    }

    fn nodes(&self) -> usize {
        self.offsets[self.graphs()]
    }

    fn graph_nodes(&self, b: usize) -> std::ops::Range<usize> {
        self.offsets[b]..self.offsets[b + 1]
    }

    /// Adds each graph's row of `per_graph` [B, width] to its nodes' rows of `per_node`
    /// [ΣN, width] (a per-graph term of a split product, eqs. 1 and 9).
    #[inline(always)]
    fn add_to_nodes(&self, per_graph: &[f32], width: usize, per_node: &mut [f32]) {
        for b in 0..self.graphs() {
            let src = &per_graph[b * width..(b + 1) * width];
            for node in self.graph_nodes(b) {
                for (d, v) in per_node[node * width..(node + 1) * width]
                    .iter_mut()
                    .zip(src)
                {
                    *d += v;
                }
            }
        }
    }

    /// The reverse of [`Batch::add_to_nodes`]: each graph's nodes' rows summed. [B, width]
    #[inline(always)]
    fn sum_over_nodes(&self, per_node: &[f32], width: usize) -> Vec<f32> {
        let mut per_graph = vec![0f32; self.graphs() * width];
        for b in 0..self.graphs() {
            let out = &mut per_graph[b * width..(b + 1) * width];
            for node in self.graph_nodes(b) {
                for (o, v) in out
                    .iter_mut()
                    .zip(&per_node[node * width..(node + 1) * width])
                {
                    *o += v;
                }
            }
        }
        per_graph
    }
}

/// c = β·c + α·op(a)·op(b) on row-major slices: a is [m, k] (stored [k, m] when
/// `a_t`), b is [k, n] (stored [n, k] when `b_t`), c is [m, n]. Strided views make the
/// transposes free; nalgebra hands f32 products to matrixmultiply.
#[allow(clippy::too_many_arguments)]
fn gemm(
    (m, k, n): (usize, usize, usize),
    alpha: f32,
    (a, a_t): (&[f32], bool),
    (b, b_t): (&[f32], bool),
    beta: f32,
    c: &mut [f32],
) {
    if m <= NALGEBRA_SMALL_DIM || n <= NALGEBRA_SMALL_DIM || k <= NALGEBRA_SMALL_DIM {
        return small_gemm((m, k, n), alpha, (a, a_t), (b, b_t), beta, &mut c[..m * n]);
    }
    type View<'a> = DMatrixView<'a, f32, Dyn, Dyn>;
    let av = if a_t {
        View::from_slice_with_strides(&a[..m * k], m, k, 1, m)
    } else {
        View::from_slice_with_strides(&a[..m * k], m, k, k, 1)
    };
    let bv = if b_t {
        View::from_slice_with_strides(&b[..k * n], k, n, 1, k)
    } else {
        View::from_slice_with_strides(&b[..k * n], k, n, n, 1)
    };
    let mut cv =
        DMatrixViewMut::<f32, Dyn, Dyn>::from_slice_with_strides_mut(&mut c[..m * n], m, n, n, 1);
    cv.gemm(alpha, &av, &bv, beta);
}

/// nalgebra 0.35's `gemm` hands a product with any dimension of at most this to its own
/// column-by-column loop instead of matrixmultiply.
const NALGEBRA_SMALL_DIM: usize = 5;

/// [`gemm`] for the products nalgebra does not give matrixmultiply (a batch of at most
/// five graphs; any dimension ≤ [`NALGEBRA_SMALL_DIM`]).
///
/// Why not nalgebra: its loop for these (`gemv` → `axcpy_uninit`) iterates over the
/// length of a strided column's backing slice, not over its rows, so on our row-major
/// views it read and wrote far outside them — heap corruption for any training batch of
/// 1–5 graphs. Here are the same operations in the same order, so every value is the one
/// nalgebra computed in bounds: per output, c = (α·a₀)·b₀ + β·c (c not read when β = 0),
/// then c = (α·a_l)·b_l + c for l = 1..k, each product and sum rounded on its own
/// (`tests::small_products_compute_nalgebras_values_in_bounds`).
pub(crate) fn small_gemm(
    (m, k, n): (usize, usize, usize),
    alpha: f32,
    (a, a_t): (&[f32], bool),
    (b, b_t): (&[f32], bool),
    beta: f32,
    c: &mut [f32],
) {
    let a_at = |i: usize, l: usize| if a_t { a[l * m + i] } else { a[i * k + l] };
    let b_at = |l: usize, j: usize| if b_t { b[j * k + l] } else { b[l * n + j] };
    for i in 0..m {
        for j in 0..n {
            let y = &mut c[i * n + j];
            if k == 0 {
                *y = if beta == 0.0 { 0.0 } else { *y * beta };
                continue;
            }
            let first = alpha * a_at(i, 0) * b_at(0, j);
            *y = if beta == 0.0 {
                first
            } else {
                first + beta * *y
            };
            for l in 1..k {
                *y += alpha * a_at(i, l) * b_at(l, j);
            }
        }
    }
}

/// y = x·W + b. x: [rows, in]; returns [rows, out].
fn linear(layer: &Dense, x: &[f32], rows: usize) -> Buf {
    let mut y = Buf::overwritten(rows * layer.output);
    for row in y.chunks_exact_mut(layer.output) {
        row.copy_from_slice(&layer.bias);
    }
    gemm(
        (rows, layer.input, layer.output),
        1.0,
        (x, false),
        (&layer.weight, false),
        1.0,
        &mut y,
    );
    y
}

/// For y = x·W + b: dW += xᵀ·dy and db += Σ_rows dy. x: [rows, in], dy: [rows, out].
fn linear_grads(x: &[f32], dy: &[f32], rows: usize, grad: &mut Dense) {
    let (i, o) = (grad.input, grad.output);
    gemm(
        (i, rows, o),
        1.0,
        (x, true),
        (dy, false),
        1.0,
        &mut grad.weight,
    );
    add_column_sums(dy, o, &mut grad.bias);
}

/// dx = β·dx + dy·Wᵀ for y = x·W: dy [rows, out], W [in, out], dx [rows, in].
fn input_grad(
    weight: &[f32],
    (input, output): (usize, usize),
    dy: &[f32],
    rows: usize,
    beta: f32,
    dx: &mut [f32],
) {
    gemm(
        (rows, output, input),
        1.0,
        (dy, false),
        (weight, true),
        beta,
        dx,
    );
}

#[inline(always)]
fn add_column_sums(rows: &[f32], width: usize, sums: &mut [f32]) {
    for row in rows.chunks_exact(width) {
        for (s, v) in sums.iter_mut().zip(row) {
            *s += v;
        }
    }
}

/// What one GRU's forward pass keeps for its backward pass.
#[derive(Debug)]
struct GruTape {
    /// Per step: activated (z, r, n). [rows, 3G]
    gates: Vec<Buf>,
    /// Per step: the hidden product W_h·h + b_h, of which the backward pass reads the
    /// n part. [rows, 3G]
    hidden: Vec<Buf>,
    /// h before each step (h_0 = 0) and after the last. [steps + 1][rows, G]
    states: Vec<Buf>,
}

impl GruTape {
    fn last(&self) -> &[f32] {
        &self.states[self.states.len() - 1]
    }
}

/// burn's GRU (reset gate after the hidden product), from h = 0.
/// `x`: [rows, steps, I].
#[inline(always)]
fn gru_forward(w: &GruWeights, x: &[f32], rows: usize, steps: usize) -> GruTape {
    let g = w.state.input;
    let gx = linear(&w.input, x, rows * steps); // [rows·steps, 3G]
    let mut tape = GruTape {
        gates: Vec::with_capacity(steps),
        hidden: Vec::with_capacity(steps),
        states: vec![Buf::zeroed(rows * g)],
    };
    for t in 0..steps {
        let h = &tape.states[t];
        let gh = if t == 0 {
            // h = 0: the hidden product is the bias alone.
            let mut gh = Buf::overwritten(rows * 3 * g);
            for row in gh.chunks_exact_mut(3 * g) {
                row.copy_from_slice(&w.state.bias);
            }
            gh
        } else {
            linear(&w.state, h, rows)
        };
        // Every value of both is written below.
        let mut gates = Buf::overwritten(rows * 3 * g);
        let mut next = Buf::overwritten(rows * g);
        for r in 0..rows {
            let xg = &gx[(r * steps + t) * 3 * g..(r * steps + t + 1) * 3 * g];
            let hg = &gh[r * 3 * g..(r + 1) * 3 * g];
            let out = &mut gates[r * 3 * g..(r + 1) * 3 * g];
            let (zs, rest) = out.split_at_mut(g);
            let (rs, ns) = rest.split_at_mut(g);
            let prev = &h[r * g..(r + 1) * g];
            let new = &mut next[r * g..(r + 1) * g];
            let [xz, xr, xn] = thirds(xg, g);
            let [hz, hr, hh] = thirds(hg, g);
            // 8 gates at a time (see `fast::tanh_lanes`), each lane the scalar form's
            // operations, so the same bits.
            let full = g / LANES * LANES;
            for k0 in (0..full).step_by(LANES) {
                let [z, reset, n] = gates_lanes([xz, xr, xn], [hz, hr, hh], k0);
                zs[k0..k0 + LANES].copy_from_slice(&z);
                rs[k0..k0 + LANES].copy_from_slice(&reset);
                ns[k0..k0 + LANES].copy_from_slice(&n);
                let p = &prev[k0..k0 + LANES];
                for (i, v) in new[k0..k0 + LANES].iter_mut().enumerate() {
                    *v = (1.0 - z[i]) * n[i] + z[i] * p[i];
                }
            }
            for k in full..g {
                let z = sigmoid(xz[k] + hz[k]);
                let reset = sigmoid(xr[k] + hr[k]);
                let n = tanh(xn[k] + reset * hh[k]);
                zs[k] = z;
                rs[k] = reset;
                ns[k] = n;
                new[k] = (1.0 - z) * n + z * prev[k];
            }
        }
        tape.gates.push(gates);
        tape.hidden.push(gh);
        tape.states.push(next);
    }
    tape
}

/// Backward through [`gru_forward`]: adds the weights' gradients to `grad` and returns
/// the input's gradient [rows, steps, I] when `want_input`.
#[inline(always)]
fn gru_backward(
    w: &GruWeights,
    tape: &GruTape,
    x: &[f32],
    (rows, steps): (usize, usize),
    d_last: Buf,
    grad: &mut GruWeights,
    want_input: bool,
) -> Option<Buf> {
    let g = w.state.input;
    // Every (row, step) of dgx, and every value of dgh and dprev, is written below.
    let mut dgx = Buf::overwritten(rows * steps * 3 * g);
    let mut dh = d_last;
    for t in (0..steps).rev() {
        let gates = &tape.gates[t];
        let hidden = &tape.hidden[t];
        let prev = &tape.states[t];
        let mut dgh = Buf::overwritten(rows * 3 * g);
        let mut dprev = Buf::overwritten(rows * g);
        for r in 0..rows {
            let gt = &gates[r * 3 * g..(r + 1) * 3 * g];
            let hn = &hidden[r * 3 * g + 2 * g..(r + 1) * 3 * g];
            let p = &prev[r * g..(r + 1) * g];
            let d = &dh[r * g..(r + 1) * g];
            let dxg = &mut dgx[(r * steps + t) * 3 * g..(r * steps + t + 1) * 3 * g];
            let dhg = &mut dgh[r * 3 * g..(r + 1) * 3 * g];
            let dp = &mut dprev[r * g..(r + 1) * g];
            for k in 0..g {
                let (z, reset, n) = (gt[k], gt[g + k], gt[2 * g + k]);
                // h' = (1 − z)·n + z·h
                let dn = d[k] * (1.0 - z);
                let dz = d[k] * (p[k] - n);
                dp[k] = d[k] * z;
                // n = tanh(x_n + r·h_n)
                let da_n = dn * (1.0 - n * n);
                let dr = da_n * hn[k];
                let da_z = dz * z * (1.0 - z);
                let da_r = dr * reset * (1.0 - reset);
                dxg[k] = da_z;
                dxg[g + k] = da_r;
                dxg[2 * g + k] = da_n;
                dhg[k] = da_z;
                dhg[g + k] = da_r;
                dhg[2 * g + k] = da_n * reset;
            }
        }
        add_column_sums(&dgh, 3 * g, &mut grad.state.bias);
        if t > 0 {
            // The first step's hidden state is zero: nothing flows through W_h there.
            let (sw, so) = (grad.state.input, grad.state.output);
            gemm(
                (sw, rows, so),
                1.0,
                (prev, true),
                (&dgh, false),
                1.0,
                &mut grad.state.weight,
            );
            input_grad(&w.state.weight, (g, 3 * g), &dgh, rows, 1.0, &mut dprev);
        }
        dh = dprev;
    }
    linear_grads(x, &dgx, rows * steps, &mut grad.input);
    want_input.then(|| {
        // β = 0: the product writes every value.
        let mut dx = Buf::overwritten(rows * steps * w.input.input);
        input_grad(
            &w.input.weight,
            (w.input.input, 3 * g),
            &dgx,
            rows * steps,
            0.0,
            &mut dx,
        );
        dx
    })
}

/// Dropout masks (0 or 1/(1 − p)) for the two places `Sgn::forward` drops: after f_enc1
/// (eq. 4) and after f_pred (eq. 10).
#[derive(Debug)]
struct Masks {
    enc: Vec<f32>,
    out: Vec<f32>,
}

impl Masks {
    fn draw(rng: &mut ChaCha8Rng, len: usize, p: f32) -> Self {
        let keep = 1.0 / (1.0 - p);
        let mut mask = || -> Vec<f32> {
            (0..len)
                .map(|_| if rng.random::<f32>() < p { 0.0 } else { keep })
                .collect()
        };
        let enc = mask();
        let out = mask();
        Self { enc, out }
    }
}

/// `x` times its dropout mask (0 or 1/(1 − p) per value), or a copy of `x` without one.
#[inline(always)]
fn dropped_out(x: &[f32], mask: Option<&[f32]>) -> Buf {
    let mut y = Buf::overwritten(x.len());
    match mask {
        Some(mask) => {
            debug_assert_eq!(mask.len(), x.len());
            for ((o, v), k) in y.iter_mut().zip(x).zip(mask) {
                *o = v * k;
            }
        }
        None => y.copy_from_slice(x),
    }
    y
}

/// Everything the forward pass keeps for the backward pass.
#[derive(Debug)]
struct Tape {
    /// Eq. 1's relative features. [ΣN, H, R]
    rel: Buf,
    gru_relative: GruTape,
    gru_reference: GruTape,
    /// tanh(f_enc1(ĥ_{j→i})) before dropout, and after. [ΣN, E]
    enc_t: Buf,
    enc: Buf,
    /// Per graph b, pairs (j, k) from pair_offsets[b]: tanh(left_j + right_k). [Σn², A]
    u: Buf,
    /// α_jk. [Σn²]
    alpha: Buf,
    pair_offsets: Vec<usize>,
    /// Eq. 7. [ΣN, E]
    aggregated: Buf,
    /// tanh(f_enc2(..)). [ΣN, E]
    edge: Buf,
    /// (1 + ε)·h̄ + h_ij. [ΣN, E]
    q: Buf,
    /// tanh(f_pred(q)) before dropout, and after. [ΣN, E]
    o_t: Buf,
    o: Buf,
    /// [ΣN, M·10 + 1]
    heads: Buf,
    masks: Option<Masks>,
}

/// The loss terms of a batch (means over graphs, standardised units) and per-graph
/// predictions.
#[derive(Debug, Clone)]
pub struct BatchLoss {
    pub total: f64,
    pub nll: f64,
    pub ce: f64,
    /// argmax of the insertion probabilities per graph (lowest index on ties).
    pub predicted: Vec<usize>,
}

/// A training or validation pass over one batch.
pub(crate) struct Pass<'a> {
    params: &'a Params,
    batch: &'a Batch,
    /// β (eq. 16) and the covariance floor k.
    beta: f64,
    floor: f64,
}

impl<'a> Pass<'a> {
    /// `(beta, floor)`: β (eq. 16) and the covariance floor k.
    pub(crate) fn new(params: &'a Params, batch: &'a Batch, (beta, floor): (f64, f64)) -> Self {
        Self {
            params,
            batch,
            beta,
            floor,
        }
    }

    /// Loss and gradient (training mode: dropout masks drawn from `rng` with rate
    /// `dropout`).
    pub(crate) fn loss_and_grads(&self, rng: &mut ChaCha8Rng, dropout: f32) -> (BatchLoss, Params) {
        let masks = (dropout > 0.0)
            .then(|| Masks::draw(rng, self.batch.nodes() * self.params.enc1.output, dropout));
        pulp::Arch::new().dispatch(Step { pass: self, masks })
    }

    /// Loss without dropout or gradient (validation).
    pub(crate) fn loss(&self) -> BatchLoss {
        pulp::Arch::new().dispatch(Evaluate { pass: self })
    }

    #[inline(always)]
    fn forward(&self, masks: Option<Masks>) -> Tape {
        let (p, bt) = (self.params, self.batch);
        let (rows, graphs, steps) = (bt.nodes(), bt.graphs(), bt.steps);
        let f = p.relative.input / 2;
        let r = p.relative.output;
        let e = p.enc1.output;
        // Eq. 1, split: x_{j→i} = x_j·W_b + (x_i·W_a + b).
        // β = 0: the product writes every value.
        let mut rel = Buf::overwritten(rows * steps * r);
        gemm(
            (rows * steps, f, r),
            1.0,
            (&bt.x, false),
            (&p.relative.weight[f * r..], false),
            0.0,
            &mut rel,
        );
        let ref_part = linear(&p.relative.rows(0, f, true), &bt.x_ref, graphs * steps); // [B·H, R]
        bt.add_to_nodes(&ref_part, steps * r, &mut rel);
        // Eqs. 2–3.
        let gru_relative = gru_forward(&p.gru_relative, &rel, rows, steps);
        let gru_reference = gru_forward(&p.gru_reference, &bt.x_ref, graphs, steps);
        let h_rel = gru_relative.last();
        // Eq. 4, then dropout.
        let mut enc_t = linear(&p.enc1, h_rel, rows);
        enc_t.iter_mut().for_each(|v| *v = tanh(*v));
        let enc = dropped_out(&enc_t, masks.as_ref().map(|m| &m.enc[..]));
        // Eqs. 5–7.
        let (u, alpha, pair_offsets) = self.attention(&enc);
        let mut aggregated = Buf::zeroed(rows * e);
        for b in 0..graphs {
            let nodes = bt.graph_nodes(b);
            let n = nodes.len();
            for (j, node) in nodes.clone().enumerate() {
                let out = &mut aggregated[node * e..(node + 1) * e];
                for (k, other) in nodes.clone().enumerate() {
                    let w = alpha[pair_offsets[b] + j * n + k];
                    for (y, v) in out.iter_mut().zip(&enc[other * e..(other + 1) * e]) {
                        *y += w * v;
                    }
                }
            }
        }
        // Eqs. 8–9, split: ĥ_{j→i} rows per node, ĥ_i rows (and the bias) per graph.
        let g = p.gru_relative.state.input;
        let (rel_rows, ref_rows) = self.enc2_split();
        let ref_enc = linear(&ref_rows, gru_reference.last(), graphs); // [B, E]
        let mut edge = Buf::zeroed(rows * e);
        bt.add_to_nodes(&ref_enc, e, &mut edge);
        if let Some(rel_rows) = rel_rows {
            gemm(
                (rows, g, e),
                1.0,
                (h_rel, false),
                (rel_rows, false),
                1.0,
                &mut edge,
            );
        }
        edge.iter_mut().for_each(|v| *v = tanh(*v));
        // Eq. 10, then dropout.
        let one_plus_eps = 1.0 + p.epsilon[0];
        let mut q = Buf::overwritten(rows * e);
        for ((y, h), a) in q.iter_mut().zip(edge.iter()).zip(aggregated.iter()) {
            *y = one_plus_eps * a + h;
        }
        let mut o_t = linear(&p.pred, &q, rows);
        o_t.iter_mut().for_each(|v| *v = tanh(*v));
        let o = dropped_out(&o_t, masks.as_ref().map(|m| &m.out[..]));
        // Eqs. 11–15: the heads.
        let heads = linear(&p.heads, &o, rows);
        Tape {
            rel,
            gru_relative,
            gru_reference,
            enc_t,
            enc,
            u,
            alpha,
            pair_offsets,
            aggregated,
            edge,
            q,
            o_t,
            o,
            heads,
            masks,
        }
    }

    /// f_enc2's rows for ĥ_{j→i} (None in the NC ablation) and for ĥ_i, with the bias.
    fn enc2_split(&self) -> (Option<&[f32]>, Dense) {
        let (enc2, g) = (&self.params.enc2, self.params.gru_relative.state.input);
        if self.params.concat {
            (
                Some(&enc2.weight[..g * enc2.output]),
                enc2.rows(g, 2 * g, true),
            )
        } else {
            (None, enc2.clone())
        }
    }

    /// Eqs. 5–6 per graph: a_jk = w·tanh(left_j + right_k), α = softmax over k (UA:
    /// α = 1/n). Returns (u, α, pair offsets).
    #[inline(always)]
    fn attention(&self, enc: &[f32]) -> (Buf, Buf, Vec<usize>) {
        let (p, bt) = (self.params, self.batch);
        let a = p.att.output / 2;
        let mut pair_offsets = vec![0];
        for b in 0..bt.graphs() {
            let n = bt.graph_nodes(b).len();
            pair_offsets.push(pair_offsets[b] + n * n);
        }
        let pairs = pair_offsets[bt.graphs()];
        if p.uniform_attention {
            let mut alpha = Vec::with_capacity(pairs);
            for b in 0..bt.graphs() {
                let n = bt.graph_nodes(b).len();
                alpha.extend(std::iter::repeat_n(1.0 / n as f32, n * n));
            }
            return (Buf::default(), alpha.into(), pair_offsets);
        }
        let att_in = linear(&p.att, enc, bt.nodes()); // [ΣN, 2A]
        // Every pair's u and α are written below.
        let mut u = Buf::overwritten(pairs * a);
        let mut alpha = Buf::overwritten(pairs);
        for (b, &first_pair) in pair_offsets.iter().take(bt.graphs()).enumerate() {
            let nodes = bt.graph_nodes(b);
            let n = nodes.len();
            for (j, nj) in nodes.clone().enumerate() {
                let left = &att_in[nj * 2 * a..nj * 2 * a + a];
                let row = first_pair + j * n;
                let u_row = &mut u[row * a..(row + n) * a];
                for (uu, nk) in u_row.chunks_exact_mut(a).zip(nodes.clone()) {
                    let right = &att_in[nk * 2 * a + a..(nk + 1) * 2 * a];
                    for ((o, l), r) in uu.iter_mut().zip(left).zip(right) {
                        *o = tanh(l + r);
                    }
                }
                // a_jk = w·u_jk, from 0.0 as the loop this replaced summed it.
                row_dots(u_row, &p.att_out, 0.0, &mut alpha[row..row + n]);
                softmax_in_place(&mut alpha[row..row + n]);
            }
        }
        (u, alpha, pair_offsets)
    }

    /// The loss (eq. 16) and its gradient with respect to the heads' outputs.
    #[inline(always)]
    fn head_loss(&self, heads: &[f32], want_grad: bool) -> (BatchLoss, Vec<f32>) {
        let (p, bt) = (self.params, self.batch);
        let width = p.heads.output;
        let m = p.mixtures;
        let inv_b = 1.0 / bt.graphs().max(1) as f64;
        let mut dheads = if want_grad {
            vec![0f32; heads.len()]
        } else {
            Vec::new()
        };
        let (mut nll, mut ce) = (0.0, 0.0);
        let mut predicted = Vec::with_capacity(bt.graphs());
        for b in 0..bt.graphs() {
            let nodes = bt.graph_nodes(b);
            let c = nodes.start + bt.class[b].min(nodes.len().saturating_sub(1));
            // Mixture NLL of the inserted edge (eqs. 11–14).
            let mix = &heads[c * width..c * width + m * 10];
            let mut dmix = vec![0f64; m * 10];
            nll += mixture_nll(mix, bt.y[b], self.floor, &mut dmix);
            // Cross-entropy of the normalised insertion weights (eq. 15).
            let scores: Vec<f64> = nodes
                .clone()
                .map(|j| f64::from(heads[j * width + width - 1]))
                .collect();
            let mut dscore = vec![0f64; scores.len()];
            ce += insertion_ce(&scores, c - nodes.start, &mut dscore);
            predicted.push(argmax_lowest(&scores));
            if want_grad {
                for (d, v) in dheads[c * width..c * width + m * 10].iter_mut().zip(&dmix) {
                    *d = (v * inv_b) as f32;
                }
                for (j, v) in nodes.zip(&dscore) {
                    dheads[j * width + width - 1] = (v * self.beta * inv_b) as f32;
                }
            }
        }
        let (nll, ce) = (nll * inv_b, ce * inv_b);
        let loss = BatchLoss {
            total: nll + self.beta * ce,
            nll,
            ce,
            predicted,
        };
        (loss, dheads)
    }

    /// The reverse pass: every parameter's gradient of the batch loss.
    #[inline(always)]
    fn backward(&self, tape: &Tape, mut dheads: Vec<f32>) -> Params {
        let (p, bt) = (self.params, self.batch);
        let mut grad = p.zeros_like();
        let (rows, graphs, steps) = (bt.nodes(), bt.graphs(), bt.steps);
        let e = p.enc1.output;
        let g = p.gru_relative.state.input;
        // Heads.
        linear_grads(&tape.o, &dheads, rows, &mut grad.heads);
        // β = 0: the products write every value of d and dq.
        let mut d = Buf::overwritten(rows * e);
        input_grad(
            &p.heads.weight,
            (e, p.heads.output),
            &dheads,
            rows,
            0.0,
            &mut d,
        );
        dheads.clear();
        // Dropout and tanh of f_pred.
        if let Some(m) = &tape.masks {
            d.iter_mut().zip(&m.out).for_each(|(v, k)| *v *= k);
        }
        d.iter_mut()
            .zip(&tape.o_t)
            .for_each(|(v, o)| *v *= 1.0 - o * o);
        linear_grads(&tape.q, &d, rows, &mut grad.pred);
        let mut dq = Buf::overwritten(rows * e);
        input_grad(&p.pred.weight, (e, e), &d, rows, 0.0, &mut dq);
        // Eq. 10: q = (1 + ε)·h̄ + h_ij.
        let one_plus_eps = 1.0 + p.epsilon[0];
        grad.epsilon[0] = dq.iter().zip(&tape.aggregated).map(|(a, b)| a * b).sum();
        let dagg: Vec<f32> = dq.iter().map(|v| v * one_plus_eps).collect();
        // Eqs. 8–9: tanh(f_enc2(..)).
        let mut dedge = dq;
        dedge
            .iter_mut()
            .zip(&tape.edge)
            .for_each(|(v, h)| *v *= 1.0 - h * h);
        let dref_enc = bt.sum_over_nodes(&dedge, e);
        let h_ref = tape.gru_reference.last();
        let h_rel = tape.gru_relative.last();
        // Written by β = 0 products below, but for dh_rel in the NC ablation, where
        // f_enc1's gradient is its first term.
        let mut dh_rel = if p.concat {
            Buf::overwritten(rows * g)
        } else {
            Buf::zeroed(rows * g)
        };
        let mut dh_ref = Buf::overwritten(graphs * g);
        let ref_row0 = if p.concat { g } else { 0 };
        {
            let w_ref = &p.enc2.weight[ref_row0 * e..(ref_row0 + g) * e];
            let gw_ref = &mut grad.enc2.weight[ref_row0 * e..(ref_row0 + g) * e];
            gemm(
                (g, graphs, e),
                1.0,
                (h_ref, true),
                (&dref_enc, false),
                1.0,
                gw_ref,
            );
            add_column_sums(&dedge, e, &mut grad.enc2.bias);
            input_grad(w_ref, (g, e), &dref_enc, graphs, 0.0, &mut dh_ref);
        }
        if p.concat {
            let w_rel = &p.enc2.weight[..g * e];
            gemm(
                (g, rows, e),
                1.0,
                (h_rel, true),
                (&dedge, false),
                1.0,
                &mut grad.enc2.weight[..g * e],
            );
            input_grad(w_rel, (g, e), &dedge, rows, 0.0, &mut dh_rel);
        }
        // Eqs. 5–7.
        let denc = self.attention_backward(tape, &dagg, &mut grad);
        // Eq. 4: dropout and tanh of f_enc1.
        let mut denc = denc;
        if let Some(m) = &tape.masks {
            denc.iter_mut().zip(&m.enc).for_each(|(v, k)| *v *= k);
        }
        denc.iter_mut()
            .zip(&tape.enc_t)
            .for_each(|(v, t)| *v *= 1.0 - t * t);
        linear_grads(h_rel, &denc, rows, &mut grad.enc1);
        input_grad(&p.enc1.weight, (g, e), &denc, rows, 1.0, &mut dh_rel);
        // Eqs. 2–3.
        let drel = gru_backward(
            &p.gru_relative,
            &tape.gru_relative,
            &tape.rel,
            (rows, steps),
            dh_rel,
            &mut grad.gru_relative,
            true,
        )
        .unwrap_or_default();
        gru_backward(
            &p.gru_reference,
            &tape.gru_reference,
            &bt.x_ref,
            (graphs, steps),
            dh_ref,
            &mut grad.gru_reference,
            false,
        );
        // Eq. 1: rows F..2F see x_j, rows 0..F see x_i (summed over the graph's nodes).
        let f = p.relative.input / 2;
        let r = p.relative.output;
        gemm(
            (f, rows * steps, r),
            1.0,
            (&bt.x, true),
            (&drel, false),
            1.0,
            &mut grad.relative.weight[f * r..],
        );
        let dref_part = bt.sum_over_nodes(&drel, steps * r);
        gemm(
            (f, graphs * steps, r),
            1.0,
            (&bt.x_ref, true),
            (&dref_part, false),
            1.0,
            &mut grad.relative.weight[..f * r],
        );
        add_column_sums(&drel, r, &mut grad.relative.bias);
        grad
    }

    /// Backward through eqs. 5–7; returns the gradient of the (dropped-out) encodings.
    #[inline(always)]
    fn attention_backward(&self, tape: &Tape, dagg: &[f32], grad: &mut Params) -> Buf {
        let (p, bt) = (self.params, self.batch);
        let rows = bt.nodes();
        let e = p.enc1.output;
        let a = p.att.output / 2;
        let mut denc = Buf::zeroed(rows * e);
        let mut datt_in = Buf::zeroed(if p.uniform_attention { 0 } else { rows * 2 * a });
        for b in 0..bt.graphs() {
            let nodes = bt.graph_nodes(b);
            let n = nodes.len();
            for (j, nj) in nodes.clone().enumerate() {
                let row = tape.pair_offsets[b] + j * n;
                let alpha = &tape.alpha[row..row + n];
                let dout = &dagg[nj * e..(nj + 1) * e];
                // h̄_j = Σ_k α_jk h_k. dα_jk = dout·h_k, from −0.0 as `Iterator::sum` does.
                let mut dalpha = vec![0f32; n];
                let enc = &tape.enc[nodes.start * e..nodes.end * e];
                row_dots(enc, dout, -0.0, &mut dalpha);
                for (k, nk) in nodes.clone().enumerate() {
                    for (dv, v) in denc[nk * e..(nk + 1) * e].iter_mut().zip(dout) {
                        *dv += alpha[k] * v;
                    }
                }
                if p.uniform_attention {
                    continue;
                }
                // Softmax over k, then a_jk = w·u_jk with u = tanh(left_j + right_k).
                let mean: f32 = alpha.iter().zip(&dalpha).map(|(x, y)| x * y).sum();
                for (k, nk) in nodes.clone().enumerate() {
                    let ds = alpha[k] * (dalpha[k] - mean);
                    let uu = &tape.u[(row + k) * a..(row + k + 1) * a];
                    for ((gw, w), (ui, dl)) in grad
                        .att_out
                        .iter_mut()
                        .zip(&p.att_out)
                        .zip(uu.iter().zip(0..a))
                    {
                        *gw += ds * ui;
                        let dpre = ds * w * (1.0 - ui * ui);
                        datt_in[nj * 2 * a + dl] += dpre;
                        datt_in[nk * 2 * a + a + dl] += dpre;
                    }
                }
            }
        }
        if !p.uniform_attention {
            linear_grads(&tape.enc, &datt_in, rows, &mut grad.att);
            // att_right has no bias.
            grad.att.bias[a..].iter_mut().for_each(|v| *v = 0.0);
            input_grad(&p.att.weight, (e, 2 * a), &datt_in, rows, 1.0, &mut denc);
        }
        denc
    }
}

/// [`Pass::loss_and_grads`] compiled for the CPU's SIMD level (see `fast::Forward`).
struct Step<'a, 'b> {
    pass: &'a Pass<'b>,
    masks: Option<Masks>,
}

impl pulp::WithSimd for Step<'_, '_> {
    type Output = (BatchLoss, Params);

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> Self::Output {
        let tape = self.pass.forward(self.masks);
        let (loss, dheads) = self.pass.head_loss(&tape.heads, true);
        let grads = self.pass.backward(&tape, dheads);
        (loss, grads)
    }
}

struct Evaluate<'a, 'b> {
    pass: &'a Pass<'b>,
}

impl pulp::WithSimd for Evaluate<'_, '_> {
    type Output = BatchLoss;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> Self::Output {
        let tape = self.pass.forward(None);
        self.pass.head_loss(&tape.heads, false).0
    }
}

/// `out[k] = start + Σ_i rows[k, i]·v[i]`, summed over i in order, every product rounded
/// before it is added: the dot products of each row of `rows` ([out.len(), v.len()])
/// with `v`, as a serial `fold` from `start` gives them.
///
/// One row's sum is a chain of dependent additions; summing rows one after another left
/// the core waiting on it (as in `fast::attention_scores`). Here up to 8 rows run their
/// own chains side by side, so each sum keeps its bits and the models trained keep theirs.
#[inline(always)]
pub(crate) fn row_dots(rows: &[f32], v: &[f32], start: f32, out: &mut [f32]) {
    const ROWS: usize = 8;
    let width = v.len();
    for (k0, out) in (0..out.len()).step_by(ROWS).zip(out.chunks_mut(ROWS)) {
        let mut sums = [start; ROWS];
        for (i, vi) in v.iter().enumerate() {
            for (lane, s) in sums.iter_mut().take(out.len()).enumerate() {
                *s += rows[(k0 + lane) * width + i] * vi;
            }
        }
        out.copy_from_slice(&sums[..out.len()]);
    }
}

#[inline(always)]
fn softmax_in_place(v: &mut [f32]) {
    let max = v.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let mut total = 0.0;
    for x in v.iter_mut() {
        *x = (*x - max).exp();
        total += *x;
    }
    for x in v.iter_mut() {
        *x /= total;
    }
}
