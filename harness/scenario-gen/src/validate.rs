//! What a generated scene must satisfy: static checks on the built net, and a short SUMO
//! run with no collisions, no teleports, no gridlock and enough interactions.

use std::collections::HashMap;

use serde::Serialize;
use sim_api::{Simulation, StepSnapshot};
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

/// Steps `sim` for `seconds` and measures the run.
pub fn measure_run<S: Simulation>(
    sim: &mut S,
    zones: &InteractionZones,
    seconds: f64,
) -> Result<RunStats, S::Error> {
    let mut stats = RunStats::default();
    let mut previous_lane: HashMap<String, String> = HashMap::new();
    let mut still_since: HashMap<String, f64> = HashMap::new();
    let prefixes: Vec<String> = zones.junctions.iter().map(|j| format!(":{j}_")).collect();
    while stats.simulated_s < seconds - 1e-9 {
        let snapshot = sim.step()?;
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

#[cfg(test)]
mod tests {
    use super::*;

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
