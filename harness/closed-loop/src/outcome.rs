//! What a controlled vehicle's decisions led to, scored from what the simulation did.
//!
//! Per controlled vehicle (issue 32, item 3):
//! - **collision**: SUMO reported a collision it took part in (junction checks on);
//! - **post-encroachment time** (PET) at its conflict point: the time between one
//!   vehicle's footprint leaving the point and the next one's reaching it, the smallest
//!   over the vehicles of *other approaches* that crossed the point before or after it
//!   (its own leader and follower are its stream, not conflicts; 0 when two footprints
//!   held the point at once). A second pass of the same point by one vehicle extends
//!   its one passage;
//! - **hard braking imposed**: vehicle-steps (0.1 s each) in which another
//!   (uncontrolled) vehicle within
//!   [`NEAR_M`] of it braked harder than [`HARD_BRAKE`] while it was within [`NEAR_M`] of
//!   its conflict point (an attribution by proximity: SUMO does not say why a driver
//!   braked);
//! - **delay**: its travel time minus its free-flow time (route length / speed limit,
//!   given by the caller);
//! - **deadlock**: it stood (moved less than [`PROGRESS_M`]) for [`DEADLOCK_S`] or more.

use std::collections::BTreeMap;

use serde::Serialize;

/// Deceleration counted as hard braking, m/s².
pub const HARD_BRAKE: f64 = 4.5;
/// How near another vehicle (and the conflict point) must be for its hard braking to be
/// put down to a controlled vehicle, m.
pub const NEAR_M: f64 = 30.0;
/// No progress for this long is a deadlock, s.
pub const DEADLOCK_S: f64 = 60.0;
/// Movement below this does not count as progress, m.
pub const PROGRESS_M: f64 = 0.1;
/// A vehicle's footprint width for the point's occupancy, m (SUMO's passenger car 1.8 m).
pub const FOOTPRINT_WIDTH: f64 = 1.8;

/// One vehicle at one step, as the scorer reads it (x, y: SUMO's front-bumper centre).
#[derive(Debug, Clone, PartialEq)]
pub struct Observed<'a> {
    pub id: &'a str,
    /// Its approach (the caller's choice: the first edge of its route): vehicles of one
    /// approach are one stream, not each other's conflicts.
    pub approach: &'a str,
    pub x: f64,
    pub y: f64,
    pub heading_deg: f64,
    pub length: f64,
    pub accel: f64,
}

/// Whether a vehicle's footprint (a `length` × [`FOOTPRINT_WIDTH`] rectangle behind its
/// front bumper, along SUMO's heading: degrees clockwise from north) holds `point`.
pub fn footprint_holds(v: &Observed<'_>, point: (f64, f64)) -> bool {
    let h = v.heading_deg.to_radians();
    let (dx, dy) = (h.sin(), h.cos()); // the direction of travel
    let (px, py) = (point.0 - v.x, point.1 - v.y);
    let along = px * dx + py * dy; // ≤ 0 behind the front bumper
    let across = -px * dy + py * dx;
    along <= 0.0 && along >= -v.length && across.abs() <= FOOTPRINT_WIDTH / 2.0
}

/// When one vehicle's footprint first and last held a point, s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Passage {
    pub enter: f64,
    pub leave: f64,
}

/// A [`Passage`] and the approach the vehicle came by.
#[derive(Debug, Clone, PartialEq)]
struct Crossing {
    passage: Passage,
    approach: String,
}

/// The PET between two passages of one point: the gap between one leaving and the other
/// entering, 0 if they overlap.
pub fn post_encroachment_time(a: Passage, b: Passage) -> f64 {
    if a.leave <= b.enter {
        b.enter - a.leave
    } else if b.leave <= a.enter {
        a.enter - b.leave
    } else {
        0.0
    }
}

/// One controlled vehicle's outcome.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VehicleOutcome {
    pub id: String,
    pub collided: bool,
    /// The smallest PET at its conflict point; `None` if nobody else crossed it.
    pub pet_s: Option<f64>,
    pub hard_brakes_imposed: u32,
    /// `None` while it has not arrived.
    pub delay_s: Option<f64>,
    pub deadlocked: bool,
}

#[derive(Debug, Clone)]
struct Tracked {
    /// Its conflict point, once known (its first topological active point).
    point: Option<(f64, f64)>,
    departed: f64,
    free_flow_s: f64,
    arrived: Option<f64>,
    collided: bool,
    hard_brakes: u32,
    last_position: (f64, f64),
    last_progress: f64,
    deadlocked: bool,
}

/// The outcomes of a run's controlled vehicles, step by step.
#[derive(Debug, Clone, Default)]
pub struct Outcomes {
    tracked: BTreeMap<String, Tracked>,
    /// (point, vehicle) → its passage of the point; every vehicle's, for the PETs.
    passages: BTreeMap<(u64, u64, String), Crossing>,
}

fn point_key(p: (f64, f64)) -> (u64, u64) {
    // Points come from the map: the same point is the same bits.
    (p.0.to_bits(), p.1.to_bits())
}

impl Outcomes {
    /// A controlled vehicle departed at `time`; its delay is against `free_flow_s`.
    pub fn track(&mut self, id: &str, time: f64, free_flow_s: f64) {
        self.tracked.insert(
            id.to_owned(),
            Tracked {
                point: None,
                departed: time,
                free_flow_s,
                arrived: None,
                collided: false,
                hard_brakes: 0,
                last_position: (f64::NAN, f64::NAN),
                last_progress: time,
                deadlocked: false,
            },
        );
    }

    /// The point where a controlled vehicle's PET is measured (the first topological
    /// point it approaches; the first one given counts).
    pub fn conflict_point(&mut self, id: &str, point: (f64, f64)) {
        if let Some(t) = self.tracked.get_mut(id) {
            t.point.get_or_insert(point);
        }
    }

    /// One step: every vehicle in the network, and the ids SUMO reported colliding.
    pub fn observe(&mut self, time: f64, vehicles: &[Observed<'_>], colliding: &[&str]) {
        let mut points: Vec<(f64, f64)> = self.tracked.values().filter_map(|t| t.point).collect();
        points.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
        points.dedup();
        for v in vehicles {
            for &p in &points {
                if footprint_holds(v, p) {
                    let (kx, ky) = point_key(p);
                    self.passages
                        .entry((kx, ky, v.id.to_owned()))
                        .and_modify(|c| c.passage.leave = time)
                        .or_insert(Crossing {
                            passage: Passage {
                                enter: time,
                                leave: time,
                            },
                            approach: v.approach.to_owned(),
                        });
                }
            }
        }
        let near = |a: (f64, f64), b: (f64, f64)| (a.0 - b.0).hypot(a.1 - b.1) <= NEAR_M;
        for v in vehicles {
            let Some(t) = self.tracked.get(v.id) else {
                continue;
            };
            let here = (v.x, v.y);
            let braking_near = vehicles
                .iter()
                .filter(|o| o.id != v.id && !self.tracked.contains_key(o.id))
                .filter(|o| o.accel < -HARD_BRAKE && near((o.x, o.y), here))
                .count();
            let at_point = t.point.is_some_and(|p| near(here, p));
            let t = self.tracked.get_mut(v.id).expect("tracked");
            if at_point && braking_near > 0 {
                t.hard_brakes += 1;
            }
            let moved = (here.0 - t.last_position.0).hypot(here.1 - t.last_position.1);
            if moved >= PROGRESS_M || moved.is_nan() {
                t.last_position = here;
                t.last_progress = time;
            } else if time - t.last_progress >= DEADLOCK_S {
                t.deadlocked = true;
            }
        }
        for id in colliding {
            if let Some(t) = self.tracked.get_mut(*id) {
                t.collided = true;
            }
        }
    }

    /// A vehicle left the network at `time`.
    pub fn arrived(&mut self, id: &str, time: f64) {
        if let Some(t) = self.tracked.get_mut(id) {
            t.arrived = Some(time);
        }
    }

    /// Each controlled vehicle's outcome, by id.
    pub fn finish(&self) -> Vec<VehicleOutcome> {
        self.tracked
            .iter()
            .map(|(id, t)| {
                let pet_s = t.point.and_then(|point| {
                    let (kx, ky) = point_key(point);
                    let own = self.passages.get(&(kx, ky, id.clone()))?;
                    self.passages
                        .range((kx, ky, String::new())..)
                        .take_while(|((x, y, _), _)| (*x, *y) == (kx, ky))
                        .filter(|((_, _, other), c)| other != id && c.approach != own.approach)
                        .map(|(_, c)| post_encroachment_time(own.passage, c.passage))
                        .min_by(f64::total_cmp)
                });
                VehicleOutcome {
                    id: id.clone(),
                    collided: t.collided,
                    pet_s,
                    hard_brakes_imposed: t.hard_brakes,
                    delay_s: t.arrived.map(|a| a - t.departed - t.free_flow_s),
                    deadlocked: t.deadlocked,
                }
            })
            .collect()
    }
}

/// The shares a closed-loop table reports over controlled vehicles.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    pub vehicles: usize,
    pub collisions: usize,
    /// Of the vehicles with a PET, the share below 1 s and below 1.5 s.
    pub pet_below_1s: Option<f64>,
    pub pet_below_1_5s: Option<f64>,
    pub hard_brakes_imposed: u32,
    /// Mean delay of the vehicles that arrived, s.
    pub mean_delay_s: Option<f64>,
    /// Vehicles still in the network when the run ended (no delay: not in the mean).
    pub not_arrived: usize,
    pub deadlocks: usize,
}

impl Summary {
    pub fn of(outcomes: &[VehicleOutcome]) -> Self {
        let pets: Vec<f64> = outcomes.iter().filter_map(|o| o.pet_s).collect();
        let share = |limit: f64| {
            (!pets.is_empty())
                .then(|| pets.iter().filter(|&&p| p < limit).count() as f64 / pets.len() as f64)
        };
        let delays: Vec<f64> = outcomes.iter().filter_map(|o| o.delay_s).collect();
        Self {
            vehicles: outcomes.len(),
            collisions: outcomes.iter().filter(|o| o.collided).count(),
            pet_below_1s: share(1.0),
            pet_below_1_5s: share(1.5),
            hard_brakes_imposed: outcomes.iter().map(|o| o.hard_brakes_imposed).sum(),
            mean_delay_s: (!delays.is_empty())
                .then(|| delays.iter().sum::<f64>() / delays.len() as f64),
            not_arrived: outcomes.iter().filter(|o| o.delay_s.is_none()).count(),
            deadlocks: outcomes.iter().filter(|o| o.deadlocked).count(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A vehicle heading east (90°) with its front bumper at (x, 0), 5 m long.
    fn east(id: &str, x: f64, accel: f64) -> Observed<'_> {
        Observed {
            id,
            approach: "west",
            x,
            y: 0.0,
            heading_deg: 90.0,
            length: 5.0,
            accel,
        }
    }

    /// Heading north (0°) with its front bumper at (0, y).
    fn north(id: &str, y: f64) -> Observed<'_> {
        Observed {
            id,
            approach: "south",
            x: 0.0,
            y,
            heading_deg: 0.0,
            length: 5.0,
            accel: 0.0,
        }
    }

    #[test]
    fn a_footprint_holds_the_points_behind_the_front_bumper_within_its_length_and_width() {
        let v = east("a", 10.0, 0.0);
        assert!(footprint_holds(&v, (8.0, 0.5)));
        assert!(footprint_holds(&v, (5.0, -0.9)));
        assert!(!footprint_holds(&v, (10.5, 0.0)), "ahead of the bumper");
        assert!(!footprint_holds(&v, (4.9, 0.0)), "behind the rear");
        assert!(!footprint_holds(&v, (8.0, 1.0)), "beside it");
        let n = north("b", 3.0);
        assert!(footprint_holds(&n, (0.0, 0.0)) && !footprint_holds(&n, (0.0, 3.5)));
    }

    #[test]
    fn pet_is_the_gap_between_one_leaving_and_the_other_entering() {
        let a = Passage {
            enter: 10.0,
            leave: 11.0,
        };
        let b = Passage {
            enter: 12.5,
            leave: 13.0,
        };
        assert_eq!(post_encroachment_time(a, b), 1.5);
        assert_eq!(post_encroachment_time(b, a), 1.5);
        let overlapping = Passage {
            enter: 10.5,
            leave: 12.0,
        };
        assert_eq!(post_encroachment_time(a, overlapping), 0.0);
    }

    /// The controlled vehicle `c` drives east through the point (0, 0) at 10 m/s from
    /// t = 0; the uncontrolled `m` drives north through it at 10 m/s, `offset` s later.
    fn crossing(offset: f64) -> Vec<VehicleOutcome> {
        let mut o = Outcomes::default();
        o.track("c", 0.0, 3.0);
        o.conflict_point("c", (0.0, 0.0));
        for step in 0..=60 {
            let t = f64::from(step) * 0.1;
            let c = east("c", -20.0 + 10.0 * t, 0.0);
            let m = north("m", -20.0 + 10.0 * (t - offset));
            o.observe(t, &[c, m], &[]);
        }
        o.arrived("c", 6.0);
        o.finish()
    }

    #[test]
    fn a_crossing_gives_the_pet_its_timing_makes_and_the_delay_over_free_flow() {
        // c's footprint holds (0, 0) for t in [2.0, 2.5]; m's for [2.0 + offset, 2.5 + offset].
        let later = crossing(2.0);
        assert_eq!(later.len(), 1);
        let pet = later[0].pet_s.expect("a PET");
        assert!((pet - 1.5).abs() < 1e-9, "{pet}");
        assert!((later[0].delay_s.expect("arrived") - 3.0).abs() < 1e-9);
        assert!(!later[0].collided && !later[0].deadlocked);
        let close = crossing(0.6);
        assert!(close[0].pet_s.expect("a PET") < 0.2);
        let together = crossing(0.0);
        assert_eq!(together[0].pet_s, Some(0.0));
        let s = Summary::of(&[later[0].clone(), close[0].clone()]);
        assert_eq!((s.pet_below_1s, s.pet_below_1_5s), (Some(0.5), Some(0.5)));
    }

    #[test]
    fn the_controlled_vehicles_own_follower_is_not_a_conflict() {
        let mut o = Outcomes::default();
        o.track("c", 0.0, 3.0);
        o.conflict_point("c", (0.0, 0.0));
        for step in 0..=60 {
            let t = f64::from(step) * 0.1;
            // A follower of the same approach 0.8 s behind.
            let (c, f) = (
                east("c", -20.0 + 10.0 * t, 0.0),
                east("f", -28.0 + 10.0 * t, 0.0),
            );
            o.observe(t, &[c, f], &[]);
        }
        assert_eq!(
            o.finish()[0].pet_s,
            None,
            "nobody of another approach crossed"
        );
    }

    #[test]
    fn standing_for_a_minute_is_a_deadlock_and_hard_braking_nearby_is_imposed() {
        let mut o = Outcomes::default();
        o.track("c", 0.0, 10.0);
        o.conflict_point("c", (0.0, 0.0));
        o.conflict_point("c", (50.0, 0.0)); // the first point counts
        for step in 0..=700 {
            let t = f64::from(step) * 0.1;
            let c = east("c", -5.0, 0.0);
            // Another vehicle brakes hard beside it for the first second only; one far
            // away brakes all the time.
            let beside = east("near", -15.0, if t < 1.0 { -6.0 } else { 0.0 });
            let far = east("far", -200.0, -8.0);
            o.observe(t, &[c, beside, far], if step == 5 { &["c"] } else { &[] });
        }
        let out = &o.finish()[0];
        assert!(out.deadlocked && out.collided);
        assert_eq!(out.hard_brakes_imposed, 10);
        assert_eq!(out.delay_s, None, "it never arrived");
        let s = Summary::of(std::slice::from_ref(out));
        assert_eq!((s.collisions, s.deadlocks, s.mean_delay_s), (1, 1, None));
    }
}
