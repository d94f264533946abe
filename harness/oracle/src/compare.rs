//! Matching the harness's events with what the oracle recorded: passing orders at
//! crossings and merges, SUMO's neighbours at lane changes.

use std::collections::HashMap;

use extract::{EventKind, InsertionEvent};

use crate::lanes;
use crate::names::Name;
use crate::observe::{LaneChange, Neighbour, Oracle, PointLanes, SumoLeader};
use crate::validation::{Disagreement, FollowerReason, Issue, Validation};

/// An event and the oracle's passage or lane change match when their times differ by at
/// most this, s (one step, plus rounding).
const MATCH_S: f64 = sim_api::STEP_LENGTH + 1e-6;

/// Passers at one point, by time then id (the harness orders ties the same way).
type Order = Vec<(f64, Name)>;

/// What the oracle says about one event.
struct Verdict {
    lanes: Vec<String>,
    found: bool,
    leader: Option<String>,
    follower: Option<String>,
    note: String,
    /// For a lane change: why SUMO's follower differs from the harness's, if it does.
    follower_reason: Option<FollowerReason>,
}

impl Oracle {
    /// Matches every event against the recorded run. Crossing and merge events are looked
    /// up in the point's passing order (the passer just before the ego is the leader, the
    /// one just after — up to the first step past T_max, as long as the harness waits —
    /// the follower); lane
    /// changes in SUMO's lane changes; stop-line events are only counted.
    pub fn compare(&self, events: &[InsertionEvent]) -> Validation {
        let crossings = self.crossing_passages();
        let mut out = Validation::default();
        for e in events {
            let verdict = match e.kind {
                EventKind::StopLine => {
                    out.row_mut(e.kind).events += 1;
                    continue;
                }
                EventKind::Crossing | EventKind::Merge => {
                    let mut verdict = self.judge_passage(e, &crossings);
                    if let Some(note) = e
                        .point
                        .and_then(|p| self.points.get(&p))
                        .and_then(|at| self.map_centred(at))
                    {
                        out.oracle.events_on_map_centres += 1;
                        verdict.note = format!("{}; {note}", verdict.note);
                    }
                    verdict
                }
                EventKind::LaneChange => self.judge_lane_change(e),
            };
            record(&mut out, e, verdict);
        }
        let on_map = out.oracle.events_on_map_centres;
        out.oracle = self.counts;
        out.oracle.events_on_map_centres = on_map;
        out.oracle.zone_centres = self.zones.len() as u64;
        out.oracle.map_centres = self.map_centres().len() as u64;
        out.oracle.zone_spread_max_m = self.zones.max_spread();
        out.oracle.map_offset_max_m = self.map_offset_max();
        out.oracle.crossing_passages = crossings.values().map(|v| v.len() as u64).sum();
        out.oracle.lane_changes = self.lane_changes.len() as u64;
        out.unresolved.clone_from(&self.unresolved);
        out.total();
        out
    }

    /// Every passage of a zone centre: (lane, foe lane) → passers on `lane`.
    pub(crate) fn crossing_passages(&self) -> HashMap<(Name, Name), Order> {
        let centres = self.centres();
        let mut out: HashMap<(Name, Name), Order> = HashMap::new();
        for m in &self.moves {
            let Some(chain) = self.book.chains.get(m.chain as usize) else {
                continue;
            };
            for (&lane, &start) in chain.lanes.iter().zip(&chain.starts) {
                for &(foe, at) in centres.get(&lane).map_or(&[][..], Vec::as_slice) {
                    if let Some(t) = m.passage(start + at) {
                        out.entry((lane, foe)).or_default().push((t, m.vehicle));
                    }
                }
            }
        }
        out
    }

    /// Zone centres per lane: SUMO's, and the map's for the crossings whose zone SUMO
    /// never showed. `getJunctionFoes` lists a zone only while a foe approaches it and
    /// leaves some conflicts out altogether (seen at all-way stops), so without them
    /// those points could not be judged at all; the map's centres are held to SUMO's
    /// wherever both exist ([`OracleCounts::map_offset_max_m`]).
    fn centres(&self) -> HashMap<Name, Vec<(Name, f64)>> {
        let mut centres = self.zones.by_lane();
        for (lane, foe, at) in self.map_centres() {
            centres.entry(lane).or_default().push((foe, at));
        }
        centres
    }

    /// (lane, foe lane, position) of the map's crossing centres SUMO never showed.
    fn map_centres(&self) -> Vec<(Name, Name, f64)> {
        let mut out = Vec::new();
        for at in self.points.values() {
            if let PointLanes::Crossing { lanes, map_at } = *at {
                for (i, j) in [(0, 1), (1, 0)] {
                    if !self.zones.contains(lanes[i], lanes[j]) {
                        out.push((lanes[i], lanes[j], map_at[i]));
                    }
                }
            }
        }
        out.sort_by_key(|c| (c.0, c.1));
        out.dedup_by(|a, b| (a.0, a.1) == (b.0, b.1));
        out
    }

    /// The passing order at a harness point, and the lanes it is on.
    fn order(&self, at: &PointLanes, crossings: &HashMap<(Name, Name), Order>) -> Order {
        let mut order: Order = match *at {
            PointLanes::Crossing { lanes: [a, b], .. } => {
                let side = |k: (Name, Name)| crossings.get(&k).into_iter().flatten().copied();
                side((a, b)).chain(side((b, a))).collect()
            }
            PointLanes::Merge { lane } => self.entries.get(&lane).cloned().unwrap_or_default(),
        };
        order.sort_by(|x, y| {
            x.0.total_cmp(&y.0)
                .then_with(|| self.vehicles.name(x.1).cmp(self.vehicles.name(y.1)))
        });
        order
    }

    fn judge_passage(
        &self,
        e: &InsertionEvent,
        crossings: &HashMap<(Name, Name), Order>,
    ) -> Verdict {
        let Some(at) = e.point.and_then(|p| self.points.get(&p)) else {
            return Verdict::missing(Vec::new(), "the point is no crossing or merge of the map");
        };
        let lanes: Vec<String> = match *at {
            PointLanes::Crossing { lanes, .. } => lanes.to_vec(),
            PointLanes::Merge { lane } => vec![lane],
        }
        .into_iter()
        .map(|l| self.lanes.name(l).to_owned())
        .collect();
        let order = self.order(at, crossings);
        let ego = self.vehicles.get(&e.vehicle);
        let nearest = order
            .iter()
            .enumerate()
            .filter(|(_, p)| Some(p.1) == ego)
            .min_by(|a, b| (a.1.0 - e.time).abs().total_cmp(&(b.1.0 - e.time).abs()));
        let Some((k, &(t, _))) = nearest.filter(|(_, p)| (p.0 - e.time).abs() <= MATCH_S) else {
            let note = match nearest {
                Some((_, p)) => format!("the oracle's passage is at t={:.2}", p.0),
                None => self.why_no_passage(at),
            };
            return Verdict::missing(lanes, &note);
        };
        let leader = k
            .checked_sub(1)
            .map(|j| self.vehicles.name(order[j].1).to_owned());
        let follower = order
            .get(k + 1)
            .filter(|p| p.0 <= self.follower_deadline(t))
            .map(|p| self.vehicles.name(p.1).to_owned());
        Verdict {
            lanes,
            found: true,
            leader,
            follower,
            note: self.order_context(&order, k, e.leader.as_deref()),
            follower_reason: None,
        }
    }

    /// The last time a passer still counts as the follower of an event at `t`. The harness
    /// waits at most T_max for the follower and settles the event at the first step past
    /// that, with whatever passed up to that step; later passers are no follower.
    fn follower_deadline(&self, t: f64) -> f64 {
        let dt = self.step_length;
        let steps = ((t + self.config.t_max) / dt + 1e-6).floor() + 1.0;
        steps * dt + 1e-9
    }

    /// Why the ego has no passage at all.
    fn why_no_passage(&self, at: &PointLanes) -> String {
        match at {
            PointLanes::Crossing { .. } => "no oracle passage of this vehicle at the point".into(),
            PointLanes::Merge { .. } => "the oracle saw no entry of this vehicle".into(),
        }
    }

    /// The point's lanes whose centre is the map's, for the note.
    fn map_centred(&self, at: &PointLanes) -> Option<String> {
        let PointLanes::Crossing { lanes: [a, b], .. } = *at else {
            return None;
        };
        let from_map: Vec<&str> = [(a, b), (b, a)]
            .iter()
            .filter(|(l, f)| !self.zones.contains(*l, *f))
            .map(|(l, _)| self.lanes.name(*l))
            .collect();
        (!from_map.is_empty()).then(|| {
            format!(
                "zone centre on {} from the map (SUMO never showed it)",
                from_map.join(", ")
            )
        })
    }

    /// The passers around the ego (`[ ]`), and where the harness's leader passed.
    fn order_context(&self, order: &Order, k: usize, harness_leader: Option<&str>) -> String {
        let from = k.saturating_sub(3);
        let to = (k + 2).min(order.len());
        let around: Vec<String> = (from..to)
            .map(|j| {
                let (t, v) = order[j];
                let name = self.vehicles.name(v);
                if j == k {
                    format!("[{name}@{t:.2}]")
                } else {
                    format!("{name}@{t:.2}")
                }
            })
            .collect();
        let mut note = format!("order: {}", around.join(" "));
        if let Some(h) = harness_leader {
            match order.iter().find(|(_, v)| self.vehicles.name(*v) == h) {
                Some((t, _)) => note.push_str(&format!("; harness leader passed at {t:.2}")),
                None => note.push_str("; harness leader never passed here"),
            }
        }
        note
    }

    fn judge_lane_change(&self, e: &InsertionEvent) -> Verdict {
        let ego = self.vehicles.get(&e.vehicle);
        let nearest = self
            .lane_changes
            .iter()
            .filter(|c| Some(c.vehicle) == ego)
            .min_by(|a, b| (a.time - e.time).abs().total_cmp(&(b.time - e.time).abs()));
        let Some(change) = nearest.filter(|c| (c.time - e.time).abs() <= MATCH_S) else {
            let note = nearest.map_or("SUMO shows no lane change of this vehicle".into(), |c| {
                format!("SUMO's nearest lane change is at t={:.2}", c.time)
            });
            return Verdict::missing(Vec::new(), &note);
        };
        let name = |n: &Option<Neighbour>| {
            n.filter(|x| x.within)
                .map(|x| self.vehicles.name(x.vehicle).to_owned())
        };
        let follower = name(&change.follower);
        let (reason, why) = self.follower_reason(change, e.follower.as_deref());
        let mut note = self.neighbour_note(change);
        if follower != e.follower {
            note.push_str(&format!("; follower: {why}"));
        }
        Verdict {
            lanes: vec![
                self.lanes.name(change.from).to_owned(),
                self.lanes.name(change.to).to_owned(),
            ],
            found: true,
            leader: name(&change.leader),
            follower,
            note,
            follower_reason: Some(reason),
        }
    }

    fn show(&self, n: &Option<Neighbour>) -> String {
        match n {
            Some(x) => format!(
                "{} on {} at {:.1} m{}",
                self.vehicles.name(x.vehicle),
                x.lane.map_or("?", |l| self.lanes.name(l)),
                x.distance,
                if x.within { "" } else { " (beyond range)" }
            ),
            None => "none".into(),
        }
    }

    /// The route leader and SUMO's raw answers, with lanes and distances (also those
    /// beyond the ranges), how getLeader relates to the route leader, and the route.
    fn neighbour_note(&self, c: &LaneChange) -> String {
        let mut note = format!(
            "route leader {}; SUMO getLeader {}",
            self.show(&c.leader),
            self.show(&c.sumo_leader)
        );
        note.push_str(match c.sumo_leader_reason(&self.lanes) {
            SumoLeader::Agree => "",
            SumoLeader::OffRoute => {
                " [a link leader off the ego's route: SUMO also names vehicles on links it \
                 does not take]"
            }
            SumoLeader::PartWay => {
                " [on a lane beside the route's: part-way through a lane change, SUMO counts \
                 it on both lanes]"
            }
            SumoLeader::Other => " [differs]",
        });
        note.push_str(&format!(", getFollower {}", self.show(&c.follower)));
        let route: Vec<&str> = c.route.iter().map(|&(l, _)| self.lanes.name(l)).collect();
        note.push_str(&format!("; route {}", route.join(" ")));
        if c.via_best_lane {
            note.push_str(" (next lanes from the best lane)");
        }
        note
    }

    /// Why SUMO's `getFollower` and the harness's follower differ, as a class and a text.
    fn follower_reason(&self, c: &LaneChange, harness: Option<&str>) -> (FollowerReason, String) {
        let sumo = c.follower.filter(|n| n.within);
        if let Some(n) = sumo.filter(|n| n.lane == Some(c.from)) {
            return (
                FollowerReason::OnLaneLeft,
                format!(
                    "getFollower's {} is on the lane the ego left (the ego is part-way across; \
                     SUMO keeps it on both lanes)",
                    self.vehicles.name(n.vehicle)
                ),
            );
        }
        if let Some(h) = harness {
            let at = self
                .vehicles
                .get(h)
                .and_then(|hv| c.around.iter().find(|a| a.0 == hv));
            let Some(&(_, lane, pos)) = at else {
                return (
                    FollowerReason::Other,
                    format!("harness follower {h} not on a lane then"),
                );
            };
            let lane_name = self.lanes.name(lane);
            if lane == c.to {
                let rear = c.pos - self.lengths.get(&c.vehicle).copied().unwrap_or(0.0);
                return (
                    FollowerReason::HarnessOnTargetLane,
                    format!(
                        "harness follower {h} is behind on the target lane, {:.1} m from the \
                         ego's rear",
                        rear - pos
                    ),
                );
            }
            let same_edge = !lanes::is_internal(lane_name)
                && lanes::edge_of(lane_name) == lanes::edge_of(self.lanes.name(c.to));
            if same_edge {
                return (
                    FollowerReason::Other,
                    format!("harness follower {h} is on {lane_name} at {pos:.1}"),
                );
            }
            return (
                FollowerReason::HarnessUpstream,
                format!(
                    "harness follower {h} is upstream of the target lane, on {lane_name} at \
                     {pos:.1}"
                ),
            );
        }
        if sumo.is_some() {
            return (
                FollowerReason::HarnessNone,
                "the harness has no follower within range".into(),
            );
        }
        (FollowerReason::Other, "-".into())
    }

    /// How far the map's crossing points are from SUMO's zone centres, m.
    fn map_offset_max(&self) -> f64 {
        let mut worst: f64 = 0.0;
        for at in self.points.values() {
            if let PointLanes::Crossing { lanes, map_at } = *at {
                for (i, j) in [(0, 1), (1, 0)] {
                    if let Some(c) = self.zones.get(lanes[i], lanes[j]) {
                        worst = worst.max((c.at - map_at[i]).abs());
                    }
                }
            }
        }
        worst
    }
}

impl Verdict {
    fn missing(lanes: Vec<String>, note: &str) -> Self {
        Self {
            lanes,
            found: false,
            leader: None,
            follower: None,
            note: note.to_owned(),
            follower_reason: None,
        }
    }
}

/// Adds one event's verdict to the counts and, if they differ, to the disagreements.
fn record(out: &mut Validation, e: &InsertionEvent, v: Verdict) {
    let leader_ok = v.leader == e.leader;
    let follower_ok = v.follower == e.follower;
    if v.found
        && !follower_ok
        && let Some(reason) = v.follower_reason
    {
        out.lane_change_followers.record(reason);
    }
    let tally = out.row_mut(e.kind);
    tally.events += 1;
    let issue = if !v.found {
        Some(Issue::NotFound)
    } else {
        tally.found += 1;
        tally.leader_agree += u64::from(leader_ok);
        tally.follower_agree += u64::from(follower_ok);
        match (leader_ok, follower_ok) {
            (true, true) => None,
            (false, true) => Some(Issue::Leader),
            (true, false) => Some(Issue::Follower),
            (false, false) => Some(Issue::LeaderAndFollower),
        }
    };
    if let Some(issue) = issue {
        out.disagreements.push(Disagreement {
            scene: None,
            time: e.time,
            kind: e.kind,
            vehicle: e.vehicle.clone(),
            lanes: v.lanes,
            point: e.point,
            issue,
            harness_leader: e.leader.clone(),
            harness_follower: e.follower.clone(),
            oracle_leader: v.leader,
            oracle_follower: v.follower,
            note: v.note,
        });
    }
}
