//! The result of a comparison: agreement per event kind, every disagreement, and what the
//! oracle itself saw — serialisable, mergeable over scenes, printable as a table.

use std::fmt::Write;

use extract::EventKind;
use serde::Serialize;

use crate::observe::SumoLeader;

/// Follower-only disagreements printed by [`Validation::to_table`]; the rest are counted
/// (all of them are in the JSON).
const FOLLOWER_ROWS_SHOWN: usize = 20;

/// Counts for one kind of event (or all compared kinds).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Tally {
    /// Harness events.
    pub events: u64,
    /// Events the oracle has too: a passage of that vehicle at that point, or a lane
    /// change of that vehicle, within 0.1 s.
    pub found: u64,
    /// Found events whose leader the oracle names too (both none counts as agreement).
    pub leader_agree: u64,
    pub follower_agree: u64,
}

impl Tally {
    fn add(&mut self, other: &Tally) {
        self.events += other.events;
        self.found += other.found;
        self.leader_agree += other.leader_agree;
        self.follower_agree += other.follower_agree;
    }

    /// Share of events found (1 when there are none: nothing was missed).
    pub fn found_rate(&self) -> f64 {
        ratio(self.found, self.events)
    }

    /// Share of found events whose leader agrees.
    pub fn leader_rate(&self) -> f64 {
        ratio(self.leader_agree, self.found)
    }

    pub fn follower_rate(&self) -> f64 {
        ratio(self.follower_agree, self.found)
    }
}

fn ratio(n: u64, d: u64) -> f64 {
    if d == 0 { 1.0 } else { n as f64 / d as f64 }
}

/// One row of the table.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct KindRow {
    pub kind: EventKind,
    /// Stop-line events are counted but not compared: no passing order exists at a stop
    /// line (the event is the end of stage one, not a passage).
    pub compared: bool,
    #[serde(flatten)]
    pub tally: Tally,
}

/// What kind of disagreement a row is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Issue {
    /// The oracle has no such passage or lane change.
    NotFound,
    Leader,
    Follower,
    LeaderAndFollower,
}

/// One harness event the oracle disagrees with.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Disagreement {
    /// Set when validations of several scenes are merged.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub scene: Option<String>,
    pub time: f64,
    pub kind: EventKind,
    pub vehicle: String,
    /// The crossing's two internal lanes, the merge's shared lane, or a lane change's
    /// (from, to).
    pub lanes: Vec<String>,
    pub point: Option<u32>,
    pub issue: Issue,
    pub harness_leader: Option<String>,
    pub harness_follower: Option<String>,
    pub oracle_leader: Option<String>,
    pub oracle_follower: Option<String>,
    /// What the oracle saw around the event, to tell its mistakes from the harness's.
    pub note: String,
}

/// SUMO's own `getLeader` at every lane change the oracle saw, against the oracle's
/// leader along the route (SUMO's best lanes): reported so a reader sees both, not a
/// target.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct GetLeaderCheck {
    pub lane_changes: u64,
    /// The same vehicle within the window (or none within it on both sides).
    pub agree: u64,
    /// `getLeader` names a vehicle on no lane of the ego's route nor beside one: a link
    /// leader inside the junction ahead, on a diverging or a crossing link.
    pub link_leader_off_route: u64,
    /// `getLeader` names a vehicle on a lane beside the route's: it or the ego is part-way
    /// through a lane change (SUMO counts a vehicle on both lanes until it is across).
    pub part_way_lane_change: u64,
    /// Any other difference (each is in the event's note when the harness has the event).
    pub other: u64,
    /// Lane changes onto a lane that does not lead on along the route: the route's next
    /// lanes are those of the best lane SUMO points to.
    pub via_best_lane: u64,
}

impl GetLeaderCheck {
    pub(crate) fn record(&mut self, reason: SumoLeader) {
        self.lane_changes += 1;
        match reason {
            SumoLeader::Agree => self.agree += 1,
            SumoLeader::OffRoute => self.link_leader_off_route += 1,
            SumoLeader::PartWay => self.part_way_lane_change += 1,
            SumoLeader::Other => self.other += 1,
        }
    }

    fn add(&mut self, o: &GetLeaderCheck) {
        self.lane_changes += o.lane_changes;
        self.agree += o.agree;
        self.link_leader_off_route += o.link_leader_off_route;
        self.part_way_lane_change += o.part_way_lane_change;
        self.other += o.other;
        self.via_best_lane += o.via_best_lane;
    }
}

/// Why the harness's lane-change follower and SUMO's `getFollower` differ (the follower is
/// reported, not a target), one count per found lane-change event whose followers differ.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct FollowerReasons {
    /// `getFollower` names a vehicle on the lane the ego left: the ego is part-way across
    /// and SUMO keeps it on both lanes.
    pub on_lane_left: u64,
    /// The harness's follower is behind the ego on the target lane (by lane id).
    pub harness_on_target_lane: u64,
    /// The harness's follower is upstream of the target lane: on an internal lane or the
    /// lane before it, whose route continues onto it.
    pub harness_upstream: u64,
    /// `getFollower` names a vehicle within range, the harness none.
    pub harness_none: u64,
    pub other: u64,
}

impl FollowerReasons {
    pub(crate) fn record(&mut self, reason: FollowerReason) {
        match reason {
            FollowerReason::OnLaneLeft => self.on_lane_left += 1,
            FollowerReason::HarnessOnTargetLane => self.harness_on_target_lane += 1,
            FollowerReason::HarnessUpstream => self.harness_upstream += 1,
            FollowerReason::HarnessNone => self.harness_none += 1,
            FollowerReason::Other => self.other += 1,
        }
    }

    fn add(&mut self, o: &FollowerReasons) {
        self.on_lane_left += o.on_lane_left;
        self.harness_on_target_lane += o.harness_on_target_lane;
        self.harness_upstream += o.harness_upstream;
        self.harness_none += o.harness_none;
        self.other += o.other;
    }
}

/// A follower disagreement's reason (see [`FollowerReasons`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum FollowerReason {
    OnLaneLeft,
    HarnessOnTargetLane,
    HarnessUpstream,
    HarnessNone,
    Other,
}

/// What the oracle recorded, to judge the oracle itself.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct OracleCounts {
    pub steps: u64,
    /// `getJunctionFoes` calls made to learn zone centres.
    pub foe_queries: u64,
    /// Ordered lane pairs whose zone centre SUMO showed.
    pub zone_centres: u64,
    /// Ordered lane pairs of the map's crossings SUMO never showed: their centre is the
    /// map's (see `Oracle::compare`).
    pub map_centres: u64,
    /// Crossing events judged with at least one centre from the map.
    pub events_on_map_centres: u64,
    /// Largest difference between two readings of one zone centre, m.
    pub zone_spread_max_m: f64,
    /// Largest distance between the map's crossing point and SUMO's zone centre, m.
    pub map_offset_max_m: f64,
    pub crossing_passages: u64,
    /// Arrivals on a normal lane out of a junction.
    pub entries: u64,
    /// Of those, arrivals beside the link's own exit lane (lane changed as it left).
    pub beside_entries: u64,
    pub lane_changes: u64,
    /// Lane switches into or inside a junction (no passage is taken from those steps).
    pub junction_lane_switches: u64,
    /// Steps between normal lanes that no chain of links explains (should stay 0).
    pub unresolved_moves: u64,
    pub get_leader: GetLeaderCheck,
}

impl OracleCounts {
    fn add(&mut self, o: &OracleCounts) {
        self.steps += o.steps;
        self.foe_queries += o.foe_queries;
        self.zone_centres += o.zone_centres;
        self.map_centres += o.map_centres;
        self.events_on_map_centres += o.events_on_map_centres;
        self.zone_spread_max_m = self.zone_spread_max_m.max(o.zone_spread_max_m);
        self.map_offset_max_m = self.map_offset_max_m.max(o.map_offset_max_m);
        self.crossing_passages += o.crossing_passages;
        self.entries += o.entries;
        self.beside_entries += o.beside_entries;
        self.lane_changes += o.lane_changes;
        self.junction_lane_switches += o.junction_lane_switches;
        self.unresolved_moves += o.unresolved_moves;
        self.get_leader.add(&o.get_leader);
    }
}

/// The oracle's verdict on a run's (or several runs') insertion events.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Validation {
    /// One row per event kind, in [`KINDS`] order.
    pub kinds: Vec<KindRow>,
    /// The compared kinds together.
    pub all: Tally,
    pub disagreements: Vec<Disagreement>,
    /// Why lane-change followers differ.
    pub lane_change_followers: FollowerReasons,
    pub oracle: OracleCounts,
    /// Examples of steps no chain of SUMO's links explains (`oracle.unresolved_moves`).
    pub unresolved: Vec<String>,
}

/// The kinds of the table, in order; the last is not compared.
pub const KINDS: [EventKind; 4] = [
    EventKind::Crossing,
    EventKind::Merge,
    EventKind::LaneChange,
    EventKind::StopLine,
];

impl Default for Validation {
    fn default() -> Self {
        Self {
            kinds: KINDS
                .iter()
                .map(|&kind| KindRow {
                    kind,
                    compared: kind != EventKind::StopLine,
                    tally: Tally::default(),
                })
                .collect(),
            all: Tally::default(),
            disagreements: Vec::new(),
            lane_change_followers: FollowerReasons::default(),
            oracle: OracleCounts::default(),
            unresolved: Vec::new(),
        }
    }
}

impl Validation {
    /// The row of one kind.
    pub fn row(&self, kind: EventKind) -> Tally {
        self.kinds
            .iter()
            .find(|r| r.kind == kind)
            .map(|r| r.tally)
            .unwrap_or_default()
    }

    pub(crate) fn row_mut(&mut self, kind: EventKind) -> &mut Tally {
        let k = KINDS.iter().position(|&x| x == kind).unwrap_or(0);
        &mut self.kinds[k].tally
    }

    /// Recomputes [`Validation::all`] from the compared rows.
    pub(crate) fn total(&mut self) {
        let mut all = Tally::default();
        for row in self.kinds.iter().filter(|r| r.compared) {
            all.add(&row.tally);
        }
        self.all = all;
    }

    /// Adds another run's validation; its disagreements are tagged with `scene`.
    pub fn merge(&mut self, scene: &str, other: &Validation) {
        for row in &other.kinds {
            self.row_mut(row.kind).add(&row.tally);
        }
        self.disagreements
            .extend(other.disagreements.iter().cloned().map(|mut d| {
                d.scene.get_or_insert_with(|| scene.to_owned());
                d
            }));
        self.oracle.add(&other.oracle);
        self.lane_change_followers.add(&other.lane_change_followers);
        self.unresolved
            .extend(other.unresolved.iter().map(|u| format!("{scene}: {u}")));
        self.total();
    }

    /// The summary table, then every disagreement on presence or leader (follower-only
    /// ones: the first few).
    pub fn to_table(&self) -> String {
        let mut out = String::new();
        let _ = writeln!(
            out,
            "{:<12} {:>7} {:>7} {:>8} {:>7} {:>8} {:>8} {:>9}",
            "kind", "events", "found", "found%", "leader", "leader%", "follower", "follower%"
        );
        for row in &self.kinds {
            if row.compared {
                table_row(&mut out, kind_name(row.kind), &row.tally);
            } else {
                let _ = writeln!(
                    out,
                    "{:<12} {:>7}   not compared (no passing order at a stop line)",
                    kind_name(row.kind),
                    row.tally.events
                );
            }
        }
        table_row(&mut out, "all compared", &self.all);
        self.oracle_line(&mut out);
        self.lane_change_lines(&mut out);
        for u in &self.unresolved {
            let _ = writeln!(out, "unresolved step: {u}");
        }
        self.disagreement_lines(&mut out);
        out
    }

    fn oracle_line(&self, out: &mut String) {
        let o = &self.oracle;
        let _ = writeln!(
            out,
            "oracle: {} steps, {} zone centres from SUMO (spread ≤ {:.1e} m, map within {:.3} m), \
             {} from the map ({} events on them), \
             {} crossing passages, {} entries ({} beside), {} lane changes, \
             {} lane switches in junctions, {} unresolved moves",
            o.steps,
            o.zone_centres,
            o.zone_spread_max_m,
            o.map_offset_max_m,
            o.map_centres,
            o.events_on_map_centres,
            o.crossing_passages,
            o.entries,
            o.beside_entries,
            o.lane_changes,
            o.junction_lane_switches,
            o.unresolved_moves
        );
    }

    fn lane_change_lines(&self, out: &mut String) {
        let g = &self.oracle.get_leader;
        let _ = writeln!(
            out,
            "lane changes: leader = nearest along SUMO's best lanes (route-aware); SUMO's \
             getLeader agrees in {} of {} ({:.2} %); differs: link leader off the route {}, \
             part-way lane change {}, other {}; {} onto a lane that does not lead on (next \
             lanes from the best lane)",
            g.agree,
            g.lane_changes,
            100.0 * ratio(g.agree, g.lane_changes),
            g.link_leader_off_route,
            g.part_way_lane_change,
            g.other,
            g.via_best_lane
        );
        let f = &self.lane_change_followers;
        let _ = writeln!(
            out,
            "lane-change follower disagreements (getFollower, not a target): on the lane the \
             ego left {}, harness follower on the target lane {}, upstream of it {}, harness \
             none {}, other {}",
            f.on_lane_left, f.harness_on_target_lane, f.harness_upstream, f.harness_none, f.other
        );
    }

    fn disagreement_lines(&self, out: &mut String) {
        if self.disagreements.is_empty() {
            let _ = writeln!(out, "no disagreements");
            return;
        }
        let _ = writeln!(out, "disagreements ({}):", self.disagreements.len());
        let mut followers_left = FOLLOWER_ROWS_SHOWN;
        let mut hidden = 0;
        for d in &self.disagreements {
            if d.issue == Issue::Follower {
                if followers_left == 0 {
                    hidden += 1;
                    continue;
                }
                followers_left -= 1;
            }
            let _ = writeln!(out, "  {}", d.line());
        }
        if hidden > 0 {
            let _ = writeln!(
                out,
                "  … and {hidden} more follower-only disagreements (all are in the JSON)"
            );
        }
    }
}

impl Disagreement {
    /// One line: where, what the harness says, what SUMO says, and the oracle's note.
    pub fn line(&self) -> String {
        let opt = |v: &Option<String>| v.clone().unwrap_or_else(|| "-".into());
        format!(
            "{}t={:.2} {} {} {} lanes={} point={} | harness leader={} follower={} | oracle leader={} follower={} | {}",
            self.scene
                .as_ref()
                .map(|s| format!("{s}: "))
                .unwrap_or_default(),
            self.time,
            kind_name(self.kind),
            issue_name(self.issue),
            self.vehicle,
            self.lanes.join(","),
            self.point.map_or("-".into(), |p| p.to_string()),
            opt(&self.harness_leader),
            opt(&self.harness_follower),
            opt(&self.oracle_leader),
            opt(&self.oracle_follower),
            self.note
        )
    }
}

fn table_row(out: &mut String, name: &str, t: &Tally) {
    let _ = writeln!(
        out,
        "{:<12} {:>7} {:>7} {:>8.2} {:>7} {:>8.2} {:>8} {:>9.2}",
        name,
        t.events,
        t.found,
        100.0 * t.found_rate(),
        t.leader_agree,
        100.0 * t.leader_rate(),
        t.follower_agree,
        100.0 * t.follower_rate()
    );
}

pub(crate) fn kind_name(kind: EventKind) -> &'static str {
    match kind {
        EventKind::Crossing => "crossing",
        EventKind::Merge => "merge",
        EventKind::LaneChange => "lane_change",
        EventKind::StopLine => "stop_line",
    }
}

fn issue_name(issue: Issue) -> &'static str {
    match issue {
        Issue::NotFound => "NOT-FOUND",
        Issue::Leader => "LEADER",
        Issue::Follower => "FOLLOWER",
        Issue::LeaderAndFollower => "LEADER+FOLLOWER",
    }
}
