//! Per-frame scores and their additive sums.

use std::collections::BTreeMap;

use crate::metric::Metric;
use predict_api::{Gaussian3, mixture_log_density};
use serde::{Deserialize, Serialize};

/// Horizon-to-event bins (s): ≤1, 1–2, 2–3, 3–5, >5.
pub const HORIZON_BINS: [&str; 5] = ["0-1", "1-2", "2-3", "3-5", "5+"];

pub fn horizon_bin(y_t: f64) -> &'static str {
    match y_t {
        t if t <= 1.0 => HORIZON_BINS[0],
        t if t <= 2.0 => HORIZON_BINS[1],
        t if t <= 3.0 => HORIZON_BINS[2],
        t if t <= 5.0 => HORIZON_BINS[3],
        _ => HORIZON_BINS[4],
    }
}

/// What scoring one frame needs: the predictor's output and the ground truth.
#[derive(Debug, Clone)]
pub struct FrameInput<'a> {
    pub probs: &'a [f64],
    /// The true DIA's mixture over (y_s1, y_s2, y_t).
    pub mixture: &'a [Gaussian3],
    pub class: usize,
    pub y: [f64; 3],
}

/// ECE uses 15 equal-width confidence bins.
pub const ECE_BINS: usize = 15;

#[derive(Debug, Clone, PartialEq)]
pub struct FrameScore {
    /// Top-1 and top-2 accuracy of this frame under random tie-breaking (the fair tie
    /// rule, [`fair_top_k`]): 1 or 0 without ties, 1/k when the truth is one of k
    /// probabilities tied at the top.
    pub top1: f64,
    pub top2: f64,
    pub nll_class: f64,
    pub brier: f64,
    pub confidence: f64,
    /// Most likely mode of the true DIA's mixture minus the truth, (s1, s2, t).
    pub error: [f64; 3],
    pub nll_gmm: f64,
    /// Share of the three dimensions inside the mode's 50 % / 90 % marginal intervals.
    pub cover50: f64,
    pub cover90: f64,
    /// The top-1 DIA, the lowest index among ties (for flips and examples).
    pub top1_class: usize,
    /// The share of the top-1 choice that falls on node 0 under random tie-breaking:
    /// 1/k when node 0 is one of k nodes tied at the top.
    pub top1_own_gap: f64,
    /// The predictor gave a mixture for the true DIA (a Python predictor may give
    /// probabilities only: its mixture metrics are then not available, never 0).
    pub has_mixture: bool,
    /// The true DIA is node 0, the ego's own front gap (the reference DIA).
    pub truth_is_own_gap: bool,
}

/// NLL values are capped so one degenerate frame cannot dominate a mean.
const NLL_CAP: f64 = 50.0;

/// The expected top-`k` accuracy of `probs` for the true node `class` when ties are
/// broken at random: with `above` nodes strictly more probable than the truth and `tied`
/// nodes (the truth among them) exactly as probable, the truth is in the top `k` with
/// probability min(1, (k − above) / tied), and never when `above` ≥ k. A predictor that
/// returns equal probabilities is then credited 1/n per frame, not whenever node 0 is
/// right (README, "Reading the report": the tie rule).
pub fn fair_top_k(probs: &[f64], class: usize, k: usize) -> f64 {
    let Some(&p_true) = probs.get(class) else {
        return 0.0;
    };
    let above = probs.iter().filter(|&&p| p > p_true).count();
    let tied = probs.iter().filter(|&&p| p == p_true).count();
    if above >= k || tied == 0 {
        return 0.0;
    }
    ((k - above) as f64 / tied as f64).min(1.0)
}

/// The top-1 node (the lowest index among ties) and how many nodes share its probability.
pub fn top_choice(probs: &[f64]) -> (usize, usize) {
    let Some(best) =
        (0..probs.len()).max_by(|&a, &b| probs[a].total_cmp(&probs[b]).then(b.cmp(&a)))
    else {
        return (0, 0);
    };
    let tied = probs.iter().filter(|&&p| p == probs[best]).count();
    (best, tied)
}

impl FrameScore {
    pub fn of(input: &FrameInput<'_>) -> Self {
        let (top1_class, tied_at_top) = top_choice(input.probs);
        let own_gap_at_top = input
            .probs
            .first()
            .is_some_and(|&p0| input.probs.get(top1_class) == Some(&p0));
        let p_true = input.probs.get(input.class).copied().unwrap_or(0.0);
        let brier = input
            .probs
            .iter()
            .enumerate()
            .map(|(k, &q)| (q - if k == input.class { 1.0 } else { 0.0 }).powi(2))
            .sum();
        let mode = input
            .mixture
            .iter()
            .max_by(|a, b| a.weight.total_cmp(&b.weight));
        let (error, cover50, cover90) = match mode {
            Some(Gaussian3 { mean, cov, .. }) => {
                let error = [0, 1, 2].map(|d| mean[d] - input.y[d]);
                let inside = |z: f64| {
                    (0..3)
                        .filter(|&d| error[d].abs() <= z * cov[d][d].max(0.0).sqrt())
                        .count() as f64
                        / 3.0
                };
                (error, inside(0.674_49), inside(1.644_85))
            }
            None => ([f64::NAN; 3], 0.0, 0.0),
        };
        let log_p = mixture_log_density(input.mixture, input.y);
        Self {
            top1: fair_top_k(input.probs, input.class, 1),
            top2: fair_top_k(input.probs, input.class, 2),
            nll_class: (-p_true.max(1e-12).ln()).min(NLL_CAP),
            brier,
            confidence: input.probs.get(top1_class).copied().unwrap_or(0.0),
            error,
            nll_gmm: (-log_p).min(NLL_CAP),
            cover50,
            cover90,
            top1_class,
            top1_own_gap: if own_gap_at_top {
                1.0 / tied_at_top as f64
            } else {
                0.0
            },
            has_mixture: !input.mixture.is_empty(),
            truth_is_own_gap: input.class == 0,
        }
    }
}

/// Additive sufficient statistics of a set of frames.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Sums {
    pub frames: u64,
    pub top1: f64,
    pub top2: f64,
    pub nll_class: f64,
    pub brier: f64,
    pub nll_gmm: f64,
    pub cover50: f64,
    pub cover90: f64,
    /// Σ e and Σ e² for (s1, s2, t).
    pub err: [f64; 3],
    pub err2: [f64; 3],
    /// Per confidence bin: (frames, Σ confidence, Σ correct).
    pub ece: Vec<(f64, f64, f64)>,
    /// Events with an anticipation time, and its sum (s).
    pub anticipation_events: f64,
    pub anticipation_s: f64,
    /// Consecutive frame pairs of an event, and how often the top-1 DIA changed.
    pub flip_pairs: f64,
    pub flips: f64,
    /// Frames whose top-1 DIA is node 0 (the ego's own front gap), and frames whose true
    /// DIA is (for the report's reading; absent from results written before).
    #[serde(default)]
    pub top1_own_gap: f64,
    #[serde(default)]
    pub truth_own_gap: f64,
    /// Frames scored with a mixture (the denominator of the mixture metrics); `None` in
    /// results written before it existed, when every frame had one.
    #[serde(default)]
    pub mixture_frames: Option<u64>,
}

impl Sums {
    pub fn add(&mut self, s: &FrameScore) {
        if self.ece.is_empty() {
            self.ece = vec![(0.0, 0.0, 0.0); ECE_BINS];
        }
        self.frames += 1;
        self.top1 += s.top1;
        self.top2 += s.top2;
        self.nll_class += s.nll_class;
        self.brier += s.brier;
        self.mixture_frames =
            Some(self.mixture_frames.unwrap_or(self.frames - 1) + u64::from(s.has_mixture));
        if s.has_mixture {
            self.nll_gmm += s.nll_gmm;
            self.cover50 += s.cover50;
            self.cover90 += s.cover90;
        }
        for d in 0..3 {
            if s.has_mixture && s.error[d].is_finite() {
                self.err[d] += s.error[d];
                self.err2[d] += s.error[d] * s.error[d];
            }
        }
        let bin = ((s.confidence * ECE_BINS as f64) as usize).min(ECE_BINS - 1);
        self.ece[bin].0 += 1.0;
        self.ece[bin].1 += s.confidence;
        // The reliability diagram counts a tied frame's accuracy by the same rule.
        self.ece[bin].2 += s.top1;
        self.top1_own_gap += s.top1_own_gap;
        self.truth_own_gap += f64::from(u8::from(s.truth_is_own_gap));
    }

    pub fn merge(&mut self, other: &Sums) {
        if self.ece.is_empty() {
            self.ece = vec![(0.0, 0.0, 0.0); ECE_BINS];
        }
        self.mixture_frames = Some(self.mixture_count() + other.mixture_count());
        self.frames += other.frames;
        self.top1 += other.top1;
        self.top2 += other.top2;
        self.nll_class += other.nll_class;
        self.brier += other.brier;
        self.nll_gmm += other.nll_gmm;
        self.cover50 += other.cover50;
        self.cover90 += other.cover90;
        for d in 0..3 {
            self.err[d] += other.err[d];
            self.err2[d] += other.err2[d];
        }
        for (a, b) in self.ece.iter_mut().zip(other.ece.iter()) {
            a.0 += b.0;
            a.1 += b.1;
            a.2 += b.2;
        }
        self.anticipation_events += other.anticipation_events;
        self.anticipation_s += other.anticipation_s;
        self.flip_pairs += other.flip_pairs;
        self.flips += other.flips;
        self.top1_own_gap += other.top1_own_gap;
        self.truth_own_gap += other.truth_own_gap;
    }

    /// Adds one event's frames in time order: (top-1 correct, top-1 DIA id, frame time),
    /// with the event time. Anticipation = time before the event from which the top-1
    /// stays correct (0 if the last frame is wrong); flips = top-1 DIA changes.
    pub fn add_event(&mut self, frames: &[(bool, String, f64)], event_time: f64) {
        if frames.is_empty() {
            return;
        }
        let mut from = None;
        for (k, f) in frames.iter().enumerate().rev() {
            if f.0 {
                from = Some(k);
            } else {
                break;
            }
        }
        self.anticipation_events += 1.0;
        self.anticipation_s += from.map_or(0.0, |k| event_time - frames[k].2);
        for w in frames.windows(2) {
            self.flip_pairs += 1.0;
            self.flips += f64::from(u8::from(w[0].1 != w[1].1));
        }
    }

    /// Frames scored with a mixture.
    pub fn mixture_count(&self) -> u64 {
        self.mixture_frames.unwrap_or(self.frames)
    }

    /// The metric's value, NaN when it is undefined here (no frames, no events, no
    /// mixtures for a mixture metric: "n/a" in report.md, null in report.json). The
    /// all-frames accuracy is the accuracy of a cell built over every frame.
    pub fn metric(&self, metric: Metric) -> f64 {
        let n = self.frames as f64;
        let mean = |x: f64| if n > 0.0 { x / n } else { f64::NAN };
        let m = self.mixture_count() as f64;
        let mixture_mean = |x: f64| if m > 0.0 { x / m } else { f64::NAN };
        let rmse = |d: usize| mixture_mean(self.err2[d]).sqrt();
        // (`max` would turn NaN into 0: no mixture must stay undefined.)
        let std = |d: usize| {
            let var = mixture_mean(self.err2[d]) - mixture_mean(self.err[d]).powi(2);
            if var.is_nan() {
                var
            } else {
                var.max(0.0).sqrt()
            }
        };
        match metric {
            Metric::Accuracy | Metric::AccuracyAllFrames => mean(self.top1),
            Metric::Top2Accuracy => mean(self.top2),
            Metric::NllClass => mean(self.nll_class),
            Metric::Brier => mean(self.brier),
            Metric::Ece => {
                if n == 0.0 {
                    return f64::NAN;
                }
                self.ece
                    .iter()
                    .filter(|b| b.0 > 0.0)
                    .map(|(c, conf, ok)| (c / n) * (conf / c - ok / c).abs())
                    .sum()
            }
            Metric::RmseS1 => rmse(0),
            Metric::RmseS2 => rmse(1),
            Metric::RmseT => rmse(2),
            Metric::StdS1 => std(0),
            Metric::StdS2 => std(1),
            Metric::StdT => std(2),
            Metric::NllGmm => mixture_mean(self.nll_gmm),
            Metric::Coverage50 => mixture_mean(self.cover50),
            Metric::Coverage90 => mixture_mean(self.cover90),
            Metric::AnticipationS => {
                if self.anticipation_events > 0.0 {
                    self.anticipation_s / self.anticipation_events
                } else {
                    f64::NAN
                }
            }
            Metric::FlipRate => {
                if self.flip_pairs > 0.0 {
                    self.flips / self.flip_pairs
                } else {
                    f64::NAN
                }
            }
            // A skill needs the prior's frames too: [`Sums::skill_over`].
            Metric::SkillAccuracy | Metric::BrierSkill | Metric::SkillNll => f64::NAN,
        }
    }

    /// A skill score of these frames over the prior's answers on the same frames
    /// (forecast verification): the accuracy gain, the Brier skill score 1 − B / B_prior,
    /// or the NLL gain NLL_prior − NLL. Zero means no better than the prior; NaN for a
    /// metric that is not a skill, or where either side is undefined.
    pub fn skill_over(&self, prior: &Sums, metric: Metric) -> f64 {
        match metric {
            Metric::SkillAccuracy => self.metric(Metric::Accuracy) - prior.metric(Metric::Accuracy),
            Metric::BrierSkill => 1.0 - self.metric(Metric::Brier) / prior.metric(Metric::Brier),
            Metric::SkillNll => prior.metric(Metric::NllClass) - self.metric(Metric::NllClass),
            _ => f64::NAN,
        }
    }
}

/// A cell of a run's results.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct Cell {
    pub predictor: String,
    pub regulation: String,
    pub horizon: String,
    /// Frames with two or more candidate DIAs.
    pub interactive: bool,
}

/// Everything one scenario run contributes to a report (one file per run).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RunResult {
    pub scene: String,
    /// The report's family label (the suite set's name).
    pub family: String,
    pub regulation: String,
    pub cells: Vec<(Cell, Sums)>,
    pub events: u64,
    pub frames: u64,
    pub dropped_frames: u64,
    pub collisions: u64,
    pub teleports: u64,
    /// Seconds spent per stage, and per-step wall times (ms) summarised.
    pub timing: BTreeMap<String, f64>,
    /// A few insertion events with the first predictor's per-frame probabilities and the
    /// attention of each predictor that has it (for the plots; not aggregated).
    #[serde(default)]
    pub examples: Vec<ExampleEvent>,
    /// The seed the scene's layout and demand were drawn from (generated scenes): runs of
    /// one family with equal seeds differ only in regulation, and pair up in the report's
    /// regulation effect.
    #[serde(default)]
    pub layout_seed: Option<u64>,
    /// A domain-shift reference run (a train set's scene, run without predictors): its
    /// inputs are compared with the test families', nothing of it is scored.
    #[serde(default)]
    pub reference: bool,
    /// A bounded sample of the inputs the predictors saw (`arena::InputSampler`).
    #[serde(default)]
    pub inputs: Vec<InputRow>,
    /// What produced this result; `None` in results written before it was recorded
    /// (`bench --resume` recomputes those).
    #[serde(default)]
    pub provenance: Option<RunProvenance>,
    /// The run ended early on a deadlock: vehicles remained and none advanced for the
    /// standstill limit (`sim_api::standstill`), so it stopped instead of stepping to the
    /// time cap. Its scores cover the run up to `at_s`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub deadlock: Option<Deadlock>,
    /// What report.html's drill-down draws of this run (a few events, bounded). Read
    /// leniently: it is only drawn, so a result file of an older layout loses its
    /// drill-down, not its scores.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "crate::drill::lenient"
    )]
    pub drill: Option<crate::drill::Drill>,
}

/// Where a run deadlocked (`RunResult::deadlock`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Deadlock {
    /// Simulation time the deadlock was detected, and the run ended, s.
    pub at_s: f64,
    /// Vehicles standing in the network then.
    pub vehicles: u64,
    /// How long none of them had advanced, s (the standstill began at `at_s - still_s`).
    pub still_s: f64,
}

/// What produced a run result: `bench --resume` recomputes a run whose record differs
/// from what the invocation would run, and `diabench report --runs` refuses parts whose
/// records differ, naming the difference.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunProvenance {
    /// The predictors in order: each label and the content digest of what defines it
    /// (a model folder, a Python file and its keyword arguments, or a built-in's name).
    pub predictors: Vec<(String, String)>,
    /// The extraction settings.
    pub extraction: serde_json::Value,
    /// Simulated seconds asked for (`--end`).
    pub end_s: f64,
    /// The `diabench` version and the content digest of the binary that ran it.
    pub diabench: String,
    pub binary: String,
}

impl RunProvenance {
    /// The first field in which `self` and `other` differ, as (what, this, other), or
    /// `None` when they are the same.
    pub fn difference(&self, other: &RunProvenance) -> Option<(&'static str, String, String)> {
        let labels = |p: &RunProvenance| {
            p.predictors
                .iter()
                .map(|(label, _)| label.as_str())
                .collect::<Vec<_>>()
                .join(",")
        };
        let shown = |p: &RunProvenance| {
            p.predictors
                .iter()
                .map(|(label, digest)| format!("{label} {digest}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        if labels(self) != labels(other) {
            return Some(("predictors", labels(self), labels(other)));
        }
        if self.predictors != other.predictors {
            return Some(("predictors' models or files", shown(self), shown(other)));
        }
        if self.extraction != other.extraction {
            return Some((
                "extraction settings",
                self.extraction.to_string(),
                other.extraction.to_string(),
            ));
        }
        if self.end_s.to_bits() != other.end_s.to_bits() {
            return Some((
                "simulated seconds (--end)",
                self.end_s.to_string(),
                other.end_s.to_string(),
            ));
        }
        if self.diabench != other.diabench || self.binary != other.binary {
            return Some((
                "diabench binary",
                format!("{} {}", self.diabench, self.binary),
                format!("{} {}", other.diabench, other.binary),
            ));
        }
        None
    }
}

impl RunResult {
    /// A run of `family` with nothing in it yet (tests fill what they need).
    #[cfg(test)]
    pub(crate) fn empty(scene: &str, family: &str, regulation: &str) -> Self {
        Self {
            scene: scene.into(),
            family: family.into(),
            regulation: regulation.into(),
            cells: Vec::new(),
            events: 0,
            frames: 0,
            dropped_frames: 0,
            collisions: 0,
            teleports: 0,
            timing: BTreeMap::new(),
            examples: Vec::new(),
            layout_seed: None,
            reference: false,
            inputs: Vec::new(),
            provenance: None,
            deadlock: None,
            drill: None,
        }
    }
}

/// One node of a sampled frame in both representations the domain-shift measure
/// compares: the Table I features at the current step, and the DIA's boundaries as
/// positions and velocities relative to the ego in the map's x, y.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InputRow {
    pub generic: Vec<f32>,
    pub cartesian: Vec<f32>,
}

/// One insertion event as the first predictor saw it, frame by frame, with the attention
/// of every predictor that has attention at one frame of it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExampleEvent {
    /// The predictor whose probabilities `frames` holds (the run's first).
    pub predictor: String,
    pub vehicle: String,
    pub event_time: f64,
    /// Label of the DIA the vehicle inserted into.
    pub inserted: String,
    /// Per frame (time order): time and (DIA label, probability) for each candidate.
    pub frames: Vec<(f64, Vec<(String, f64)>)>,
    /// The attention coefficients α_jk at one frame (the same frame for all), one map per
    /// predictor that has them, in the run's predictor order, at most
    /// [`ATTENTION_MAPS`]. Results written before this was a list hold the first
    /// predictor's map or `null`; they read as a list of one or none.
    #[serde(default, deserialize_with = "one_or_many")]
    pub attention: Vec<AttentionMap>,
}

/// The most attention maps an example keeps (one per predictor that has attention).
pub const ATTENTION_MAPS: usize = 6;

/// α_jk of one frame: rows j attend over columns k, in `labels` order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AttentionMap {
    /// Whose attention this is; empty in results written before it was recorded (then
    /// it is the example's `predictor`).
    #[serde(default)]
    pub predictor: String,
    pub time: f64,
    pub labels: Vec<String>,
    pub alpha: Vec<Vec<f64>>,
}

impl ExampleEvent {
    /// The predictor a map of this example belongs to.
    pub fn attention_of<'a>(&'a self, map: &'a AttentionMap) -> &'a str {
        if map.predictor.is_empty() {
            &self.predictor
        } else {
            &map.predictor
        }
    }
}

/// `attention` as written now (a list) or before (one map or `null`).
fn one_or_many<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Vec<AttentionMap>, D::Error> {
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Shape {
        Many(Vec<AttentionMap>),
        One(AttentionMap),
    }
    Ok(match Option::<Shape>::deserialize(d)? {
        None => Vec::new(),
        Some(Shape::Many(maps)) => maps,
        Some(Shape::One(map)) => vec![map],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit() -> [[f64; 3]; 3] {
        [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    }

    #[test]
    fn a_frame_score_has_known_values() {
        let mix = [Gaussian3 {
            weight: 1.0,
            mean: [1.0, 2.0, 3.0],
            cov: unit(),
        }];
        let s = FrameScore::of(&FrameInput {
            probs: &[0.2, 0.5, 0.3],
            mixture: &mix,
            class: 2,
            y: [1.0, 2.5, 3.0],
        });
        assert_eq!((s.top1, s.top2), (0.0, 1.0));
        assert!((s.nll_class + 0.3f64.ln()).abs() < 1e-12);
        assert!((s.brier - (0.04 + 0.25 + 0.49)).abs() < 1e-12);
        assert_eq!(s.error, [0.0, -0.5, 0.0]);
        assert!((s.cover50 - 1.0).abs() < 1e-12, "0.5 < 0.674 σ");
        let expected = 0.5 * 0.25 + 1.5 * (2.0 * std::f64::consts::PI).ln();
        assert!((s.nll_gmm - expected).abs() < 1e-12);
    }

    #[test]
    fn without_mixtures_the_mixture_metrics_are_undefined_not_zero() {
        let mix = [Gaussian3 {
            weight: 1.0,
            mean: [0.0; 3],
            cov: unit(),
        }];
        let mut none = Sums::default();
        let mut some = Sums::default();
        for (sums, mixture) in [(&mut none, &[][..]), (&mut some, &mix[..])] {
            sums.add(&FrameScore::of(&FrameInput {
                probs: &[0.6, 0.4],
                mixture,
                class: 0,
                y: [1.0, 0.0, 0.0],
            }));
        }
        for m in [
            Metric::NllGmm,
            Metric::RmseS1,
            Metric::Coverage50,
            Metric::StdT,
        ] {
            assert!(none.metric(m).is_nan(), "{m}");
            assert!(some.metric(m).is_finite(), "{m}");
        }
        assert_eq!(none.metric(Metric::Accuracy), 1.0);
        // Merged, the mixture metrics average over the frames that had one.
        let mut both = none.clone();
        both.merge(&some);
        assert_eq!(both.frames, 2);
        assert_eq!(both.mixture_count(), 1);
        assert_eq!(both.metric(Metric::RmseS1), some.metric(Metric::RmseS1));
        // Results written before the count existed: every frame had a mixture.
        let mut legacy = some.clone();
        legacy.mixture_frames = None;
        assert_eq!(legacy.metric(Metric::NllGmm), some.metric(Metric::NllGmm));
    }

    #[test]
    fn sums_give_accuracy_rmse_ece_anticipation_and_flips() {
        let mix = [Gaussian3 {
            weight: 1.0,
            mean: [0.0; 3],
            cov: unit(),
        }];
        let mut sums = Sums::default();
        for (probs, class, y) in [([0.9, 0.1], 0, 1.0), ([0.6, 0.4], 1, -1.0)] {
            sums.add(&FrameScore::of(&FrameInput {
                probs: &probs,
                mixture: &mix,
                class,
                y: [y, 0.0, 0.0],
            }));
        }
        assert_eq!(sums.metric(Metric::Accuracy), 0.5);
        assert_eq!(sums.metric(Metric::RmseS1), 1.0);
        assert_eq!(sums.metric(Metric::StdS1), 1.0);
        // Bins: 0.9 (correct) and 0.6 (wrong): ECE = ½·|0.9 − 1| + ½·|0.6 − 0| = 0.35.
        assert!((sums.metric(Metric::Ece) - 0.35).abs() < 1e-12);
        sums.add_event(
            &[
                (false, "a".into(), 1.0),
                (true, "b".into(), 2.0),
                (true, "b".into(), 3.0),
            ],
            4.0,
        );
        assert_eq!(sums.metric(Metric::AnticipationS), 2.0);
        assert_eq!(sums.metric(Metric::FlipRate), 0.5);
        assert!(Sums::default().metric(Metric::Accuracy).is_nan());
    }

    fn scored(probs: &[f64], class: usize) -> FrameScore {
        FrameScore::of(&FrameInput {
            probs,
            mixture: &[],
            class,
            y: [0.0; 3],
        })
    }

    #[test]
    fn a_tie_between_node_0_and_the_truth_scores_one_half() {
        let s = scored(&[0.4, 0.4, 0.2], 1);
        assert_eq!((s.top1, s.top2), (0.5, 1.0));
        assert_eq!(s.top1_own_gap, 0.5);
        // The same tie credits node 0 no more than the other.
        assert_eq!(scored(&[0.4, 0.4, 0.2], 0).top1, 0.5);
        // Three tied for two top-2 places: 2/3 each; one above and two tied: 1/2.
        assert_eq!(scored(&[0.3, 0.3, 0.3, 0.1], 2).top2, 2.0 / 3.0);
        assert_eq!(scored(&[0.5, 0.2, 0.2, 0.1], 2).top2, 0.5);
        assert_eq!(scored(&[0.5, 0.2, 0.2, 0.1], 3).top2, 0.0);
        // Without ties the rule is plain top-k.
        assert_eq!(scored(&[0.1, 0.6, 0.3], 1).top1, 1.0);
        assert_eq!(scored(&[0.1, 0.6, 0.3], 2).top1, 0.0);
        assert_eq!(scored(&[0.1, 0.6, 0.3], 2).top2, 1.0);
    }

    #[test]
    fn a_uniform_predictors_accuracy_is_the_mean_of_one_over_n() {
        let mut sums = Sums::default();
        let mut expected = 0.0;
        let sizes = [2usize, 3, 5, 2, 7, 4];
        for (i, &n) in sizes.iter().enumerate() {
            let probs = vec![1.0 / n as f64; n];
            sums.add(&scored(&probs, i % n));
            expected += 1.0 / n as f64;
        }
        assert_eq!(sums.metric(Metric::Accuracy), expected / sizes.len() as f64);
        // Its reliability bins count the same fractional accuracy (summed bin by bin).
        let correct: f64 = sums.ece.iter().map(|b| b.2).sum();
        assert!(
            (correct - sums.top1).abs() < 1e-12,
            "{correct} against {}",
            sums.top1
        );
    }

    /// Results written when an example held one attention map (or `null`) still read,
    /// and a list of maps written now reads back as it was.
    #[test]
    fn an_examples_attention_reads_as_one_map_none_or_a_list() {
        let base = r#""predictor":"sgn","vehicle":"v","event_time":3.0,"inserted":"a","frames":[]"#;
        let map = r#"{"time":1.0,"labels":["a"],"alpha":[[1.0]]}"#;
        let read = |tail: &str| -> ExampleEvent {
            serde_json::from_str(&format!("{{{base}{tail}}}")).expect("example")
        };
        assert!(read("").attention.is_empty());
        assert!(read(r#","attention":null"#).attention.is_empty());
        let old = read(&format!(r#","attention":{map}"#));
        assert_eq!(old.attention.len(), 1);
        assert_eq!(old.attention_of(&old.attention[0]), "sgn");
        let mut now = old.clone();
        now.attention.push(AttentionMap {
            predictor: "sgn-in-domain".into(),
            ..old.attention[0].clone()
        });
        let text = serde_json::to_string(&now).expect("json");
        let back: ExampleEvent = serde_json::from_str(&text).expect("back");
        assert_eq!(back, now);
        assert_eq!(back.attention_of(&back.attention[1]), "sgn-in-domain");
    }
}
