//! The report's renderings: results.csv, and report.md as its sections in order; how a
//! value and its interval are written.

use std::fmt::Write;

use super::{MetricValue, RESAMPLES, Report};

/// A value with its interval; "n/a" where the metric is undefined (no frames, or a
/// mixture metric of a predictor that gives no mixtures).
/// "—" in place of the interval where the cell has too few runs for one.
pub(super) fn fmt(m: Option<&MetricValue>) -> String {
    match m {
        Some(MetricValue {
            value,
            ci: Some([lo, hi]),
        }) if value.is_finite() => format!("{value:.3} [{lo:.3}, {hi:.3}]"),
        Some(MetricValue { value, ci: None }) if value.is_finite() => format!("{value:.3} —"),
        _ => "n/a".into(),
    }
}

/// A signed difference with its interval, or "—" without one.
pub(super) fn fmt_signed(d: &MetricValue) -> String {
    if !d.value.is_finite() {
        return "n/a".into();
    }
    match d.ci {
        Some([lo, hi]) => format!("{:+.3} [{lo:+.3}, {hi:+.3}]", d.value),
        None => format!("{:+.3} —", d.value),
    }
}

/// Words for a paired difference a − b of a higher-is-better metric.
pub(super) fn verdict(d: &MetricValue, a: &str, b: &str) -> String {
    match d.ci {
        None => "too few runs for an interval".into(),
        Some([lo, _]) if lo > 0.0 => format!("{a} is better (the interval excludes zero)"),
        Some([_, hi]) if hi < 0.0 => format!("{b} is better (the interval excludes zero)"),
        Some(_) => "not distinguishable at this sample size (the interval contains zero)".into(),
    }
}

impl Report {
    /// The metrics people look at first (`diabench run --predictors` prints them), a row
    /// per predictor over the interactive frames (all regulations and horizons): top-1
    /// accuracy and its gain over the prior, the Brier skill score, class NLL, ECE, the
    /// time error. "n/a" where a metric has no value.
    pub fn main_metrics(&self) -> String {
        const COLUMNS: [(&str, &str); 6] = [
            ("accuracy", "top-1"),
            ("skill_accuracy", "top-1 − prior"),
            ("brier_skill", "Brier skill"),
            ("nll_class", "NLL"),
            ("ece", "ECE"),
            ("rmse_t", "RMSE t (s)"),
        ];
        let mut out = format!("{:<16}", "predictor");
        for (_, title) in COLUMNS {
            out.push_str(&format!(" {title:>14}"));
        }
        out.push('\n');
        for row in self
            .results
            .iter()
            .filter(|r| r.family == "all" && r.regulation == "all" && r.horizon == "all")
        {
            out.push_str(&format!("{:<16}", row.predictor));
            for (metric, _) in COLUMNS {
                let value = row
                    .metrics
                    .get(metric)
                    .map(|m| m.value)
                    .filter(|v| v.is_finite());
                match value {
                    Some(v) => out.push_str(&format!(" {v:>14.3}")),
                    None => out.push_str(&format!(" {:>14}", "n/a")),
                }
            }
            out.push('\n');
        }
        out
    }

    /// results.csv: one metric of one row a line, quoted where a field needs it (a
    /// predictor label or family name may hold a comma).
    pub fn to_csv(&self) -> Result<Vec<u8>, csv::Error> {
        let mut w = csv::Writer::from_writer(Vec::new());
        w.write_record([
            "predictor",
            "family",
            "regulation",
            "horizon",
            "runs",
            "events",
            "frames",
            "metric",
            "value",
            "ci_lo",
            "ci_hi",
        ])?;
        for r in &self.results {
            for (name, m) in &r.metrics {
                let c = &r.counts;
                w.write_record([
                    r.predictor.clone(),
                    r.family.clone(),
                    r.regulation.clone(),
                    r.horizon.clone(),
                    c.runs.to_string(),
                    c.events.to_string(),
                    c.frames.to_string(),
                    name.clone(),
                    m.value.to_string(),
                    m.ci.map_or(String::new(), |c| c[0].to_string()),
                    m.ci.map_or(String::new(), |c| c[1].to_string()),
                ])?;
            }
        }
        w.into_inner().map_err(|e| csv::Error::from(e.into_error()))
    }

    /// The human-readable report: tables like the paper's Table III and the transfer
    /// table, a per-regulation stress table, accuracy by horizon, and a short reading.
    pub fn markdown(&self) -> String {
        let mut out = String::new();
        let (predictors, families) = (self.predictors(), self.families());
        self.intro_markdown(&mut out);
        self.skill_markdown(&mut out, &predictors, &families);
        self.results_markdown(&mut out, &predictors, &families);
        self.transfer_markdown(&mut out);
        self.regulation_effect_markdown(&mut out);
        self.domain_shift_markdown(&mut out);
        self.stress_markdown(&mut out, &predictors, &families);
        self.horizon_markdown(&mut out, &predictors, &families);
        self.comparisons_markdown(&mut out);
        let _ = writeln!(out, "\n## Reading\n");
        self.prior_reading(&mut out, &families);
        self.comparisons_reading(&mut out);
        self.transfer_reading(&mut out);
        self.own_gap_reading(&mut out);
        self.failed_markdown(&mut out);
        self.deadlocked_markdown(&mut out);
        self.timing_markdown(&mut out);
        out
    }

    /// The rows' predictors, in their order.
    fn predictors(&self) -> Vec<String> {
        let mut seen = Vec::new();
        for r in &self.results {
            if !seen.contains(&r.predictor) {
                seen.push(r.predictor.clone());
            }
        }
        seen
    }

    /// The rows' families, in their order (`all` and `macro` left out).
    fn families(&self) -> Vec<String> {
        let mut seen = Vec::new();
        for r in &self.results {
            if r.family != "all" && r.family != "macro" && !seen.contains(&r.family) {
                seen.push(r.family.clone());
            }
        }
        seen
    }

    /// The title, the partial-run warning, and how to read the intervals.
    fn intro_markdown(&self, out: &mut String) {
        let _ = writeln!(
            out,
            "# diabench report — suite `{}` (seed {})\n",
            self.suite, self.seed
        );
        if self.stopped {
            let _ = writeln!(
                out,
                "**Partial: the run was stopped by a signal before every scene ran** (the scenes not run are listed under \"Failed runs\"; `bench --resume` completes it).\n"
            );
        }
        let _ = writeln!(
            out,
            "Values are over interactive frames (≥ 2 candidate DIAs) unless named otherwise; brackets are 95 % intervals from a seeded bootstrap over scenario runs ({RESAMPLES} resamples); \"—\" stands where a cell rests on fewer than {} runs, too few for an interval to mean anything (suite setting `[report] min_runs`; report.json has `ci: null` there and `check` does not gate such cells).\n",
            self.min_runs
        );
    }
}
