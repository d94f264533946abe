//! The metrics the benchmark reports, defined once: their names in report.json, which
//! direction is better, and how the CI gate treats them (DESIGN.md, "Benchmark protocol").

use std::fmt;

/// One reported metric. Every cell metric is computed over interactive frames (two or
/// more candidate DIAs) except [`Metric::AccuracyAllFrames`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Metric {
    Accuracy,
    Top2Accuracy,
    NllClass,
    Brier,
    Ece,
    RmseT,
    StdT,
    RmseS1,
    StdS1,
    RmseS2,
    StdS2,
    NllGmm,
    Coverage50,
    Coverage90,
    AnticipationS,
    FlipRate,
    /// Top-1 accuracy over every frame, single-candidate ones included.
    AccuracyAllFrames,
    /// Skill over the `prior` predictor on the same frames (forecast verification):
    /// accuracy − the prior's accuracy.
    SkillAccuracy,
    /// The Brier skill score 1 − B / B_prior.
    BrierSkill,
    /// The prior's class NLL − this NLL (nats per frame): the information gained.
    SkillNll,
}

/// What "better" means for a metric.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    HigherIsBetter,
    LowerIsBetter,
    /// A spread (std of an error): reported, never gated.
    Neither,
}

impl Metric {
    /// The metrics of one cell's interactive frames, in report order.
    pub const PER_CELL: [Metric; 16] = [
        Metric::Accuracy,
        Metric::Top2Accuracy,
        Metric::NllClass,
        Metric::Brier,
        Metric::Ece,
        Metric::RmseT,
        Metric::StdT,
        Metric::RmseS1,
        Metric::StdS1,
        Metric::RmseS2,
        Metric::StdS2,
        Metric::NllGmm,
        Metric::Coverage50,
        Metric::Coverage90,
        Metric::AnticipationS,
        Metric::FlipRate,
    ];

    /// The skill scores over the prior a row carries when `prior` was scored.
    pub const SKILL: [Metric; 3] = [Metric::SkillAccuracy, Metric::BrierSkill, Metric::SkillNll];

    /// Every metric a report row carries: the cell metrics, the all-frames accuracy, then
    /// the skill scores.
    pub const ALL: [Metric; 20] = {
        let mut all = [Metric::AccuracyAllFrames; 20];
        let mut k = 0;
        while k < Metric::PER_CELL.len() {
            all[k] = Metric::PER_CELL[k];
            k += 1;
        }
        let mut j = 0;
        while j < Metric::SKILL.len() {
            all[Metric::PER_CELL.len() + 1 + j] = Metric::SKILL[j];
            j += 1;
        }
        all
    };

    /// Metrics of the transfer table (zero-shot against in-domain).
    pub const TRANSFER: [Metric; 3] = [Metric::Accuracy, Metric::NllClass, Metric::NllGmm];

    /// The key in report.json and results.csv.
    pub const fn name(self) -> &'static str {
        match self {
            Metric::Accuracy => "accuracy",
            Metric::Top2Accuracy => "top2_accuracy",
            Metric::NllClass => "nll_class",
            Metric::Brier => "brier",
            Metric::Ece => "ece",
            Metric::RmseT => "rmse_t",
            Metric::StdT => "std_t",
            Metric::RmseS1 => "rmse_s1",
            Metric::StdS1 => "std_s1",
            Metric::RmseS2 => "rmse_s2",
            Metric::StdS2 => "std_s2",
            Metric::NllGmm => "nll_gmm",
            Metric::Coverage50 => "coverage_50",
            Metric::Coverage90 => "coverage_90",
            Metric::AnticipationS => "anticipation_s",
            Metric::FlipRate => "flip_rate",
            Metric::AccuracyAllFrames => "accuracy_all_frames",
            Metric::SkillAccuracy => "skill_accuracy",
            Metric::BrierSkill => "brier_skill",
            Metric::SkillNll => "skill_nll",
        }
    }

    /// The metric with this report key.
    pub fn from_name(name: &str) -> Option<Metric> {
        Metric::ALL.into_iter().find(|m| m.name() == name)
    }

    pub const fn direction(self) -> Direction {
        match self {
            Metric::Accuracy
            | Metric::Top2Accuracy
            | Metric::AccuracyAllFrames
            | Metric::Coverage50
            | Metric::Coverage90
            | Metric::AnticipationS
            | Metric::SkillAccuracy
            | Metric::BrierSkill
            | Metric::SkillNll => Direction::HigherIsBetter,
            Metric::NllClass
            | Metric::Brier
            | Metric::Ece
            | Metric::RmseT
            | Metric::RmseS1
            | Metric::RmseS2
            | Metric::NllGmm
            | Metric::FlipRate => Direction::LowerIsBetter,
            Metric::StdT | Metric::StdS1 | Metric::StdS2 => Direction::Neither,
        }
    }

    /// A rate in [0, 1] or a skill score (a difference that is often near zero): the CI
    /// gate's tolerance is absolute for these, relative for the others (NLLs, RMSEs,
    /// seconds).
    pub const fn is_rate(self) -> bool {
        matches!(
            self,
            Metric::SkillAccuracy
                | Metric::BrierSkill
                | Metric::SkillNll
                | Metric::Accuracy
                | Metric::Top2Accuracy
                | Metric::AccuracyAllFrames
                | Metric::Coverage50
                | Metric::Coverage90
                | Metric::Brier
                | Metric::Ece
                | Metric::FlipRate
        )
    }

    /// Whether the CI gate compares this metric with its baseline.
    pub const fn is_gated(self) -> bool {
        !matches!(self.direction(), Direction::Neither)
    }

    /// Computed from the predicted Gaussian mixture over (y_s1, y_s2, y_t).
    pub const fn needs_mixture(self) -> bool {
        matches!(
            self,
            Metric::RmseT
                | Metric::StdT
                | Metric::RmseS1
                | Metric::StdS1
                | Metric::RmseS2
                | Metric::StdS2
                | Metric::NllGmm
                | Metric::Coverage50
                | Metric::Coverage90
        )
    }
}

impl fmt::Display for Metric {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_are_unique() {
        for m in Metric::ALL {
            assert_eq!(Metric::from_name(m.name()), Some(m));
        }
        let names: std::collections::BTreeSet<_> = Metric::ALL.iter().map(|m| m.name()).collect();
        assert_eq!(names.len(), Metric::ALL.len());
        assert_eq!(Metric::from_name("accuracy_typo"), None);
    }

    #[test]
    fn per_cell_is_all_but_the_all_frames_accuracy() {
        assert!(Metric::PER_CELL.iter().all(|m| Metric::ALL.contains(m)));
        assert!(!Metric::PER_CELL.contains(&Metric::AccuracyAllFrames));
        assert!(Metric::SKILL.iter().all(|m| Metric::ALL.contains(m)));
        assert_eq!(
            Metric::PER_CELL.len() + 1 + Metric::SKILL.len(),
            Metric::ALL.len()
        );
    }

    #[test]
    fn spreads_are_not_gated() {
        assert!(!Metric::StdT.is_gated());
        assert!(Metric::NllGmm.is_gated() && !Metric::NllGmm.is_rate());
        assert!(Metric::Accuracy.is_gated() && Metric::Accuracy.is_rate());
    }
}
