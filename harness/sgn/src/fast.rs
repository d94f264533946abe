//! A dedicated f32 inference path over a trained SGN's weights (paper §V, eqs. 1–15).
//!
//! Why: burn's `flex` backend pays a fixed cost per tensor op (~1.9 ms per forward at
//! batch 16), which dominated the in-the-loop benchmark. This path computes the same
//! function as [`Sgn::forward`] in eval mode (no dropout) with a handful of matrix products
//! (register-tiled fused multiply-adds) and fused element-wise loops, compiled for the
//! CPU's SIMD level at run time (pulp), on *ragged* batches: graphs are not padded, so a batch of graphs
//! of 2–10 nodes costs what its real nodes cost. Algebraic shortcuts that keep the
//! function exact (up to float rounding):
//! - eq. 1's linear map of [x_i; x_j] is split into a per-graph part (x_i) and a per-node
//!   part (x_j);
//! - the GRU's first step starts from h = 0, so its hidden product is just the bias;
//! - eq. 9's f_enc2 over [ĥ_{j→i}; ĥ_i] is split likewise, the ĥ_i part once per graph.
//!
//! `tests::fast_path_matches_burn_forward` checks it against the burn forward.

use burn::module::Param;
use burn::prelude::*;
use nalgebra::{DMatrixView, DMatrixViewMut};

use crate::data::Normalizer;
use crate::model::Sgn;
use crate::predictor::{Graph, checked_feature};
use crate::scratch::Buf;

/// A dense layer y = x·W + b, W stored row-major as [in, out] (burn's layout).
#[derive(Debug, Clone)]
pub(crate) struct Dense {
    pub(crate) input: usize,
    pub(crate) output: usize,
    pub(crate) weight: Vec<f32>,
    pub(crate) bias: Vec<f32>,
    /// W again, column blocks of 32 (then one of 16) each stored [k][32] contiguously,
    /// for the AVX-512 kernel ([`Dense::pack`]); empty until packed.
    panels: Vec<f32>,
}

pub(crate) fn tensor_values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data()
        .convert::<f32>()
        .try_to_vec::<f32>()
        .unwrap_or_default()
}

/// What to read out of a burn parameter: its values, or its gradient (training's checks).
pub(crate) trait ReadParam {
    fn read<const D: usize>(&self, p: &Param<Tensor<D>>) -> Vec<f32>;
}

/// Reads parameter values.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Values;

impl ReadParam for Values {
    fn read<const D: usize>(&self, p: &Param<Tensor<D>>) -> Vec<f32> {
        tensor_values(p.val())
    }
}

impl Dense {
    pub(crate) fn from_linear(l: &burn::nn::Linear) -> Self {
        Self::read(l, &Values)
    }

    /// A layer's weight and bias as `reader` sees them (a missing bias reads as zeros).
    pub(crate) fn read(l: &burn::nn::Linear, reader: &impl ReadParam) -> Self {
        let [input, output] = l.weight.val().dims();
        let bias = l
            .bias
            .as_ref()
            .map_or_else(|| vec![0.0; output], |b| reader.read(b));
        Self {
            input,
            output,
            weight: reader.read(&l.weight),
            bias,
            panels: Vec::new(),
        }
    }

    /// The columns `[from, to)` of W and b as a layer of its own (undoing
    /// [`Dense::side_by_side`]).
    pub(crate) fn columns(&self, from: usize, to: usize) -> Self {
        let weight = self
            .weight
            .chunks_exact(self.output)
            .flat_map(|row| row[from..to].iter().copied())
            .collect();
        Self {
            input: self.input,
            output: to - from,
            weight,
            bias: self.bias[from..to].to_vec(),
            panels: Vec::new(),
        }
    }

    /// The rows `[from, to)` of W as a layer of its own (splitting a concatenated input).
    pub(crate) fn rows(&self, from: usize, to: usize, with_bias: bool) -> Self {
        Self {
            input: to - from,
            output: self.output,
            weight: self.weight[from * self.output..to * self.output].to_vec(),
            bias: if with_bias {
                self.bias.clone()
            } else {
                vec![0.0; self.output]
            },
            panels: Vec::new(),
        }
    }

    /// Fills in [`Dense::panels`].
    fn pack(&mut self) {
        let out = self.output;
        let full = out / 32 * 32;
        let mut blocks: Vec<(usize, usize)> = (0..full).step_by(32).map(|c0| (c0, 32)).collect();
        if full + 16 <= out {
            blocks.push((full, 16));
        }
        let mut panels = Vec::with_capacity(self.weight.len());
        for (c0, width) in blocks {
            for row in self.weight.chunks_exact(out) {
                panels.extend_from_slice(&row[c0..c0 + width]);
            }
        }
        self.panels = panels;
    }

    /// Layers side by side: one product computes all their outputs.
    pub(crate) fn side_by_side(parts: &[Dense]) -> Self {
        let input = parts[0].input;
        let output = parts.iter().map(|p| p.output).sum();
        let mut weight = Vec::with_capacity(input * output);
        for r in 0..input {
            for p in parts {
                weight.extend_from_slice(&p.weight[r * p.output..(r + 1) * p.output]);
            }
        }
        let bias = parts.iter().flat_map(|p| p.bias.iter().copied()).collect();
        Self {
            input,
            output,
            weight,
            bias,
            panels: Vec::new(),
        }
    }

    /// # Shapes
    /// - `x`: [rows, input] row-major; returns [rows, output] row-major.
    #[inline(always)]
    pub(crate) fn forward(&self, x: &[f32], rows: usize) -> Buf {
        self.forward_with(Narrow, x, rows)
    }

    /// [`Dense::forward`] with the products of `kernel`.
    #[inline(always)]
    fn forward_with(&self, kernel: impl Kernel, x: &[f32], rows: usize) -> Buf {
        let mut y = Buf::overwritten(rows * self.output);
        for row in y.chunks_exact_mut(self.output) {
            row.copy_from_slice(&self.bias);
        }
        kernel.accumulate(self, x, rows, &mut y);
        y
    }

    /// y += x·W. Large products go to matrixmultiply (nalgebra's f32 GEMM, whose
    /// AVX-512 kernels are twice as fast as anything AVX2 here); small ones — a simulation
    /// step's few graphs — to a register-tiled kernel without packing overhead.
    #[inline(always)]
    pub(crate) fn accumulate(&self, x: &[f32], rows: usize, y: &mut [f32]) {
        if rows >= GEMM_ROWS {
            // Row-major [rows, k] read column-major is its transpose: yᵀ += Wᵀ·xᵀ in place.
            let wt = DMatrixView::from_slice(&self.weight, self.output, self.input);
            let xt = DMatrixView::from_slice(&x[..rows * self.input], self.input, rows);
            let mut yt =
                DMatrixViewMut::from_slice(&mut y[..rows * self.output], self.output, rows);
            yt.gemm(1.0, &wt, &xt, 1.0);
        } else {
            self.accumulate_tiled(x, rows, y);
        }
    }

    /// y += x·W by register tiles of 4 rows × 16 outputs (compute-bound once compiled for
    /// AVX2 + FMA, see `FastSgn::forward`), each element a chain of fused multiply-adds.
    #[inline(always)]
    fn accumulate_tiled(&self, x: &[f32], rows: usize, y: &mut [f32]) {
        const TILE_ROWS: usize = 4;
        const TILE_COLS: usize = 16;
        let (k_in, out) = (self.input, self.output);
        let w = &self.weight;
        let full_cols = out / TILE_COLS * TILE_COLS;
        let mut r0 = 0;
        // The tile's inputs transposed, [k][row], so the inner loop reads one chunk per k.
        let mut xt = Buf::zeroed(k_in * TILE_ROWS);
        while r0 + TILE_ROWS <= rows {
            for r in 0..TILE_ROWS {
                for (k, v) in x[(r0 + r) * k_in..(r0 + r + 1) * k_in].iter().enumerate() {
                    xt[k * TILE_ROWS + r] = *v;
                }
            }
            for c0 in (0..full_cols).step_by(TILE_COLS) {
                let mut acc = [[0f32; TILE_COLS]; TILE_ROWS];
                for (r, a) in acc.iter_mut().enumerate() {
                    a.copy_from_slice(&y[(r0 + r) * out + c0..(r0 + r) * out + c0 + TILE_COLS]);
                }
                for (xk, wrow) in xt.chunks_exact(TILE_ROWS).zip(w.chunks_exact(out)) {
                    let wk = &wrow[c0..c0 + TILE_COLS];
                    for (a, xv) in acc.iter_mut().zip(xk) {
                        for (acc_l, w_l) in a.iter_mut().zip(wk) {
                            *acc_l = xv.mul_add(*w_l, *acc_l);
                        }
                    }
                }
                for (r, a) in acc.iter().enumerate() {
                    y[(r0 + r) * out + c0..(r0 + r) * out + c0 + TILE_COLS].copy_from_slice(a);
                }
            }
            for r in r0..r0 + TILE_ROWS {
                self.accumulate_cells(x, r, full_cols..out, y);
            }
            r0 += TILE_ROWS;
        }
        for r in r0..rows {
            self.accumulate_cells(x, r, 0..out, y);
        }
    }

    /// The same chains of fused multiply-adds for one row's outputs `cols`, k outermost
    /// so the weights are read contiguously.
    #[inline(always)]
    pub(crate) fn accumulate_cells(
        &self,
        x: &[f32],
        row: usize,
        cols: std::ops::Range<usize>,
        y: &mut [f32],
    ) {
        let (k_in, out) = (self.input, self.output);
        let xr = &x[row * k_in..(row + 1) * k_in];
        let yr = &mut y[row * out + cols.start..row * out + cols.end];
        for (xv, wrow) in xr.iter().zip(self.weight.chunks_exact(out)) {
            for (acc, w) in yr.iter_mut().zip(&wrow[cols.clone()]) {
                *acc = xv.mul_add(*w, *acc);
            }
        }
    }
}

/// A GRU (burn's, reset gate applied after the hidden product, like PyTorch's) with the
/// three gates' weights side by side: gate order (z, r, n).
#[derive(Debug, Clone)]
struct FastGru {
    hidden: usize,
    input: Dense,
    state: Dense,
}

impl FastGru {
    fn from_gru(g: &burn::nn::Gru) -> Self {
        let gates = [&g.update_gate, &g.reset_gate, &g.new_gate];
        let input = Dense::side_by_side(&gates.map(|c| Dense::from_linear(&c.input_transform)));
        let state = Dense::side_by_side(&gates.map(|c| Dense::from_linear(&c.hidden_transform)));
        Self {
            hidden: state.input,
            input,
            state,
        }
    }

    /// # Shapes
    /// - `x`: [rows, steps, input] row-major; returns the last hidden state [rows, hidden].
    #[inline(always)]
    fn last_state(&self, kernel: impl Kernel, x: &[f32], rows: usize, steps: usize) -> Buf {
        // Input products of every step at once: [rows·steps, 3G].
        let gx = self.input.forward_with(kernel, x, rows * steps);
        self.recur(kernel, &gx, rows, steps)
    }

    /// The recurrence over input products `gx` [rows, steps, 3G] already made (with b_x);
    /// returns the last hidden state [rows, hidden].
    #[inline(always)]
    fn recur(&self, kernel: impl Kernel, gx: &[f32], rows: usize, steps: usize) -> Buf {
        let g = self.hidden;
        let mut h = Buf::zeroed(rows * g);
        // Every row is set to the bias at each step before it is read.
        let mut gh = Buf::overwritten(rows * 3 * g);
        for t in 0..steps {
            // h = 0 before the first step: its hidden product is the bias alone.
            for row in gh.chunks_exact_mut(3 * g) {
                row.copy_from_slice(&self.state.bias);
            }
            if t > 0 {
                kernel.accumulate(&self.state, &h, rows, &mut gh);
            }
            for r in 0..rows {
                let xg = &gx[(r * steps + t) * 3 * g..(r * steps + t + 1) * 3 * g];
                let hg = &gh[r * 3 * g..(r + 1) * 3 * g];
                gru_cell(xg, hg, &mut h[r * g..(r + 1) * g]);
            }
        }
        h
    }
}

/// h' = (1 − z)·n + z·h with z = σ(x_z + h_z), r = σ(x_r + h_r), n = tanh(x_n + r·h_n).
#[inline(always)]
pub(crate) fn gru_cell(xg: &[f32], hg: &[f32], h: &mut [f32]) {
    let g = h.len();
    let [xz, xr, xn] = thirds(xg, g);
    let [hz, hr, hn] = thirds(hg, g);
    let full = g / LANES * LANES;
    for k0 in (0..full).step_by(LANES) {
        let [z, _, n] = gates_lanes([xz, xr, xn], [hz, hr, hn], k0);
        for (i, v) in h[k0..k0 + LANES].iter_mut().enumerate() {
            *v = (1.0 - z[i]) * n[i] + z[i] * *v;
        }
    }
    for k in full..g {
        let z = sigmoid(xz[k] + hz[k]);
        let r = sigmoid(xr[k] + hr[k]);
        let n = tanh(xn[k] + r * hn[k]);
        h[k] = (1.0 - z) * n + z * h[k];
    }
}

/// A GRU row's gates `[z, r, n]` for `k0..k0 + LANES`, from its input products `x` and
/// hidden products `h` (each as `[z, r, n]` parts): [`gru_cell`]'s formulas, lane by lane.
#[inline(always)]
pub(crate) fn gates_lanes(x: [&[f32]; 3], h: [&[f32]; 3], k0: usize) -> [[f32; LANES]; 3] {
    let z = sigmoid_lanes(add_lanes(lanes(x[0], k0), lanes(h[0], k0)));
    let r = sigmoid_lanes(add_lanes(lanes(x[1], k0), lanes(h[1], k0)));
    let hn = lanes(h[2], k0);
    let n = tanh_lanes(add_lanes(
        lanes(x[2], k0),
        std::array::from_fn(|i| r[i] * hn[i]),
    ));
    [z, r, n]
}

/// The three gates' parts `[z, r, n]` of a row of 3G values, each exactly `g` long (so
/// loops over them need no bounds checks).
#[inline(always)]
pub(crate) fn thirds(row: &[f32], g: usize) -> [&[f32]; 3] {
    [&row[..g], &row[g..2 * g], &row[2 * g..3 * g]]
}

/// Values side by side in the element-wise `*_lanes` functions: one AVX2 vector.
pub(crate) const LANES: usize = 8;

/// `s[k0..k0 + LANES]` as an array.
#[inline(always)]
fn lanes(s: &[f32], k0: usize) -> [f32; LANES] {
    let mut a = [0f32; LANES];
    a.copy_from_slice(&s[k0..k0 + LANES]);
    a
}

#[inline(always)]
fn add_lanes(a: [f32; LANES], b: [f32; LANES]) -> [f32; LANES] {
    std::array::from_fn(|i| a[i] + b[i])
}

/// [`tanh`] of 8 values, each lane the very same operations in the same order, so the
/// same bits (`tests::fast_tanh_keeps_the_bits_of_its_written_out_form`). Why: LLVM left
/// the per-element loops that call [`tanh`] (the GRU's gates) scalar; written over
/// fixed-size arrays, each step of it is one vector operation.
#[inline(always)]
pub(crate) fn tanh_lanes(x: [f32; LANES]) -> [f32; LANES] {
    let x = x.map(|v| v.clamp(-TANH_CLAMP, TANH_CLAMP));
    let x2: [f32; LANES] = std::array::from_fn(|i| x[i] * x[i]);
    let mut p = [TANH_P[0]; LANES];
    for c in &TANH_P[1..] {
        for (p, x2) in p.iter_mut().zip(&x2) {
            *p = *p * x2 + c;
        }
    }
    let mut q = [TANH_Q[0]; LANES];
    for c in &TANH_Q[1..] {
        for (q, x2) in q.iter_mut().zip(&x2) {
            *q = *q * x2 + c;
        }
    }
    std::array::from_fn(|i| p[i] * x[i] / q[i])
}

/// [`sigmoid`] of 8 values, lane by lane the same operations.
#[inline(always)]
pub(crate) fn sigmoid_lanes(x: [f32; LANES]) -> [f32; LANES] {
    let t = tanh_lanes(x.map(|v| 0.5 * v));
    t.map(|v| 0.5 + 0.5 * v)
}

/// tanh as a clamped 13/6 rational approximation (the one Eigen uses for f32): within a
/// few ulp of `f32::tanh`, branch-free; [`tanh_lanes`] is the same on 8 values at once.
#[inline(always)]
pub(crate) fn tanh(x: f32) -> f32 {
    let x = x.clamp(-TANH_CLAMP, TANH_CLAMP);
    let x2 = x * x;
    // Horner's steps p·x² + c, each product rounded before its sum (no fusing).
    let p = TANH_P[1..].iter().fold(TANH_P[0], |p, c| p * x2 + c) * x;
    let q = TANH_Q[1..].iter().fold(TANH_Q[0], |q, c| q * x2 + c);
    p / q
}

/// [`tanh`]'s clamp and its numerator's and denominator's coefficients, highest first.
const TANH_CLAMP: f32 = 7.905_311;
const TANH_P: [f32; 7] = [
    -2.760_768_5e-16,
    2.000_188e-13,
    -8.604_672e-11,
    5.122_297e-8,
    1.485_722_4e-5,
    6.372_619_3e-4,
    4.893_524_6e-3,
];
const TANH_Q: [f32; 4] = [1.198_258_4e-6, 1.185_347e-4, 2.268_434_6e-3, 4.893_525e-3];

#[inline(always)]
pub(crate) fn sigmoid(x: f32) -> f32 {
    0.5 + 0.5 * tanh(0.5 * x)
}

#[inline(always)]
pub(crate) fn tanh_all(v: &mut [f32]) {
    for x in v {
        *x = tanh(*x);
    }
}

/// The outputs of one graph, per real node.
#[derive(Debug, Clone, PartialEq)]
pub struct GraphOutput {
    /// s_ij (eq. 15: w_ij = 1/(1 + exp(s_ij))). [nodes]
    pub insertion_score: Vec<f32>,
    /// Per node and component: (logit, mean ×3, Cholesky ×6), standardised. [nodes, M, 10]
    pub mixture: Vec<f32>,
    /// α_jk. [nodes, nodes]
    pub attention: Vec<f32>,
}

/// The SGN's weights laid out for [`FastSgn::forward`].
#[derive(Debug, Clone)]
pub struct FastSgn {
    features: usize,
    hidden: usize,
    encoding: usize,
    attention_width: usize,
    mixtures: usize,
    uniform_attention: bool,
    relative_ref: Dense,
    relative_node: Dense,
    gru_relative: FastGru,
    gru_reference: FastGru,
    enc1: Dense,
    /// att_left and att_right side by side (att_right has no bias).
    att_in: Dense,
    att_out: Vec<f32>,
    /// f_enc2's rows for ĥ_{j→i} (None in the NC ablation) and for ĥ_i (with the bias).
    enc2_relative: Option<Dense>,
    enc2_reference: Dense,
    one_plus_epsilon: f32,
    pred: Dense,
    /// mixture and insertion side by side: M·10 + 1 outputs.
    heads: Dense,
}

impl FastSgn {
    pub fn from_model(model: &Sgn) -> Self {
        let p = model;
        let relative = Dense::from_linear(&p.relative);
        let features = relative.input / 2;
        let gru_relative = FastGru::from_gru(&p.gru_relative);
        let gru_reference = FastGru::from_gru(&p.gru_reference);
        let hidden = gru_relative.hidden;
        let enc2 = Dense::from_linear(&p.enc2);
        let (enc2_relative, enc2_reference) = if p.concat {
            (
                Some(enc2.rows(0, hidden, false)),
                enc2.rows(hidden, 2 * hidden, true),
            )
        } else {
            (None, enc2)
        };
        let att_left = Dense::from_linear(&p.att_left);
        let att_right = Dense::from_linear(&p.att_right);
        let attention_width = att_left.output;
        let heads = Dense::side_by_side(&[
            Dense::from_linear(&p.mixture),
            Dense::from_linear(&p.insertion),
        ]);
        let enc1 = Dense::from_linear(&p.enc1);
        let mut fast = Self {
            features,
            hidden,
            encoding: enc1.output,
            attention_width,
            mixtures: p.mixtures,
            uniform_attention: p.uniform_attention,
            relative_ref: relative.rows(0, features, true),
            relative_node: relative.rows(features, 2 * features, false),
            gru_relative,
            gru_reference,
            enc1,
            att_in: Dense::side_by_side(&[att_left, att_right]),
            att_out: tensor_values(p.att_out.weight.val()),
            enc2_relative,
            enc2_reference,
            one_plus_epsilon: 1.0 + tensor_values(p.epsilon.val())[0],
            pred: Dense::from_linear(&p.pred),
            heads,
        };
        fast.pack();
        fast
    }

    /// Lays out every layer's weights for the AVX-512 kernel too.
    fn pack(&mut self) {
        let layers = [
            &mut self.relative_ref,
            &mut self.relative_node,
            &mut self.gru_relative.input,
            &mut self.gru_relative.state,
            &mut self.gru_reference.input,
            &mut self.gru_reference.state,
            &mut self.enc1,
            &mut self.att_in,
            &mut self.enc2_reference,
            &mut self.pred,
            &mut self.heads,
        ];
        for layer in layers.into_iter().chain(self.enc2_relative.as_mut()) {
            layer.pack();
        }
    }

    pub fn mixtures(&self) -> usize {
        self.mixtures
    }

    /// # Shapes
    /// - `graphs`: B graphs of n_b nodes × H steps × F raw features (all with one H)
    /// - returns, per graph, scores [n_b], mixtures [n_b, M, 10], attention [n_b, n_b]
    pub fn forward(&self, graphs: &[&Graph], norm: &Normalizer) -> Vec<GraphOutput> {
        self.forward_dispatched(graphs, norm, true)
    }

    /// [`FastSgn::forward`] with every batch in one piece, to test that chunks keep the
    /// bits.
    #[cfg(test)]
    pub(crate) fn forward_in_one_piece(
        &self,
        graphs: &[&Graph],
        norm: &Normalizer,
    ) -> Vec<GraphOutput> {
        self.forward_dispatched(graphs, norm, false)
    }

    fn forward_dispatched(
        &self,
        graphs: &[&Graph],
        norm: &Normalizer,
        chunked: bool,
    ) -> Vec<GraphOutput> {
        #[cfg(target_arch = "x86_64")]
        if let Some(avx512) = wide::Avx512::detect() {
            return avx512.forward(self, graphs, norm, chunked);
        }
        self.forward_narrow(graphs, norm, chunked)
    }

    /// [`FastSgn::forward`] compiled for the best SIMD level pulp knows (AVX2 + FMA at
    /// most), chosen at run time: what runs where AVX-512 is missing. No float
    /// reassociation happens: results are the same at every level.
    pub fn forward_avx2(&self, graphs: &[&Graph], norm: &Normalizer) -> Vec<GraphOutput> {
        self.forward_narrow(graphs, norm, true)
    }

    /// [`FastSgn::forward_avx2`], chunked or not.
    fn forward_narrow(
        &self,
        graphs: &[&Graph],
        norm: &Normalizer,
        chunked: bool,
    ) -> Vec<GraphOutput> {
        pulp::Arch::new().dispatch(Forward {
            model: self,
            kernel: Narrow,
            graphs,
            norm,
            chunked,
        })
    }

    /// Large batches go through in chunks of [`CHUNK_GRAPHS`] graphs (the last one takes
    /// the rest), so that each layer's activations stay in cache between layers.
    ///
    /// Why the bits do not move: graphs are independent through the whole network, and
    /// every product of a chunk has at least `CHUNK_GRAPHS ≥ GEMM_ROWS` rows, so it goes to
    /// matrixmultiply as the whole batch's does; matrixmultiply sums each output over k in
    /// the same order whatever the number of rows (`tests::chunked_forward_keeps_the_whole_batchs_bits`).
    #[inline(always)]
    fn forward_inlined(
        &self,
        kernel: impl Kernel,
        graphs: &[&Graph],
        norm: &Normalizer,
    ) -> Vec<GraphOutput> {
        let chunks = graphs.len() / CHUNK_GRAPHS;
        if chunks < 2 {
            return self.forward_chunk(kernel, graphs, norm);
        }
        let mut outputs = Vec::with_capacity(graphs.len());
        for c in 0..chunks {
            let end = if c + 1 == chunks {
                graphs.len()
            } else {
                (c + 1) * CHUNK_GRAPHS
            };
            outputs.extend(self.forward_chunk(kernel, &graphs[c * CHUNK_GRAPHS..end], norm));
        }
        outputs
    }

    /// The forward pass of one batch, in one piece.
    #[inline(always)]
    fn forward_chunk(
        &self,
        kernel: impl Kernel,
        graphs: &[&Graph],
        norm: &Normalizer,
    ) -> Vec<GraphOutput> {
        let (f, g, e) = (self.features, self.hidden, self.encoding);
        let steps = graphs.first().map_or(1, |gr| gr.history);
        let offsets: Vec<usize> = graphs
            .iter()
            .scan(0, |acc, gr| {
                let start = *acc;
                *acc += gr.nodes;
                Some(start)
            })
            .collect();
        let rows = graphs.iter().map(|gr| gr.nodes).sum::<usize>();
        let (x, x_ref) = standardised(graphs, norm, steps, f);
        // Eq. 1, split: x_{j→i} = W_a·x_i + W_b·x_j + b.
        let ref_part = self
            .relative_ref
            .forward_with(kernel, &x_ref, graphs.len() * steps); // [B·H, R]
        let mut rel = self.relative_node.forward_with(kernel, &x, rows * steps); // [ΣN·H, R]
        let r = self.relative_node.output;
        for (bi, gr) in graphs.iter().enumerate() {
            for j in 0..gr.nodes {
                for t in 0..steps {
                    let at = ((offsets[bi] + j) * steps + t) * r;
                    let from = (bi * steps + t) * r;
                    for k in 0..r {
                        rel[at + k] += ref_part[from + k];
                    }
                }
            }
        }
        // Eqs. 2–3.
        let h_rel = self.gru_relative.last_state(kernel, &rel, rows, steps); // [ΣN, G]
        let h_ref = self
            .gru_reference
            .last_state(kernel, &x_ref, graphs.len(), steps); // [B, G]
        // Eq. 4.
        let mut enc = self.enc1.forward_with(kernel, &h_rel, rows); // [ΣN, E]
        tanh_all(&mut enc);
        // Eqs. 5–7 per graph.
        let a = self.attention_width;
        let att_in = if self.uniform_attention {
            Buf::default()
        } else {
            self.att_in.forward_with(kernel, &enc, rows) // [ΣN, 2A]: left | right
        };
        let mut aggregated = Buf::zeroed(rows * e);
        let mut attention = Vec::with_capacity(graphs.len());
        for (bi, gr) in graphs.iter().enumerate() {
            let (o, n) = (offsets[bi], gr.nodes);
            let alpha = if self.uniform_attention {
                vec![1.0 / n as f32; n * n]
            } else {
                self.attention_coefficients(kernel, &att_in[o * 2 * a..(o + n) * 2 * a], n)
            };
            for j in 0..n {
                let out = &mut aggregated[(o + j) * e..(o + j + 1) * e];
                for k in 0..n {
                    let w = alpha[j * n + k];
                    let src = &enc[(o + k) * e..(o + k + 1) * e];
                    for (y, v) in out.iter_mut().zip(src) {
                        *y += w * v;
                    }
                }
            }
            attention.push(alpha);
        }
        // Eqs. 8–9, split: f_enc2(ĥ_{j→i}) part per node + f_enc2(ĥ_i) part per graph.
        let ref_enc = self
            .enc2_reference
            .forward_with(kernel, &h_ref, graphs.len()); // [B, E]
        // Every node's row is copied in below before anything reads it.
        let mut edge = Buf::overwritten(rows * e);
        for (bi, gr) in graphs.iter().enumerate() {
            for j in 0..gr.nodes {
                edge[(offsets[bi] + j) * e..(offsets[bi] + j + 1) * e]
                    .copy_from_slice(&ref_enc[bi * e..(bi + 1) * e]);
            }
        }
        if let Some(enc2_relative) = &self.enc2_relative {
            debug_assert_eq!(enc2_relative.input, g);
            kernel.accumulate(enc2_relative, &h_rel, rows, &mut edge);
        }
        tanh_all(&mut edge);
        // Eq. 10.
        for (y, v) in edge.iter_mut().zip(&aggregated) {
            *y += self.one_plus_epsilon * v;
        }
        let mut o = self.pred.forward_with(kernel, &edge, rows);
        tanh_all(&mut o);
        // Eqs. 11–15: the heads.
        let heads = self.heads.forward_with(kernel, &o, rows); // [ΣN, M·10 + 1]
        let width = self.heads.output;
        graphs
            .iter()
            .enumerate()
            .zip(attention)
            .map(|((bi, gr), attention)| {
                let nodes = offsets[bi]..offsets[bi] + gr.nodes;
                let mut mixture = Vec::with_capacity(gr.nodes * (width - 1));
                let mut insertion_score = Vec::with_capacity(gr.nodes);
                for node in nodes {
                    let row = &heads[node * width..(node + 1) * width];
                    mixture.extend_from_slice(&row[..width - 1]);
                    insertion_score.push(row[width - 1]);
                }
                GraphOutput {
                    insertion_score,
                    mixture,
                    attention,
                }
            })
            .collect()
    }

    /// Eqs. 5–6 for one graph: a_jk = w·tanh(left_j + right_k), softmax over k.
    /// `att_in`: [n, 2A] (left | right); returns α [n, n].
    #[inline(always)]
    fn attention_coefficients(&self, kernel: impl Kernel, att_in: &[f32], n: usize) -> Vec<f32> {
        let mut scores = kernel.attention_scores(att_in, &self.att_out, n);
        for row in scores.chunks_exact_mut(n) {
            let max = row.iter().copied().fold(f32::NEG_INFINITY, f32::max);
            let mut total = 0.0;
            for v in row.iter_mut() {
                *v = (*v - max).exp();
                total += *v;
            }
            for v in row.iter_mut() {
                *v /= total;
            }
        }
        scores
    }
}

/// Eq. 5's scores a_jk = Σ_i w_i·tanh(left_j,i + right_k,i) of one graph, each summed over
/// i in order from −0.0 (as `Iterator::sum` does), every product rounded before it is
/// added. `att_in`: [n, 2A] (left | right); returns [n, n].
///
/// Why this shape: one pair's sum is a chain of A dependent additions (4 cycles each), so
/// a graph of 30 nodes spent ~900 × 128 × 4 cycles waiting on them. Here 8 pairs (j and
/// k, …, k + 7) run their chains side by side in one vector, each lane the very chain it
/// was, so the scores keep their bits (`tests::attention_scores_keep_the_pairwise_sums_bits`).
#[inline(always)]
pub(crate) fn attention_scores(att_in: &[f32], w: &[f32], n: usize) -> Vec<f32> {
    const PAIRS: usize = 8;
    let a = w.len();
    let (right, padded) = right_halves_by_column(att_in, a, n, PAIRS);
    let mut scores = vec![0f32; n * n];
    for j in 0..n {
        let left = &att_in[j * 2 * a..j * 2 * a + a];
        for k0 in (0..padded).step_by(PAIRS) {
            let mut sums = [-0.0f32; PAIRS];
            for (i, (l, wi)) in left.iter().zip(w).enumerate() {
                let r = &right[i * padded + k0..i * padded + k0 + PAIRS];
                for (s, rk) in sums.iter_mut().zip(r) {
                    *s += tanh(l + rk) * wi;
                }
            }
            let real = (n - k0).min(PAIRS);
            scores[j * n + k0..j * n + k0 + real].copy_from_slice(&sums[..real]);
        }
    }
    scores
}

/// The right halves of `att_in` ([n, 2A]) transposed to [A][k], k padded with zeros to
/// a whole number of `lanes`-wide vectors; returns them and the padded width.
#[inline(always)]
fn right_halves_by_column(att_in: &[f32], a: usize, n: usize, lanes: usize) -> (Buf, usize) {
    let padded = n.div_ceil(lanes) * lanes;
    let mut right = Buf::zeroed(a * padded);
    for k in 0..n {
        for (i, v) in att_in[k * 2 * a + a..(k + 1) * 2 * a].iter().enumerate() {
            right[i * padded + k] = *v;
        }
    }
    (right, padded)
}

/// Products of at least this many rows go to matrixmultiply.
const GEMM_ROWS: usize = 64;

/// Graphs per chunk of a large batch ([`FastSgn::forward_inlined`]).
const CHUNK_GRAPHS: usize = 64;
const _: () = assert!(
    CHUNK_GRAPHS >= GEMM_ROWS,
    "a chunk's products must stay on matrixmultiply"
);

/// How a layer's product y += x·W is computed: the forward pass is generic over it.
pub(crate) trait Kernel: Copy {
    fn accumulate(self, layer: &Dense, x: &[f32], rows: usize, y: &mut [f32]);

    /// [`attention_scores`], with the same bits.
    #[inline(always)]
    fn attention_scores(self, att_in: &[f32], w: &[f32], n: usize) -> Vec<f32> {
        attention_scores(att_in, w, n)
    }
}

/// [`Dense::accumulate`]: matrixmultiply for large products, 4 × 16 register tiles
/// (two AVX2 vectors a row) for small ones.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Narrow;

impl Kernel for Narrow {
    #[inline(always)]
    fn accumulate(self, layer: &Dense, x: &[f32], rows: usize, y: &mut [f32]) {
        layer.accumulate(x, rows, y);
    }
}

/// The forward pass compiled for AVX-512, which pulp 0.22 does not dispatch to (its
/// `x86-v4` feature would also change the `gemm` crate under burn), with products in
/// AVX-512 register tiles. Each output is the same chain of fused multiply-adds, in the
/// same order, as in [`Dense::accumulate_tiled`], so small batches give the AVX2 path's
/// bits (`tests::avx512_path_computes_the_avx2_paths_bits`).
#[cfg(target_arch = "x86_64")]
pub(crate) mod wide {
    use std::arch::x86_64::{
        __m512, _mm512_add_ps, _mm512_div_ps, _mm512_fmadd_ps, _mm512_max_ps, _mm512_min_ps,
        _mm512_mul_ps, _mm512_set1_ps,
    };

    use super::{
        Buf, Dense, FastSgn, Forward, GEMM_ROWS, Graph, GraphOutput, Kernel, Normalizer,
        TANH_CLAMP, TANH_P, TANH_Q,
    };

    /// Proof that this CPU has every feature this module's functions are compiled for:
    /// the only way to make one is [`Avx512::detect`].
    #[derive(Debug, Clone, Copy)]
    pub(crate) struct Avx512(());

    impl Avx512 {
        pub(crate) fn detect() -> Option<Self> {
            let has = |f: bool| f.then_some(());
            has(std::arch::is_x86_feature_detected!("avx512f"))?;
            has(std::arch::is_x86_feature_detected!("avx512vl"))?;
            has(std::arch::is_x86_feature_detected!("avx2"))?;
            has(std::arch::is_x86_feature_detected!("fma"))?;
            Some(Self(()))
        }

        pub(crate) fn forward(
            self,
            model: &FastSgn,
            graphs: &[&Graph],
            norm: &Normalizer,
            chunked: bool,
        ) -> Vec<GraphOutput> {
            pulp::Arch::new().dispatch(Forward {
                model,
                kernel: self,
                graphs,
                norm,
                chunked,
            })
        }
    }

    impl Kernel for Avx512 {
        fn attention_scores(self, att_in: &[f32], w: &[f32], n: usize) -> Vec<f32> {
            // SAFETY: an `Avx512` exists only where `detect` found avx512f, the feature
            // `attention_scores` is compiled for.
            #[allow(unsafe_code)]
            unsafe {
                attention_scores(att_in, w, n)
            }
        }

        #[inline(always)]
        fn accumulate(self, layer: &Dense, x: &[f32], rows: usize, y: &mut [f32]) {
            // SAFETY: an `Avx512` exists only where `detect` found avx512f, the feature
            // `accumulate` is compiled for.
            #[allow(unsafe_code)]
            unsafe {
                accumulate(layer, x, rows, y)
            }
        }
    }

    const LANES: usize = 16;

    /// y += x·W, row-major. Rows go in tiles of 8, then 4, 2 and 1 (8 rows of two
    /// vectors are 16 accumulators of the 32 registers); columns in blocks of 32, then
    /// 16, then one by one. Blocks are the outer loop, so a block's weights (K × 32)
    /// stay in L1 while every tile passes over them.
    #[target_feature(enable = "avx512f")]
    fn accumulate(layer: &Dense, x: &[f32], rows: usize, y: &mut [f32]) {
        // Large products: matrixmultiply's packed AVX-512 kernel was faster (these tiles
        // ran at 0.87–0.97× its speed at 64–2048 rows, `bench-model`).
        if rows >= GEMM_ROWS || layer.panels.is_empty() {
            layer.accumulate(x, rows, y);
            return;
        }
        let (k_in, out) = (layer.input, layer.output);
        let tiles = tiles(rows);
        // Each tile's inputs transposed, [k][row]: one base address for its broadcasts.
        let mut xt = Buf::zeroed(k_in * rows);
        for &(r0, r) in &tiles {
            let t = &mut xt[r0 * k_in..(r0 + r) * k_in];
            for (row, xs) in x[r0 * k_in..(r0 + r) * k_in].chunks_exact(k_in).enumerate() {
                for (k, v) in xs.iter().enumerate() {
                    t[k * r + row] = *v;
                }
            }
        }
        let full = out / (2 * LANES) * (2 * LANES);
        let panels = layer.panels.chunks_exact(k_in * 2 * LANES);
        for (c0, panel) in (0..full).step_by(2 * LANES).zip(panels) {
            every_tile::<2>(panel, (out, c0), (&tiles, &xt, k_in), y);
        }
        let mut c0 = full;
        if c0 + LANES <= out {
            let panel = &layer.panels[k_in * full..k_in * (full + LANES)];
            every_tile::<1>(panel, (out, c0), (&tiles, &xt, k_in), y);
            c0 += LANES;
        }
        if c0 < out {
            for row in 0..rows {
                layer.accumulate_cells(x, row, c0..out, y);
            }
        }
    }

    /// One column block (`panel`, 16V columns from `c0`) of every tile: [`block`] at each
    /// tile's row count. `xt`: the tiles' transposed inputs, K = `k_in` values a row.
    #[target_feature(enable = "avx512f")]
    fn every_tile<const V: usize>(
        panel: &[f32],
        (out, c0): (usize, usize),
        (tiles, xt, k_in): (&[(usize, usize)], &[f32], usize),
        y: &mut [f32],
    ) {
        for &(r0, r) in tiles {
            let t = &xt[r0 * k_in..(r0 + r) * k_in];
            let ys = &mut y[r0 * out..(r0 + r) * out];
            match r {
                8 => block::<8, V>(panel, out, c0, t, ys),
                4 => block::<4, V>(panel, out, c0, t, ys),
                2 => block::<2, V>(panel, out, c0, t, ys),
                _ => block::<1, V>(panel, out, c0, t, ys),
            }
        }
    }

    /// Tiles of 8, 4, 2 and 1 rows covering `rows`: (first row, rows).
    fn tiles(rows: usize) -> Vec<(usize, usize)> {
        let mut tiles = Vec::with_capacity(rows / 8 + 3);
        let mut r0 = 0;
        for size in [8, 4, 2, 1] {
            while r0 + size <= rows {
                tiles.push((r0, size));
                r0 += size;
            }
        }
        tiles
    }

    /// Columns `c0..c0 + 16V` of a tile's R rows (`ys`, R × out) += xᵀ (`xt`, [k][R])
    /// · W (`panel`: those columns of W, [k][16V]), in R × V vector accumulators: every
    /// output a chain of fused multiply-adds over k in order.
    #[target_feature(enable = "avx512f")]
    fn block<const R: usize, const V: usize>(
        panel: &[f32],
        out: usize,
        c0: usize,
        xt: &[f32],
        ys: &mut [f32],
    ) {
        let mut acc = [[_mm512_set1_ps(0.0); V]; R];
        for (r, a) in acc.iter_mut().enumerate() {
            for (v, lane) in a.iter_mut().enumerate() {
                *lane = load(&ys[r * out + c0 + v * LANES..]);
            }
        }
        for (xk, wk) in xt.chunks_exact(R).zip(panel.chunks_exact(V * LANES)) {
            let mut wv = [_mm512_set1_ps(0.0); V];
            for (v, lane) in wv.iter_mut().enumerate() {
                *lane = load(&wk[v * LANES..]);
            }
            for (a, xv) in acc.iter_mut().zip(xk) {
                let xv = _mm512_set1_ps(*xv);
                for (lane, wl) in a.iter_mut().zip(&wv) {
                    *lane = _mm512_fmadd_ps(xv, *wl, *lane);
                }
            }
        }
        for (r, a) in acc.iter().enumerate() {
            for (v, lane) in a.iter().enumerate() {
                store(*lane, &mut ys[r * out + c0 + v * LANES..]);
            }
        }
    }

    /// [`super::attention_scores`] with 16 pairs per vector: each lane computes what the
    /// scalar form does, operation for operation (tanh's clamp, products and sums each
    /// rounded, the division), so the scores keep their bits.
    #[target_feature(enable = "avx512f")]
    fn attention_scores(att_in: &[f32], w: &[f32], n: usize) -> Vec<f32> {
        if n <= LANES / 2 {
            // Half a vector of pairs would be padding.
            return super::attention_scores(att_in, w, n);
        }
        let a = w.len();
        let (right, padded) = super::right_halves_by_column(att_in, a, n, LANES);
        let mut scores = vec![0f32; n * n];
        for j in 0..n {
            let left = &att_in[j * 2 * a..j * 2 * a + a];
            for k0 in (0..padded).step_by(LANES) {
                let mut sums = _mm512_set1_ps(-0.0);
                for (i, (l, wi)) in left.iter().zip(w).enumerate() {
                    let r = load(&right[i * padded + k0..]);
                    let u = tanh(_mm512_add_ps(_mm512_set1_ps(*l), r));
                    sums = _mm512_add_ps(sums, _mm512_mul_ps(u, _mm512_set1_ps(*wi)));
                }
                let sums: [f32; LANES] = bytemuck::cast(sums);
                let real = (n - k0).min(LANES);
                scores[j * n + k0..j * n + k0 + real].copy_from_slice(&sums[..real]);
            }
        }
        scores
    }

    /// [`super::tanh`] on 16 lanes. `max(−c, x)` then `min(c, ·)` return x itself when it
    /// is NaN (the second operand), as `f32::clamp` does.
    #[target_feature(enable = "avx512f")]
    fn tanh(x: __m512) -> __m512 {
        let x = _mm512_min_ps(
            _mm512_set1_ps(TANH_CLAMP),
            _mm512_max_ps(_mm512_set1_ps(-TANH_CLAMP), x),
        );
        let x2 = _mm512_mul_ps(x, x);
        let horner = |coefficients: &[f32]| {
            let mut acc = _mm512_set1_ps(coefficients[0]);
            for c in &coefficients[1..] {
                acc = _mm512_add_ps(_mm512_mul_ps(acc, x2), _mm512_set1_ps(*c));
            }
            acc
        };
        let p = _mm512_mul_ps(horner(&TANH_P), x);
        _mm512_div_ps(p, horner(&TANH_Q))
    }

    /// The first 16 values of `s` as one vector.
    #[inline(always)]
    fn load(s: &[f32]) -> __m512 {
        bytemuck::pod_read_unaligned(bytemuck::cast_slice(&s[..LANES]))
    }

    /// `v` into the first 16 values of `s`.
    #[inline(always)]
    fn store(v: __m512, s: &mut [f32]) {
        s[..LANES].copy_from_slice(&bytemuck::cast::<__m512, [f32; LANES]>(v));
    }
}

/// [`FastSgn::forward`] as a pulp operation: `with_simd` is inlined into a function
/// compiled with the CPU's SIMD features (AVX2 + FMA at most), and everything it calls
/// is `inline(always)`; `kernel` makes the products.
struct Forward<'a, K> {
    model: &'a FastSgn,
    kernel: K,
    graphs: &'a [&'a Graph],
    norm: &'a Normalizer,
    /// Whether large batches go in chunks (always, but for the test that this keeps the
    /// bits).
    chunked: bool,
}

impl<K: Kernel> pulp::WithSimd for Forward<'_, K> {
    type Output = Vec<GraphOutput>;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> Self::Output {
        if self.chunked {
            self.model
                .forward_inlined(self.kernel, self.graphs, self.norm)
        } else {
            self.model
                .forward_chunk(self.kernel, self.graphs, self.norm)
        }
    }
}

/// Standardised node features [ΣN, H, F] and the reference nodes' [B, H, F].
#[inline(always)]
pub(crate) fn standardised(
    graphs: &[&Graph],
    norm: &Normalizer,
    steps: usize,
    f: usize,
) -> (Buf, Buf) {
    let rows = graphs.iter().map(|g| g.nodes).sum::<usize>();
    // Both are written in full below, in order.
    let mut x = Buf::overwritten(rows * steps * f);
    let mut x_ref = Buf::overwritten(graphs.len() * steps * f);
    let (mut at, mut at_ref) = (0, 0);
    for gr in graphs {
        if gr.nodes == 0 {
            // Keeps the reference rows aligned with the graphs.
            x_ref[at_ref..at_ref + steps * f].fill(0.0);
            at_ref += steps * f;
        }
        for j in 0..gr.nodes {
            for t in 0..steps {
                for k in 0..f {
                    let v =
                        (checked_feature(gr, j, t, k) - norm.feature_mean[k]) / norm.feature_std[k];
                    x[at] = v;
                    at += 1;
                    if j == 0 {
                        x_ref[at_ref] = v;
                        at_ref += 1;
                    }
                }
            }
        }
    }
    debug_assert_eq!((at, at_ref), (x.len(), x_ref.len()));
    (x, x_ref)
}
