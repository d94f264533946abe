//! Unit tests with hand-built snapshots and a fake SUMO whose answers are known.

use std::cell::RefCell;
use std::collections::HashMap;

use extract::{EventKind, ExtractConfig, InsertionEvent};
use scene::fixtures::NetBuilder;
use scene::math::point;
use scene::{Map, MapConfig, PointKind};
use sim_api::{
    BestLanes, JunctionFoe, LaneId, LaneLink, SimQueries, StepSnapshot, VehicleId, VehicleState,
};

use crate::lanes::{edge_of, is_lane_change};
use crate::names::Names;
use crate::observe::{LaneChange, Move, Neighbour, SumoLeader};
use crate::{Issue, Oracle, Validation};

#[derive(Debug)]
struct Unknown(String);

impl std::fmt::Display for Unknown {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "unknown {}", self.0)
    }
}

impl std::error::Error for Unknown {}

/// A conflict zone: centres on both internal lanes, half its length.
struct Zone {
    lane: &'static str,
    foe_lane: &'static str,
    centre: f64,
    foe_centre: f64,
}

const HALF_ZONE: f64 = 1.6;

/// A SUMO stand-in: static lanes and links, zones answered from where vehicles are now
/// (as `getJunctionFoes` does, for vehicles on a zone's lane or on the lane before it),
/// fixed leaders, followers, best lanes, lengths and min gaps.
#[derive(Default)]
struct FakeSim {
    lengths: HashMap<String, f64>,
    links: HashMap<String, Vec<LaneLink>>,
    /// Internal lane → the approach lane before it.
    approach: HashMap<String, String>,
    zones: Vec<Zone>,
    now: RefCell<HashMap<String, (String, f64)>>,
    leaders: HashMap<String, (String, f64)>,
    followers: HashMap<String, (String, f64)>,
    best: HashMap<String, Vec<BestLanes>>,
    lengths_of: HashMap<String, f64>,
    min_gaps: HashMap<String, f64>,
}

impl FakeSim {
    fn lane(&mut self, id: &str, length: f64, links: &[(&str, Option<&str>)]) {
        self.lengths.insert(id.into(), length);
        let links = links
            .iter()
            .map(|(to, via)| LaneLink {
                to: LaneId::new(*to),
                via: via.map(LaneId::new),
            })
            .collect();
        self.links.insert(id.into(), links);
    }

    /// Distance from a vehicle's front to position `at` on internal lane `lane`, if it is
    /// on that lane or on the lane before it.
    fn distance_to(&self, lane: &str, at: f64, (on, pos): &(String, f64)) -> Option<f64> {
        if on == lane {
            return Some(at - pos);
        }
        let before = self.approach.get(lane)?;
        (on == before).then(|| self.lengths[before] - pos + at)
    }
}

impl SimQueries for FakeSim {
    type Error = Unknown;

    fn junction_foes(&self, vehicle: &VehicleId, _: f64) -> Result<Vec<JunctionFoe>, Unknown> {
        let now = self.now.borrow();
        let ego = now
            .get(vehicle.as_str())
            .ok_or_else(|| Unknown(vehicle.to_string()))?;
        let mut out = Vec::new();
        for z in &self.zones {
            let Some(d) = self.distance_to(z.lane, z.centre, ego) else {
                continue;
            };
            for (foe, state) in now.iter().filter(|(f, _)| f.as_str() != vehicle.as_str()) {
                if let Some(fd) = self.distance_to(z.foe_lane, z.foe_centre, state) {
                    out.push(JunctionFoe {
                        foe: VehicleId::new(foe.clone()),
                        ego_dist: d - HALF_ZONE,
                        foe_dist: fd - HALF_ZONE,
                        ego_exit_dist: d + HALF_ZONE,
                        foe_exit_dist: fd + HALF_ZONE,
                        ego_lane: LaneId::new(z.lane),
                        foe_lane: LaneId::new(z.foe_lane),
                        ego_response: false,
                        foe_response: true,
                    });
                }
            }
        }
        Ok(out)
    }

    fn leader(&self, v: &VehicleId, _: f64) -> Result<Option<(VehicleId, f64)>, Unknown> {
        Ok(self
            .leaders
            .get(v.as_str())
            .map(|(id, gap)| (VehicleId::new(id.clone()), *gap)))
    }

    fn follower(&self, v: &VehicleId, _: f64) -> Result<Option<(VehicleId, f64)>, Unknown> {
        Ok(self
            .followers
            .get(v.as_str())
            .map(|(id, gap)| (VehicleId::new(id.clone()), *gap)))
    }

    fn best_lanes(&self, v: &VehicleId) -> Result<Vec<BestLanes>, Unknown> {
        if let Some(best) = self.best.get(v.as_str()) {
            return Ok(best.clone());
        }
        // Unless told otherwise: the vehicle's lane, leading nowhere further.
        let now = self.now.borrow();
        let (lane, _) = now.get(v.as_str()).ok_or_else(|| Unknown(v.to_string()))?;
        Ok(vec![best_lane(lane, 0, &[lane])])
    }

    fn vehicle_length(&self, v: &VehicleId) -> Result<f64, Unknown> {
        Ok(self.lengths_of.get(v.as_str()).copied().unwrap_or(5.0))
    }

    fn min_gap(&self, v: &VehicleId) -> Result<f64, Unknown> {
        Ok(self.min_gaps.get(v.as_str()).copied().unwrap_or(2.5))
    }

    fn lane_links(&self, lane: &LaneId) -> Result<Vec<LaneLink>, Unknown> {
        self.links
            .get(lane.as_str())
            .cloned()
            .ok_or_else(|| Unknown(lane.to_string()))
    }

    fn lane_length(&self, lane: &LaneId) -> Result<f64, Unknown> {
        self.lengths
            .get(lane.as_str())
            .copied()
            .ok_or_else(|| Unknown(lane.to_string()))
    }
}

/// A best-lanes entry: `continuation` after `lane` leads on when it has more than one lane.
fn best_lane(lane: &str, offset: i32, continuation: &[&str]) -> BestLanes {
    BestLanes {
        lane: LaneId::new(lane),
        length: 100.0,
        occupation: 0.0,
        offset,
        allows_continuation: continuation.len() > 1,
        continuation: continuation.iter().map(|l| LaneId::new(*l)).collect(),
    }
}

/// A vehicle driving a chain of lanes at constant speed from `s_start` at t = 0.1 s.
struct Trip {
    id: &'static str,
    lanes: Vec<(&'static str, f64)>,
    s_start: f64,
    speed: f64,
}

impl Trip {
    /// Lane and position after `step` steps of 0.1 s.
    fn at(&self, step: usize) -> Option<(String, f64)> {
        let mut s = self.s_start + self.speed * 0.1 * step as f64;
        for &(lane, length) in &self.lanes {
            if s < length {
                return Some((lane.to_owned(), s));
            }
            s -= length;
        }
        None
    }
}

fn state(id: &str, lane: &str, pos: f64, speed: f64) -> VehicleState {
    VehicleState {
        id: VehicleId::new(id),
        x: 0.0,
        y: 0.0,
        heading_deg: 0.0,
        speed,
        accel: 0.0,
        lane: LaneId::new(lane),
        lane_pos: pos,
        lateral_offset: 0.0,
        route_index: 0,
        next_signal: None,
    }
}

/// Drives the trips for `steps` steps (t = 0.1, 0.2, …), telling the fake where everyone
/// is before the oracle asks.
fn drive(oracle: &mut Oracle, sim: &FakeSim, trips: &[Trip], steps: usize) {
    for i in 0..steps {
        let mut snapshot = StepSnapshot {
            time: (i + 1) as f64 * 0.1,
            ..StepSnapshot::default()
        };
        let mut now = HashMap::new();
        for trip in trips {
            if let Some((lane, pos)) = trip.at(i) {
                snapshot
                    .vehicles
                    .push(state(trip.id, &lane, pos, trip.speed));
                now.insert(trip.id.to_owned(), (lane, pos));
            }
        }
        *sim.now.borrow_mut() = now;
        oracle.observe(&snapshot, sim).expect("fake answers");
    }
}

fn event(
    kind: EventKind,
    vehicle: &str,
    time: f64,
    point: Option<u32>,
    leader: Option<&str>,
    follower: Option<&str>,
) -> InsertionEvent {
    InsertionEvent {
        vehicle: vehicle.into(),
        time,
        kind,
        point,
        x: 0.0,
        y: 0.0,
        leader: leader.map(str::to_owned),
        follower: follower.map(str::to_owned),
        dia: None,
        labelled_frames: 1,
        dropped_frames: 0,
    }
}

/// Junction J: link A `w_0 → :J_0_0 → e_0` (major) crosses link B `s_0 → :J_1_0 → n_0`
/// at the origin; link C `s_0 → :J_2_0 → e_0` merges with A onto `e_0`.
fn junction() -> (Map, FakeSim) {
    let mut b = NetBuilder::new("priority");
    b.edge("w", &[vec![point(-100.0, 0.0), point(-5.0, 0.0)]], 13.89);
    b.edge("s", &[vec![point(0.0, -100.0), point(0.0, -5.0)]], 13.89);
    b.edge("e", &[vec![point(5.0, 0.0), point(100.0, 0.0)]], 13.89);
    b.edge("n", &[vec![point(0.0, 5.0), point(0.0, 100.0)]], 13.89);
    let a = b.link(
        ("w", 0),
        ("e", 0),
        vec![point(-5.0, 0.0), point(5.0, 0.0)],
        "M",
    );
    let bb = b.link(
        ("s", 0),
        ("n", 0),
        vec![point(0.0, -5.0), point(0.0, 5.0)],
        "m",
    );
    let c = b.link(
        ("s", 0),
        ("e", 0),
        vec![point(0.0, -5.0), point(0.0, 0.0), point(5.0, 0.0)],
        "m",
    );
    b.conflict(a, bb, Some(bb)).conflict(a, c, Some(c));
    let map = Map::build(&b.build(), MapConfig::default());
    let mut sim = FakeSim::default();
    sim.lane("w_0", 95.0, &[("e_0", Some(":J_0_0"))]);
    sim.lane(
        "s_0",
        95.0,
        &[("n_0", Some(":J_1_0")), ("e_0", Some(":J_2_0"))],
    );
    sim.lane(":J_0_0", 10.0, &[("e_0", None)]);
    sim.lane(":J_1_0", 10.0, &[("n_0", None)]);
    sim.lane(":J_2_0", 10.0, &[("e_0", None)]);
    sim.lane("e_0", 95.0, &[]);
    sim.lane("n_0", 95.0, &[]);
    for (lane, before) in [(":J_0_0", "w_0"), (":J_1_0", "s_0"), (":J_2_0", "s_0")] {
        sim.approach.insert(lane.into(), before.into());
    }
    sim.zones.push(Zone {
        lane: ":J_0_0",
        foe_lane: ":J_1_0",
        centre: 5.0,
        foe_centre: 5.0,
    });
    (map, sim)
}

fn point_of(map: &Map, kind: PointKind) -> u32 {
    map.points
        .iter()
        .find(|p| p.kind == kind)
        .map(|p| p.id.0)
        .expect("the fixture has this point")
}

const A: [(&str, f64); 3] = [("w_0", 95.0), (":J_0_0", 10.0), ("e_0", 95.0)];
const B: [(&str, f64); 3] = [("s_0", 95.0), (":J_1_0", 10.0), ("n_0", 95.0)];
const C: [(&str, f64); 3] = [("s_0", 95.0), (":J_2_0", 10.0), ("e_0", 95.0)];

/// a and c on A, b on B, d on C; known passage times (chain s 100 = the zone centre on
/// both internal lanes, 105 = the start of `e_0`): the crossing order is a 1.075, b 1.25,
/// c 2.075; the entry order onto `e_0` is a 1.575, d 2.0, c 2.575.
fn trips() -> Vec<Trip> {
    let trip = |id, lanes: [(&'static str, f64); 3], s_start| Trip {
        id,
        lanes: lanes.to_vec(),
        s_start,
        speed: 10.0,
    };
    vec![
        trip("a", A, 90.25),
        trip("b", B, 88.5),
        trip("c", A, 80.25),
        trip("d", C, 86.0),
    ]
}

#[test]
fn passage_time_is_interpolated_by_speed_within_the_step() {
    let m = Move {
        vehicle: 0,
        chain: 0,
        t0: 1.0,
        t1: 1.1,
        s0: 4.0,
        s1: 5.0,
        speed: 10.0,
    };
    assert!((m.passage(4.5).expect("passes") - 1.05).abs() < 1e-12);
    assert_eq!(m.passage(5.0), Some(1.1), "reaching the point counts");
    assert_eq!(m.passage(4.0), None, "it was already there before the step");
    assert_eq!(m.passage(5.01), None);
    let stopped_speed = Move { speed: 0.0, ..m };
    assert!((stopped_speed.passage(4.25).expect("passes") - 1.025).abs() < 1e-12);
}

#[test]
fn zone_centres_are_learned_from_both_sides_of_sumo_answers() {
    let (map, sim) = junction();
    let mut oracle = Oracle::new(&map, ExtractConfig::default());
    drive(&mut oracle, &sim, &trips(), 30);
    let (j0, j1) = (
        oracle.lanes.get(":J_0_0").expect("interned"),
        oracle.lanes.get(":J_1_0").expect("interned"),
    );
    for (lane, foe) in [(j0, j1), (j1, j0)] {
        let c = oracle.zones.get(lane, foe).expect("learned");
        assert!((c.at - 5.0).abs() < 1e-9, "{c:?}");
        assert!(c.spread < 1e-9);
    }
    // The map's crossing point of the fixture is at the same place.
    let v = oracle.compare(&[]);
    assert!(v.oracle.map_offset_max_m < 1e-6, "{:?}", v.oracle);
}

#[test]
fn passing_orders_at_crossings_and_merges_have_known_times() {
    let (map, sim) = junction();
    let mut oracle = Oracle::new(&map, ExtractConfig::default());
    drive(&mut oracle, &sim, &trips(), 30);
    let passages = oracle.crossing_passages();
    let mut times: Vec<(String, f64)> = passages
        .values()
        .flatten()
        .map(|&(t, v)| (oracle.vehicles.name(v).to_owned(), t))
        .collect();
    times.sort_by(|x, y| x.1.total_cmp(&y.1));
    let expected = [("a", 1.075), ("b", 1.25), ("c", 2.075)];
    assert_eq!(times.len(), expected.len(), "{times:?}");
    for ((name, t), (want_name, want_t)) in times.iter().zip(expected) {
        assert_eq!(name, want_name);
        assert!((t - want_t).abs() < 1e-9, "{name}: {t} vs {want_t}");
    }
    let e0 = oracle.lanes.get("e_0").expect("interned");
    let entries: Vec<(String, f64)> = oracle.entries[&e0]
        .iter()
        .map(|&(t, v)| (oracle.vehicles.name(v).to_owned(), t))
        .collect();
    let expected = [("a", 1.575), ("d", 2.0), ("c", 2.575)];
    for ((name, t), (want_name, want_t)) in entries.iter().zip(expected) {
        assert_eq!(name, want_name);
        assert!((t - want_t).abs() < 1e-9, "{name}: {t} vs {want_t}");
    }
    assert_eq!(oracle.counts.unresolved_moves, 0);
}

#[test]
fn events_are_matched_and_disagreements_listed() {
    let (map, sim) = junction();
    let mut oracle = Oracle::new(&map, ExtractConfig::default());
    drive(&mut oracle, &sim, &trips(), 30);
    let cross = point_of(&map, PointKind::Crossing);
    let merge = point_of(&map, PointKind::Merge);
    use EventKind::{Crossing, Merge, StopLine};
    let events = [
        event(Crossing, "a", 1.075, Some(cross), None, Some("b")),
        event(Crossing, "b", 1.25, Some(cross), Some("a"), Some("c")),
        event(Crossing, "c", 2.08, Some(cross), Some("b"), None),
        // d never crossed B's lane: not found.
        event(Crossing, "d", 2.0, Some(cross), None, None),
        event(Merge, "d", 2.0, Some(merge), Some("a"), Some("c")),
        // The harness misses d's entry: a wrong leader.
        event(Merge, "c", 2.575, Some(merge), Some("a"), None),
        event(StopLine, "b", 0.5, None, None, None),
    ];
    let v = oracle.compare(&events);
    let crossing = v.row(Crossing);
    assert_eq!(
        (
            crossing.events,
            crossing.found,
            crossing.leader_agree,
            crossing.follower_agree
        ),
        (4, 3, 3, 3)
    );
    let merging = v.row(Merge);
    assert_eq!(
        (
            merging.events,
            merging.found,
            merging.leader_agree,
            merging.follower_agree
        ),
        (2, 2, 1, 2)
    );
    assert_eq!(v.row(StopLine).events, 1);
    assert_eq!((v.all.events, v.all.found, v.all.leader_agree), (6, 5, 4));
    assert_eq!(v.disagreements.len(), 2, "{:#?}", v.disagreements);
    let missing = &v.disagreements[0];
    assert_eq!(
        (missing.issue, missing.vehicle.as_str()),
        (Issue::NotFound, "d")
    );
    assert_eq!(missing.lanes, [":J_0_0", ":J_1_0"]);
    let wrong = &v.disagreements[1];
    assert_eq!(wrong.issue, Issue::Leader);
    assert_eq!(wrong.oracle_leader.as_deref(), Some("d"));
    assert!(wrong.note.contains("[c@2.58]"), "{}", wrong.note);
    let table = v.to_table();
    assert!(table.contains("not compared"), "{table}");
    assert!(table.contains("NOT-FOUND d"), "{table}");
}

#[test]
fn a_follower_beyond_t_max_is_none() {
    let (map, sim) = junction();
    let config = ExtractConfig {
        t_max: 0.5,
        ..ExtractConfig::default()
    };
    let mut oracle = Oracle::new(&map, config);
    drive(&mut oracle, &sim, &trips(), 30);
    let cross = point_of(&map, PointKind::Crossing);
    // c passes 0.825 s after b: beyond T_max = 0.5 s.
    let v = oracle.compare(&[event(
        EventKind::Crossing,
        "b",
        1.25,
        Some(cross),
        Some("a"),
        None,
    )]);
    assert_eq!(v.row(EventKind::Crossing).follower_agree, 1);
}

#[test]
fn a_zone_sumo_never_shows_takes_the_maps_centre_and_says_so() {
    let (map, mut sim) = junction();
    sim.zones.clear();
    let mut oracle = Oracle::new(&map, ExtractConfig::default());
    drive(&mut oracle, &sim, &trips(), 30);
    let cross = point_of(&map, PointKind::Crossing);
    let v = oracle.compare(&[event(
        EventKind::Crossing,
        "b",
        1.25,
        Some(cross),
        None,
        Some("c"),
    )]);
    // The fixture's map centre is SUMO's (5 m into both internal lanes): same order.
    assert_eq!(v.row(EventKind::Crossing).found, 1);
    assert_eq!((v.oracle.zone_centres, v.oracle.map_centres), (0, 2));
    assert_eq!(v.oracle.events_on_map_centres, 1);
    let wrong = &v.disagreements[0];
    assert_eq!(wrong.oracle_leader.as_deref(), Some("a"));
    assert!(wrong.note.contains("from the map"), "{}", wrong.note);
}

/// Edge `x` with lanes `x_0`, `x_1`; the internal lane `:K_0_0` leads onto `x_1`.
fn two_lane_exit() -> FakeSim {
    let mut sim = FakeSim::default();
    sim.lane("in_0", 50.0, &[("x_1", Some(":K_0_0"))]);
    sim.lane(":K_0_0", 10.0, &[("x_1", None)]);
    sim.lane("x_0", 100.0, &[]);
    sim.lane("x_1", 100.0, &[]);
    sim
}

#[test]
fn an_entry_beside_the_links_exit_lane_counts_on_the_lane_it_is_put_onto() {
    let sim = two_lane_exit();
    let mut oracle = Oracle::new(&Map::default(), ExtractConfig::default());
    let steps = [
        (0.1, state("g", ":K_0_0", 9.5, 10.0)),
        // Left the junction onto x_1 and changed to x_0 in the same step.
        (0.2, state("g", "x_0", 0.5, 10.0)),
    ];
    for (time, v) in steps {
        let snapshot = StepSnapshot {
            time,
            vehicles: vec![v],
            ..StepSnapshot::default()
        };
        oracle.observe(&snapshot, &sim).expect("fake answers");
    }
    let x0 = oracle.lanes.get("x_0").expect("interned");
    let entries = &oracle.entries[&x0];
    assert_eq!(entries.len(), 1);
    assert!((entries[0].0 - 0.15).abs() < 1e-9, "{entries:?}");
    assert_eq!(oracle.counts.beside_entries, 1);
    assert_eq!(oracle.counts.unresolved_moves, 0);
    assert_eq!(
        oracle.lane_changes.len(),
        0,
        "not a lane change of one edge"
    );
}

/// Edge `h` (lanes `h_0`, `h_1`, 100 m) ends at junction K: `h_0` goes straight on
/// through `:K_0_0` to `x_0` (the route) or turns off through `:K_1_0` to `y_0`; `h_1`
/// leads nowhere on the route. v changes `h_1 → h_0` at 60 m, w `h_0 → h_1` at 10 m.
fn diverging_lanes() -> FakeSim {
    let mut sim = FakeSim::default();
    sim.lane(
        "h_0",
        100.0,
        &[("x_0", Some(":K_0_0")), ("y_0", Some(":K_1_0"))],
    );
    sim.lane("h_1", 100.0, &[]);
    sim.lane(":K_0_0", 10.0, &[("x_0", None)]);
    sim.lane(":K_1_0", 10.0, &[("y_0", None)]);
    sim.lane("x_0", 200.0, &[]);
    sim.lane("y_0", 200.0, &[]);
    let best = vec![
        best_lane("h_0", 0, &["h_0", "x_0"]),
        best_lane("h_1", -1, &["h_1"]),
    ];
    sim.best.insert("v".into(), best.clone());
    sim.best.insert("w".into(), best);
    sim
}

/// Two steps: v and w change lanes at t = 0.2 s, with everyone else placed around them.
fn drive_diverging(sim: &FakeSim) -> Oracle {
    let mut oracle = Oracle::new(&Map::default(), ExtractConfig::default());
    let second = [
        ("v", "h_0", 60.0),
        ("w", "h_1", 10.0),
        // On the link v does not take: nearest by distance, but off its route.
        ("off", ":K_1_0", 5.0),
        // 110 + 20 - 60 = 70 m ahead of v's front, its rear 65 m: v's leader.
        ("lead", "x_0", 20.0),
        // On h_1 by its lane id: w's leader (rear 55 m ahead), none of v's.
        ("side", "h_1", 70.0),
        // Rear 195 m ahead of v: beyond observation range + d_uo.
        ("far", "x_0", 150.0),
        // Behind v on the target lane, its front 15 m from v's rear.
        ("back", "h_0", 40.0),
    ];
    let steps: [&[(&str, &str, f64)]; 2] = [&[("v", "h_1", 59.0), ("w", "h_0", 9.0)], &second];
    for (i, vehicles) in steps.iter().enumerate() {
        let snapshot = StepSnapshot {
            time: (i + 1) as f64 * 0.1,
            vehicles: vehicles
                .iter()
                .map(|&(id, lane, pos)| state(id, lane, pos, 10.0))
                .collect(),
            ..StepSnapshot::default()
        };
        *sim.now.borrow_mut() = vehicles
            .iter()
            .map(|&(id, lane, pos)| (id.to_owned(), (lane.to_owned(), pos)))
            .collect();
        oracle.observe(&snapshot, sim).expect("fake answers");
    }
    oracle
}

#[test]
fn the_lane_change_leader_is_the_nearest_along_sumos_best_lanes() {
    let mut sim = diverging_lanes();
    // SUMO's getLeader names the link leader on :K_1_0 for v (40 + 2.5 m), side for w.
    sim.leaders.insert("v".into(), ("off".into(), 40.0));
    sim.leaders.insert("w".into(), ("side".into(), 52.5));
    let oracle = drive_diverging(&sim);
    assert_eq!(oracle.lane_changes.len(), 2);
    let name = |n: Option<Neighbour>| n.map(|n| oracle.vehicles.name(n.vehicle).to_owned());
    let lanes = |c: &LaneChange| -> Vec<String> {
        c.route
            .iter()
            .map(|&(l, s)| format!("{}@{s}", oracle.lanes.name(l)))
            .collect()
    };
    let v = &oracle.lane_changes[0];
    assert_eq!(lanes(v), ["h_0@0", ":K_0_0@100", "x_0@110"]);
    assert!(!v.via_best_lane);
    assert_eq!(name(v.leader).as_deref(), Some("lead"));
    assert!((v.leader.expect("a leader").distance - 65.0).abs() < 1e-9);
    assert_eq!(name(v.sumo_leader).as_deref(), Some("off"));
    assert_eq!(v.sumo_leader_reason(&oracle.lanes), SumoLeader::OffRoute);
    // w's lane h_1 leads nowhere: the lanes after it are those of the best lane, h_0.
    let w = &oracle.lane_changes[1];
    assert_eq!(lanes(w), ["h_1@0", ":K_0_0@100", "x_0@110"]);
    assert!(w.via_best_lane);
    assert_eq!(name(w.leader).as_deref(), Some("side"));
    assert_eq!(w.sumo_leader_reason(&oracle.lanes), SumoLeader::Agree);
    let g = oracle.counts.get_leader;
    assert_eq!(
        (
            g.lane_changes,
            g.agree,
            g.link_leader_off_route,
            g.via_best_lane
        ),
        (2, 1, 1, 1)
    );
}

#[test]
fn lane_change_events_are_judged_by_the_route_leader_and_sumos_follower() {
    let mut sim = diverging_lanes();
    sim.leaders.insert("v".into(), ("off".into(), 40.0));
    // v's follower: 79 + 2 = 81 m behind, beyond the observation range (80 m).
    sim.followers.insert("v".into(), ("back".into(), 79.0));
    sim.min_gaps.insert("back".into(), 2.0);
    let oracle = drive_diverging(&sim);
    let events = [
        // The harness's follower is behind on the target lane; getFollower's is beyond.
        event(
            EventKind::LaneChange,
            "v",
            0.2,
            None,
            Some("lead"),
            Some("back"),
        ),
        // Taking the link leader is wrong: it is not on w's route.
        event(EventKind::LaneChange, "w", 0.2, None, Some("off"), None),
        event(EventKind::LaneChange, "w", 5.0, None, None, None),
    ];
    let v = oracle.compare(&events);
    let row = v.row(EventKind::LaneChange);
    assert_eq!(
        (row.events, row.found, row.leader_agree, row.follower_agree),
        (3, 2, 1, 1)
    );
    let follower = &v.disagreements[0];
    assert_eq!(
        (follower.issue, follower.vehicle.as_str()),
        (Issue::Follower, "v")
    );
    assert_eq!(follower.lanes, ["h_1", "h_0"]);
    assert!(follower.note.contains("beyond range"), "{}", follower.note);
    assert!(
        follower.note.contains("link leader off"),
        "{}",
        follower.note
    );
    assert!(
        follower.note.contains("15.0 m from the ego's rear"),
        "{}",
        follower.note
    );
    assert_eq!(v.lane_change_followers.harness_on_target_lane, 1);
    let leader = &v.disagreements[1];
    assert_eq!(
        (leader.issue, leader.vehicle.as_str()),
        (Issue::Leader, "w")
    );
    assert_eq!(leader.oracle_leader.as_deref(), Some("side"));
    assert_eq!(v.disagreements[2].issue, Issue::NotFound);
    let table = v.to_table();
    assert!(table.contains("getLeader agrees in 0 of 2"), "{table}");
}

#[test]
fn sumos_leader_beside_the_route_is_a_part_way_lane_change() {
    let mut names = Names::default();
    let [h0, h1, k, x0] = ["h_0", "h_1", ":K_0_0", "x_0"].map(|l| names.intern(l));
    let at = |vehicle, lane| {
        Some(Neighbour {
            vehicle,
            distance: 10.0,
            within: true,
            lane: Some(lane),
        })
    };
    let change = LaneChange {
        vehicle: 0,
        time: 1.0,
        from: h1,
        to: h0,
        leader: at(1, x0),
        sumo_leader: at(2, h1),
        follower: None,
        route: vec![(h0, 0.0), (k, 100.0), (x0, 110.0)],
        via_best_lane: false,
        around: Vec::new(),
        pos: 50.0,
    };
    assert_eq!(change.sumo_leader_reason(&names), SumoLeader::PartWay);
    let on_route = LaneChange {
        sumo_leader: at(2, x0),
        ..change.clone()
    };
    assert_eq!(on_route.sumo_leader_reason(&names), SumoLeader::Other);
    let beyond = LaneChange {
        sumo_leader: None,
        leader: None,
        ..change
    };
    assert_eq!(beyond.sumo_leader_reason(&names), SumoLeader::Agree);
}

#[test]
fn lane_ids_name_their_edge() {
    assert_eq!(edge_of("a_b_0"), "a_b");
    assert_eq!(edge_of("gneE3_12"), "gneE3");
    assert_eq!(edge_of("odd"), "odd");
    assert!(is_lane_change("e_0", "e_1"));
    assert!(!is_lane_change("e_0", "e_0"));
    assert!(!is_lane_change("e_0", "f_1"));
    assert!(
        !is_lane_change(":J_0_0", ":J_0_1"),
        "internal lanes are no lane change"
    );
}

#[test]
fn validations_merge_over_scenes_and_serialise() {
    let (map, sim) = junction();
    let mut oracle = Oracle::new(&map, ExtractConfig::default());
    drive(&mut oracle, &sim, &trips(), 30);
    let cross = point_of(&map, PointKind::Crossing);
    let one = oracle.compare(&[event(
        EventKind::Crossing,
        "b",
        1.25,
        Some(cross),
        None,
        Some("c"),
    )]);
    let mut all = Validation::default();
    all.merge("s1", &one);
    all.merge("s2", &one);
    assert_eq!(all.row(EventKind::Crossing).events, 2);
    assert_eq!(all.all.leader_agree, 0);
    assert_eq!(all.disagreements[1].scene.as_deref(), Some("s2"));
    let json = serde_json::to_value(&all).expect("serialises");
    assert_eq!(json["kinds"][0]["kind"], "crossing");
    assert_eq!(json["kinds"][0]["events"], 2);
    assert_eq!(json["disagreements"][0]["issue"], "leader");
}
