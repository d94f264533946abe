//! What a generated scene must satisfy: static checks on the built net, and a SUMO run
//! with no collisions, no teleports, no gridlock and enough interactions in its first
//! `validate_s` seconds, that then goes on until the network empties.

use std::collections::HashMap;

use serde::Serialize;
use sim_api::{Simulation, Standstill, StandstillDetector, StepSnapshot};
use sumo_net::Net;

/// A property of the built network that the recipe promises.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "check", rename_all = "snake_case")]
pub enum StaticCheck {
    /// netconvert kept a `<roundabout>` element.
    Roundabout,
    /// Every link at `node` from these edges has a state among `allowed`.
    LinkStates {
        node: String,
        from_edges: Vec<String>,
        allowed: String,
    },
    /// At least one link at `node` has this state.
    SomeLink { node: String, state: char },
    /// `node` is a traffic-light junction with a program controlling every link.
    Signalised { node: String },
    /// Every program passes through yellow whenever a link goes from green to red.
    YellowBeforeRed,
    /// The edge's outermost lane is an acceleration lane.
    AccelerationLane { edge: String },
}

/// The outcome of one check, as scenario.json records it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CheckOutcome {
    pub check: String,
    pub passed: bool,
    pub detail: String,
}

impl CheckOutcome {
    fn new(check: impl Into<String>, passed: bool, detail: impl Into<String>) -> Self {
        Self {
            check: check.into(),
            passed,
            detail: detail.into(),
        }
    }
}

/// Runs the static checks against a parsed net.
pub fn check_net(net: &Net, checks: &[StaticCheck]) -> Vec<CheckOutcome> {
    checks.iter().map(|c| check_one(net, c)).collect()
}

fn check_one(net: &Net, check: &StaticCheck) -> CheckOutcome {
    match check {
        StaticCheck::Roundabout => CheckOutcome::new(
            "roundabout",
            !net.roundabouts.is_empty(),
            format!("{} <roundabout> elements", net.roundabouts.len()),
        ),
        StaticCheck::LinkStates {
            node,
            from_edges,
            allowed,
        } => {
            let name = format!("link_states:{node}:{}", from_edges.join("+"));
            let Some(junction) = net.junction(node) else {
                return CheckOutcome::new(name, false, format!("junction {node} is missing"));
            };
            let links: Vec<_> = net
                .junction_links(junction)
                .into_iter()
                .filter(|l| from_edges.contains(&l.from))
                .collect();
            let bad: Vec<String> = links
                .iter()
                .filter(|l| !l.state.chars().all(|c| allowed.contains(c)))
                .map(|l| format!("{}->{}={}", l.from, l.to, l.state))
                .collect();
            let passed = !links.is_empty() && bad.is_empty();
            let detail = if links.is_empty() {
                "no links from these edges".to_owned()
            } else if bad.is_empty() {
                format!("{} links, all in `{allowed}`", links.len())
            } else {
                format!("expected `{allowed}`, found {}", bad.join(", "))
            };
            CheckOutcome::new(name, passed, detail)
        }
        StaticCheck::SomeLink { node, state } => {
            let name = format!("some_link:{node}:{state}");
            let found = net
                .junction(node)
                .map(|j| {
                    net.junction_links(j)
                        .iter()
                        .filter(|l| l.state.starts_with(*state))
                        .count()
                })
                .unwrap_or(0);
            CheckOutcome::new(name, found > 0, format!("{found} links in state `{state}`"))
        }
        StaticCheck::Signalised { node } => {
            let name = format!("signalised:{node}");
            let Some(junction) = net.junction(node) else {
                return CheckOutcome::new(name, false, format!("junction {node} is missing"));
            };
            let links = net.junction_links(junction);
            let uncontrolled = links
                .iter()
                .filter(|l| l.tl.is_none() || l.link_index.is_none())
                .count();
            let program = net
                .tl_logics
                .iter()
                .any(|t| Some(t.id.as_str()) == links.first().and_then(|l| l.tl.as_deref()));
            let passed = junction.kind.starts_with("traffic_light")
                && program
                && uncontrolled == 0
                && !links.is_empty();
            CheckOutcome::new(
                name,
                passed,
                format!(
                    "type {}, program {program}, {uncontrolled} of {} links uncontrolled",
                    junction.kind,
                    links.len()
                ),
            )
        }
        StaticCheck::YellowBeforeRed => {
            let mut bad = Vec::new();
            for logic in &net.tl_logics {
                let phases: Vec<Vec<char>> = logic
                    .phases
                    .iter()
                    .map(|p| p.state.chars().collect())
                    .collect();
                for (k, phase) in phases.iter().enumerate() {
                    let next = &phases[(k + 1) % phases.len()];
                    for (i, (&a, &b)) in phase.iter().zip(next).enumerate() {
                        if matches!(a, 'G' | 'g') && b == 'r' {
                            bad.push(format!("{} link {i} phase {k}", logic.id));
                        }
                    }
                }
            }
            let passed = !net.tl_logics.is_empty() && bad.is_empty();
            CheckOutcome::new(
                "yellow_before_red",
                passed,
                if bad.is_empty() {
                    format!("{} programs", net.tl_logics.len())
                } else {
                    format!("green straight to red: {}", bad.join(", "))
                },
            )
        }
        StaticCheck::AccelerationLane { edge } => {
            let ok = net
                .edge(edge)
                .and_then(|e| e.lanes.first())
                .is_some_and(|l| l.acceleration);
            CheckOutcome::new(
                format!("acceleration_lane:{edge}"),
                ok,
                format!("{edge}_0 acceleration={ok}"),
            )
        }
    }
}

/// Where interactions are counted during the validation run.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct InteractionZones {
    pub junctions: Vec<String>,
    pub lane_change_edges: Vec<String>,
}

/// What the validation run saw.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct RunStats {
    pub simulated_s: f64,
    pub departed: usize,
    pub arrived: usize,
    pub collisions: u64,
    pub teleports: u64,
    /// The longest time any vehicle stood still (speed < 0.1 m/s), s.
    pub max_standstill_s: f64,
    /// Vehicles in the network at the end of the run, and how many of them stood still.
    pub running_at_end: usize,
    pub stopped_at_end: usize,
    /// Entries into a conflict junction (or lane changes on an acceleration lane) with
    /// another vehicle on a different lane within 30 m at that step.
    pub interactions: u64,
}

/// Radius within which another vehicle makes an entry an interaction, m.
const INTERACTION_RADIUS_M: f64 = 30.0;

/// How long after the demand ends the validation run may go on before a scene that has
/// not emptied is rejected, s. A scene below capacity clears its queues soon after its
/// last departure: the default suite's accepted scenes empty 15–413 s after it (median
/// 39 s; the slowest are signalised 6–8-leg roundabouts). Ten minutes keeps those, and
/// bounds what a network that crawls without quite standing still costs to find out (the
/// suite had one: nearly frozen for 200 s, empty 617 s after its demand).
pub const DRAIN_BOUND_S: f64 = 600.0;

/// Watches the whole validation run for a standstill (nobody advancing while vehicles
/// remain) and keeps the first one.
#[derive(Debug, Clone)]
pub struct StandstillWatch {
    detector: StandstillDetector,
    found: Option<Standstill>,
}

impl StandstillWatch {
    pub fn new(limit_s: f64) -> Self {
        Self {
            detector: StandstillDetector::new(limit_s),
            found: None,
        }
    }

    /// Reads a step; whether a standstill has been found by now.
    fn observe(&mut self, snapshot: &StepSnapshot) -> bool {
        if self.found.is_none() {
            self.found = self.detector.observe(snapshot);
        }
        self.found.is_some()
    }
}

/// How the validation run went on after its first `validate_s` seconds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DrainStats {
    /// The run stops here if the network has not emptied: the demand's end plus
    /// [`DRAIN_BOUND_S`], s.
    pub bound_s: f64,
    /// How long nobody may advance while vehicles remain, s
    /// ([`sim_api::standstill::standstill_limit_s`]).
    pub standstill_limit_s: f64,
    /// When every vehicle had departed and none was left, s.
    pub emptied_s: Option<f64>,
    /// Vehicles in the network when the run stopped.
    pub left: usize,
    /// The standstill that stopped the run, if any.
    pub standstill: Option<Standstill>,
}

/// Steps `sim` for `seconds` and measures the run; `watch` sees every step.
pub fn measure_run<S: Simulation>(
    sim: &mut S,
    zones: &InteractionZones,
    seconds: f64,
    watch: &mut StandstillWatch,
) -> Result<RunStats, S::Error> {
    let mut stats = RunStats::default();
    let mut previous_lane: HashMap<String, String> = HashMap::new();
    let mut still_since: HashMap<String, f64> = HashMap::new();
    let prefixes: Vec<String> = zones.junctions.iter().map(|j| format!(":{j}_")).collect();
    while stats.simulated_s < seconds - 1e-9 {
        let snapshot = sim.step()?;
        watch.observe(snapshot);
        stats.simulated_s = snapshot.time;
        stats.departed += snapshot.departed.len();
        stats.arrived += snapshot.arrived.len();
        stats.collisions += u64::from(snapshot.collisions);
        stats.teleports += u64::from(snapshot.teleports);
        for (i, v) in snapshot.vehicles.iter().enumerate() {
            let lane = v.lane.as_str();
            let before = previous_lane.get(v.id.as_str()).map(String::as_str);
            if let Some(event) = before
                .filter(|b| *b != lane)
                .and_then(|b| zone_event(b, lane, &prefixes, &zones.lane_change_edges))
                && has_neighbour(snapshot, i, event)
            {
                stats.interactions += 1;
            }
            if v.speed < 0.1 {
                let since = *still_since
                    .entry(v.id.as_str().to_owned())
                    .or_insert(snapshot.time);
                stats.max_standstill_s = stats.max_standstill_s.max(snapshot.time - since);
            } else {
                still_since.remove(v.id.as_str());
            }
            previous_lane.insert(v.id.as_str().to_owned(), lane.to_owned());
        }
        stats.running_at_end = snapshot.vehicles.len();
        stats.stopped_at_end = snapshot.vehicles.iter().filter(|v| v.speed < 0.1).count();
        for gone in &snapshot.arrived {
            previous_lane.remove(gone.as_str());
            still_since.remove(gone.as_str());
        }
        if !sim.has_pending_vehicles() {
            break;
        }
    }
    Ok(stats)
}

/// Goes on stepping `sim` (after [`measure_run`]) until the network empties, `watch`
/// finds a standstill, or the simulation time reaches `bound_s`.
pub fn drain_run<S: Simulation>(
    sim: &mut S,
    bound_s: f64,
    watch: &mut StandstillWatch,
) -> Result<DrainStats, S::Error> {
    let mut emptied_s = None;
    while watch.found.is_none() {
        if !sim.has_pending_vehicles() {
            emptied_s = Some(sim.snapshot().time);
            break;
        }
        if sim.snapshot().time >= bound_s - 1e-9 {
            break;
        }
        let snapshot = sim.step()?;
        watch.observe(snapshot);
    }
    Ok(DrainStats {
        bound_s,
        standstill_limit_s: watch.detector.limit_s(),
        emptied_s,
        left: sim.snapshot().vehicles.len(),
        standstill: watch.found,
    })
}

fn edge_of(lane: &str) -> &str {
    lane.rsplit_once('_').map_or(lane, |(edge, _)| edge)
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ZoneEvent {
    /// Entering a conflict junction from outside it.
    JunctionEntry,
    /// Changing lanes within a listed edge.
    LaneChange,
}

fn zone_event(
    before: &str,
    now: &str,
    junction_prefixes: &[String],
    lane_change_edges: &[String],
) -> Option<ZoneEvent> {
    let inside = |lane: &str| {
        junction_prefixes
            .iter()
            .any(|p| lane.starts_with(p.as_str()))
    };
    if inside(now) && !inside(before) {
        Some(ZoneEvent::JunctionEntry)
    } else if edge_of(before) == edge_of(now) && lane_change_edges.iter().any(|e| e == edge_of(now))
    {
        Some(ZoneEvent::LaneChange)
    } else {
        None
    }
}

/// A junction entry interacts with vehicles on other lanes (a follower on the same lane
/// does not count); a lane change interacts with vehicles on the lane it enters.
fn has_neighbour(snapshot: &StepSnapshot, ego: usize, event: ZoneEvent) -> bool {
    let e = &snapshot.vehicles[ego];
    snapshot.vehicles.iter().enumerate().any(|(i, o)| {
        let relevant = match event {
            ZoneEvent::JunctionEntry => o.lane != e.lane,
            ZoneEvent::LaneChange => o.lane == e.lane,
        };
        i != ego && relevant && (o.x - e.x).hypot(o.y - e.y) <= INTERACTION_RADIUS_M
    })
}

/// The run's pass/fail checks.
pub fn judge_run(stats: &RunStats, min_interactions: u32) -> Vec<CheckOutcome> {
    vec![
        CheckOutcome::new(
            "no_collisions",
            stats.collisions == 0,
            format!("{} collisions", stats.collisions),
        ),
        CheckOutcome::new(
            "no_teleports",
            stats.teleports == 0,
            format!("{} teleports", stats.teleports),
        ),
        // Gridlock: someone waits for minutes, or most of the network stands at the end.
        CheckOutcome::new(
            "no_gridlock",
            stats.max_standstill_s <= 180.0 && stats.stopped_at_end * 5 <= stats.running_at_end * 3,
            format!(
                "longest standstill {:.1} s, {} of {} vehicles standing at the end",
                stats.max_standstill_s, stats.stopped_at_end, stats.running_at_end
            ),
        ),
        CheckOutcome::new(
            "interactions",
            stats.interactions >= u64::from(min_interactions),
            format!(
                "{} interactions (minimum {min_interactions})",
                stats.interactions
            ),
        ),
    ]
}

/// The drain's check: the network emptied, with no standstill on the way.
pub fn judge_drain(drain: &DrainStats) -> CheckOutcome {
    let detail = match (&drain.standstill, drain.emptied_s) {
        (Some(standstill), _) => format!("gridlock: {standstill}"),
        (None, None) => format!(
            "did not empty by {:.0} s ({} vehicles left)",
            drain.bound_s, drain.left
        ),
        (None, Some(t)) => format!("emptied at {t:.1} s"),
    };
    let passed = drain.standstill.is_none() && drain.emptied_s.is_some();
    CheckOutcome::new("empties", passed, detail)
}

#[cfg(test)]
mod tests {
    use sim_api::trace::RecordedTrace;
    use sim_api::{LaneId, VehicleId, VehicleState};

    use super::*;

    /// Three vehicles 100 m apart (no interactions) on their own lanes for `duration` s,
    /// at 15 m/s (an advance every step) except where `standing` says.
    fn trace(duration: f64, standing: impl Fn(f64) -> bool) -> RecordedTrace {
        let steps = (1..=(duration * 10.0).round() as u32)
            .map(|k| {
                let time = f64::from(k) * 0.1;
                let speed = if standing(time) { 0.0 } else { 15.0 };
                let vehicles = (0..3)
                    .map(|i| VehicleState {
                        id: VehicleId::new(format!("v{i}")),
                        x: f64::from(i) * 100.0,
                        y: 0.0,
                        heading_deg: 0.0,
                        speed,
                        accel: 0.0,
                        lane: LaneId::new(format!("e{i}_0")),
                        lane_pos: 0.0,
                        lateral_offset: 0.0,
                        route_index: 0,
                        next_signal: None,
                    })
                    .collect();
                StepSnapshot {
                    time,
                    vehicles,
                    ..StepSnapshot::default()
                }
            })
            .collect();
        RecordedTrace::new(steps)
    }

    /// The validation run as a scene runs it: 200 s judged, then the drain up to 900 s
    /// (300 s of demand + DRAIN_BOUND_S) with a 120 s standstill limit.
    fn validate(mut sim: RecordedTrace) -> (Vec<CheckOutcome>, DrainStats, f64) {
        let mut watch = StandstillWatch::new(120.0);
        let zones = InteractionZones::default();
        let run = measure_run(&mut sim, &zones, 200.0, &mut watch).expect("trace");
        let checks = judge_run(&run, 0);
        let drain = drain_run(&mut sim, 300.0 + DRAIN_BOUND_S, &mut watch).expect("trace");
        (checks, drain, sim.snapshot().time)
    }

    #[test]
    fn a_network_that_stands_still_after_the_window_is_rejected_as_gridlock() {
        // Moving until 260 s, then standing to 2000 s.
        let (checks, drain, stopped_at) = validate(trace(2000.0, |t| t >= 260.0));
        assert!(checks.iter().all(|c| c.passed), "{checks:?}");
        let outcome = judge_drain(&drain);
        assert!(!outcome.passed);
        assert_eq!(outcome.check, "empties");
        assert_eq!(
            outcome.detail,
            "gridlock: 3 vehicles stood still from 259.9 s for 120 s"
        );
        // The run stopped when the limit passed, not at the bound.
        assert!((stopped_at - 379.9).abs() < 0.15, "{stopped_at}");
        assert_eq!((drain.emptied_s, drain.left), (None, 3));
    }

    #[test]
    fn a_standstill_inside_the_window_rejects_even_if_it_resolved() {
        // Standing 130 s from 30 s: the window's own checks pass (moving at its end,
        // longest standstill under 180 s), the drain reports the standstill at once.
        let (checks, drain, stopped_at) = validate(trace(300.0, |t| (30.0..160.0).contains(&t)));
        assert!(checks.iter().all(|c| c.passed), "{checks:?}");
        let outcome = judge_drain(&drain);
        assert_eq!(
            outcome.detail,
            "gridlock: 3 vehicles stood still from 29.9 s for 120 s"
        );
        assert!((stopped_at - 200.0).abs() < 1e-6, "the drain took no step");
    }

    #[test]
    fn a_network_still_running_at_the_bound_did_not_empty() {
        let (_, drain, stopped_at) = validate(trace(2000.0, |_| false));
        let outcome = judge_drain(&drain);
        assert!(!outcome.passed);
        assert_eq!(outcome.detail, "did not empty by 900 s (3 vehicles left)");
        assert!((stopped_at - 900.0).abs() < 0.05, "{stopped_at}");
    }

    #[test]
    fn a_network_that_empties_passes_and_says_when() {
        // The trace ends (nothing pending) at 340 s; a 100 s stop on the way is a wait.
        let (_, drain, _) = validate(trace(340.0, |t| (220.0..320.0).contains(&t)));
        let outcome = judge_drain(&drain);
        assert!(outcome.passed, "{outcome:?}");
        assert_eq!(outcome.detail, "emptied at 340.0 s");
    }

    #[test]
    fn zone_events() {
        let prefixes = vec![":C_".to_owned()];
        let accel = vec!["accel".to_owned()];
        assert_eq!(
            zone_event("in_s_0", ":C_3_0", &prefixes, &[]),
            Some(ZoneEvent::JunctionEntry)
        );
        assert_eq!(
            zone_event(":C_3_0", ":C_6_0", &prefixes, &[]),
            None,
            "moving on inside the junction"
        );
        assert_eq!(zone_event(":C_3_0", "out_w_0", &prefixes, &[]), None);
        assert_eq!(
            zone_event("accel_0", "accel_1", &[], &accel),
            Some(ZoneEvent::LaneChange)
        );
        assert_eq!(zone_event("main_in_0", "main_in_1", &[], &accel), None);
    }

    #[test]
    fn a_failed_run_check_names_itself() {
        let stats = RunStats {
            collisions: 1,
            departed: 10,
            arrived: 2,
            interactions: 0,
            running_at_end: 8,
            stopped_at_end: 7,
            ..RunStats::default()
        };
        let failed: Vec<String> = judge_run(&stats, 5)
            .into_iter()
            .filter(|c| !c.passed)
            .map(|c| c.check)
            .collect();
        assert_eq!(failed, ["no_collisions", "no_gridlock", "interactions"]);
    }
}
