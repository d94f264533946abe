//! Eq. 16 per graph, in f64, with its gradient with respect to the heads' outputs: the
//! inserted edge's mixture NLL (eqs. 11–14), differentiated by forward-mode dual numbers
//! over the same closed-form 3×3 Cholesky as [`crate::loss`] (clamps included), and the
//! cross-entropy of the normalised insertion weights (eq. 15). Used by
//! [`crate::backprop`]; checked against burn's autodiff through it.

use std::f64::consts::PI;

pub(crate) fn argmax_lowest(scores: &[f64]) -> usize {
    // The largest w = 1/(1 + e^s) is the smallest s.
    let mut best = 0;
    for (j, s) in scores.iter().enumerate() {
        if *s < scores[best] {
            best = j;
        }
    }
    best
}

/// −log p_c with p_j = w_j / (Σ w + 1e-12), w_j = 1/(1 + e^{s_j}) (eq. 15), as
/// `loss::loss` computes it; `dscore` gets ∂/∂s_j.
pub(crate) fn insertion_ce(scores: &[f64], c: usize, dscore: &mut [f64]) -> f64 {
    let w: Vec<f64> = scores.iter().map(|s| 1.0 / (1.0 + s.exp())).collect();
    let total: f64 = w.iter().sum::<f64>() + 1e-12;
    let p = w[c] / total + 1e-12;
    for (j, (d, wj)) in dscore.iter_mut().zip(&w).enumerate() {
        let dp_dw = (if j == c { 1.0 / total } else { 0.0 }) - w[c] / (total * total);
        let dw_ds = -wj * (1.0 - wj);
        *d = -dp_dw * dw_ds / p;
    }
    -p.ln()
}

/// −log Σ_m π_m N(y; μ_m, Σ_m) for one edge's mixture parameters `mix` [M, 10] =
/// (logit, μ ×3, Cholesky ×6) per component; `dmix` gets the gradient.
pub(crate) fn mixture_nll(mix: &[f32], y: [f64; 3], floor: f64, dmix: &mut [f64]) -> f64 {
    let m = mix.len() / 10;
    let logits: Vec<f64> = (0..m).map(|c| f64::from(mix[c * 10])).collect();
    let log_w = log_softmax(&logits);
    let mut log_n = Vec::with_capacity(m);
    let mut dlog_n = Vec::with_capacity(m);
    for c in 0..m {
        let params: [Dual; 9] =
            std::array::from_fn(|i| Dual::variable(f64::from(mix[c * 10 + 1 + i]), i));
        let l = log_normal(&params, y, floor);
        log_n.push(l.value);
        dlog_n.push(l.grad);
    }
    let joint: Vec<f64> = log_w.iter().zip(&log_n).map(|(a, b)| a + b).collect();
    let posterior = softmax_f64(&joint);
    let prior = softmax_f64(&logits);
    for c in 0..m {
        dmix[c * 10] = prior[c] - posterior[c];
        for i in 0..9 {
            dmix[c * 10 + 1 + i] = -posterior[c] * dlog_n[c][i];
        }
    }
    -log_sum_exp(&joint)
}

fn log_sum_exp(v: &[f64]) -> f64 {
    let max = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    max + v.iter().map(|x| (x - max).exp()).sum::<f64>().ln()
}

fn log_softmax(v: &[f64]) -> Vec<f64> {
    let lse = log_sum_exp(v);
    v.iter().map(|x| x - lse).collect()
}

fn softmax_f64(v: &[f64]) -> Vec<f64> {
    log_softmax(v).into_iter().map(f64::exp).collect()
}

/// log N(y; μ, Σ) with Σ = A·Aᵀ + k·I built from (μ ×3, log d ×3, a21, a31, a32) exactly
/// as `loss::cholesky` and `loss::mixture_log_density` do (clamps included).
fn log_normal(p: &[Dual; 9], y: [f64; 3], k: f64) -> Dual {
    let d = |i: usize| p[3 + i].clamp(-7.0, 7.0).exp();
    let (d1, d2, d3) = (d(0), d(1), d(2));
    let (a21, a31, a32) = (p[6], p[7], p[8]);
    let s11 = d1 * d1 + k;
    let s21 = a21 * d1;
    let s31 = a31 * d1;
    let s22 = a21 * a21 + d2 * d2 + k;
    let s32 = a31 * a21 + a32 * d2;
    let s33 = a31 * a31 + a32 * a32 + d3 * d3 + k;
    let l11 = s11.sqrt();
    let l21 = s21 / l11;
    let l31 = s31 / l11;
    let l22 = (s22 - l21 * l21).clamp_min(1e-12).sqrt();
    let l32 = (s32 - l31 * l21) / l22;
    let l33 = (s33 - l31 * l31 - l32 * l32).clamp_min(1e-12).sqrt();
    let e = |i: usize| Dual::constant(y[i]) - p[i];
    let z1 = e(0) / l11;
    let z2 = (e(1) - l21 * z1) / l22;
    let z3 = (e(2) - l31 * z1 - l32 * z2) / l33;
    let maha = z1 * z1 + z2 * z2 + z3 * z3;
    let log_det_half = l11.ln() + l22.ln() + l33.ln();
    maha * -0.5 - log_det_half - 1.5 * (2.0 * PI).ln()
}

/// A forward-mode dual number over the 9 parameters of one mixture component.
#[derive(Debug, Clone, Copy)]
struct Dual {
    value: f64,
    grad: [f64; 9],
}

impl Dual {
    fn constant(value: f64) -> Self {
        Self {
            value,
            grad: [0.0; 9],
        }
    }

    fn variable(value: f64, i: usize) -> Self {
        let mut grad = [0.0; 9];
        grad[i] = 1.0;
        Self { value, grad }
    }

    /// f(self) with f' = `slope`.
    fn chain(self, value: f64, slope: f64) -> Self {
        Self {
            value,
            grad: self.grad.map(|g| g * slope),
        }
    }

    fn exp(self) -> Self {
        let v = self.value.exp();
        self.chain(v, v)
    }

    fn ln(self) -> Self {
        self.chain(self.value.ln(), 1.0 / self.value)
    }

    fn sqrt(self) -> Self {
        let v = self.value.sqrt();
        self.chain(v, 0.5 / v)
    }

    /// Clamping passes the gradient inside the range and stops it outside (as burn).
    fn clamp(self, lo: f64, hi: f64) -> Self {
        if self.value < lo || self.value > hi {
            Self::constant(self.value.clamp(lo, hi))
        } else {
            self
        }
    }

    fn clamp_min(self, lo: f64) -> Self {
        self.clamp(lo, f64::INFINITY)
    }
}

impl std::ops::Add for Dual {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self {
            value: self.value + o.value,
            grad: std::array::from_fn(|i| self.grad[i] + o.grad[i]),
        }
    }
}

impl std::ops::Add<f64> for Dual {
    type Output = Self;
    fn add(self, o: f64) -> Self {
        Self {
            value: self.value + o,
            grad: self.grad,
        }
    }
}

impl std::ops::Sub for Dual {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        Self {
            value: self.value - o.value,
            grad: std::array::from_fn(|i| self.grad[i] - o.grad[i]),
        }
    }
}

impl std::ops::Sub<f64> for Dual {
    type Output = Self;
    fn sub(self, o: f64) -> Self {
        self + -o
    }
}

impl std::ops::Mul for Dual {
    type Output = Self;
    // The product rule: (uv)' = u'v + v'u.
    #[allow(clippy::suspicious_arithmetic_impl)]
    fn mul(self, o: Self) -> Self {
        Self {
            value: self.value * o.value,
            grad: std::array::from_fn(|i| self.grad[i] * o.value + o.grad[i] * self.value),
        }
    }
}

impl std::ops::Mul<f64> for Dual {
    type Output = Self;
    fn mul(self, o: f64) -> Self {
        self.chain(self.value * o, o)
    }
}

impl std::ops::Div for Dual {
    type Output = Self;
    fn div(self, o: Self) -> Self {
        let inv = 1.0 / o.value;
        Self {
            value: self.value * inv,
            grad: std::array::from_fn(|i| (self.grad[i] - self.value * inv * o.grad[i]) * inv),
        }
    }
}
