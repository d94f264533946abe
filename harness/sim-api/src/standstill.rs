//! Whether a run has stopped moving: vehicles remain and none of them advances.
//!
//! SUMO runs here with teleports off (`--time-to-teleport -1`), so a gridlock never
//! resolves: left alone, the run steps to its time cap with every vehicle standing. The
//! generator's validation run and the benchmark loop both watch for it with
//! [`StandstillDetector`] and end the run once nobody has advanced for the limit.

use std::collections::HashMap;

use serde::{Deserialize, Serialize};

use crate::StepSnapshot;

/// The shortest time nobody may advance, while vehicles remain, before a run counts as
/// deadlocked, s. A normal wait is shorter: a red phase of the generated programs lasts at
/// most a cycle (40–90 s by default), and an all-way stop or a yield keeps some vehicle
/// moving. Twice that is still short enough that a stuck run ends within minutes instead
/// of stepping to the 3600 s cap.
pub const MIN_STANDSTILL_S: f64 = 120.0;

/// A vehicle has advanced once it travelled this far since the standstill began, m. A
/// distance rather than a speed threshold, so that a queue creeping up by centimetres (a
/// driver closing its gap) does not count as moving, while any real progress does.
pub const ADVANCE_M: f64 = 1.0;

/// The standstill limit for a network whose longest signal cycle is `longest_cycle_s`:
/// a vehicle waits at most one cycle for its green, so a standstill shorter than that may
/// be everyone waiting at red.
pub fn standstill_limit_s(longest_cycle_s: f64) -> f64 {
    MIN_STANDSTILL_S.max(longest_cycle_s)
}

/// A standstill that reached the limit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Standstill {
    /// When the limit was reached (simulation time), s.
    pub at_s: f64,
    /// Vehicles in the network then.
    pub vehicles: usize,
    /// How long nobody had advanced, s (the standstill began at `at_s - still_s`).
    pub still_s: f64,
}

impl Standstill {
    /// When the standstill began, s.
    pub fn since_s(&self) -> f64 {
        self.at_s - self.still_s
    }
}

impl std::fmt::Display for Standstill {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} vehicles stood still from {:.1} s for {:.0} s",
            self.vehicles,
            self.since_s(),
            self.still_s
        )
    }
}

/// Watches snapshots in step order for a standstill of at least `limit_s`.
#[derive(Debug, Clone)]
pub struct StandstillDetector {
    limit_s: f64,
    /// When the current standstill began: the last step anyone advanced, or the first
    /// step with vehicles after the network was empty. `None` while it is empty.
    since: Option<f64>,
    /// Distance each vehicle travelled since `since`, m.
    travelled: HashMap<String, f64>,
    last_time: Option<f64>,
}

impl StandstillDetector {
    pub fn new(limit_s: f64) -> Self {
        Self {
            limit_s,
            since: None,
            travelled: HashMap::new(),
            last_time: None,
        }
    }

    pub fn limit_s(&self) -> f64 {
        self.limit_s
    }

    /// Reads the next step; returns the standstill once nobody has advanced for the
    /// limit while vehicles remain (and on every later step of it).
    pub fn observe(&mut self, snapshot: &StepSnapshot) -> Option<Standstill> {
        let dt = self.last_time.map_or(0.0, |t| (snapshot.time - t).max(0.0));
        self.last_time = Some(snapshot.time);
        if snapshot.vehicles.is_empty() {
            self.restart(None);
            return None;
        }
        // A vehicle leaving the network is progress too (it drove to its end).
        let advanced = self.travel(snapshot, dt) || !snapshot.arrived.is_empty();
        let since = match self.since {
            Some(since) if !advanced => since,
            _ => {
                self.restart(Some(snapshot.time));
                return None;
            }
        };
        let still_s = snapshot.time - since;
        (still_s >= self.limit_s - 1e-9).then_some(Standstill {
            at_s: snapshot.time,
            vehicles: snapshot.vehicles.len(),
            still_s,
        })
    }

    /// Adds this step's distance to every vehicle's; whether one reached [`ADVANCE_M`].
    fn travel(&mut self, snapshot: &StepSnapshot, dt: f64) -> bool {
        let mut advanced = false;
        for v in &snapshot.vehicles {
            let step = v.speed.max(0.0) * dt;
            let total = match self.travelled.get_mut(v.id.as_str()) {
                Some(total) => {
                    *total += step;
                    *total
                }
                None => *self
                    .travelled
                    .entry(v.id.as_str().to_owned())
                    .or_insert(step),
            };
            advanced |= total >= ADVANCE_M;
        }
        advanced
    }

    fn restart(&mut self, since: Option<f64>) {
        self.since = since;
        self.travelled.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{LaneId, VehicleId, VehicleState};

    fn vehicle(id: &str, speed: f64) -> VehicleState {
        VehicleState {
            id: VehicleId::new(id),
            x: 0.0,
            y: 0.0,
            heading_deg: 0.0,
            speed,
            accel: 0.0,
            lane: LaneId::new("e_0"),
            lane_pos: 0.0,
            lateral_offset: 0.0,
            route_index: 0,
            next_signal: None,
        }
    }

    /// A step at `time` with one vehicle per speed.
    fn step(time: f64, speeds: &[f64]) -> StepSnapshot {
        StepSnapshot {
            time,
            vehicles: speeds
                .iter()
                .enumerate()
                .map(|(i, &s)| vehicle(&format!("v{i}"), s))
                .collect(),
            ..StepSnapshot::default()
        }
    }

    /// Feeds `speeds` for steps 1..=n (0.1 s each); the first standstill reported.
    fn first_standstill(
        detector: &mut StandstillDetector,
        n: u32,
        speeds: impl Fn(u32) -> Vec<f64>,
    ) -> Option<Standstill> {
        (1..=n).find_map(|k| detector.observe(&step(f64::from(k) * 0.1, &speeds(k))))
    }

    #[test]
    fn vehicles_that_all_stand_are_reported_once_the_limit_passed() {
        let mut d = StandstillDetector::new(10.0);
        // Moving for 5 s (2 m a step: an advance every step), then standing.
        let found = first_standstill(&mut d, 400, |k| {
            if k <= 50 {
                vec![20.0, 20.0, 20.0]
            } else {
                vec![0.0, 0.0, 0.0]
            }
        })
        .expect("a standstill");
        // The last advance was at step 50 (5.0 s): limit reached at 15.0 s.
        assert!((found.at_s - 15.0).abs() < 1e-9, "{found:?}");
        assert!((found.since_s() - 5.0).abs() < 1e-9, "{found:?}");
        assert_eq!(found.vehicles, 3);
        assert_eq!(
            found.to_string(),
            "3 vehicles stood still from 5.0 s for 10 s"
        );
    }

    #[test]
    fn one_vehicle_moving_keeps_the_run_alive() {
        let mut d = StandstillDetector::new(10.0);
        assert_eq!(
            first_standstill(&mut d, 1000, |_| vec![0.0, 0.0, 2.0]),
            None
        );
    }

    #[test]
    fn a_queue_creeping_by_centimetres_is_still_standing() {
        let mut d = StandstillDetector::new(10.0);
        // 0.05 m/s: 0.5 m in 10 s, less than ADVANCE_M.
        let found = first_standstill(&mut d, 200, |_| vec![0.05, 0.0]);
        assert!(
            found.is_some_and(|s| (s.at_s - 10.1).abs() < 1e-9),
            "{found:?}"
        );
    }

    #[test]
    fn slow_but_steady_progress_is_not_a_standstill() {
        let mut d = StandstillDetector::new(10.0);
        // 0.2 m/s: ADVANCE_M every 5 s.
        assert_eq!(first_standstill(&mut d, 1000, |_| vec![0.2, 0.0]), None);
    }

    #[test]
    fn an_arrival_or_an_empty_network_restarts_the_clock() {
        let mut d = StandstillDetector::new(10.0);
        for k in 1..=90 {
            assert_eq!(d.observe(&step(f64::from(k) * 0.1, &[0.0])), None);
        }
        // 9.0 s standing, then someone leaves: the clock restarts at 9.1 s.
        let mut leaving = step(9.1, &[0.0]);
        leaving.arrived.push(VehicleId::new("gone"));
        assert_eq!(d.observe(&leaving), None);
        for k in 92..=190 {
            assert_eq!(d.observe(&step(f64::from(k) * 0.1, &[0.0])), None, "{k}");
        }
        assert!(d.observe(&step(19.1, &[0.0])).is_some());
        // An empty network is no deadlock, and the next vehicles start a new clock.
        assert_eq!(d.observe(&step(19.2, &[])), None);
        for k in 193..=292 {
            assert_eq!(d.observe(&step(f64::from(k) * 0.1, &[0.0])), None, "{k}");
        }
        assert!(d.observe(&step(29.3, &[0.0])).is_some());
    }

    #[test]
    fn the_limit_covers_the_longest_signal_cycle() {
        assert_eq!(standstill_limit_s(0.0), MIN_STANDSTILL_S);
        assert_eq!(standstill_limit_s(60.0), MIN_STANDSTILL_S);
        assert_eq!(standstill_limit_s(200.0), 200.0);
    }
}
