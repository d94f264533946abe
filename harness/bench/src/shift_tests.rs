use super::*;

/// `n` rows of `d` independent standard normals (Box–Muller), seeded.
fn gaussian(n: usize, d: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            (0..d)
                .map(|_| {
                    let u1: f64 = 1.0 - rng.random::<f64>(); // (0, 1]
                    let u2: f64 = rng.random::<f64>();
                    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
                })
                .collect()
        })
        .collect()
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

#[test]
fn shift_mmd2_rbf_hand_computed() {
    // σ = 1, a = {0, 1}, b = {0, 2}:
    // within a: k(0,1) = e^-½; within b: k(0,2) = e^-2;
    // cross mean: (1 + e^-2 + e^-½ + e^-½) / 4  ⇒  MMD²_u = (e^-2 − 1) / 2.
    let a = [[0.0], [1.0]];
    let b = [[0.0], [2.0]];
    let want = ((-2.0_f64).exp() - 1.0) / 2.0;
    assert!(close(mmd2_rbf(&a, &b, 1.0), want, 1e-15));
    // The test's matrix path gives the same observed statistic.
    let mut opts = MmdOptions::new(10, 1);
    opts.bandwidth = Some(1.0);
    let r = mmd2_test_with(&a, &b, &opts).expect("two rows per side");
    assert!(close(r.mmd2, want, 1e-15));
    assert_eq!(r.bandwidth, 1.0);
}

#[test]
fn shift_mmd2_identical_samples_is_small() {
    // For b = a the unbiased estimator is exactly −2(1 − m̄)/n, m̄ the mean off-diagonal
    // kernel value: small, ≤ 0 and |·| ≤ 2/n.
    let a = gaussian(100, 3, 7);
    let sigma = median_heuristic(&a);
    let got = mmd2_rbf(&a, &a, sigma);
    let gamma = 1.0 / (2.0 * sigma * sigma);
    let n = a.len();
    let mut off = 0.0;
    for i in 0..n {
        for j in 0..n {
            if i != j {
                off += rbf(sq_dist(&a[i], &a[j]), gamma);
            }
        }
    }
    let mbar = off / (n * (n - 1)) as f64;
    let want = -2.0 * (1.0 - mbar) / n as f64;
    assert!(close(got, want, 1e-12), "{got} vs {want}");
    assert!(got <= 0.0 && got.abs() <= 2.0 / n as f64);
}

#[test]
fn shift_mmd2_same_distribution_is_null() {
    let a = gaussian(300, 3, 11);
    let b = gaussian(300, 3, 12);
    let r = mmd2_test(&a, &b, 200, 42).expect("test runs");
    assert_eq!((r.n_a, r.n_b), (300, 300));
    assert!(r.mmd2.abs() < 0.01, "mmd2 {}", r.mmd2);
    assert!(r.ci_low <= 0.0 && 0.0 <= r.ci_high, "{r:?}");
    assert!(r.p_value > 0.05, "{r:?}");
    // The matrix path agrees with the streaming estimator.
    assert!(close(r.mmd2, mmd2_rbf(&a, &b, r.bandwidth), 1e-12));
}

#[test]
fn shift_mmd2_detects_one_sigma_shift() {
    let a = gaussian(300, 3, 11);
    let mut b = gaussian(300, 3, 12);
    b.iter_mut().for_each(|r| r[0] += 1.0);
    let null = mmd2_test(&a, &gaussian(300, 3, 12), 200, 42).expect("test runs");
    let r = mmd2_test(&a, &b, 200, 42).expect("test runs");
    assert!(r.mmd2 > 0.05, "{r:?}");
    assert!(r.mmd2 > 10.0 * null.mmd2.abs(), "{r:?} vs {null:?}");
    assert!(
        r.ci_low > 0.0 && r.ci_low <= r.mmd2 && r.mmd2 <= r.ci_high,
        "{r:?}"
    );
    // No permutation reaches the observed value: p at its floor 1 / 201.
    assert!(r.p_value < 0.01, "{r:?}");
    assert_eq!(r.p_value, 1.0 / 201.0);
}

#[test]
fn shift_weighted_forms_agree() {
    // 0/1 weights of the original split and all-ones bootstrap counts both give the
    // observed MMD²_u; counts with a duplicate skip the duplicate pair.
    let a = gaussian(37, 2, 5);
    let b = gaussian(23, 2, 6);
    let pooled: Vec<&[f64]> = a.iter().chain(&b).map(|r| r.as_slice()).collect();
    let k = kernel_matrix(&pooled, 0.5);
    let want = mmd2_rbf(&a, &b, 1.0);
    let (mut wa, mut wb) = (vec![0.0; 60], vec![0.0; 60]);
    wa[..37].fill(1.0);
    wb[37..].fill(1.0);
    assert!(close(weighted_mmd2(&k, 60, &wa, &wb), want, 1e-13));
    assert!(close(
        resampled_mmd2(&k, &[1.0; 37], &[1.0; 23]),
        want,
        1e-13
    ));
    // Counts (2, 0, 1, 1, …): the same as listing row 0 twice, minus the (0, 0') pairs.
    let mut ca = [1.0; 37];
    ca[0] = 2.0;
    ca[1] = 0.0;
    let rows: Vec<Vec<f64>> = std::iter::once(a[0].clone())
        .chain(a[..1].iter().cloned())
        .chain(a[2..].iter().cloned())
        .collect();
    let mut s = 0.0;
    let mut pairs = 0.0;
    for i in 0..37 {
        for j in 0..37 {
            if i != j && !(i < 2 && j < 2) {
                s += rbf(sq_dist(&rows[i], &rows[j]), 0.5);
                pairs += 1.0;
            }
        }
    }
    let mut cross = 0.0;
    for x in &rows {
        for y in &b {
            cross += rbf(sq_dist(x, y), 0.5);
        }
    }
    let mut sb = 0.0;
    for i in 0..23 {
        for j in 0..23 {
            if i != j {
                sb += rbf(sq_dist(&b[i], &b[j]), 0.5);
            }
        }
    }
    let want_dup = s / pairs + sb / (23.0 * 22.0) - 2.0 * cross / (37.0 * 23.0);
    assert!(close(resampled_mmd2(&k, &ca, &[1.0; 23]), want_dup, 1e-13));
}

#[test]
fn shift_mmd2_test_is_deterministic() {
    let a = gaussian(120, 4, 1);
    let mut b = gaussian(150, 4, 2);
    b.iter_mut().for_each(|r| r[1] += 0.3);
    let bits = |r: &MmdResult| {
        [
            r.mmd2.to_bits(),
            r.ci_low.to_bits(),
            r.ci_high.to_bits(),
            r.p_value.to_bits(),
            r.bandwidth.to_bits(),
            r.n_a as u64,
            r.n_b as u64,
        ]
    };
    let r1 = mmd2_test(&a, &b, 100, 9).expect("runs");
    let r2 = mmd2_test(&a, &b, 100, 9).expect("runs");
    assert_eq!(bits(&r1), bits(&r2));
    // Another seed moves the random parts only.
    let r3 = mmd2_test(&a, &b, 100, 10).expect("runs");
    assert_eq!(r1.mmd2.to_bits(), r3.mmd2.to_bits());
    assert_ne!(bits(&r1), bits(&r3));
    // More permutations do not change the bootstrap (separate streams).
    let r4 = mmd2_test(&a, &b, 50, 9).expect("runs");
    assert_eq!(r1.ci_low.to_bits(), r4.ci_low.to_bits());
    assert_eq!(r1.ci_high.to_bits(), r4.ci_high.to_bits());
}

#[test]
fn shift_mmd2_test_subsamples_and_rejects_degenerate() {
    let a = gaussian(700, 2, 3);
    let b = gaussian(40, 2, 4);
    let mut opts = MmdOptions::new(20, 5);
    opts.bootstraps = 20;
    let r = mmd2_test_with(&a, &b, &opts).expect("runs");
    assert_eq!((r.n_a, r.n_b), (MAX_N, 40));
    let same = mmd2_test_with(&a, &b, &opts).expect("runs");
    assert_eq!(r.mmd2.to_bits(), same.mmd2.to_bits());

    assert!(mmd2_test(&a[..1], &b, 10, 0).is_none());
    assert!(mmd2_test(&a, &b[..1], 10, 0).is_none());
    let mut bad = b.clone();
    bad[3][0] = f64::NAN;
    assert!(mmd2_test(&a, &bad, 10, 0).is_none());
    assert!(mmd2_test(&a, &gaussian(5, 3, 1), 10, 0).is_none());
    assert!(mmd2_rbf(&a[..1], &b, 1.0).is_nan());

    // No permutations: p = 1 by the (1 + k) / (1 + P) rule.
    let r0 = mmd2_test(&a[..30], &b, 0, 0).expect("runs");
    assert_eq!(r0.p_value, 1.0);
}

#[test]
fn shift_median_heuristic_hand_built() {
    // 3-4-5 triangle: distances 3, 4, 5.
    assert_eq!(median_heuristic(&[[0.0, 0.0], [3.0, 0.0], [0.0, 4.0]]), 4.0);
    // 0, 1, 3, 7 on a line: 1 2 3 4 6 7 → (3 + 4) / 2.
    assert_eq!(median_heuristic(&[[0.0], [1.0], [3.0], [7.0]]), 3.5);
    assert!(median_heuristic(&[[1.0]]).is_nan());
    // Mostly duplicates: the heuristic is 0, the test falls back to non-zero distances.
    let dup = [[0.0], [0.0], [0.0], [0.0], [2.0]];
    assert_eq!(median_heuristic(&dup), 0.0);
    assert_eq!(auto_bandwidth(&dup), 2.0);
    assert_eq!(auto_bandwidth(&[[1.0], [1.0]]), 1.0);
}

#[test]
fn shift_median_heuristic_large_sample_uses_fixed_pairs() {
    // 1001 evenly spaced points: 500 500 pairs > MEDIAN_MAX_PAIRS, so pairs are drawn.
    let rows: Vec<[f64; 1]> = (0..1001).map(|i| [i as f64]).collect();
    let got = median_heuristic(&rows);
    let mut all = Vec::new();
    for i in 0..rows.len() {
        for j in i + 1..rows.len() {
            all.push((j - i) as f64);
        }
    }
    let exact = median(&mut all);
    assert!((got / exact - 1.0).abs() < 0.01, "{got} vs {exact}");
    assert_eq!(got.to_bits(), median_heuristic(&rows).to_bits());
}

#[test]
fn shift_standardize_pooled() {
    let a = [[1.0, 5.0, 10.0], [3.0, 5.0, 20.0]];
    let b = [[5.0, 5.0, 30.0], [7.0, 5.0, 40.0]];
    let s = Standardizer::fit(&[&a[..], &b[..]]);
    assert_eq!(s.kept, vec![0, 2]);
    assert_eq!(s.mean, vec![4.0, 5.0, 25.0]);
    assert!(close(s.std[0], 5.0_f64.sqrt(), 1e-15));
    assert_eq!(s.std[1], 0.0);
    let (za, zb) = standardize_pooled(&a, &b);
    assert_eq!(za.len(), 2);
    assert!(za.iter().chain(&zb).all(|r| r.len() == 2));
    // Pooled z-scores: mean 0, population variance 1, and b stays above a.
    for c in 0..2 {
        let col: Vec<f64> = za.iter().chain(&zb).map(|r| r[c]).collect();
        let mean = col.iter().sum::<f64>() / 4.0;
        let var = col.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / 4.0;
        assert!(close(mean, 0.0, 1e-15) && close(var, 1.0, 1e-14));
    }
    assert!(zb[0][0] > za[1][0]);
    // A column with a non-finite value is dropped too.
    let s = Standardizer::fit(&[&[[1.0, f64::INFINITY], [2.0, 0.0]][..]]);
    assert_eq!(s.kept, vec![0]);
}

#[test]
fn shift_pca_line_is_first_component() {
    // Points on the line t·(1, −2, 3) + 5: after z-scoring the columns are (z, −z, z),
    // so PC1 = (1, −1, 1)/√3 carrying all variance and PC2 scores are 0.
    let rows: Vec<[f64; 3]> = (0..50)
        .map(|i| {
            let t = i as f64 * 0.37 - 4.0;
            [5.0 + t, 5.0 - 2.0 * t, 5.0 + 3.0 * t]
        })
        .collect();
    let p = pca_2d_fit(&rows);
    let u = 1.0 / 3.0_f64.sqrt();
    for (got, want) in p.components[0].iter().zip([u, -u, u]) {
        assert!(close(*got, want, 1e-12), "{:?}", p.components[0]);
    }
    assert!(close(p.explained[0], 1.0, 1e-12));
    assert!(close(p.variance[0], 3.0, 1e-12));
    assert!(p.scores.iter().all(|s| s[1].abs() < 1e-9));
    // PC1 score grows with t (sign convention: the first, largest loading is +).
    assert!(p.scores.windows(2).all(|w| w[1][0] > w[0][0]));
    assert_eq!(pca_2d(&rows), p.scores);
}

#[test]
fn shift_pca_eigenpairs_and_sign_convention() {
    // Correlated 4-D data: check C v = λ v, ordering, orthonormality.
    let g = gaussian(400, 4, 21);
    let rows: Vec<Vec<f64>> = g
        .iter()
        .map(|r| {
            vec![
                r[0],
                0.8 * r[0] + 0.6 * r[1],
                r[2] * 3.0 + 10.0,
                -r[3] + 0.5 * r[2],
            ]
        })
        .collect();
    let p = pca_2d_fit(&rows);
    assert!(p.variance[0] >= p.variance[1] && p.variance[1] > 0.0);
    let z = p.standardizer.transform(&rows);
    let d = 4;
    let n = z.len() as f64;
    let cov = |i: usize, j: usize| z.iter().map(|r| r[i] * r[j]).sum::<f64>() / n;
    for c in 0..2 {
        let v = &p.components[c];
        assert!(close(v.iter().map(|x| x * x).sum::<f64>(), 1.0, 1e-12));
        for i in 0..d {
            let cv: f64 = (0..d).map(|j| cov(i, j) * v[j]).sum();
            assert!(close(cv, p.variance[c] * v[i], 1e-10));
        }
        let lead = v
            .iter()
            .fold(0.0_f64, |m, x| if x.abs() > m.abs() { *x } else { m });
        assert!(lead > 0.0);
    }
    let dot: f64 = p.components[0]
        .iter()
        .zip(&p.components[1])
        .map(|(a, b)| a * b)
        .sum();
    assert!(close(dot, 0.0, 1e-12));
    // Negating the data keeps the components (sign convention) and negates the scores.
    let neg: Vec<Vec<f64>> = rows
        .iter()
        .map(|r| r.iter().map(|x| -x).collect())
        .collect();
    let q = pca_2d_fit(&neg);
    for c in 0..2 {
        for (x, y) in p.components[c].iter().zip(&q.components[c]) {
            assert!(close(*x, *y, 1e-10));
        }
    }
    for (s, t) in p.scores.iter().zip(&q.scores) {
        assert!(close(s[0], -t[0], 1e-9) && close(s[1], -t[1], 1e-9));
    }
}

#[test]
fn shift_pca_degenerate_inputs() {
    // One non-constant column: PC2 is absent (zero loadings, zero scores).
    let rows = [[1.0, 7.0], [2.0, 7.0], [4.0, 7.0]];
    let p = pca_2d_fit(&rows);
    assert_eq!(p.components[0], vec![1.0, 0.0]);
    assert_eq!(p.components[1], vec![0.0, 0.0]);
    assert!(p.scores.iter().all(|s| s[1] == 0.0));
    assert!(pca_2d(&[[1.0, 2.0]]).iter().all(|s| *s == [0.0, 0.0]));
    assert!(pca_2d::<[f64; 2]>(&[]).is_empty());
}

#[test]
fn shift_symmetric_eigen_known_matrix() {
    let (vals, vecs) = symmetric_eigen(vec![2.0, 1.0, 1.0, 2.0], 2);
    let mut v = vals.clone();
    v.sort_by(f64::total_cmp);
    assert!(close(v[0], 1.0, 1e-14) && close(v[1], 3.0, 1e-14));
    let big = if vals[0] > vals[1] { 0 } else { 1 };
    assert!(close(vecs[big].abs(), 0.5_f64.sqrt(), 1e-14));
    assert!(close(vecs[2 + big].abs(), 0.5_f64.sqrt(), 1e-14));
}

#[test]
fn shift_spearman_hand_cases() {
    let x = [1.0, 2.0, 3.0, 4.0, 5.0];
    let cubed: Vec<f64> = x.iter().map(|v| v * v * v).collect();
    assert_eq!(spearman(&x, &cubed), Some(1.0));
    let rev: Vec<f64> = x.iter().map(|v| -v.exp()).collect();
    assert_eq!(spearman(&x, &rev), Some(-1.0));
    // Ties: ranks (1, 2.5, 2.5, 4) vs (1, 2, 3, 4) ⇒ 4.5 / √(4.5·5) = 3/√10
    // (scipy.stats.spearmanr gives 0.9486832980505138).
    let r = spearman(&[1.0, 2.0, 2.0, 3.0], &[1.0, 2.0, 3.0, 4.0]).expect("defined");
    assert!(close(r, 3.0 / 10.0_f64.sqrt(), 1e-15), "{r}");
    // Independent-looking case: ranks (1,2,3,4) vs (2,4,1,3) ⇒ 1 − 6·10/(4·15) = 0.
    assert_eq!(
        spearman(&[1.0, 2.0, 3.0, 4.0], &[20.0, 40.0, 10.0, 30.0]),
        Some(0.0)
    );
    assert_eq!(spearman(&[1.0, 2.0], &[1.0, 2.0]), None);
    assert_eq!(spearman(&[1.0, 1.0, 1.0], &[1.0, 2.0, 3.0]), None);
    assert_eq!(spearman(&[1.0, 2.0, 3.0], &[1.0, 2.0]), None);
    assert_eq!(spearman(&[1.0, f64::NAN, 3.0], &[1.0, 2.0, 3.0]), None);
}
