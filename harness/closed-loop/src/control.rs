//! Which vehicles the harness drives, and how SUMO is told to let it.

use serde::Serialize;
use sim_api::Fnv1a;

/// The seeded rule that picks controlled vehicles: a vehicle is controlled when its
/// departure is on one of `approaches` (its first edge; empty = every approach) and a
/// hash of (seed, vehicle id) falls in one of `every` buckets. By id, not by departure
/// order, so the same vehicles are controlled whatever else changes in the run (the
/// predictor, the threshold, another vehicle's fate): runs pair by scene and vehicle.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ControlRule {
    pub seed: u64,
    /// About one vehicle in `every` is controlled (1: all of them).
    pub every: u32,
    /// First edges whose departures may be controlled (minor approaches, say).
    pub approaches: Vec<String>,
}

impl ControlRule {
    /// Whether the vehicle `id`, departing on `first_edge`, is driven by the planner.
    pub fn controls(&self, id: &str, first_edge: &str) -> bool {
        if !self.approaches.is_empty() && !self.approaches.iter().any(|e| e == first_edge) {
            return false;
        }
        let mut h = Fnv1a::default();
        h.write(&self.seed.to_le_bytes());
        h.write(id.as_bytes());
        h.finish() % u64::from(self.every.max(1)) == 0
    }
}

/// SUMO's speed mode bits for a controlled vehicle (`traci.vehicle.setSpeedMode`): what
/// SUMO still checks while the harness sets its speed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct SpeedMode(pub i32);

impl SpeedMode {
    /// Safe speed to the leader (bit 0), maximum acceleration (1) and deceleration (2),
    /// and braking for red lights (4) are kept; the right of way is dropped both for foes
    /// approaching the junction (bit 3 off) and for foes already inside it (bit 5 on:
    /// "disregard"), so a bad "go" can drive into a conflicting vehicle. Red lights are
    /// kept because the planner decides gaps, not signals.
    pub const CONTROLLED: SpeedMode = SpeedMode(0b11_0111);
    /// SUMO's default (every check on): a vehicle handed back.
    pub const SUMO: SpeedMode = SpeedMode(0b1_1111);

    pub fn regards_right_of_way(self) -> bool {
        self.0 & 0b1000 != 0
    }

    pub fn regards_safe_speed(self) -> bool {
        self.0 & 0b1 != 0
    }

    /// Whether it yields to foes already inside the junction (bit 5 clear).
    pub fn regards_foes_inside_junctions(self) -> bool {
        self.0 & 0b10_0000 == 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rule_is_a_function_of_seed_and_id_and_keeps_to_its_approaches() {
        let rule = ControlRule {
            seed: 7,
            every: 3,
            approaches: vec!["in_s".into()],
        };
        let ids: Vec<String> = (0..300).map(|i| format!("in_s.{i}")).collect();
        let picked: Vec<bool> = ids.iter().map(|id| rule.controls(id, "in_s")).collect();
        let again: Vec<bool> = ids.iter().map(|id| rule.controls(id, "in_s")).collect();
        assert_eq!(picked, again);
        let share = picked.iter().filter(|&&c| c).count() as f64 / 300.0;
        assert!((share - 1.0 / 3.0).abs() < 0.1, "{share}");
        assert!(
            !ids.iter().any(|id| rule.controls(id, "in_w")),
            "other approaches"
        );
        let other_seed = ControlRule {
            seed: 8,
            ..rule.clone()
        };
        assert_ne!(
            picked,
            ids.iter()
                .map(|id| other_seed.controls(id, "in_s"))
                .collect::<Vec<_>>()
        );
        let all = ControlRule {
            seed: 1,
            every: 1,
            approaches: vec![],
        };
        assert!(ids.iter().all(|id| all.controls(id, "anywhere")));
    }

    #[test]
    fn a_controlled_vehicle_keeps_its_leader_and_red_lights_but_not_the_right_of_way() {
        let m = SpeedMode::CONTROLLED;
        assert!(m.regards_safe_speed() && !m.regards_right_of_way());
        assert!(!m.regards_foes_inside_junctions());
        assert!(SpeedMode::SUMO.regards_right_of_way());
        assert!(SpeedMode::SUMO.regards_foes_inside_junctions());
    }
}
