//! The "Reading" of report.md: what the tables say, in sentences.

use std::collections::BTreeSet;
use std::fmt::Write;

use super::render::{fmt_signed, verdict};
use super::{PRIOR, Report, Row};
use crate::metric::Metric;

impl Report {
    /// Scenario runs of a family (all regulations), as the report's rows count them.
    fn runs_of(&self, family: &str) -> u64 {
        self.results
            .iter()
            .find(|r| r.family == family && r.regulation == "all" && r.horizon == "all")
            .map_or(0, |r| r.counts.runs)
    }

    /// Names every (family, regulation) cell where no predictor's accuracy gain over the
    /// prior has an interval above zero: there nothing beats the prior.
    pub(super) fn prior_reading(&self, out: &mut String, families: &[String]) {
        let beaten = |r: &Row| {
            r.metrics
                .get(Metric::SkillAccuracy.name())
                .and_then(|m| m.ci)
                .is_some_and(|[lo, _]| lo > 0.0)
        };
        let mut unbeaten = Vec::new();
        for family in families {
            let cells: BTreeSet<&str> = self
                .results
                .iter()
                .filter(|r| &r.family == family && r.horizon == "all")
                .map(|r| r.regulation.as_str())
                .collect();
            for regulation in cells {
                let rows: Vec<&Row> = self
                    .results
                    .iter()
                    .filter(|r| {
                        &r.family == family
                            && r.regulation == regulation
                            && r.horizon == "all"
                            && r.predictor != PRIOR
                            && r.metrics.contains_key(Metric::SkillAccuracy.name())
                    })
                    .collect();
                if rows.is_empty() || rows.iter().any(|r| beaten(r)) {
                    continue;
                }
                let best = rows
                    .iter()
                    .filter_map(|r| {
                        let m = r.metrics.get(Metric::SkillAccuracy.name())?;
                        m.value.is_finite().then_some((r.predictor.as_str(), m))
                    })
                    .max_by(|a, b| a.1.value.total_cmp(&b.1.value));
                unbeaten.push(match best {
                    Some((p, m)) => format!(
                        "{family} / {regulation} (best: {p}, accuracy gain {})",
                        fmt_signed(m)
                    ),
                    None => format!("{family} / {regulation}"),
                });
            }
        }
        self.reference_against_prior_reading(out, families);
        if unbeaten.is_empty() {
            if self.results.iter().any(|r| r.predictor == PRIOR) {
                let _ = writeln!(
                    out,
                    "- In every family and regulation some predictor beats the prior on top-1 accuracy (its accuracy gain's interval lies above zero)."
                );
            }
            return;
        }
        let _ = writeln!(
            out,
            "- Nothing beats the prior on top-1 accuracy (no accuracy gain's interval lies above zero) in {}: {}.",
            if unbeaten.len() == 1 {
                "one cell".to_owned()
            } else {
                format!("{} cells", unbeaten.len())
            },
            unbeaten.join("; ")
        );
    }
    /// Names the (family, regulation) cells where the reference's accuracy gain over the
    /// prior has no interval above zero: there the model under test has not shown that it
    /// reads the scene, whatever other predictors do.
    fn reference_against_prior_reading(&self, out: &mut String, families: &[String]) {
        let Some(reference) = self.reference.as_deref().filter(|r| *r != PRIOR) else {
            return;
        };
        let cells: Vec<String> = self
            .results
            .iter()
            .filter(|r| {
                r.predictor == reference
                    && r.horizon == "all"
                    && r.regulation != "all"
                    && families.contains(&r.family)
            })
            .filter_map(|r| {
                let m = r.metrics.get(Metric::SkillAccuracy.name())?;
                let beats = m.ci.is_some_and(|[lo, _]| lo > 0.0);
                (!beats).then(|| format!("{} / {} ({})", r.family, r.regulation, fmt_signed(m)))
            })
            .collect();
        if !cells.is_empty() {
            let _ = writeln!(
                out,
                "- The reference `{reference}` does not beat the prior on top-1 accuracy (its accuracy gain's interval does not lie above zero) in {}: {}.",
                if cells.len() == 1 {
                    "one cell".to_owned()
                } else {
                    format!("{} cells", cells.len())
                },
                cells.join("; ")
            );
        }
    }

    /// The reference against each other predictor on top-1 accuracy, per family.
    pub(super) fn comparisons_reading(&self, out: &mut String) {
        for c in self.comparisons.iter().filter(|c| {
            c.metric == Metric::Accuracy.name()
                && c.family != "all"
                && Some(c.a.as_str()) == self.reference.as_deref()
                && c.b != PRIOR
        }) {
            let d = &c.difference;
            let _ = writeln!(
                out,
                "- {}: {} − {} on top-1 accuracy is {}: {}{}.",
                c.family,
                c.a,
                c.b,
                fmt_signed(d),
                verdict(d, &c.a, &c.b),
                c.minimum_detectable.map_or(String::new(), |m| format!(
                    "; {} runs detect a difference of {m:.3} with 80 % power",
                    self.runs_of(&c.family)
                ))
            );
        }
    }

    /// The transfer gap on top-1 accuracy, per family.
    pub(super) fn transfer_reading(&self, out: &mut String) {
        for t in self
            .transfer
            .iter()
            .filter(|t| t.metric == Metric::Accuracy.name())
        {
            let g = &t.gap;
            let _ = writeln!(
                out,
                "- {}: the transfer gap (zero-shot − in-domain top-1) is {}: {}.",
                t.family,
                fmt_signed(g),
                verdict(g, "zero-shot", "in-domain")
            );
        }
    }

    /// Where a predictor's top choice is the ego's own front gap (node 0) far more often
    /// than that gap is the true DIA, the reading says so: such a model treats the scene
    /// as "keep following", which is wrong where vehicles must merge or change lanes.
    pub(super) fn own_gap_reading(&self, out: &mut String) {
        // The prior picks the own gap by construction wherever it is the likeliest
        // position: saying so for it would be noise.
        for r in self.results.iter().filter(|r| {
            r.horizon == "all"
                && r.regulation != "all"
                && r.family != "all"
                && r.family != "macro"
                && r.predictor != PRIOR
        }) {
            let Some(g) = r.own_gap else { continue };
            if g.top1_share - g.truth_share >= 0.15 {
                // Where the own gap is never the answer, every insertion is a lane change
                // onto another path (ARCHITECTURE.md, "Decisions"): those frames are lost
                // to treating the scene as car-following.
                let why = if g.truth_share < 0.005 {
                    " — every insertion there is a lane change onto the target lane, so each of those frames treats the merge as car-following and is wrong"
                } else {
                    ""
                };
                let _ = writeln!(
                    out,
                    "- {} / {}: {} puts its top choice on the ego's own front gap in {:.0} % of interactive frames; that gap is the true DIA in {:.0} %{why}.",
                    r.family,
                    r.regulation,
                    r.predictor,
                    100.0 * g.top1_share,
                    100.0 * g.truth_share
                );
            }
        }
    }
}
