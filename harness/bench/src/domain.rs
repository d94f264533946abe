//! Domain shift, measured: how different each test family's inputs are from the training
//! family's, in the SGN's generic (Frenet, semantic) features and in plain Cartesian
//! coordinates of the same DIAs — the paper's argument (its t-SNE figure) that the
//! generic representation makes domains look alike, put to a number: the unbiased MMD²
//! with an RBF kernel (median-heuristic bandwidth on the pooled, standardised sample),
//! a permutation p-value and a bootstrap interval (`shift`), and the rank correlation of
//! shift and transfer gap across families.

use std::collections::BTreeMap;

use serde::Serialize;

use crate::metric::Metric;
use crate::metrics::RunResult;
use crate::report::TransferRow;
use crate::shift::{MmdResult, mmd2_test, pca_2d, spearman, standardize_pooled};

/// Permutations of each MMD² test.
pub const PERMUTATIONS: usize = 200;
/// Points per family in the embedding plots.
pub const EMBEDDED_PER_FAMILY: usize = 300;

/// The two representations compared.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Representation {
    /// Table I features at the current step.
    Generic,
    /// The DIA's boundaries relative to the ego in x, y.
    Cartesian,
}

impl Representation {
    pub const ALL: [Self; 2] = [Self::Generic, Self::Cartesian];

    pub fn name(self) -> &'static str {
        match self {
            Self::Generic => "generic",
            Self::Cartesian => "cartesian",
        }
    }

    fn rows(self, runs: &[&RunResult]) -> Vec<Vec<f64>> {
        runs.iter()
            .flat_map(|r| &r.inputs)
            .map(|row| {
                let values = match self {
                    Self::Generic => &row.generic,
                    Self::Cartesian => &row.cartesian,
                };
                values.iter().map(|&v| f64::from(v)).collect()
            })
            .collect()
    }
}

/// One test family against the training family.
#[derive(Debug, Clone, Serialize)]
pub struct FamilyShift {
    pub family: String,
    /// Sampled nodes: the training family's, this family's.
    pub rows: [usize; 2],
    pub generic: Option<MmdResult>,
    pub cartesian: Option<MmdResult>,
    /// Zero-shot − in-domain top-1 accuracy (the transfer table), where there is one.
    pub transfer_gap: Option<f64>,
}

/// The report's domain-shift section.
#[derive(Debug, Clone, Serialize)]
pub struct DomainShift {
    /// The training families (the reference runs').
    pub reference: Vec<String>,
    pub families: Vec<FamilyShift>,
    /// Spearman's ρ between MMD² and the transfer gap across families, per
    /// representation; `None` below three families with a gap.
    pub rank_correlation: BTreeMap<String, Option<f64>>,
    /// Per representation, 2-D PCA coordinates of sampled nodes with their family (for
    /// the plots; not in report.json).
    #[serde(skip)]
    pub embedding: BTreeMap<Representation, Vec<(String, [f64; 2])>>,
}

/// At most `n` rows, evenly spread.
fn spread(rows: &[Vec<f64>], n: usize) -> Vec<Vec<f64>> {
    if rows.len() <= n {
        return rows.to_vec();
    }
    (0..n).map(|k| rows[k * rows.len() / n].clone()).collect()
}

/// MMD² of two samples after standardising both with their pooled moments.
fn mmd(a: &[Vec<f64>], b: &[Vec<f64>], seed: u64) -> Option<MmdResult> {
    let (a, b) = standardize_pooled(a, b);
    mmd2_test(&a, &b, PERMUTATIONS, seed)
}

/// The domain shift of every test family from the reference (training-family) runs;
/// `None` without reference runs or sampled inputs.
pub fn domain_shift(
    references: &[&RunResult],
    tested: &[&RunResult],
    transfer: &[TransferRow],
    seed: impl Fn(&str) -> u64,
) -> Option<DomainShift> {
    let mut reference: Vec<String> = references.iter().map(|r| r.family.clone()).collect();
    reference.dedup();
    let base: BTreeMap<Representation, Vec<Vec<f64>>> = Representation::ALL
        .into_iter()
        .map(|r| (r, r.rows(references)))
        .collect();
    if base.values().all(Vec::is_empty) {
        return None;
    }
    let mut families: Vec<&str> = tested.iter().map(|r| r.family.as_str()).collect();
    families.dedup();
    let mut embedding: BTreeMap<Representation, Vec<(String, Vec<f64>)>> = BTreeMap::new();
    for (repr, rows) in &base {
        let label = reference.join("+");
        embedding.entry(*repr).or_default().extend(
            spread(rows, EMBEDDED_PER_FAMILY)
                .into_iter()
                .map(|r| (label.clone(), r)),
        );
    }
    let mut out = Vec::new();
    for family in families {
        let runs: Vec<&RunResult> = tested
            .iter()
            .copied()
            .filter(|r| r.family == family)
            .collect();
        let test: BTreeMap<Representation, Vec<Vec<f64>>> = Representation::ALL
            .into_iter()
            .map(|r| (r, r.rows(&runs)))
            .collect();
        let result = |r: Representation| {
            mmd(
                &base[&r],
                &test[&r],
                seed(&format!("shift|{family}|{}", r.name())),
            )
        };
        for (repr, rows) in &test {
            embedding.entry(*repr).or_default().extend(
                spread(rows, EMBEDDED_PER_FAMILY)
                    .into_iter()
                    .map(|r| (family.to_owned(), r)),
            );
        }
        out.push(FamilyShift {
            family: family.to_owned(),
            rows: [
                base[&Representation::Generic].len(),
                test[&Representation::Generic].len(),
            ],
            generic: result(Representation::Generic),
            cartesian: result(Representation::Cartesian),
            transfer_gap: transfer
                .iter()
                .find(|t| t.family == family && t.metric == Metric::Accuracy.name())
                .map(|t| t.gap.value),
        });
    }
    let rank_correlation = Representation::ALL
        .into_iter()
        .map(|repr| {
            let (shift, gap): (Vec<f64>, Vec<f64>) = out
                .iter()
                .filter_map(|f| {
                    let m = match repr {
                        Representation::Generic => f.generic,
                        Representation::Cartesian => f.cartesian,
                    }?;
                    Some((m.mmd2, f.transfer_gap?))
                })
                .unzip();
            (repr.name().to_owned(), spearman(&shift, &gap))
        })
        .collect();
    let embedding = embedding
        .into_iter()
        .map(|(repr, labelled)| {
            let (labels, rows): (Vec<String>, Vec<Vec<f64>>) = labelled.into_iter().unzip();
            let points = pca_2d(&rows);
            (repr, labels.into_iter().zip(points).collect())
        })
        .collect();
    Some(DomainShift {
        reference,
        families: out,
        rank_correlation,
        embedding,
    })
}

#[cfg(test)]
mod tests {
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::metrics::InputRow;

    /// A run whose sampled nodes are N(shift, 1) in every generic column and N(0, 1) in
    /// the Cartesian ones.
    fn run(family: &str, shift: f64, seed: u64, reference: bool) -> RunResult {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut normal = move || {
            // Box–Muller.
            let (u, v): (f64, f64) = (rng.random_range(1e-12..1.0), rng.random_range(0.0..1.0));
            (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
        };
        let inputs = (0..200)
            .map(|_| InputRow {
                generic: (0..3).map(|_| (normal() + shift) as f32).collect(),
                cartesian: (0..2).map(|_| normal() as f32).collect(),
            })
            .collect();
        RunResult {
            reference,
            inputs,
            ..RunResult::empty(&format!("{family}-{seed}"), family, "yield")
        }
    }

    #[test]
    fn a_shifted_family_has_the_larger_mmd_and_the_same_one_is_near_zero() {
        let reference = [run("train", 0.0, 1, true)];
        let tested = [run("alike", 0.0, 2, false), run("shifted", 1.0, 3, false)];
        let refs: Vec<&RunResult> = reference.iter().collect();
        let test: Vec<&RunResult> = tested.iter().collect();
        let shift = domain_shift(&refs, &test, &[], |_| 7).expect("a shift section");
        let of = |f: &str| {
            shift
                .families
                .iter()
                .find(|x| x.family == f)
                .and_then(|x| x.generic)
                .expect("generic MMD")
        };
        let (alike, shifted) = (of("alike"), of("shifted"));
        assert!(alike.ci_low <= 0.0 && 0.0 <= alike.ci_high, "{alike:?}");
        assert!(alike.p_value > 0.05, "{alike:?}");
        assert!(
            shifted.mmd2 > 10.0 * alike.mmd2.abs(),
            "{shifted:?} vs {alike:?}"
        );
        assert!(shifted.p_value < 0.01, "{shifted:?}");
        // The Cartesian columns are alike in both: no shift there.
        let cart = shift.families[1].cartesian.expect("cartesian");
        assert!(cart.p_value > 0.05, "{cart:?}");
        // No transfer table: no correlation to report.
        assert_eq!(shift.rank_correlation["generic"], None);
        assert_eq!(shift.embedding[&Representation::Generic].len(), 3 * 200);
        assert!(domain_shift(&[], &test, &[], |_| 7).is_none());
    }
}
