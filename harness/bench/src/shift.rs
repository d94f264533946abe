//! Domain-shift statistics between two feature samples (issue #16): an MMD² two-sample
//! test with a permutation p-value and a bootstrap interval, feature standardisation,
//! a 2-D PCA projection for plots, and Spearman rank correlation.
//!
//! Everything here is pure and deterministic: the same inputs and seed give the same
//! bits on any machine and thread count (no threads are used; every sum runs in a fixed
//! order). Rows are feature vectors (`&[R]` with `R: AsRef<[f64]>`, so `Vec<f64>` and
//! `[f64; N]` rows both work); all rows of one call must have the same length.
//!
//! Features of different units should be put on one scale first
//! ([`standardize_pooled`]) — the RBF kernel and PCA both use Euclidean distance.
//!
//! Why MMD: the maximum mean discrepancy with a characteristic kernel (RBF) is zero iff
//! the two distributions are equal, needs no density estimate and works in any
//! dimension. The estimator, the median-distance bandwidth and the permutation test
//! follow Gretton, Borgwardt, Rasch, Schölkopf & Smola, "A Kernel Two-Sample Test",
//! JMLR 13 (2012) 723–773: the unbiased estimator MMD²_u is their Lemma 6, the median
//! bandwidth and the null distribution by relabelling the pooled sample (permutation
//! test; they call it "bootstrap") are from their Section 8 experiments.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::report::percentile;

/// Default cap on rows per side in [`mmd2_test`]: larger samples are subsampled
/// (seeded, without replacement) so one test costs at most a 1000 × 1000 kernel matrix.
pub const MAX_N: usize = 500;

/// Default number of bootstrap resamples behind [`MmdResult::ci_low`] / `ci_high`
/// (the same count as the report's run bootstrap).
pub const BOOTSTRAPS: usize = 1000;

/// [`median_heuristic`] uses every pair while the sample has at most this many pairs
/// (500 000 pairs = every pair of a pooled 1000-row sample, i.e. 2 × [`MAX_N`]); beyond
/// that it uses this many pairs drawn with a fixed seed ([`MEDIAN_SEED`]).
pub const MEDIAN_MAX_PAIRS: usize = 500_000;

/// Seed of the pair draw in [`median_heuristic`] for samples above [`MEDIAN_MAX_PAIRS`]
/// pairs. Fixed so the bandwidth depends on the data only.
pub const MEDIAN_SEED: u64 = 0x5eed_6d6d_d15c_0001;

// ChaCha streams of one `mmd2_test` seed: each use gets its own stream, so changing
// the number of permutations does not change the bootstrap draws and vice versa.
const STREAM_SUBSAMPLE_A: u64 = 1;
const STREAM_SUBSAMPLE_B: u64 = 2;
const STREAM_PERMUTE: u64 = 3;
const STREAM_BOOTSTRAP: u64 = 4;

/// ChaCha8 seeded like the report's bootstrap, on its own stream.
fn stream_rng(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng
}

/// Squared Euclidean distance, summed in index order.
fn sq_dist(x: &[f64], y: &[f64]) -> f64 {
    x.iter().zip(y).map(|(a, b)| (a - b) * (a - b)).sum()
}

/// The common row length of `rows`; panics on ragged rows.
fn dim_of<R: AsRef<[f64]>>(rows: &[R]) -> usize {
    let d = rows.first().map_or(0, |r| r.as_ref().len());
    assert!(
        rows.iter().all(|r| r.as_ref().len() == d),
        "shift: rows of different lengths"
    );
    d
}

fn all_finite<R: AsRef<[f64]>>(rows: &[R]) -> bool {
    rows.iter()
        .all(|r| r.as_ref().iter().all(|v| v.is_finite()))
}

/// The RBF kernel value for a squared distance.
fn rbf(sq: f64, gamma: f64) -> f64 {
    (-sq * gamma).exp()
}

/// Unbiased MMD² between samples `a` and `b` with the RBF kernel
/// k(x, y) = exp(−‖x − y‖² / (2σ²)), σ = `bandwidth`:
///
/// MMD²_u = 1/(m(m−1)) Σ_{i≠j} k(aᵢ, aⱼ) + 1/(n(n−1)) Σ_{i≠j} k(bᵢ, bⱼ) − 2/(mn) Σ_{i,j} k(aᵢ, bⱼ)
///
/// (Gretton et al. 2012, Lemma 6). Leaving out the i = j terms makes it unbiased: its
/// expectation is the population MMD², so it is ≈ 0 (and can be slightly negative) for
/// two samples of one distribution, where the biased V-statistic is positive by about
/// (1 − E k)(1/m + 1/n) and so depends on the sample sizes.
///
/// Uses every row (no subsampling; O((m + n)² d) time, O(1) extra memory). Returns NaN
/// when either side has fewer than two rows.
///
/// # Panics
/// If `bandwidth` is not finite and positive, or the rows have different lengths.
pub fn mmd2_rbf<R: AsRef<[f64]>>(a: &[R], b: &[R], bandwidth: f64) -> f64 {
    assert!(
        bandwidth.is_finite() && bandwidth > 0.0,
        "mmd2_rbf: bandwidth must be finite and positive, got {bandwidth}"
    );
    let da = dim_of(a);
    let db = dim_of(b);
    assert!(
        a.is_empty() || b.is_empty() || da == db,
        "mmd2_rbf: samples have different dimensions"
    );
    let (m, n) = (a.len(), b.len());
    if m < 2 || n < 2 {
        return f64::NAN;
    }
    let gamma = 1.0 / (2.0 * bandwidth * bandwidth);
    let within = |s: &[R]| -> f64 {
        let mut sum = 0.0;
        for (i, x) in s.iter().enumerate() {
            for y in &s[i + 1..] {
                sum += rbf(sq_dist(x.as_ref(), y.as_ref()), gamma);
            }
        }
        2.0 * sum
    };
    let mut cross = 0.0;
    for x in a {
        for y in b {
            cross += rbf(sq_dist(x.as_ref(), y.as_ref()), gamma);
        }
    }
    let (mf, nf) = (m as f64, n as f64);
    within(a) / (mf * (mf - 1.0)) + within(b) / (nf * (nf - 1.0)) - 2.0 * cross / (mf * nf)
}

/// Pairwise distances the median is taken over: every pair while there are at most
/// [`MEDIAN_MAX_PAIRS`], else that many pairs (i ≠ j) drawn with [`MEDIAN_SEED`].
fn pair_distances<R: AsRef<[f64]>>(rows: &[R]) -> Vec<f64> {
    let n = rows.len();
    let pairs = n.saturating_mul(n.saturating_sub(1)) / 2;
    let dist = |i: usize, j: usize| sq_dist(rows[i].as_ref(), rows[j].as_ref()).sqrt();
    if pairs <= MEDIAN_MAX_PAIRS {
        let mut out = Vec::with_capacity(pairs);
        for i in 0..n {
            for j in i + 1..n {
                out.push(dist(i, j));
            }
        }
        out
    } else {
        let mut rng = ChaCha8Rng::seed_from_u64(MEDIAN_SEED);
        (0..MEDIAN_MAX_PAIRS)
            .map(|_| {
                let i = rng.random_range(0..n);
                // j uniform over the other n − 1 rows.
                let j = (i + 1 + rng.random_range(0..n - 1)) % n;
                dist(i, j)
            })
            .collect()
    }
}

/// Median of `v` (mean of the two middle values for an even count); NaN if empty.
fn median(v: &mut [f64]) -> f64 {
    let n = v.len();
    if n == 0 {
        return f64::NAN;
    }
    let k = n / 2;
    let (left, mid, _) = v.select_nth_unstable_by(k, f64::total_cmp);
    let hi = *mid;
    if n % 2 == 1 {
        hi
    } else {
        let lo = left.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        0.5 * (lo + hi)
    }
}

/// The median heuristic for the RBF bandwidth: σ = median Euclidean distance between
/// two distinct rows of the pooled sample (Gretton et al. 2012, Section 8), so the
/// kernel is neither ≈ 1 nor ≈ 0 for a typical pair.
///
/// For more than [`MEDIAN_MAX_PAIRS`] pairs (a pooled sample above 1000 rows) the
/// median is taken over [`MEDIAN_MAX_PAIRS`] pairs drawn uniformly (with replacement,
/// i ≠ j) with the fixed [`MEDIAN_SEED`]: deterministic, and within a fraction of a
/// percent of the full median. An even count takes the mean of the two middle values.
/// Returns NaN for fewer than two rows; 0 when most pairs are duplicates.
///
/// # Panics
/// If the rows have different lengths.
pub fn median_heuristic<R: AsRef<[f64]>>(pooled: &[R]) -> f64 {
    dim_of(pooled);
    median(&mut pair_distances(pooled))
}

/// Bandwidth for [`mmd2_test`]: the median heuristic; if that is 0 (over half the pairs
/// are duplicate rows) the median of the non-zero distances; 1 if all rows are equal.
fn auto_bandwidth<R: AsRef<[f64]>>(pooled: &[R]) -> f64 {
    let mut d = pair_distances(pooled);
    let med = median(&mut d);
    if med > 0.0 {
        return med;
    }
    d.retain(|&x| x > 0.0);
    let med = median(&mut d);
    if med > 0.0 { med } else { 1.0 }
}

/// Result of [`mmd2_test`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MmdResult {
    /// Unbiased MMD² ([`mmd2_rbf`]) of the (subsampled) samples.
    pub mmd2: f64,
    /// 2.5 % and 97.5 % percentiles of MMD² over bootstrap resamples (each sample
    /// resampled with replacement within itself). NaN if no resample was usable.
    pub ci_low: f64,
    /// Upper end of the interval (97.5 % percentile).
    pub ci_high: f64,
    /// Permutation p-value (1 + #{permuted MMD² ≥ observed}) / (1 + permutations):
    /// the chance of an MMD² this large if both samples came from one distribution.
    pub p_value: f64,
    /// RBF σ used.
    pub bandwidth: f64,
    /// Rows used per side, after subsampling to `max_n`.
    pub n_a: usize,
    /// Rows used on side B.
    pub n_b: usize,
}

/// Settings of [`mmd2_test_with`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MmdOptions {
    /// Label permutations for the p-value (0 gives p = 1).
    pub permutations: usize,
    /// Bootstrap resamples for the interval (0 gives a NaN interval).
    pub bootstraps: usize,
    /// Rows per side at most; larger samples are subsampled without replacement.
    pub max_n: usize,
    /// RBF σ; `None` takes the median heuristic of the pooled (subsampled) rows.
    pub bandwidth: Option<f64>,
    /// Seed of every random draw (subsampling, permutations, bootstrap).
    pub seed: u64,
}

impl MmdOptions {
    /// `permutations` and `seed` with the defaults [`BOOTSTRAPS`], [`MAX_N`] and the
    /// median-heuristic bandwidth.
    pub fn new(permutations: usize, seed: u64) -> Self {
        Self {
            permutations,
            bootstraps: BOOTSTRAPS,
            max_n: MAX_N,
            bandwidth: None,
            seed,
        }
    }
}

/// [`mmd2_test_with`] with [`MmdOptions::new`]`(permutations, seed)`.
pub fn mmd2_test<R: AsRef<[f64]>>(
    a: &[R],
    b: &[R],
    permutations: usize,
    seed: u64,
) -> Option<MmdResult> {
    mmd2_test_with(a, b, &MmdOptions::new(permutations, seed))
}

/// `max_n` row indices of `0..n` (all of them if n ≤ max_n), drawn without replacement
/// by a partial Fisher–Yates shuffle and returned in ascending order.
fn subsample(n: usize, max_n: usize, rng: &mut ChaCha8Rng) -> Vec<usize> {
    let mut ix: Vec<usize> = (0..n).collect();
    if n <= max_n {
        return ix;
    }
    for k in 0..max_n {
        let j = rng.random_range(k..n);
        ix.swap(k, j);
    }
    ix.truncate(max_n);
    ix.sort_unstable();
    ix
}

/// Pooled kernel matrix, row-major N × N (N = pooled rows), symmetric, unit diagonal.
fn kernel_matrix(rows: &[&[f64]], gamma: f64) -> Vec<f64> {
    let n = rows.len();
    let mut k = vec![0.0; n * n];
    for i in 0..n {
        k[i * n + i] = 1.0;
        for j in i + 1..n {
            let v = rbf(sq_dist(rows[i], rows[j]), gamma);
            k[i * n + j] = v;
            k[j * n + i] = v;
        }
    }
    k
}

/// Two dot products of `row` with `wa` and `wb`, in four fixed lanes (vectorisable,
/// and the same order on every machine).
fn dot2(row: &[f64], wa: &[f64], wb: &[f64]) -> (f64, f64) {
    let mut sa = [0.0; 4];
    let mut sb = [0.0; 4];
    let mut r = row.chunks_exact(4);
    let mut a = wa.chunks_exact(4);
    let mut b = wb.chunks_exact(4);
    for ((r4, a4), b4) in (&mut r).zip(&mut a).zip(&mut b) {
        for l in 0..4 {
            sa[l] += r4[l] * a4[l];
            sb[l] += r4[l] * b4[l];
        }
    }
    let mut ta = (sa[0] + sa[1]) + (sa[2] + sa[3]);
    let mut tb = (sb[0] + sb[1]) + (sb[2] + sb[3]);
    for ((x, y), z) in r.remainder().iter().zip(a.remainder()).zip(b.remainder()) {
        ta += x * y;
        tb += x * z;
    }
    (ta, tb)
}

/// Unbiased MMD² from the pooled kernel matrix `k` (N × N) with multiplicity weights:
/// `wa[u]` / `wb[u]` is how often pooled row u is in sample A / B. With 0/1 weights this
/// is MMD²_u of that split (permutations); with bootstrap counts, pairs of two copies of
/// one original row are left out just like the i = j diagonal, which keeps the resampled
/// statistic's expectation at the observed MMD²_u rather than above it (duplicates
/// would add k(x, x) = 1 terms). The sums are Σ_{u≠v} w_u w_v k_uv = wᵀKw − Σ w_u² k_uu
/// over (Σw)² − Σw² pairs.
fn weighted_mmd2(k: &[f64], n: usize, wa: &[f64], wb: &[f64]) -> f64 {
    let (mut saa, mut sbb, mut sab) = (0.0, 0.0, 0.0);
    let (mut ma, mut mb, mut qa, mut qb) = (0.0, 0.0, 0.0, 0.0);
    for i in 0..n {
        let (ai, bi) = (wa[i], wb[i]);
        if ai == 0.0 && bi == 0.0 {
            continue;
        }
        let row = &k[i * n..(i + 1) * n];
        let (ra, rb) = dot2(row, wa, wb);
        let kii = row[i];
        saa += ai * ra - ai * ai * kii;
        sbb += bi * rb - bi * bi * kii;
        sab += ai * rb;
        ma += ai;
        mb += bi;
        qa += ai * ai;
        qb += bi * bi;
    }
    saa / (ma * ma - qa) + sbb / (mb * mb - qb) - 2.0 * sab / (ma * mb)
}

/// Dot product in four fixed lanes (vectorisable, the same order on every machine).
fn dot(x: &[f64], w: &[f64]) -> f64 {
    let mut acc = [0.0; 4];
    let mut xs = x.chunks_exact(4);
    let mut ws = w.chunks_exact(4);
    for (x4, w4) in (&mut xs).zip(&mut ws) {
        for l in 0..4 {
            acc[l] += x4[l] * w4[l];
        }
    }
    let mut t = (acc[0] + acc[1]) + (acc[2] + acc[3]);
    for (a, b) in xs.remainder().iter().zip(ws.remainder()) {
        t += a * b;
    }
    t
}

/// [`weighted_mmd2`] for a bootstrap resample, where A's weights live on the first `m`
/// pooled rows only (`ca`, counts) and B's on the rest (`cb`): each dot product runs
/// over its own block of columns, about a third of the work of the general form.
fn resampled_mmd2(k: &[f64], ca: &[f64], cb: &[f64]) -> f64 {
    let (m, n) = (ca.len(), cb.len());
    let total = m + n;
    let (mut saa, mut sbb, mut sab) = (0.0, 0.0, 0.0);
    for (i, &ai) in ca.iter().enumerate() {
        if ai == 0.0 {
            continue;
        }
        let row = &k[i * total..(i + 1) * total];
        saa += ai * dot(&row[..m], ca) - ai * ai * row[i];
        sab += ai * dot(&row[m..], cb);
    }
    for (j, &bj) in cb.iter().enumerate() {
        if bj == 0.0 {
            continue;
        }
        let row = &k[(m + j) * total + m..(m + j + 1) * total];
        sbb += bj * dot(row, cb) - bj * bj * row[j];
    }
    let squares = |c: &[f64]| c.iter().map(|x| x * x).sum::<f64>();
    let (mf, nf) = (m as f64, n as f64);
    saa / (mf * mf - squares(ca)) + sbb / (nf * nf - squares(cb)) - 2.0 * sab / (mf * nf)
}

/// Kernel two-sample test of "`a` and `b` come from one distribution" (Gretton et al.
/// 2012): the unbiased MMD² with an RBF kernel, a permutation p-value and a bootstrap
/// 95 % percentile interval.
///
/// Steps, all seeded from `opts.seed` (separate ChaCha8 streams per step):
/// 1. each side above `opts.max_n` rows is subsampled to `max_n` rows without
///    replacement (cost cap: the pooled kernel matrix is at most (2·max_n)²);
/// 2. σ = `opts.bandwidth` or the median heuristic of the pooled rows (falling back to
///    the median non-zero distance, then 1, when the median is 0); σ depends on the
///    pooled rows only, not on which side a row is on, so the permutation test stays
///    exact;
/// 3. the pooled kernel matrix is computed once and reused by every permutation and
///    resample;
/// 4. p-value: the pooled rows are relabelled uniformly at random `permutations` times
///    (same side sizes), p = (1 + #{MMD²_perm ≥ MMD²_obs}) / (1 + permutations), which
///    never gives 0 and is a valid p-value for any number of permutations (Phipson &
///    Smyth 2010);
/// 5. interval: each side is resampled with replacement within itself `bootstraps`
///    times (pairs of two copies of one row skipped like the diagonal, so the
///    resampled statistic's expectation is the observed MMD²_u), 2.5 / 97.5 %
///    nearest-rank percentiles. Near MMD² = 0 this interval is approximate (the
///    statistic is then a degenerate U-statistic); use the p-value to decide whether
///    there is a shift and the interval for how large it is.
///
/// Returns `None` if a side has fewer than two rows, a value is not finite, or the rows
/// have no columns.
///
/// Cost: O(N² d) for the kernel matrix plus O(N²) per permutation and per resample,
/// N = n_a + n_b ≤ 2·max_n; memory 8·N² bytes (8 MB at N = 1000).
///
/// # Panics
/// If the rows have different lengths, or `opts.bandwidth` is not finite and positive.
pub fn mmd2_test_with<R: AsRef<[f64]>>(a: &[R], b: &[R], opts: &MmdOptions) -> Option<MmdResult> {
    let da = dim_of(a);
    let db = dim_of(b);
    if a.len() < 2 || b.len() < 2 || da != db || da == 0 || !all_finite(a) || !all_finite(b) {
        return None;
    }
    let max_n = opts.max_n.max(2);
    let ia = subsample(
        a.len(),
        max_n,
        &mut stream_rng(opts.seed, STREAM_SUBSAMPLE_A),
    );
    let ib = subsample(
        b.len(),
        max_n,
        &mut stream_rng(opts.seed, STREAM_SUBSAMPLE_B),
    );
    let pooled: Vec<&[f64]> = ia
        .iter()
        .map(|&i| a[i].as_ref())
        .chain(ib.iter().map(|&i| b[i].as_ref()))
        .collect();
    let (m, n) = (ia.len(), ib.len());
    let total = m + n;

    let bandwidth = match opts.bandwidth {
        Some(s) => {
            assert!(
                s.is_finite() && s > 0.0,
                "mmd2_test: bandwidth must be finite and positive, got {s}"
            );
            s
        }
        None => auto_bandwidth(&pooled),
    };
    let k = kernel_matrix(&pooled, 1.0 / (2.0 * bandwidth * bandwidth));

    let mut wa = vec![0.0; total];
    let mut wb = vec![0.0; total];
    wa[..m].fill(1.0);
    wb[m..].fill(1.0);
    let mmd2 = weighted_mmd2(&k, total, &wa, &wb);

    // Permutation null.
    let mut rng = stream_rng(opts.seed, STREAM_PERMUTE);
    let mut perm: Vec<usize> = (0..total).collect();
    let mut exceed = 0usize;
    for _ in 0..opts.permutations {
        for i in (1..total).rev() {
            let j = rng.random_range(0..=i);
            perm.swap(i, j);
        }
        for (pos, &u) in perm.iter().enumerate() {
            let in_a = pos < m;
            wa[u] = if in_a { 1.0 } else { 0.0 };
            wb[u] = if in_a { 0.0 } else { 1.0 };
        }
        if weighted_mmd2(&k, total, &wa, &wb) >= mmd2 {
            exceed += 1;
        }
    }
    let p_value = (1 + exceed) as f64 / (1 + opts.permutations) as f64;

    // Bootstrap within each side.
    let mut rng = stream_rng(opts.seed, STREAM_BOOTSTRAP);
    let mut draws = Vec::with_capacity(opts.bootstraps);
    let mut ca = vec![0.0; m];
    let mut cb = vec![0.0; n];
    for _ in 0..opts.bootstraps {
        ca.fill(0.0);
        cb.fill(0.0);
        for _ in 0..m {
            ca[rng.random_range(0..m)] += 1.0;
        }
        for _ in 0..n {
            cb[rng.random_range(0..n)] += 1.0;
        }
        let v = resampled_mmd2(&k, &ca, &cb);
        // A side drawn as copies of one row has no usable pair.
        if v.is_finite() {
            draws.push(v);
        }
    }
    draws.sort_by(f64::total_cmp);

    Some(MmdResult {
        mmd2,
        ci_low: percentile(&draws, 0.025),
        ci_high: percentile(&draws, 0.975),
        p_value,
        bandwidth,
        n_a: m,
        n_b: n,
    })
}

/// Per-column z-scoring fitted on a pooled sample: z = (x − mean) / std, population std
/// (divide by the row count). Generic features mix units (metres, seconds, counts), and
/// an RBF kernel or PCA on raw values would be dominated by the largest-unit column.
///
/// Columns that are constant over the pooled rows (min = max) carry no information
/// and would divide by 0: they are dropped, and so are columns with a non-finite value.
/// `kept` lists the columns that stay, in order.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Standardizer {
    /// Pooled mean of every input column.
    pub mean: Vec<f64>,
    /// Pooled population standard deviation of every input column.
    pub std: Vec<f64>,
    /// Input columns kept by [`Standardizer::transform`].
    pub kept: Vec<usize>,
}

impl Standardizer {
    /// Fits on all rows of all `samples` together (two-pass mean and variance).
    ///
    /// # Panics
    /// If the rows have different lengths.
    pub fn fit<R: AsRef<[f64]>>(samples: &[&[R]]) -> Self {
        let rows: Vec<&[f64]> = samples
            .iter()
            .flat_map(|s| s.iter().map(|r| r.as_ref()))
            .collect();
        let d = dim_of(&rows);
        let nf = rows.len() as f64;
        let mut mean = vec![0.0; d];
        let mut std = vec![0.0; d];
        let mut kept = Vec::new();
        for c in 0..d {
            let col = || rows.iter().map(|r| r[c]);
            let mu = col().sum::<f64>() / nf;
            let var = col().map(|x| (x - mu) * (x - mu)).sum::<f64>() / nf;
            mean[c] = mu;
            std[c] = var.sqrt();
            let (lo, hi) = col().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
                (lo.min(x), hi.max(x))
            });
            if col().all(f64::is_finite) && lo < hi && std[c] > 0.0 {
                kept.push(c);
            }
        }
        Self { mean, std, kept }
    }

    /// Z-scores of the kept columns of `rows`.
    ///
    /// # Panics
    /// If a row is shorter than the fitted column count.
    pub fn transform<R: AsRef<[f64]>>(&self, rows: &[R]) -> Vec<Vec<f64>> {
        rows.iter()
            .map(|r| {
                let r = r.as_ref();
                self.kept
                    .iter()
                    .map(|&c| (r[c] - self.mean[c]) / self.std[c])
                    .collect()
            })
            .collect()
    }
}

/// `a` and `b` z-scored with the mean and std of `a` and `b` pooled (the same scale for
/// both, so a shift in one sample stays visible); constant columns dropped
/// ([`Standardizer`]).
pub fn standardize_pooled<R: AsRef<[f64]>>(a: &[R], b: &[R]) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let s = Standardizer::fit(&[a, b]);
    (s.transform(a), s.transform(b))
}

/// Eigen-decomposition of a symmetric d × d matrix (row-major), by nalgebra's
/// `SymmetricEigen`: returns (eigenvalues, eigenvectors as columns of a row-major d × d
/// matrix), in no particular order and with either sign (the caller sorts and
/// [`fix_sign`]s). Deterministic, accurate to round-off.
fn symmetric_eigen(a: Vec<f64>, d: usize) -> (Vec<f64>, Vec<f64>) {
    if d == 0 {
        return (Vec::new(), Vec::new());
    }
    let eigen = nalgebra::DMatrix::from_row_slice(d, d, &a).symmetric_eigen();
    let vectors = (0..d)
        .flat_map(|i| (0..d).map(move |j| (i, j)))
        .map(|(i, j)| eigen.eigenvectors[(i, j)])
        .collect();
    (eigen.eigenvalues.iter().copied().collect(), vectors)
}

/// Flips `v` so its largest-magnitude entry is positive (ties within 1e-9 relative go
/// to the first such index, so round-off cannot flip a symmetric loading).
fn fix_sign(v: &mut [f64]) {
    let max = v.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
    if let Some(&lead) = v.iter().find(|x| x.abs() >= max * (1.0 - 1e-9))
        && lead < 0.0
    {
        v.iter_mut().for_each(|x| *x = -*x);
    }
}

/// Result of [`pca_2d_fit`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Pca2 {
    /// Each row's coordinates on the first two principal components.
    pub scores: Vec<[f64; 2]>,
    /// The two components as unit loadings on the standardized input columns (length =
    /// input columns; 0 on dropped constant columns; all 0 if there is no such
    /// component, e.g. a single non-constant column has no second one).
    pub components: [Vec<f64>; 2],
    /// Variance along each component (eigenvalues of the correlation matrix).
    pub variance: [f64; 2],
    /// Share of the total standardized variance along each component (0 if none).
    pub explained: [f64; 2],
    /// The standardisation applied first.
    pub standardizer: Standardizer,
}

/// Principal component analysis of `rows` after z-scoring every column
/// ([`Standardizer`] fitted on `rows`), keeping the first two components.
///
/// PCA rather than t-SNE / UMAP for the shift plots: it is linear, deterministic, has a
/// closed form, the axes mean something (loadings), and distances along them are
/// comparable between runs — and no maintained t-SNE crate is assumed. To compare two
/// samples, pass them pooled and split the scores afterwards, so both share one
/// projection.
///
/// Sign convention: each component is flipped so its largest-magnitude loading is
/// positive (first index on ties), so the plot does not mirror between runs.
/// Components with equal variance (e.g. isotropic data) are not unique; any
/// deterministic choice is returned then.
///
/// # Panics
/// If the rows have different lengths.
pub fn pca_2d_fit<R: AsRef<[f64]>>(rows: &[R]) -> Pca2 {
    let standardizer = Standardizer::fit(&[rows]);
    let z = standardizer.transform(rows);
    let d_in = standardizer.mean.len();
    let d = standardizer.kept.len();
    let nf = rows.len() as f64;
    let mut cov = vec![0.0; d * d];
    for r in &z {
        for i in 0..d {
            for j in i..d {
                cov[i * d + j] += r[i] * r[j];
            }
        }
    }
    for i in 0..d {
        for j in i..d {
            cov[i * d + j] /= nf;
            cov[j * d + i] = cov[i * d + j];
        }
    }
    let trace: f64 = (0..d).map(|i| cov[i * d + i]).sum();
    let (vals, vecs) = symmetric_eigen(cov, d);
    let mut order: Vec<usize> = (0..d).collect();
    order.sort_by(|&x, &y| vals[y].total_cmp(&vals[x]));

    let mut components = [vec![0.0; d_in], vec![0.0; d_in]];
    let mut local = [vec![0.0; d], vec![0.0; d]];
    let mut variance = [0.0; 2];
    let mut explained = [0.0; 2];
    for (c, &e) in order.iter().take(2).enumerate() {
        let mut v: Vec<f64> = (0..d).map(|k| vecs[k * d + e]).collect();
        fix_sign(&mut v);
        for (k, &col) in standardizer.kept.iter().enumerate() {
            components[c][col] = v[k];
        }
        variance[c] = vals[e].max(0.0);
        explained[c] = if trace > 0.0 {
            variance[c] / trace
        } else {
            0.0
        };
        local[c] = v;
    }
    let scores = z
        .iter()
        .map(|r| {
            let dot = |v: &[f64]| r.iter().zip(v).map(|(x, y)| x * y).sum::<f64>();
            [dot(&local[0]), dot(&local[1])]
        })
        .collect();
    Pca2 {
        scores,
        components,
        variance,
        explained,
        standardizer,
    }
}

/// Coordinates of `rows` on their first two principal components ([`pca_2d_fit`]).
pub fn pca_2d<R: AsRef<[f64]>>(rows: &[R]) -> Vec<[f64; 2]> {
    pca_2d_fit(rows).scores
}

/// 1-based ranks, ties sharing the mean of their ranks.
fn average_ranks(v: &[f64]) -> Vec<f64> {
    let mut ix: Vec<usize> = (0..v.len()).collect();
    ix.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
    let mut ranks = vec![0.0; v.len()];
    let mut start = 0;
    while start < ix.len() {
        let mut end = start + 1;
        while end < ix.len() && v[ix[end]] == v[ix[start]] {
            end += 1;
        }
        // Positions start..end hold ranks start+1 ..= end.
        let rank = (start + 1 + end) as f64 / 2.0;
        for &i in &ix[start..end] {
            ranks[i] = rank;
        }
        start = end;
    }
    ranks
}

/// Spearman rank correlation: Pearson correlation of the ranks, tied values sharing
/// their average rank (the usual tie correction, as in `scipy.stats.spearmanr`).
/// Measures whether y grows with x monotonically, whatever the scale — e.g. "does the
/// score fall as the shift grows", over few points with unknown functional form.
///
/// `None` for fewer than 3 points, different lengths, a non-finite value, or zero rank
/// variance (all x or all y tied).
pub fn spearman(x: &[f64], y: &[f64]) -> Option<f64> {
    let n = x.len();
    if n < 3 || y.len() != n || !x.iter().chain(y).all(|v| v.is_finite()) {
        return None;
    }
    let (rx, ry) = (average_ranks(x), average_ranks(y));
    // Mean rank is (n + 1) / 2 with or without ties.
    let mean = (n as f64 + 1.0) / 2.0;
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in rx.iter().zip(&ry) {
        let (dx, dy) = (a - mean, b - mean);
        sxy += dx * dy;
        sxx += dx * dx;
        syy += dy * dy;
    }
    if sxx == 0.0 || syy == 0.0 {
        return None;
    }
    Some((sxy / (sxx * syy).sqrt()).clamp(-1.0, 1.0))
}

#[cfg(test)]
#[path = "shift_tests.rs"]
mod tests;
