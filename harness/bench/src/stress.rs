//! A stress search's objectives (issue 30): how badly one predictor did on a point's
//! scenes, from the scores the loop computed on them. Every objective is "larger is
//! worse for the target", so that a search maximises it and a failure is a value at or
//! above a threshold. Computed on interactive frames (two or more candidate DIAs), over
//! every horizon bin: the frames where a prediction is a choice.

use std::str::FromStr;

use crate::Metric;
use crate::metrics::{RunResult, Sums};
use crate::report::PRIOR as PRIOR_LABEL;

/// What a search maximises.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Objective {
    /// 1 − the target's top-1 accuracy.
    ErrorRate,
    /// The target's mean negative log-likelihood of the true DIA (nats).
    Nll,
    /// The prior's accuracy minus the target's: minus the skill score over the prior
    /// (positive where the target is worse than the position prior).
    SkillOverPrior,
    /// The reference's accuracy minus the target's (positive where the target is worse
    /// than the reference: where a new model is worse than the old one).
    GapToReference,
}

impl Objective {
    pub const ALL: [Objective; 4] = [
        Objective::ErrorRate,
        Objective::Nll,
        Objective::SkillOverPrior,
        Objective::GapToReference,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Objective::ErrorRate => "error-rate",
            Objective::Nll => "nll",
            Objective::SkillOverPrior => "skill-over-prior",
            Objective::GapToReference => "gap-to-reference",
        }
    }

    /// What the value means, for reports.
    pub fn describe(self) -> &'static str {
        match self {
            Objective::ErrorRate => "1 − top-1 accuracy",
            Objective::Nll => "NLL of the true DIA (nats)",
            Objective::SkillOverPrior => "prior's accuracy − target's",
            Objective::GapToReference => "reference's accuracy − target's",
        }
    }

    /// The predictor the target is compared with, if any.
    pub fn baseline(self, reference: Option<&str>) -> Option<&str> {
        match self {
            Objective::SkillOverPrior => Some(PRIOR_LABEL),
            Objective::GapToReference => reference,
            Objective::ErrorRate | Objective::Nll => None,
        }
    }

    /// The objective over these runs' pooled frames; NaN when the target (or the
    /// baseline) scored no interactive frame there.
    pub fn of(self, runs: &[&RunResult], target: &str, reference: Option<&str>) -> f64 {
        let target_sums = interactive_sums(runs, target);
        let accuracy = |s: &Sums| s.metric(Metric::Accuracy);
        match self {
            Objective::ErrorRate => 1.0 - accuracy(&target_sums),
            Objective::Nll => target_sums.metric(Metric::NllClass),
            Objective::SkillOverPrior | Objective::GapToReference => {
                match self.baseline(reference) {
                    Some(base) => accuracy(&interactive_sums(runs, base)) - accuracy(&target_sums),
                    None => f64::NAN,
                }
            }
        }
    }
}

impl FromStr for Objective {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Objective::ALL
            .into_iter()
            .find(|o| o.name() == s)
            .ok_or_else(|| {
                let names: Vec<&str> = Objective::ALL.iter().map(|o| o.name()).collect();
                format!("unknown objective `{s}`: one of {}", names.join(", "))
            })
    }
}

/// A frame where the target put its highest probability on another DIA than the one the
/// vehicle inserted into: what `search.md` draws for its worst failures.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Mispredicted {
    pub scene: String,
    pub vehicle: String,
    pub time: f64,
    /// The DIA inserted into and the one chosen (events.jsonl's ids), with their
    /// probabilities.
    pub truth: String,
    pub truth_probability: f64,
    pub predicted: String,
    pub predicted_probability: f64,
    /// The SVG of the frame, relative to the search's OUT, once drawn.
    #[serde(default)]
    pub picture: Option<String>,
}

/// Among the runs' example events of `target` (`RunResult::examples`), the frame whose
/// true DIA got the lowest probability while another DIA had the highest (the earliest
/// of equals); None when every example frame was right.
pub fn mispredicted(runs: &[&RunResult], target: &str) -> Option<Mispredicted> {
    let mut worst: Option<Mispredicted> = None;
    for run in runs {
        for event in run.examples.iter().filter(|e| e.predictor == target) {
            for (time, probs) in &event.frames {
                let Some((chosen, p)) = probs.iter().max_by(|a, b| a.1.total_cmp(&b.1)) else {
                    continue;
                };
                if *chosen == event.inserted {
                    continue;
                }
                let truth_p = probs
                    .iter()
                    .find(|(label, _)| *label == event.inserted)
                    .map_or(0.0, |(_, q)| *q);
                if worst.as_ref().is_none_or(|w| truth_p < w.truth_probability) {
                    worst = Some(Mispredicted {
                        scene: run.scene.clone(),
                        vehicle: event.vehicle.clone(),
                        time: *time,
                        truth: event.inserted.clone(),
                        truth_probability: truth_p,
                        predicted: chosen.clone(),
                        predicted_probability: *p,
                        picture: None,
                    });
                }
            }
        }
    }
    worst
}

/// A predictor's sums over the interactive frames of these runs, every horizon bin
/// pooled (not the per-event cells, which count events rather than frames).
pub fn interactive_sums(runs: &[&RunResult], predictor: &str) -> Sums {
    interactive_sums_of(runs.iter().flat_map(|r| &r.cells), predictor)
}

/// [`interactive_sums`] over any cells (one scene's scoring, say).
pub fn interactive_sums_of<'a>(
    cells: impl IntoIterator<Item = &'a (crate::metrics::Cell, Sums)>,
    predictor: &str,
) -> Sums {
    let mut sums = Sums::default();
    for (cell, s) in cells {
        if cell.predictor == predictor && cell.interactive && cell.horizon != "event" {
            sums.merge(s);
        }
    }
    sums
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::Cell;

    fn cell(
        predictor: &str,
        horizon: &str,
        interactive: bool,
        frames: u64,
        top1: f64,
    ) -> (Cell, Sums) {
        (
            Cell {
                predictor: predictor.into(),
                regulation: "stop".into(),
                horizon: horizon.into(),
                interactive,
            },
            Sums {
                frames,
                top1,
                nll_class: frames as f64 * 0.5,
                ..Sums::default()
            },
        )
    }

    fn run(cells: Vec<(Cell, Sums)>) -> RunResult {
        RunResult {
            cells,
            ..RunResult::default()
        }
    }

    #[test]
    fn objectives_pool_the_interactive_frames_of_every_horizon() {
        let a = run(vec![
            cell("sgn", "0-1s", true, 10, 8.0),
            cell("sgn", "1-2s", true, 10, 2.0),
            // Neither counts: not interactive, and the per-event cell.
            cell("sgn", "0-1s", false, 100, 100.0),
            cell("sgn", "event", true, 3, 0.0),
            cell(PRIOR_LABEL, "0-1s", true, 20, 14.0),
            cell("cv", "0-1s", true, 20, 5.0),
        ]);
        let runs = [&a];
        // sgn: 10 of 20 right.
        assert_eq!(Objective::ErrorRate.of(&runs, "sgn", None), 0.5);
        assert_eq!(Objective::Nll.of(&runs, "sgn", None), 0.5);
        // prior 0.7 − sgn 0.5; cv 0.25 − sgn 0.5.
        assert!((Objective::SkillOverPrior.of(&runs, "sgn", None) - 0.2).abs() < 1e-12);
        assert_eq!(
            Objective::GapToReference.of(&runs, "sgn", Some("cv")),
            -0.25
        );
        assert!(Objective::GapToReference.of(&runs, "sgn", None).is_nan());
    }

    #[test]
    fn runs_pool_by_frames_and_no_frame_is_no_value() {
        let a = run(vec![cell("sgn", "0-1s", true, 10, 10.0)]);
        let b = run(vec![cell("sgn", "0-1s", true, 30, 0.0)]);
        assert_eq!(Objective::ErrorRate.of(&[&a, &b], "sgn", None), 0.75);
        assert!(Objective::ErrorRate.of(&[&a], "mlp3", None).is_nan());
    }

    #[test]
    fn the_mispredicted_frame_is_the_one_whose_truth_got_least() {
        let event = |predictor: &str| crate::metrics::ExampleEvent {
            predictor: predictor.into(),
            vehicle: "v1".into(),
            event_time: 9.0,
            inserted: "A".into(),
            frames: vec![
                (7.0, vec![("A".into(), 0.6), ("B".into(), 0.4)]),
                (7.5, vec![("A".into(), 0.3), ("B".into(), 0.7)]),
                (
                    8.0,
                    vec![("A".into(), 0.1), ("B".into(), 0.5), ("C".into(), 0.4)],
                ),
            ],
            attention: vec![],
        };
        let mut a = run(vec![]);
        a.scene = "s".into();
        a.examples = vec![event("cv"), event("sgn")];
        let m = mispredicted(&[&a], "sgn").expect("a wrong frame");
        assert_eq!(
            (m.time, m.truth.as_str(), m.predicted.as_str()),
            (8.0, "A", "B")
        );
        assert_eq!((m.truth_probability, m.predicted_probability), (0.1, 0.5));
        assert!(mispredicted(&[&a], "mlp3").is_none());
        // Right at every frame: nothing to draw.
        a.examples[1].frames.truncate(1);
        a.examples.remove(0);
        assert!(mispredicted(&[&a], "sgn").is_none());
    }

    #[test]
    fn names_round_trip() {
        for o in Objective::ALL {
            assert_eq!(o.name().parse::<Objective>(), Ok(o));
        }
        assert!(
            "error"
                .parse::<Objective>()
                .expect_err("unknown")
                .contains("error-rate")
        );
    }
}
