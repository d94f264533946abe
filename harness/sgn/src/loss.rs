//! The training objective (paper eq. 16): mixture NLL of the inserted DIA's edge plus
//! β · cross-entropy of the normalised insertion weights.

use std::f64::consts::PI;

use burn::prelude::*;
use burn::tensor::activation::{log_softmax, sigmoid};

use crate::model::SgnOutput;

/// Normalised insertion probabilities (eq. 15): w = 1/(1 + e^s), zero on padding, summing
/// to 1 over each graph's real nodes. [B, N]
pub fn insertion_probabilities(score: Tensor<2>, node_mask: Tensor<2>) -> Tensor<2> {
    let w = sigmoid(score.neg()) * node_mask; // [B, N]
    let total = w.clone().sum_dim(1).add_scalar(1e-12); // [B, 1]
    w / total
}

/// The lower-triangular factor of Σ = L·Lᵀ + k·I, recomputed in closed form (3×3), and
/// its log-diagonal. Inputs: `chol` [.., 6] = (log d1, log d2, log d3, l21, l31, l32).
struct Cholesky3<const D: usize> {
    l11: Tensor<D>,
    l21: Tensor<D>,
    l31: Tensor<D>,
    l22: Tensor<D>,
    l32: Tensor<D>,
    l33: Tensor<D>,
}

fn component<const D: usize, const E: usize>(t: &Tensor<E>, k: usize) -> Tensor<D> {
    let dims = t.dims();
    let mut shape = [0usize; D];
    shape.copy_from_slice(&dims[..D]);
    t.clone().narrow(E - 1, k, 1).reshape(shape)
}

fn cholesky<const D: usize, const E: usize>(chol: &Tensor<E>, k: f64) -> Cholesky3<D> {
    // Clamp the log-diagonal: an unclamped exp is the classic NaN source.
    let d = |i| component::<D, E>(chol, i).clamp(-7.0, 7.0).exp();
    let (d1, d2, d3) = (d(0), d(1), d(2));
    let (a21, a31, a32) = (
        component::<D, E>(chol, 3),
        component::<D, E>(chol, 4),
        component::<D, E>(chol, 5),
    );
    // Σ = A·Aᵀ + k·I with A = [[d1,0,0],[a21,d2,0],[a31,a32,d3]].
    let s11 = d1.clone().powf_scalar(2.0).add_scalar(k);
    let s21 = a21.clone() * d1.clone();
    let s31 = a31.clone() * d1;
    let s22 = a21.clone().powf_scalar(2.0) + d2.clone().powf_scalar(2.0);
    let s22 = s22.add_scalar(k);
    let s32 = a31.clone() * a21 + a32.clone() * d2;
    let s33 = (a31.powf_scalar(2.0) + a32.powf_scalar(2.0) + d3.powf_scalar(2.0)).add_scalar(k);
    let l11 = s11.sqrt();
    let l21 = s21 / l11.clone();
    let l31 = s31 / l11.clone();
    let l22 = (s22 - l21.clone().powf_scalar(2.0)).clamp_min(1e-12).sqrt();
    let l32 = (s32 - l31.clone() * l21.clone()) / l22.clone();
    let l33 = (s33 - l31.clone().powf_scalar(2.0) - l32.clone().powf_scalar(2.0))
        .clamp_min(1e-12)
        .sqrt();
    Cholesky3 {
        l11,
        l21,
        l31,
        l22,
        l32,
        l33,
    }
}

/// log p(y) under each graph's chosen-edge mixture.
///
/// # Shapes
/// - `mix_logits`: [B, M], `mean`: [B, M, 3], `chol`: [B, M, 6], `y`: [B, 3]
/// - returns [B]
pub fn mixture_log_density(
    mix_logits: Tensor<2>,
    mean: Tensor<3>,
    chol: Tensor<3>,
    y: Tensor<2>,
    k: f64,
) -> Tensor<1> {
    let [b, m] = mix_logits.dims();
    let c = cholesky::<2, 3>(&chol, k); // each [B, M]
    let y = y.reshape([b, 1, 3]).expand([b, m, 3]); // [B, M, 3]
    let diff = y - mean; // [B, M, 3]
    let (e1, e2, e3) = (
        component::<2, 3>(&diff, 0),
        component::<2, 3>(&diff, 1),
        component::<2, 3>(&diff, 2),
    );
    // Forward substitution L·z = y − μ.
    let z1 = e1 / c.l11.clone();
    let z2 = (e2 - c.l21 * z1.clone()) / c.l22.clone();
    let z3 = (e3 - c.l31 * z1.clone() - c.l32 * z2.clone()) / c.l33.clone();
    let maha = z1.powf_scalar(2.0) + z2.powf_scalar(2.0) + z3.powf_scalar(2.0); // [B, M]
    let log_det_half = c.l11.log() + c.l22.log() + c.l33.log(); // [B, M]
    let log_n = maha.mul_scalar(-0.5) - log_det_half - 1.5 * (2.0 * PI).ln(); // [B, M]
    let log_w = log_softmax(mix_logits, 1); // [B, M]
    log_sum_exp(log_w + log_n) // [B]
}

/// Max-shifted log Σ exp over the last dimension. [B, M] → [B]
pub fn log_sum_exp(x: Tensor<2>) -> Tensor<1> {
    let [b, _] = x.dims();
    let max = x.clone().max_dim(1).detach(); // [B, 1]
    let shifted = (x - max.clone()).exp().sum_dim(1).log(); // [B, 1]
    (shifted + max).reshape([b])
}

/// Selects the chosen node's parameters with a one-hot mask. [B, N, ..] → [B, ..]
fn pick<const D: usize, const E: usize>(t: Tensor<E>, onehot: &Tensor<2>) -> Tensor<D> {
    let dims = t.dims();
    let mut mask_shape = [1usize; E];
    mask_shape[0] = dims[0];
    mask_shape[1] = dims[1];
    let mask = onehot.clone().reshape(mask_shape).expand(dims);
    let summed = (t * mask).sum_dim(1); // [B, 1, ..]
    let mut out = [0usize; D];
    out[0] = dims[0];
    out[1..].copy_from_slice(&dims[2..]);
    summed.reshape(out)
}

/// Per-batch means of the two terms and the total (eq. 16).
#[derive(Debug, Clone)]
pub struct LossTerms {
    pub total: Tensor<1>,
    /// Mixture NLL of the true edge, standardised units.
    pub nll: Tensor<1>,
    /// Cross-entropy of the insertion probabilities.
    pub ce: Tensor<1>,
}

/// # Shapes
/// - `onehot`: [B, N] the inserted DIA; `node_mask`: [B, N]; `y`: [B, 3] standardised
pub fn loss(
    out: &SgnOutput,
    onehot: &Tensor<2>,
    node_mask: &Tensor<2>,
    y: Tensor<2>,
    beta: f64,
    k: f64,
) -> LossTerms {
    let log_p = mixture_log_density(
        pick::<2, 3>(out.mix_logits.clone(), onehot),
        pick::<3, 4>(out.mean.clone(), onehot),
        pick::<3, 4>(out.chol.clone(), onehot),
        y,
        k,
    ); // [B]
    let probs = insertion_probabilities(out.insertion_score.clone(), node_mask.clone()); // [B, N]
    let p_true = (probs * onehot.clone()).sum_dim(1).add_scalar(1e-12).log(); // [B, 1]
    let nll = log_p.neg().mean();
    let ce = p_true.neg().mean().reshape([1]);
    let total = nll.clone() + ce.clone().mul_scalar(beta);
    LossTerms { total, nll, ce }
}
