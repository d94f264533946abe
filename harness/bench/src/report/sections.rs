//! The tables of report.md, one method per section.

use std::collections::BTreeSet;
use std::fmt::Write;

use super::render::{fmt, fmt_signed};
use super::{PRIOR, RegulationEffect, Report, Row};
use crate::metric::Metric;

impl Report {
    fn row(&self, predictor: &str, family: &str, regulation: &str, horizon: &str) -> Option<&Row> {
        self.results.iter().find(|r| {
            r.predictor == predictor
                && r.family == family
                && r.regulation == regulation
                && r.horizon == horizon
        })
    }

    /// The first table: per family, each predictor's skill over the prior (accuracy
    /// gain, Brier skill score, NLL gain) with paired intervals.
    pub(super) fn skill_markdown(
        &self,
        out: &mut String,
        predictors: &[String],
        families: &[String],
    ) {
        let _ = writeln!(out, "## Skill over the prior by family\n");
        if !predictors.iter().any(|p| p == PRIOR) {
            let _ = writeln!(
                out,
                "No `{PRIOR}` was scored, so there is no skill to show: add `{PRIOR}` to `--predictors`.\n"
            );
            return;
        }
        let _ = writeln!(
            out,
            "`{PRIOR}` knows only how often the inserted DIA sits at each position of a graph of each size, counted on the zero-shot model's training samples; a predictor that does not beat it has learnt nothing from the scene. Skill: accuracy gain (accuracy − the prior's), Brier skill score (1 − Brier / the prior's Brier) and NLL gain (the prior's class NLL − this one, nats per frame); 0 is the prior's level, higher is better, and an interval above 0 beats the prior. Intervals are paired: both predictors on the same resampled runs.\n"
        );
        let _ = writeln!(
            out,
            "| family | predictor | runs | frames | accuracy | accuracy gain | Brier skill | NLL gain |"
        );
        let _ = writeln!(out, "|---|---|---|---|---|---|---|---|");
        for family in families.iter().map(String::as_str).chain(["all", "macro"]) {
            for p in predictors {
                let Some(r) = self.row(p, family, "all", "all") else {
                    continue;
                };
                let signed = |m: Metric| r.metrics.get(m.name()).map_or("n/a".into(), fmt_signed);
                let _ = writeln!(
                    out,
                    "| {family} | {p} | {} | {} | {} | {} | {} | {} |",
                    r.counts.runs,
                    r.counts.frames,
                    fmt(r.metrics.get(Metric::Accuracy.name())),
                    signed(Metric::SkillAccuracy),
                    signed(Metric::BrierSkill),
                    signed(Metric::SkillNll)
                );
            }
        }
    }

    /// The main table: every metric per family and predictor, over all regulations and
    /// horizons.
    pub(super) fn results_markdown(
        &self,
        out: &mut String,
        predictors: &[String],
        families: &[String],
    ) {
        let _ = writeln!(out, "\n## Zero-shot results by family\n");
        let _ = writeln!(
            out,
            "| family | predictor | runs | events | frames | accuracy | top-2 | NLL class | Brier | ECE | RMSE t (s) | NLL mixture | anticipation (s) | flip rate |"
        );
        let _ = writeln!(
            out,
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
        );
        for family in families.iter().map(String::as_str).chain(["all", "macro"]) {
            for p in predictors {
                if let Some(r) = self.row(p, family, "all", "all") {
                    let m = |k: Metric| fmt(r.metrics.get(k.name()));
                    let _ = writeln!(
                        out,
                        "| {family} | {p} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                        r.counts.runs,
                        r.counts.events,
                        r.counts.frames,
                        m(Metric::Accuracy),
                        m(Metric::Top2Accuracy),
                        m(Metric::NllClass),
                        m(Metric::Brier),
                        m(Metric::Ece),
                        m(Metric::RmseT),
                        m(Metric::NllGmm),
                        m(Metric::AnticipationS),
                        m(Metric::FlipRate)
                    );
                }
            }
        }
    }

    /// The domain-shift table: MMD² from the training family in both representations,
    /// beside the transfer gap, and their rank correlation.
    pub(super) fn domain_shift_markdown(&self, out: &mut String) {
        let Some(shift) = &self.domain_shift else {
            return;
        };
        let _ = writeln!(
            out,
            "\n## Domain shift from the training family ({})\n",
            shift.reference.join(", ")
        );
        let _ = writeln!(
            out,
            "MMD² (unbiased, RBF kernel, median-heuristic bandwidth on the pooled standardised sample) between the training family's sampled nodes and each test family's, in the SGN's generic features (Table I) and in plain Cartesian coordinates of the same DIAs (boundary positions and velocities relative to the ego in x, y); brackets: bootstrap 95 % interval, p: permutation test ({} permutations). The paper argues the generic representation makes domains look alike: its MMD² should be the smaller.\n",
            crate::domain::PERMUTATIONS
        );
        let _ = writeln!(
            out,
            "| family | nodes (train / test) | MMD² generic | MMD² Cartesian | transfer gap (top-1) |"
        );
        let _ = writeln!(out, "|---|---|---|---|---|");
        let mmd = |m: &Option<crate::shift::MmdResult>| {
            m.map_or("n/a".into(), |m| {
                format!(
                    "{:.4} [{:.4}, {:.4}] (p {:.3})",
                    m.mmd2, m.ci_low, m.ci_high, m.p_value
                )
            })
        };
        for f in &shift.families {
            let _ = writeln!(
                out,
                "| {} | {} / {} | {} | {} | {} |",
                f.family,
                f.rows[0],
                f.rows[1],
                mmd(&f.generic),
                mmd(&f.cartesian),
                f.transfer_gap.map_or("n/a".into(), |g| format!("{g:+.3}"))
            );
        }
        let compared: Vec<(f64, f64)> = shift
            .families
            .iter()
            .filter_map(|f| Some((f.generic?.mmd2, f.cartesian?.mmd2)))
            .collect();
        let smaller = compared.iter().filter(|(g, c)| g < c).count();
        let _ = writeln!(
            out,
            "\nHere the generic MMD² is the smaller in {smaller} of {} families (MMD² is not comparable across representations in absolute terms — each is computed in its own standardised space — so this reads as a ranking, not a ratio).",
            compared.len()
        );
        let rho = |name: &str| {
            shift
                .rank_correlation
                .get(name)
                .copied()
                .flatten()
                .map_or("n/a (fewer than 3 families with a gap)".into(), |r| {
                    format!("{r:+.2}")
                })
        };
        let _ = writeln!(
            out,
            "\nSpearman's ρ between shift and transfer gap across {} families: generic {}, Cartesian {} — with so few families a rank correlation is a hint, not a test (a gap more negative with more shift gives ρ < 0).",
            shift.families.len(),
            rho("generic"),
            rho("cartesian")
        );
    }

    /// The paired regulation effect: each regulation minus the family's first, on the
    /// same layouts and demand.
    pub(super) fn regulation_effect_markdown(&self, out: &mut String) {
        if self.regulation_effects.is_empty() {
            return;
        }
        let _ = writeln!(
            out,
            "\n## Regulation effect (paired: the same layouts and demand, only the rule swapped)\n"
        );
        let _ = writeln!(
            out,
            "Each regulation minus the family's first, over scene pairs that share their layout and demand (paired run bootstrap over the pairs; positive Δ accuracy = better under that regulation, positive Δ NLL = worse).\n"
        );
        let _ = writeln!(
            out,
            "| family | predictor | regulation − first | pairs | Δ accuracy | Δ NLL class |"
        );
        let _ = writeln!(out, "|---|---|---|---|---|---|");
        let find = |e: &RegulationEffect, metric: Metric| {
            self.regulation_effects.iter().find(|x| {
                x.family == e.family
                    && x.predictor == e.predictor
                    && x.regulation == e.regulation
                    && x.metric == metric.name()
            })
        };
        for e in self
            .regulation_effects
            .iter()
            .filter(|e| e.metric == Metric::Accuracy.name())
        {
            let cell = |m: Metric| find(e, m).map_or("n/a".into(), |x| fmt_signed(&x.difference));
            let _ = writeln!(
                out,
                "| {} | {} | {} − {} | {} | {} | {} |",
                e.family,
                e.predictor,
                e.regulation,
                e.against,
                e.pairs,
                cell(Metric::Accuracy),
                cell(Metric::NllClass)
            );
        }
    }

    /// The transfer table (paper Table tab:transfer): zero-shot vs in-domain per family.
    pub(super) fn transfer_markdown(&self, out: &mut String) {
        if self.transfer.is_empty() {
            return;
        }
        let _ = writeln!(
            out,
            "\n## Transfer: zero-shot vs in-domain (conventional) training\n"
        );
        let _ = writeln!(
            out,
            "The in-domain model is the same SGN, trained with the same recipe on this family's own training set; the gap is zero-shot − in-domain on the same runs (paired run bootstrap)."
        );
        let samples = &self.config["models"]["training_samples"];
        if !samples.is_null() {
            let _ = writeln!(
                out,
                "Training samples — zero-shot: {}; in-domain: {}.",
                samples["zero_shot"], samples["in_domain"]
            );
        }
        let _ = writeln!(out);
        let _ = writeln!(out, "| family | metric | zero-shot | in-domain | gap |");
        let _ = writeln!(out, "|---|---|---|---|---|");
        for t in &self.transfer {
            let _ = writeln!(
                out,
                "| {} | {} | {} | {} | {} |",
                t.family,
                t.metric,
                fmt(Some(&t.zero_shot)),
                fmt(Some(&t.in_domain)),
                fmt(Some(&t.gap))
            );
        }
    }

    /// The stress table: per family and regulation, each predictor's accuracy gain over
    /// the prior (with the prior's own accuracy), or plain accuracy without a prior.
    pub(super) fn stress_markdown(
        &self,
        out: &mut String,
        predictors: &[String],
        families: &[String],
    ) {
        let has_prior = predictors.iter().any(|p| p == PRIOR);
        let shown: Vec<&String> = predictors
            .iter()
            .filter(|p| !has_prior || p.as_str() != PRIOR)
            .collect();
        if has_prior {
            let _ = writeln!(
                out,
                "\n## Regulation stress table (top-1 accuracy gain over the prior)\n"
            );
            let _ = writeln!(
                out,
                "Each cell is accuracy − the prior's accuracy on the same frames, with a paired run-bootstrap interval; an interval above zero beats the prior.\n"
            );
        } else {
            let _ = writeln!(out, "\n## Regulation stress table (accuracy)\n");
        }
        let names: Vec<&str> = shown.iter().map(|p| p.as_str()).collect();
        let prior_column = if has_prior { "prior accuracy | " } else { "" };
        let _ = writeln!(
            out,
            "| family | regulation | {prior_column}{} |",
            names.join(" | ")
        );
        let columns = names.len() + usize::from(has_prior);
        let _ = writeln!(out, "|---|---|{}", "---|".repeat(columns));
        let shown_metric = if has_prior {
            Metric::SkillAccuracy
        } else {
            Metric::Accuracy
        };
        for family in families {
            let regs: BTreeSet<&str> = self
                .results
                .iter()
                .filter(|r| &r.family == family && r.regulation != "all")
                .map(|r| r.regulation.as_str())
                .collect();
            for reg in regs {
                let mut cells: Vec<String> = Vec::new();
                if has_prior {
                    cells.push(fmt(self
                        .row(PRIOR, family, reg, "all")
                        .and_then(|r| r.metrics.get(Metric::Accuracy.name()))));
                }
                cells.extend(shown.iter().map(|p| {
                    let value = self
                        .row(p, family, reg, "all")
                        .and_then(|r| r.metrics.get(shown_metric.name()));
                    if has_prior {
                        value.map_or("n/a".into(), fmt_signed)
                    } else {
                        fmt(value)
                    }
                }));
                let _ = writeln!(out, "| {family} | {reg} | {} |", cells.join(" | "));
            }
        }
    }

    /// Accuracy by the time left to the event.
    pub(super) fn horizon_markdown(
        &self,
        out: &mut String,
        predictors: &[String],
        families: &[String],
    ) {
        let _ = writeln!(out, "\n## Accuracy by horizon to the event\n");
        let _ = writeln!(
            out,
            "| family | predictor | {} |",
            crate::metrics::HORIZON_BINS
                .map(|h| format!("{h} s"))
                .join(" | ")
        );
        let _ = writeln!(
            out,
            "|---|---|{}",
            "---|".repeat(crate::metrics::HORIZON_BINS.len())
        );
        for family in families.iter().map(String::as_str).chain(["all"]) {
            for p in predictors {
                let cells: Vec<String> = crate::metrics::HORIZON_BINS
                    .iter()
                    .map(|h| {
                        self.row(p, family, "all", h)
                            .and_then(|r| r.metrics.get(Metric::Accuracy.name()))
                            .map_or("–".into(), |m| format!("{:.3}", m.value))
                    })
                    .collect();
                let _ = writeln!(out, "| {family} | {p} | {} |", cells.join(" | "));
            }
        }
    }

    /// The paired comparisons table.
    pub(super) fn comparisons_markdown(&self, out: &mut String) {
        if self.comparisons.is_empty() {
            return;
        }
        let reference = self.reference.as_deref().unwrap_or("—");
        let _ = writeln!(
            out,
            "\n## Paired comparisons (difference a − b, paired run bootstrap)\n"
        );
        let _ = writeln!(
            out,
            "The reference `{reference}` against every other predictor, then every other predictor against `{PRIOR}`.\n"
        );
        let _ = writeln!(
            out,
            "| family | metric | a | b | a − b | detectable at 80 % power |"
        );
        let _ = writeln!(out, "|---|---|---|---|---|---|");
        for c in &self.comparisons {
            let _ = writeln!(
                out,
                "| {} | {} | {} | {} | {} | {} |",
                c.family,
                c.metric,
                c.a,
                c.b,
                fmt(Some(&c.difference)),
                c.minimum_detectable
                    .map_or("—".to_owned(), |m| format!("±{m:.3}"))
            );
        }
    }

    /// The scenes without a result, each with the worker's error.
    pub(super) fn failed_markdown(&self, out: &mut String) {
        if self.failed_runs.is_empty() {
            return;
        }
        let _ = writeln!(out, "\n## Failed runs (excluded from every table)\n");
        let _ = writeln!(out, "| scene | reason |");
        let _ = writeln!(out, "|---|---|");
        for f in &self.failed_runs {
            let reason = f.reason.replace('|', "\\|").replace('\n', " ");
            let _ = writeln!(out, "| {} | {reason} |", f.scene);
        }
    }

    /// The runs that ended early on a deadlock.
    pub(super) fn deadlocked_markdown(&self, out: &mut String) {
        if self.deadlocked_runs.is_empty() {
            return;
        }
        let _ = writeln!(
            out,
            "\n## Runs that ended on a deadlock (scored up to then)\n"
        );
        let _ = writeln!(
            out,
            "| family | scene | ended at (s) | vehicles standing | still for (s) |"
        );
        let _ = writeln!(out, "|---|---|---|---|---|");
        for d in &self.deadlocked_runs {
            let _ = writeln!(
                out,
                "| {} | {} | {:.1} | {} | {:.1} |",
                d.family, d.scene, d.deadlock.at_s, d.deadlock.vehicles, d.deadlock.still_s
            );
        }
    }

    /// Every timing entry of the runs.
    pub(super) fn timing_markdown(&self, out: &mut String) {
        let _ = writeln!(out, "\n## Timing\n");
        let _ = writeln!(out, "| what | value |");
        let _ = writeln!(out, "|---|---|");
        for (k, v) in &self.timing {
            let _ = writeln!(out, "| {k} | {v:.3} |");
        }
    }
}
