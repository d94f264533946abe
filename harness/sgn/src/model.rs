//! The SGN modules and forward pass (paper §V, eqs. 1–15).

use burn::module::Param;
use burn::nn::{Dropout, DropoutConfig, Gru, GruConfig, Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation::{softmax, tanh};
use serde::{Deserialize, Serialize};

/// Which model: the full SGN (concatenation + attention, "CA") or an ablation (§IX).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Variant {
    /// Concatenation and spatial attention: the proposed SGN.
    Full,
    /// No concatenation: f_enc2 sees only the reference node's encoding ĥ_i (eq. 9).
    NoConcat,
    /// Uniform attention: α_jk = 1/|N_i| (eq. 6).
    UniformAttention,
}

/// Hyperparameters (defaults: the paper's sizes).
#[derive(Config, Debug)]
pub struct SgnConfig {
    #[config(default = 10)]
    pub features: usize,
    #[config(default = 32)]
    pub relative: usize,
    /// GRU width (eqs. 2–3).
    #[config(default = 128)]
    pub hidden: usize,
    /// f_enc1, f_enc2, f_pred width (tanh).
    #[config(default = 64)]
    pub encoding: usize,
    /// W_att width (eq. 5).
    #[config(default = 128)]
    pub attention: usize,
    /// Mixture components M (eq. 11).
    #[config(default = 3)]
    pub mixtures: usize,
    #[config(default = 0.1)]
    pub dropout: f64,
    /// k in Σ = L·Lᵀ + k·I (standardised units).
    #[config(default = 1e-3)]
    pub covariance_floor: f64,
    pub variant: Variant,
}

/// Raw outputs for a batch of graphs.
#[derive(Debug, Clone)]
pub struct SgnOutput {
    /// Unnormalised insertion scores s_ij; w_ij = 1/(1 + exp(s_ij)) (eq. 15). [B, N]
    pub insertion_score: Tensor<2>,
    /// Mixture logits. [B, N, M]
    pub mix_logits: Tensor<3>,
    /// Means (standardised). [B, N, M, 3]
    pub mean: Tensor<4>,
    /// Cholesky factor: 3 log-diagonal then (l21, l31, l32). [B, N, M, 6]
    pub chol: Tensor<4>,
    /// Attention coefficients α_jk. [B, N, N]
    pub attention: Tensor<3>,
}

#[derive(Module, Debug)]
pub struct Sgn {
    pub(crate) relative: Linear,
    pub(crate) gru_relative: Gru,
    pub(crate) gru_reference: Gru,
    pub(crate) enc1: Linear,
    pub(crate) att_left: Linear,
    pub(crate) att_right: Linear,
    pub(crate) att_out: Linear,
    pub(crate) enc2: Linear,
    pub(crate) pred: Linear,
    pub(crate) mixture: Linear,
    pub(crate) insertion: Linear,
    pub(crate) epsilon: Param<Tensor<1>>,
    pub(crate) dropout: Dropout,
    pub(crate) mixtures: usize,
    pub(crate) uniform_attention: bool,
    pub(crate) concat: bool,
}

impl SgnConfig {
    pub fn init(&self, device: &Device) -> Sgn {
        let concat = self.variant != Variant::NoConcat;
        let enc2_in = if concat { 2 * self.hidden } else { self.hidden };
        Sgn {
            relative: LinearConfig::new(2 * self.features, self.relative).init(device),
            gru_relative: GruConfig::new(self.relative, self.hidden, true).init(device),
            gru_reference: GruConfig::new(self.features, self.hidden, true).init(device),
            enc1: LinearConfig::new(self.hidden, self.encoding).init(device),
            att_left: LinearConfig::new(self.encoding, self.attention).init(device),
            att_right: LinearConfig::new(self.encoding, self.attention)
                .with_bias(false)
                .init(device),
            att_out: LinearConfig::new(self.attention, 1)
                .with_bias(false)
                .init(device),
            enc2: LinearConfig::new(enc2_in, self.encoding).init(device),
            pred: LinearConfig::new(self.encoding, self.encoding).init(device),
            mixture: LinearConfig::new(self.encoding, self.mixtures * 10).init(device),
            insertion: LinearConfig::new(self.encoding, 1).init(device),
            epsilon: Param::from_tensor(Tensor::zeros([1], device)),
            dropout: DropoutConfig::new(self.dropout).init(),
            mixtures: self.mixtures,
            uniform_attention: self.variant == Variant::UniformAttention,
            concat,
        }
    }
}

/// The last hidden state of burn's GRU (reset gate after the hidden product, gates z, r,
/// n) from h = 0, computed with the three gates' weights side by side: two products per
/// step instead of six, all steps' input products in one, and none for the hidden state
/// at the first step (it is zero). The same function as `Gru::forward(..)` at the last
/// step, several times fewer tensor ops — which is what training time is made of here.
///
/// # Shapes
/// - `x`: [B, H, I]; returns [B, G]
pub(crate) fn gru_last_state(gru: &Gru, x: Tensor<3>) -> Tensor<2> {
    let [b, steps, i] = x.dims();
    let gates = [&gru.update_gate, &gru.reset_gate, &gru.new_gate];
    let side_by_side = |t: [Tensor<2>; 3]| Tensor::cat(t.to_vec(), 1);
    let bias = |l: &Linear, g: usize, dev: &Device| {
        l.bias
            .as_ref()
            .map_or_else(|| Tensor::zeros([g], dev), |p| p.val())
    };
    let g = gates[0].hidden_transform.weight.dims()[0];
    let dev = x.device();
    let w_x = side_by_side(gates.map(|c| c.input_transform.weight.val())); // [I, 3G]
    let w_h = side_by_side(gates.map(|c| c.hidden_transform.weight.val())); // [G, 3G]
    let b_x = Tensor::cat(gates.map(|c| bias(&c.input_transform, g, &dev)).to_vec(), 0); // [3G]
    let b_h = Tensor::cat(
        gates.map(|c| bias(&c.hidden_transform, g, &dev)).to_vec(),
        0,
    )
    .reshape([1, 3 * g]); // [1, 3G]
    let gx = (x.reshape([b * steps, i]).matmul(w_x) + b_x.reshape([1, 3 * g])).reshape([
        b,
        steps,
        3 * g,
    ]); // [B, H, 3G]
    let mut h: Option<Tensor<2>> = None;
    for t in 0..steps {
        let gx_t = gx.clone().narrow(1, t, 1).reshape([b, 3 * g]); // [B, 3G]
        let gh = match &h {
            Some(h) => h.clone().matmul(w_h.clone()) + b_h.clone(), // [B, 3G]
            None => b_h.clone().expand([b, 3 * g]),
        };
        let zr = burn::tensor::activation::sigmoid(
            gx_t.clone().narrow(1, 0, 2 * g) + gh.clone().narrow(1, 0, 2 * g),
        ); // [B, 2G]
        let z = zr.clone().narrow(1, 0, g);
        let r = zr.narrow(1, g, g);
        let n = tanh(gx_t.narrow(1, 2 * g, g) + r * gh.narrow(1, 2 * g, g)); // [B, G]
        let one_minus_z = z.clone().neg().add_scalar(1.0);
        h = Some(match h {
            Some(prev) => n * one_minus_z + z * prev,
            None => n * one_minus_z,
        });
    }
    h.unwrap_or_else(|| Tensor::zeros([b, g], &dev))
}

impl Sgn {
    /// # Shapes
    /// - `x`: [B, N, H, F] node features, node 0 the reference DIA (standardised)
    /// - `node_mask`: [B, N], 1 for real nodes, 0 for padding
    /// - returns per-node outputs (see [`SgnOutput`])
    pub fn forward(&self, x: Tensor<4>, node_mask: Tensor<2>) -> SgnOutput {
        let [b, n, h, f] = x.dims();
        // Eq. 1: relative node features x_{j→i} = f(x_i, x_j), a linear map of both.
        let x_ref = x.clone().narrow(1, 0, 1); // [B, 1, H, F]
        let pair = Tensor::cat(vec![x_ref.clone().expand([b, n, h, f]), x], 3); // [B, N, H, 2F]
        let rel = self.relative.forward(pair); // [B, N, H, R]
        let r = rel.dims()[3];
        // Eq. 2: GRU over the history of each relative node.
        let rel_seq = rel.reshape([b * n, h, r]); // [B·N, H, R]
        let h_rel = gru_last_state(&self.gru_relative, rel_seq); // [B·N, G]
        let g = h_rel.dims()[1];
        let h_rel = h_rel.reshape([b, n, g]); // [B, N, G]
        // Eq. 3: GRU over the reference node's own history.
        let ref_seq = x_ref.reshape([b, h, f]); // [B, H, F]
        let h_ref = gru_last_state(&self.gru_reference, ref_seq).reshape([b, 1, g]); // [B, 1, G]
        // Eq. 4: h_{j→i} = f_enc1(ĥ_{j→i}).
        let enc = self.dropout.forward(tanh(self.enc1.forward(h_rel.clone()))); // [B, N, E]
        // Eqs. 5–6: a_jk = f_att([h_j; h_k]; W_att), softmax over real neighbours k.
        let valid = node_mask.clone().reshape([b, 1, n]).expand([b, n, n]); // [B, N, N]
        let scores = if self.uniform_attention {
            Tensor::zeros([b, n, n], &enc.device())
        } else {
            let left = self.att_left.forward(enc.clone()); // [B, N, A]
            let a = left.dims()[2];
            let left = left.reshape([b, n, 1, a]).expand([b, n, n, a]); // [B, N, N, A]
            let right = self
                .att_right
                .forward(enc.clone())
                .reshape([b, 1, n, a])
                .expand([b, n, n, a]);
            self.att_out.forward(tanh(left + right)).reshape([b, n, n]) // [B, N, N]
        };
        let masked = scores.mask_fill(valid.clone().lower_elem(0.5), -1.0e9);
        let alpha = softmax(masked, 2) * valid; // [B, N, N]
        // Eq. 7: h̄_{j→i} = Σ_k α_jk ⊙ h_{k→i}.
        let aggregated = alpha.clone().matmul(enc.clone()); // [B, N, E]
        // Eqs. 8–9: predictor encoding h_ij = f_enc2(concat(ĥ_{j→i}, ĥ_i)) (NC: ĥ_i alone).
        let h_ref_n = h_ref.expand([b, n, g]);
        let edge_in = if self.concat {
            Tensor::cat(vec![h_rel, h_ref_n], 2)
        } else {
            h_ref_n
        };
        let edge = tanh(self.enc2.forward(edge_in)); // [B, N, E]
        // Eq. 10: o_ij = f_pred((1 + ε)·h̄_{j→i} + h_ij).
        let one_plus_eps = self.epsilon.val().add_scalar(1.0).reshape([1, 1, 1]); // [1, 1, 1]
        let o = self
            .dropout
            .forward(tanh(self.pred.forward(aggregated * one_plus_eps + edge))); // [B, N, E]
        // Eqs. 11–14: M-component 3-D mixture per edge; eq. 15: logistic insertion weight.
        let m = self.mixtures;
        let mix = self.mixture.forward(o.clone()).reshape([b, n, m, 10]); // [B, N, M, 10]
        let mix_logits = mix.clone().narrow(3, 0, 1).reshape([b, n, m]); // [B, N, M]
        let mean = mix.clone().narrow(3, 1, 3); // [B, N, M, 3]
        let chol = mix.narrow(3, 4, 6); // [B, N, M, 6]
        let insertion_score = self.insertion.forward(o).reshape([b, n]); // [B, N]
        SgnOutput {
            insertion_score,
            mix_logits,
            mean,
            chol,
            attention: alpha,
        }
    }
}
