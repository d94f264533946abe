//! The gap-acceptance planner of a controlled vehicle: one documented function of the
//! predictions, the same for every predictor, with no access to the simulation's future.
//!
//! Each step, for a controlled vehicle E approaching a topological point P (its active
//! point), and for every conflicting vehicle X (X's active point is P too):
//! 1. X's DIAs on E's path are the gaps of E's stream at P that X could insert into; the
//!    ones *ahead of E* are those whose rear bound is E or a vehicle nearer P than E
//!    ([`ahead_of_ego`]).
//! 2. The predictor's answer for X gives each DIA a probability and a mixture over
//!    (y_s1, y_s2, y_t); y_t is the time until X's insertion. X passes ahead of E within
//!    E's own time to P (plus a clearance) with probability
//!    p = Σ_{DIAs ahead} p_d · P(y_t ≤ T_E + clearance | d); without a mixture the
//!    time factor is 1 (the predictor said nothing about when).
//! 3. E goes if every X's p is below the threshold; otherwise it stops before P.
//!
//! A "go" hands the speed back to SUMO's car-following (which keeps E behind its leader
//! but, with right-of-way checks off, does not yield); a "stop" brakes to stand
//! [`PlannerConfig::stop_margin`] before P.

use extract::{BoundaryKind, Dia, Frame};
use predict_api::normal::cdf as normal_cdf;
use predict_api::{Gaussian3, Prediction};
use serde::Serialize;

/// The planner's settings (the threshold is the suite's `[closed_loop] threshold`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PlannerConfig {
    /// E goes only while every conflicting vehicle passes ahead of it with probability
    /// below this.
    pub threshold: f64,
    /// The acceleration E's time to P assumes from its current speed, m/s².
    pub start_accel: f64,
    /// The time E occupies the conflict area after reaching P, s (added to its time to
    /// P: X passing ahead of E a moment after E arrived is a conflict too).
    pub clearance_s: f64,
    /// The deceleration a stop command asks for, m/s² (SUMO caps it at the vehicle's
    /// own decel).
    pub stop_decel: f64,
    /// How far before P a stop ends, m.
    pub stop_margin: f64,
}

impl Default for PlannerConfig {
    fn default() -> Self {
        Self {
            threshold: 0.5,
            start_accel: 2.0,
            clearance_s: 1.5,
            stop_decel: 2.5,
            stop_margin: 1.0,
        }
    }
}

/// What the planner decided for one controlled vehicle at one step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "decision", rename_all = "snake_case")]
pub enum Decision {
    /// No conflicting vehicle (or none likely to pass ahead in time): drive on.
    Go,
    /// `vehicle` passes ahead within E's time to P with probability `p_ahead` ≥ the
    /// threshold: stop before P.
    Stop { vehicle: u32, p_ahead: f64 },
}

/// What the planner reads of one vehicle's frame: who it is, how far its active point
/// is, its length, and its DIAs (the graph's nodes, in the predictor's order).
#[derive(Debug, Clone, Copy)]
pub struct Seen<'a> {
    pub vehicle: u32,
    /// Distance from its front bumper to its active point, m.
    pub distance: f64,
    pub length: f64,
    pub dias: &'a [Dia],
}

impl<'a> From<&'a Frame> for Seen<'a> {
    fn from(f: &'a Frame) -> Self {
        Self {
            vehicle: f.vehicle,
            distance: f.active.distance,
            length: f.ego_length,
            dias: &f.dias,
        }
    }
}

/// The time E needs to cover `distance` from `speed` at constant `accel`, s.
pub fn time_to_point(distance: f64, speed: f64, accel: f64) -> f64 {
    let (d, v) = (distance.max(0.0), speed.max(0.0));
    if accel <= 0.0 {
        return if v > 0.0 { d / v } else { f64::INFINITY };
    }
    // d = v·t + a·t²/2.
    (-v + (v * v + 2.0 * accel * d).sqrt()) / accel
}

/// E's front bumper on the path of X's DIAs that E bounds: (that path's DIAs are E's
/// stream at P), from the DIA whose rear is E (its rear bound is E's front bumper) or
/// else the one whose front is E (its front bound is E's rear bumper, so + E's length).
fn ego_front_on_path(other: &Seen<'_>, ego: u32, ego_length: f64) -> Option<(scene::PathId, f64)> {
    let is_ego = |k: BoundaryKind| k == BoundaryKind::Vehicle(ego);
    other
        .dias
        .iter()
        .find(|d| is_ego(d.key.rear))
        .map(|d| (d.key.path, d.rear.s))
        .or_else(|| {
            other
                .dias
                .iter()
                .find(|d| is_ego(d.key.front))
                .map(|d| (d.key.path, d.front.s + ego_length))
        })
}

/// Whether X's DIA `d` (on E's path) lies ahead of E: its rear bound is E, or is nearer
/// P than E's front bumper (`ego_front_s`, on the same path's s).
pub fn ahead_of_ego(d: &Dia, ego: u32, ego_front_s: f64) -> bool {
    match (d.key.front, d.key.rear) {
        (_, BoundaryKind::Vehicle(v)) if v == ego => true,
        (BoundaryKind::Vehicle(v), _) if v == ego => false,
        _ => d.rear.s >= ego_front_s,
    }
}

/// P(y_t ≤ t) under one node's mixture (its y_t marginal: a mixture of normals).
fn p_time_within(mixture: &[Gaussian3], t: f64) -> f64 {
    let total: f64 = mixture.iter().map(|g| g.weight).sum();
    if mixture.is_empty() || total.is_nan() || total <= 0.0 {
        return 1.0;
    }
    let p: f64 = mixture
        .iter()
        .map(|g| {
            let sd = g.cov[2][2].max(1e-12).sqrt();
            g.weight * normal_cdf((t - g.mean[2]) / sd)
        })
        .sum();
    (p / total).clamp(0.0, 1.0)
}

/// The probability that X (its frame `other` and the predictor's answer for it) passes P
/// ahead of the controlled vehicle `ego` (length `ego_length`) within `within_s`.
/// 0 when X's graph holds no DIA bounded by E (X does not see E's stream near P).
pub fn p_passes_ahead(
    other: &Seen<'_>,
    prediction: &Prediction,
    ego: u32,
    ego_length: f64,
    within_s: f64,
) -> f64 {
    let Some((path, ego_front_s)) = ego_front_on_path(other, ego, ego_length) else {
        return 0.0;
    };
    let p: f64 = other
        .dias
        .iter()
        .enumerate()
        .filter(|(_, d)| d.key.path == path && ahead_of_ego(d, ego, ego_front_s))
        .map(|(j, _)| {
            let p_dia = prediction.probs.get(j).copied().unwrap_or(0.0);
            let mixture = prediction.mixtures.get(j).map_or(&[][..], Vec::as_slice);
            p_dia * p_time_within(mixture, within_s)
        })
        .sum();
    // An answer that is not a number says nothing safe: count it as passing ahead.
    if p.is_nan() { 1.0 } else { p.clamp(0.0, 1.0) }
}

/// The planner's decision for controlled vehicle `ego` (its frame, speed in m/s) given
/// the conflicting vehicles' frames and the predictor's answers for them (every frame
/// whose active point is E's; see the module doc). Ties go to the first vehicle listed.
pub fn decide(
    config: &PlannerConfig,
    ego: &Seen<'_>,
    ego_speed: f64,
    conflicting: &[(Seen<'_>, &Prediction)],
) -> Decision {
    let t_ego = time_to_point(ego.distance, ego_speed, config.start_accel);
    let within = t_ego + config.clearance_s;
    let mut worst: Option<(u32, f64)> = None;
    for (frame, prediction) in conflicting {
        if frame.vehicle == ego.vehicle {
            continue;
        }
        let p = p_passes_ahead(frame, prediction, ego.vehicle, ego.length, within);
        if p >= config.threshold && worst.is_none_or(|(_, q)| p > q) {
            worst = Some((frame.vehicle, p));
        }
    }
    match worst {
        Some((vehicle, p_ahead)) => Decision::Stop { vehicle, p_ahead },
        None => Decision::Go,
    }
}

/// The speed to set for a decision, m/s; `None` hands the speed back to SUMO's
/// car-following. A stop caps E's speed by the braking curve v = √(2·b·d) of
/// [`PlannerConfig::stop_decel`] that stands `stop_margin` before P, and by `max_speed`
/// (its lane's limit): far away it drives on, near it brakes, and a vehicle that stopped
/// short creeps up (SUMO's car-following may still ask for less, behind a leader; a
/// late stop asks for more than b, which SUMO caps at the vehicle's own decel).
pub fn speed_command(
    config: &PlannerConfig,
    decision: &Decision,
    max_speed: f64,
    distance: f64,
) -> Option<f64> {
    match decision {
        Decision::Go => None,
        Decision::Stop { .. } => {
            let room = (distance - config.stop_margin).max(0.0);
            let profile = (2.0 * config.stop_decel * room).sqrt();
            Some(profile.min(max_speed.max(0.0)))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use extract::{Boundary, DiaKey, DiaState, Relation};
    use scene::PathId;

    const EGO: u32 = 1;
    const MAJOR: u32 = 2;
    const E_PATH: PathId = PathId(0);
    const X_PATH: PathId = PathId(1);

    fn bound(kind: BoundaryKind, s: f64) -> Boundary {
        Boundary {
            kind,
            s,
            v: 10.0,
            a: 0.0,
            d_lat: 0.0,
        }
    }

    fn dia(path: PathId, front: (BoundaryKind, f64), rear: (BoundaryKind, f64)) -> Dia {
        Dia {
            key: DiaKey {
                path,
                front: front.0,
                rear: rear.0,
            },
            front: bound(front.0, front.1),
            rear: bound(rear.0, rear.1),
            theta: 0.0,
            point_s: 50.0,
            state: DiaState::Moving,
            relation: Relation::ThroughPoint,
        }
    }

    /// A vehicle's view: owned DIAs, lent to the planner as [`Seen`].
    struct View {
        vehicle: u32,
        distance: f64,
        dias: Vec<Dia>,
    }

    impl View {
        fn seen(&self) -> Seen<'_> {
            Seen {
                vehicle: self.vehicle,
                distance: self.distance,
                length: 5.0,
                dias: &self.dias,
            }
        }
    }

    fn frame(vehicle: u32, distance: f64, dias: Vec<Dia>) -> View {
        View {
            vehicle,
            distance,
            dias,
        }
    }

    /// E 20 m before P on its path (front bumper at s = 30, P at s = 50), nobody else
    /// on it: the major-road vehicle X sees two gaps of E's stream, free road ahead of
    /// E (node 1) and the gap behind E (node 2), besides its own lane (node 0).
    fn conflict() -> (View, View) {
        let ego = frame(
            EGO,
            20.0,
            vec![dia(
                E_PATH,
                (BoundaryKind::Free, 150.0),
                (BoundaryKind::Vehicle(EGO), 30.0),
            )],
        );
        let x = frame(
            MAJOR,
            15.0,
            vec![
                dia(
                    X_PATH,
                    (BoundaryKind::Free, 150.0),
                    (BoundaryKind::Vehicle(MAJOR), 35.0),
                ),
                dia(
                    E_PATH,
                    (BoundaryKind::Free, 150.0),
                    (BoundaryKind::Vehicle(EGO), 30.0),
                ),
                dia(
                    E_PATH,
                    (BoundaryKind::Vehicle(EGO), 25.0),
                    (BoundaryKind::Range, -50.0),
                ),
            ],
        );
        (ego, x)
    }

    fn says(probs: [f64; 3], y_t: f64) -> Prediction {
        let g = |w: f64| Gaussian3 {
            weight: w,
            mean: [0.0, 0.0, y_t],
            cov: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.25]],
        };
        Prediction {
            probs: probs.to_vec(),
            mixtures: vec![vec![g(1.0)]; 3],
        }
    }

    #[test]
    fn a_vehicle_said_to_pass_ahead_soon_stops_the_planner_and_one_said_to_pass_behind_lets_it_go()
    {
        let (ego, x) = conflict();
        let config = PlannerConfig::default();
        // X inserts ahead of E (free road ahead of E) in 1 s: E stops.
        let ahead = says([0.05, 0.9, 0.05], 1.0);
        assert_eq!(
            decide(&config, &ego.seen(), 8.0, &[(x.seen(), &ahead)]),
            Decision::Stop {
                vehicle: MAJOR,
                p_ahead: 0.9 * normal_cdf((time_to_point(20.0, 8.0, 2.0) + 1.5 - 1.0) / 0.5)
            }
        );
        // X inserts behind E: E goes.
        let behind = says([0.05, 0.05, 0.9], 1.0);
        assert_eq!(
            decide(&config, &ego.seen(), 8.0, &[(x.seen(), &behind)]),
            Decision::Go
        );
        // X passes ahead, but long after E has cleared P: E goes.
        let late = says([0.05, 0.9, 0.05], 30.0);
        assert_eq!(
            decide(&config, &ego.seen(), 8.0, &[(x.seen(), &late)]),
            Decision::Go
        );
        // Without a mixture only the probability counts.
        let no_time = Prediction {
            probs: vec![0.05, 0.9, 0.05],
            mixtures: vec![],
        };
        assert!(matches!(
            decide(&config, &ego.seen(), 8.0, &[(x.seen(), &no_time)]),
            Decision::Stop { p_ahead, .. } if (p_ahead - 0.9).abs() < 1e-12
        ));
    }

    #[test]
    fn an_answer_that_is_not_a_number_stops_the_planner() {
        let (ego, x) = conflict();
        let nan = Prediction {
            probs: vec![0.0, f64::NAN, 0.0],
            mixtures: vec![],
        };
        assert!(matches!(
            decide(&PlannerConfig::default(), &ego.seen(), 8.0, &[(x.seen(), &nan)]),
            Decision::Stop { p_ahead, .. } if p_ahead == 1.0
        ));
    }

    #[test]
    fn the_threshold_is_where_the_decision_flips() {
        let (ego, x) = conflict();
        let answer = Prediction {
            probs: vec![0.4, 0.6, 0.0],
            mixtures: vec![],
        };
        for (threshold, stops) in [(0.5, true), (0.6, true), (0.61, false), (0.9, false)] {
            let config = PlannerConfig {
                threshold,
                ..PlannerConfig::default()
            };
            let d = decide(&config, &ego.seen(), 5.0, &[(x.seen(), &answer)]);
            assert_eq!(matches!(d, Decision::Stop { .. }), stops, "{threshold}");
        }
    }

    #[test]
    fn a_gap_nearer_the_point_than_the_ego_is_ahead_of_it_and_the_ego_itself_is_never_a_conflict() {
        let lead = 9;
        // E's stream: a leader between E and P; X's gaps: ahead of the leader, between
        // the leader and E, behind E.
        let x = frame(
            MAJOR,
            10.0,
            vec![
                dia(
                    E_PATH,
                    (BoundaryKind::Free, 150.0),
                    (BoundaryKind::Vehicle(lead), 45.0),
                ),
                dia(
                    E_PATH,
                    (BoundaryKind::Vehicle(lead), 40.0),
                    (BoundaryKind::Vehicle(EGO), 30.0),
                ),
                dia(
                    E_PATH,
                    (BoundaryKind::Vehicle(EGO), 25.0),
                    (BoundaryKind::Range, -50.0),
                ),
            ],
        );
        let only = |j: usize| Prediction {
            probs: (0..3).map(|i| if i == j { 1.0 } else { 0.0 }).collect(),
            mixtures: vec![],
        };
        let p = |j| p_passes_ahead(&x.seen(), &only(j), EGO, 5.0, 10.0);
        assert_eq!((p(0), p(1), p(2)), (1.0, 1.0, 0.0));
        let (ego, _) = conflict();
        let itself = frame(EGO, 20.0, x.dias.clone());
        assert_eq!(
            decide(
                &PlannerConfig::default(),
                &ego.seen(),
                5.0,
                &[(itself.seen(), &only(0))]
            ),
            Decision::Go
        );
        // X sees nothing of E's stream: no conflict with E.
        let blind = frame(MAJOR, 10.0, vec![x.dias[0].clone()]);
        assert_eq!(p_passes_ahead(&blind.seen(), &only(0), EGO, 5.0, 10.0), 0.0);
    }

    #[test]
    fn a_stop_brakes_to_stand_before_the_point_and_a_go_hands_back_to_sumo() {
        let config = PlannerConfig::default();
        let stop = Decision::Stop {
            vehicle: MAJOR,
            p_ahead: 1.0,
        };
        assert_eq!(speed_command(&config, &Decision::Go, 13.9, 30.0), None);
        // Far away: at most the lane's limit.
        assert_eq!(speed_command(&config, &stop, 13.9, 100.0), Some(13.9));
        // At the margin: stand.
        assert_eq!(speed_command(&config, &stop, 13.9, 1.0), Some(0.0));
        // Close: the braking curve's speed (also for a vehicle that stopped short).
        let near = speed_command(&config, &stop, 13.9, 3.0).expect("a speed");
        assert!((near - (2.0f64 * 2.5 * 2.0).sqrt()).abs() < 1e-12, "{near}");
    }

    #[test]
    fn times_to_the_point() {
        assert!((time_to_point(20.0, 10.0, 0.0) - 2.0).abs() < 1e-12);
        // From standstill at 2 m/s²: 20 = t² → t = √20.
        assert!((time_to_point(20.0, 0.0, 2.0) - 20f64.sqrt()).abs() < 1e-12);
        assert_eq!(time_to_point(20.0, 0.0, 0.0), f64::INFINITY);
    }
}
