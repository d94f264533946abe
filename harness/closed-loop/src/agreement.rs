//! Does a better open-loop predictor make the planner safer? The rank correlation of
//! open-loop skill with closed-loop safety across predictors (issue 32, item 4).

/// Spearman's ρ (ties at mean ranks; `None` with fewer than three pairs, a non-finite
/// value or no spread): the report's one implementation, from `bench::shift`.
pub use bench::shift::spearman;

/// Closed-loop safety of one run's controlled vehicles: 1 − the share that collided,
/// passed their conflict point with a PET under 1.5 s, or deadlocked (a planner that
/// freezes traffic is not safe; `None` without vehicles).
pub fn safety(outcomes: &[crate::VehicleOutcome]) -> Option<f64> {
    if outcomes.is_empty() {
        return None;
    }
    let unsafe_ = outcomes
        .iter()
        .filter(|o| o.collided || o.deadlocked || o.pet_s.is_some_and(|p| p < 1.5))
        .count();
    Some(1.0 - unsafe_ as f64 / outcomes.len() as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spearman_of_known_rankings() {
        assert_eq!(spearman(&[1.0, 2.0, 3.0], &[10.0, 20.0, 30.0]), Some(1.0));
        assert_eq!(spearman(&[1.0, 2.0, 3.0], &[3.0, 2.0, 1.0]), Some(-1.0));
        // Ranks (1, 2, 3, 4) against (2, 1, 4, 3): 1 − 6·Σd²/(n(n²−1)) = 1 − 6·4/60.
        let rho = spearman(&[1.0, 2.0, 3.0, 4.0], &[0.2, 0.1, 0.4, 0.3]).expect("ρ");
        assert!((rho - 0.6).abs() < 1e-12, "{rho}");
        // Ties share their mean rank: (1, 2.5, 2.5) against (1, 2, 3).
        let tied = spearman(&[0.0, 1.0, 1.0], &[0.0, 1.0, 2.0]).expect("ρ");
        assert!((tied - 0.866_025_403_784_438_6).abs() < 1e-12, "{tied}");
        assert_eq!(spearman(&[1.0, 2.0], &[1.0, 2.0]), None, "two pairs");
        assert_eq!(
            spearman(&[1.0, 1.0, 1.0], &[1.0, 2.0, 3.0]),
            None,
            "no ranking"
        );
        assert_eq!(spearman(&[1.0, f64::NAN, 3.0], &[1.0, 2.0, 3.0]), None);
    }

    #[test]
    fn safety_counts_collisions_and_short_pets() {
        let o = |collided: bool, pet_s: Option<f64>| crate::VehicleOutcome {
            id: "v".into(),
            collided,
            pet_s,
            hard_brakes_imposed: 0,
            delay_s: None,
            deadlocked: false,
        };
        let outcomes = [
            o(true, None),
            o(false, Some(1.0)),
            o(false, Some(2.0)),
            o(false, None),
        ];
        assert_eq!(safety(&outcomes), Some(0.5));
        assert_eq!(safety(&[]), None);
    }
}
