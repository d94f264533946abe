//! The oracle's per-step recording: moves through junctions, entries onto exit lanes,
//! lane changes with the leader along SUMO's best lanes and SUMO's own leader and
//! follower, and zone centres.

use std::collections::{HashMap, HashSet};

use extract::ExtractConfig;
use scene::{Map, PointKind};
use sim_api::{BestLanes, LaneId, SimQueries, StepSnapshot, VehicleId};

use crate::lanes::{ChainId, LaneBook, edge_of, is_internal, is_lane_change};
use crate::names::{Name, Names};
use crate::validation::OracleCounts;
use crate::zones::ZoneBook;

/// Vehicles within this distance of their lane's end (or inside a junction) are asked
/// for their junction foes while zone centres remain to be learned, m.
const LEARN_AHEAD: f64 = 50.0;

/// How far past the junction's last internal lane the look-ahead of a foe query reaches,
/// m: into the next normal lane, never through it (see [`Oracle::learn_zones`]).
const LOOKAHEAD_MARGIN: f64 = 0.05;

/// What a harness point id stands for in SUMO's terms.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum PointLanes {
    /// The two internal lanes whose conflict the point is, with the map's position of the
    /// point on each (kept only to report how far the map is from SUMO's centre).
    Crossing { lanes: [Name; 2], map_at: [f64; 2] },
    /// The start of the shared lane.
    Merge { lane: Name },
}

/// One vehicle's step along a chain of lanes, in chain s (SUMO length units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Move {
    pub(crate) vehicle: Name,
    pub(crate) chain: ChainId,
    pub(crate) t0: f64,
    pub(crate) t1: f64,
    pub(crate) s0: f64,
    pub(crate) s1: f64,
    /// Speed after the step: SUMO's default (Euler) update moved the vehicle by it.
    pub(crate) speed: f64,
}

impl Move {
    /// When the front bumper reached `at`, if it did during this step (from before `at`
    /// to at or past it). Interpolated by speed, which under SUMO's Euler update is the
    /// same as linear in position; clamped to the step.
    pub(crate) fn passage(&self, at: f64) -> Option<f64> {
        if !(self.s0 < at && at <= self.s1) {
            return None;
        }
        let back = if self.speed > 0.0 {
            (self.s1 - at) / self.speed
        } else {
            (self.t1 - self.t0) * (self.s1 - at) / (self.s1 - self.s0)
        };
        Some((self.t1 - back).clamp(self.t0, self.t1))
    }
}

/// A vehicle beside an event, with its distance (ego front to leader back, or follower
/// front to ego back) and whether it lies within the range the harness observes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Neighbour {
    pub(crate) vehicle: Name,
    pub(crate) distance: f64,
    pub(crate) within: bool,
    /// Its lane at the time (filled in once the whole snapshot is read).
    pub(crate) lane: Option<Name>,
}

/// Lanes ahead of a vehicle, each with its start from the start of the first (SUMO
/// length units).
pub(crate) type Route = Vec<(Name, f64)>;

/// A lane change as SUMO reports it: the step its lane id switched.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct LaneChange {
    pub(crate) vehicle: Name,
    pub(crate) time: f64,
    pub(crate) from: Name,
    pub(crate) to: Name,
    /// The nearest vehicle ahead on [`LaneChange::route`] whose rear is within
    /// observation range + d_uo of the ego's front (the oracle's leader).
    pub(crate) leader: Option<Neighbour>,
    /// SUMO's `getLeader` (reported beside the route leader, not compared).
    pub(crate) sumo_leader: Option<Neighbour>,
    /// SUMO's `getFollower`.
    pub(crate) follower: Option<Neighbour>,
    /// The ego's lanes ahead as SUMO's best lanes give them: its lane, then the internal
    /// lanes and normal lanes of its route, each with its start from the start of the
    /// ego's lane (SUMO length units), as far as the leader window reaches.
    pub(crate) route: Route,
    /// The ego reached its next edges from a neighbour's continuation: its own lane does
    /// not lead on along its route ([`BestLanes::allows_continuation`]).
    pub(crate) via_best_lane: bool,
    /// Every vehicle then: (vehicle, lane, position), to explain follower disagreements.
    pub(crate) around: Vec<(Name, Name, f64)>,
    /// Ego's position on its lane then.
    pub(crate) pos: f64,
}

/// How SUMO's `getLeader` at a lane change relates to the oracle's route leader.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum SumoLeader {
    /// The same vehicle within the window, or none within it on both sides.
    Agree,
    /// A vehicle on none of the route's lanes nor beside them: a link leader in the
    /// junction ahead (a diverging link from the same lane, or a crossing link).
    OffRoute,
    /// A vehicle on a lane beside the route's (its lane id is the neighbour lane): one of
    /// the two is part-way through a lane change, and SUMO counts it on both lanes.
    PartWay,
    /// Anything else (a different vehicle on the route, or none where the route has one).
    Other,
}

impl LaneChange {
    /// Compares SUMO's `getLeader` with the route leader; `lanes` names the lanes.
    pub(crate) fn sumo_leader_reason(&self, lanes: &Names) -> SumoLeader {
        let sumo = self.sumo_leader.filter(|n| n.within);
        if sumo.map(|n| n.vehicle) == self.leader.map(|n| n.vehicle) {
            return SumoLeader::Agree;
        }
        let Some(lane) = sumo.and_then(|n| n.lane) else {
            return SumoLeader::Other;
        };
        if self.route.iter().any(|&(l, _)| l == lane) {
            return SumoLeader::Other;
        }
        let edge = edge_of(lanes.name(lane));
        let beside = !is_internal(lanes.name(lane))
            && self
                .route
                .iter()
                .any(|&(l, _)| !is_internal(lanes.name(l)) && edge_of(lanes.name(l)) == edge);
        if beside {
            SumoLeader::PartWay
        } else {
            SumoLeader::OffRoute
        }
    }
}

/// One vehicle between two consecutive snapshots.
#[derive(Debug, Clone, Copy)]
struct Step {
    vehicle: Name,
    t0: f64,
    t1: f64,
    prev_lane: Name,
    prev_pos: f64,
    lane: Name,
    pos: f64,
    speed: f64,
}

/// Runs beside the extractor: [`Oracle::observe`] after every step, then
/// [`Oracle::compare`] with the extractor's events.
#[derive(Debug)]
pub struct Oracle {
    pub(crate) config: ExtractConfig,
    pub(crate) vehicles: Names,
    pub(crate) lanes: Names,
    pub(crate) book: LaneBook,
    pub(crate) zones: ZoneBook,
    pub(crate) points: HashMap<u32, PointLanes>,
    /// Junctions with right-of-way logic (those the map has paths for).
    regulated: HashSet<String>,
    /// Ordered lane pairs of the map's crossings whose centre SUMO has not shown yet.
    unlearned: HashSet<(Name, Name)>,
    previous: HashMap<Name, (Name, f64)>,
    last_time: Option<f64>,
    /// Seconds between the last two snapshots.
    pub(crate) step_length: f64,
    min_gaps: HashMap<Name, f64>,
    /// Vehicle lengths, from the snapshots' departures (SUMO asked for any missed).
    pub(crate) lengths: HashMap<Name, f64>,
    longest: f64,
    pub(crate) moves: Vec<Move>,
    /// Per normal lane, (time, vehicle) of every arrival from a junction.
    pub(crate) entries: HashMap<Name, Vec<(f64, Name)>>,
    pub(crate) lane_changes: Vec<LaneChange>,
    pub(crate) counts: OracleCounts,
    /// The first few steps no chain of links explains, as text (for the report).
    pub(crate) unresolved: Vec<String>,
}

/// Unresolved steps kept as examples.
const UNRESOLVED_KEPT: usize = 20;

impl Oracle {
    /// An oracle for a run on `map`'s network. The map only names the points (which lane
    /// pair a crossing id is, which lane a merge id starts); `config` gives the ranges
    /// within which the harness observes leaders and followers.
    pub fn new(map: &Map, config: ExtractConfig) -> Self {
        let mut lanes = Names::default();
        let mut points = HashMap::new();
        let mut unlearned = HashSet::new();
        for point in &map.points {
            let on_paths: Vec<(Name, f64)> = point
                .paths
                .iter()
                .filter_map(|&(path, s)| lane_at(map, path, s))
                .map(|(lane, at)| (lanes.intern(lane), at))
                .collect();
            let named = match (point.kind, on_paths.as_slice()) {
                (PointKind::Crossing, &[(a, at_a), (b, at_b)]) => {
                    unlearned.insert((a, b));
                    unlearned.insert((b, a));
                    PointLanes::Crossing {
                        lanes: [a, b],
                        map_at: [at_a, at_b],
                    }
                }
                (PointKind::Merge, &[(lane, _), ..]) => PointLanes::Merge { lane },
                _ => continue,
            };
            points.insert(point.id.0, named);
        }
        Self {
            config,
            vehicles: Names::default(),
            lanes,
            book: LaneBook::default(),
            zones: ZoneBook::default(),
            points,
            regulated: map.paths.iter().map(|p| p.junction.clone()).collect(),
            unlearned,
            previous: HashMap::new(),
            last_time: None,
            step_length: sim_api::STEP_LENGTH,
            min_gaps: HashMap::new(),
            lengths: HashMap::new(),
            longest: 0.0,
            moves: Vec::new(),
            entries: HashMap::new(),
            lane_changes: Vec::new(),
            counts: OracleCounts::default(),
            unresolved: Vec::new(),
        }
    }

    /// Records one step: every vehicle's move since the last snapshot, and what SUMO
    /// says about zones and lane changes now. Call after every simulation step, before
    /// the next (the queries are about the current state).
    pub fn observe<Q: SimQueries>(
        &mut self,
        snapshot: &StepSnapshot,
        sim: &Q,
    ) -> Result<(), Q::Error> {
        let now = snapshot.time;
        let changes_before = self.lane_changes.len();
        for d in &snapshot.departed {
            let name = self.vehicles.intern(d.id.as_str());
            self.note_length(name, d.length);
        }
        let mut current = HashMap::with_capacity(snapshot.vehicles.len());
        for v in &snapshot.vehicles {
            if v.lane.as_str().is_empty() {
                continue; // off the road (parking): no lane to pass anything on
            }
            let vehicle = self.vehicles.intern(v.id.as_str());
            let lane = self.lanes.intern(v.lane.as_str());
            if let (Some(t0), Some(&(prev_lane, prev_pos))) =
                (self.last_time, self.previous.get(&vehicle))
            {
                let step = Step {
                    vehicle,
                    t0,
                    t1: now,
                    prev_lane,
                    prev_pos,
                    lane,
                    pos: v.lane_pos,
                    speed: v.speed,
                };
                self.track(sim, &step, &v.id)?;
            }
            current.insert(vehicle, (lane, v.lane_pos));
        }
        if self.lane_changes.len() > changes_before {
            self.settle_lane_changes(sim, snapshot, &current, changes_before)?;
        }
        if !self.unlearned.is_empty() {
            self.learn_zones(sim, snapshot, &current)?;
        }
        self.previous = current;
        if let Some(t0) = self.last_time.filter(|t0| now > *t0) {
            self.step_length = now - t0;
        }
        self.last_time = Some(now);
        self.counts.steps += 1;
        Ok(())
    }

    fn track<Q: SimQueries>(&mut self, sim: &Q, s: &Step, id: &VehicleId) -> Result<(), Q::Error> {
        let (from, to) = (self.lanes.name(s.prev_lane), self.lanes.name(s.lane));
        let (from_internal, to_internal) = (is_internal(from), is_internal(to));
        if is_lane_change(from, to) {
            self.lane_change(s);
            return Ok(());
        }
        if s.prev_lane == s.lane && !to_internal {
            return Ok(()); // along a normal lane: nothing to pass there
        }
        let Some(chain_id) = self.book.chain(sim, &mut self.lanes, s.prev_lane, s.lane)? else {
            if from_internal || to_internal {
                // Changed lanes as it entered or inside a junction (SUMO allows it on
                // multi-lane internal edges): the vehicle did not come along the link of
                // the lane it is on, so it passes none of that lane's zones (the rule
                // the harness follows too, ARCHITECTURE.md "Lane switches inside a
                // junction"); an arrival beside a link's exit lane is a chain, above.
                self.counts.junction_lane_switches += 1;
                return Ok(());
            }
            self.counts.unresolved_moves += 1;
            if self.unresolved.len() < UNRESOLVED_KEPT {
                self.unresolved.push(format!(
                    "t={:.2} {}: {} at {:.2} → {} at {:.2}",
                    s.t1,
                    id,
                    self.lanes.name(s.prev_lane),
                    s.prev_pos,
                    self.lanes.name(s.lane),
                    s.pos
                ));
            }
            return Ok(());
        };
        let chain = &self.book.chains[chain_id as usize];
        let m = Move {
            vehicle: s.vehicle,
            chain: chain_id,
            t0: s.t0,
            t1: s.t1,
            s0: s.prev_pos,
            s1: chain.end_s(s.pos),
            speed: s.speed,
        };
        let n = chain.lanes.len();
        let names = &self.lanes;
        if chain.lanes.iter().any(|&l| is_internal(names.name(l))) {
            self.moves.push(m);
        }
        // Arrived on a normal lane out of a junction: an entry onto that lane, beside the
        // link's own exit lane or not (the merged stream is the lane it is on).
        if n >= 2 && !to_internal && is_internal(names.name(chain.lanes[n - 2])) {
            let time = m.passage(chain.starts[n - 1]).unwrap_or(s.t1);
            self.entries
                .entry(s.lane)
                .or_default()
                .push((time, s.vehicle));
            self.counts.entries += 1;
            if chain.beside {
                self.counts.beside_entries += 1;
            }
        }
        Ok(())
    }

    /// Records a lane change at the step its lane id switched; its neighbours are read
    /// once the whole snapshot is (see [`Oracle::settle_lane_changes`]).
    fn lane_change(&mut self, s: &Step) {
        self.lane_changes.push(LaneChange {
            vehicle: s.vehicle,
            time: s.t1,
            from: s.prev_lane,
            to: s.lane,
            leader: None,
            sumo_leader: None,
            follower: None,
            route: Vec::new(),
            via_best_lane: false,
            around: Vec::new(),
            pos: s.pos,
        });
    }

    fn note_length(&mut self, vehicle: Name, length: f64) {
        if length.is_finite() {
            self.lengths.insert(vehicle, length);
            self.longest = self.longest.max(length);
        }
    }

    /// The neighbours of this step's lane changes, within the harness's ranges: the
    /// leader window reaches observation range + d_uo ahead of the ego's front (the
    /// lane-change point lies d_uo ahead, its first gap the range past it), the follower
    /// window the observation range behind its rear.
    ///
    /// The leader is the nearest vehicle, by the snapshot's lane ids and positions, on the
    /// lanes SUMO says the ego drives next (`getBestLanes` from its new lane, the links'
    /// internal lanes between them) whose front is ahead of the ego's front and whose rear
    /// is within the window: it respects the route, so a vehicle on a branch the ego does
    /// not take is no leader. SUMO's `getLeader` is kept beside it: it also names link
    /// leaders inside the junction ahead off the ego's route, and vehicles part-way
    /// through a lane change on the lane they are leaving. `getFollower` is the follower.
    fn settle_lane_changes<Q: SimQueries>(
        &mut self,
        sim: &Q,
        snapshot: &StepSnapshot,
        current: &HashMap<Name, (Name, f64)>,
        first: usize,
    ) -> Result<(), Q::Error> {
        for v in &snapshot.vehicles {
            let Some(name) = self.vehicles.get(v.id.as_str()) else {
                continue;
            };
            if current.contains_key(&name) && !self.lengths.contains_key(&name) {
                let length = sim.vehicle_length(&v.id)?;
                self.note_length(name, length);
            }
        }
        let mut around: Vec<(Name, Name, f64)> =
            current.iter().map(|(&v, &(l, p))| (v, l, p)).collect();
        around.sort_by(|a, b| a.1.cmp(&b.1).then(a.2.total_cmp(&b.2)).then(a.0.cmp(&b.0)));
        let window = self.config.observation_range + self.config.d_uo;
        let behind = self.config.observation_range;
        for k in first..self.lane_changes.len() {
            let (vehicle, lane, pos) = {
                let c = &self.lane_changes[k];
                (c.vehicle, c.to, c.pos)
            };
            let id = VehicleId::new(self.vehicles.name(vehicle));
            let best = sim.best_lanes(&id)?;
            let reach = pos + window + self.longest;
            let (route, via_best_lane) = self.route_ahead(sim, &best, lane, reach)?;
            let leader = self.route_leader(vehicle, pos, &route, &around, window);
            let sumo_leader = match sim.leader(&id, window)? {
                Some((u, gap)) => {
                    let distance = gap + self.min_gap(sim, &id)?;
                    Some(self.neighbour(&u, distance, window, current))
                }
                None => None,
            };
            let follower = match sim.follower(&id, behind)? {
                Some((u, gap)) => {
                    let distance = gap + self.min_gap(sim, &u)?;
                    Some(self.neighbour(&u, distance, behind, current))
                }
                None => None,
            };
            let c = &mut self.lane_changes[k];
            c.leader = leader;
            c.sumo_leader = sumo_leader;
            c.follower = follower;
            c.route = route;
            c.via_best_lane = via_best_lane;
            c.around.clone_from(&around);
            let reason = c.sumo_leader_reason(&self.lanes);
            self.counts.get_leader.record(reason);
            self.counts.get_leader.via_best_lane += u64::from(via_best_lane);
        }
        Ok(())
    }

    fn neighbour(
        &mut self,
        u: &VehicleId,
        distance: f64,
        range: f64,
        current: &HashMap<Name, (Name, f64)>,
    ) -> Neighbour {
        let vehicle = self.vehicles.intern(u.as_str());
        Neighbour {
            vehicle,
            distance,
            within: distance <= range,
            lane: current.get(&vehicle).map(|&(lane, _)| lane),
        }
    }

    /// The ego's lane, then the lanes of its route as far as `reach` (a position on its
    /// lane), each with its start from the start of the ego's lane: the continuation
    /// SUMO gives for the ego's lane, with the internal lanes of the link between each
    /// two of its lanes. Where the ego's lane does not lead on along the route (it must
    /// change lanes again), the lanes after it are those of the best lane SUMO points to,
    /// as the harness reads them from the neighbour's path. Second: whether it did so.
    fn route_ahead<Q: SimQueries>(
        &mut self,
        sim: &Q,
        best: &[BestLanes],
        lane: Name,
        reach: f64,
    ) -> Result<(Route, bool), Q::Error> {
        let mut route = vec![(lane, 0.0)];
        let own_id = LaneId::new(self.lanes.name(lane));
        let Some(k) = best.iter().position(|b| b.lane == own_id) else {
            return Ok((route, false));
        };
        let after_first = |b: &BestLanes| -> Vec<LaneId> {
            match b.continuation.split_first() {
                Some((first, rest)) if *first == b.lane => rest.to_vec(),
                _ => b.continuation.clone(),
            }
        };
        let own = &best[k];
        let mut from = lane;
        let mut next = after_first(own);
        let mut via_best_lane = false;
        if next.is_empty() && !own.allows_continuation {
            let target = isize::try_from(own.offset)
                .ok()
                .and_then(|o| k.checked_add_signed(o))
                .filter(|&j| j != k)
                .and_then(|j| best.get(j));
            if let Some(b) = target.filter(|b| b.continuation.len() > 1) {
                from = self.lanes.intern(b.lane.as_str());
                next = after_first(b);
                via_best_lane = true;
            }
        }
        let mut start = 0.0;
        for to in next {
            if start + self.book.length(sim, &self.lanes, from)? > reach {
                break; // nothing on the next lanes can have its rear within the window
            }
            let to = self.lanes.intern(to.as_str());
            let Some(c) = self.book.chain(sim, &mut self.lanes, from, to)? else {
                break;
            };
            let chain = &self.book.chains[c as usize];
            if chain.beside || chain.lanes.last() != Some(&to) {
                break;
            }
            for (&l, &s) in chain.lanes.iter().zip(&chain.starts).skip(1) {
                route.push((l, start + s));
            }
            start += chain.starts.last().copied().unwrap_or(0.0);
            from = to;
        }
        Ok((route, via_best_lane))
    }

    /// The nearest vehicle on `route` whose front is ahead of the ego's (at `pos` on the
    /// route's first lane) and whose rear is within `window` of it; `around` holds
    /// (vehicle, lane, position), sorted by lane, then position.
    fn route_leader(
        &self,
        ego: Name,
        pos: f64,
        route: &[(Name, f64)],
        around: &[(Name, Name, f64)],
        window: f64,
    ) -> Option<Neighbour> {
        let mut best: Option<(f64, Neighbour)> = None;
        for &(lane, start) in route {
            let from = around.partition_point(|a| a.1 < lane);
            for &(u, _, p) in around[from..].iter().take_while(|a| a.1 == lane) {
                let d = start + p - pos;
                let rear_gap = d - self.lengths.get(&u).copied().unwrap_or(0.0);
                if u != ego && d > 0.0 && rear_gap <= window && best.is_none_or(|(bd, _)| d < bd) {
                    best = Some((
                        d,
                        Neighbour {
                            vehicle: u,
                            distance: rear_gap,
                            within: true,
                            lane: Some(lane),
                        },
                    ));
                }
            }
        }
        best.map(|(_, n)| n)
    }

    fn min_gap<Q: SimQueries>(&mut self, sim: &Q, id: &VehicleId) -> Result<f64, Q::Error> {
        let name = self.vehicles.intern(id.as_str());
        if let Some(&g) = self.min_gaps.get(&name) {
            return Ok(g);
        }
        let g = sim.min_gap(id)?;
        self.min_gaps.insert(name, g);
        Ok(g)
    }

    /// Asks vehicles in and just before junctions for their foes and learns each zone's
    /// centre on whichever lane of the two its vehicle is on or about to enter (the way
    /// into a junction's internal lane is unique, so its distance is exact). The ego's
    /// distances run along its upcoming lanes from the lane it is on; see below for the
    /// foe's.
    ///
    /// libsumo 1.28 dereferences a null junction logic in `getJunctionFoes` when the
    /// look-ahead reaches a junction without right-of-way logic (type `unregulated`, as
    /// in SUMO's grid6 example) and crashes the process, so a vehicle is asked only about
    /// a junction with logic, and its look-ahead ends just past that junction.
    fn learn_zones<Q: SimQueries>(
        &mut self,
        sim: &Q,
        snapshot: &StepSnapshot,
        current: &HashMap<Name, (Name, f64)>,
    ) -> Result<(), Q::Error> {
        for v in &snapshot.vehicles {
            let Some(&(lane, pos)) = self
                .vehicles
                .get(v.id.as_str())
                .and_then(|n| current.get(&n))
            else {
                continue;
            };
            let left_on_lane = self.book.length(sim, &self.lanes, lane)? - pos;
            if !is_internal(self.lanes.name(lane)) && left_on_lane > LEARN_AHEAD {
                continue;
            }
            let Some((junction, through)) = self.book.reach(sim, &mut self.lanes, lane)? else {
                continue;
            };
            if !self.regulated.contains(&junction) {
                continue;
            }
            let lookahead = left_on_lane.max(0.0) + through + LOOKAHEAD_MARGIN;
            self.counts.foe_queries += 1;
            for f in sim.junction_foes(&v.id, lookahead)? {
                let ego_lane = self.lanes.intern(f.ego_lane.as_str());
                let foe_lane = self.lanes.intern(f.foe_lane.as_str());
                let ego_centre = pos + (f.ego_dist + f.ego_exit_dist) / 2.0;
                self.learn_from(sim, (lane, ego_centre), ego_lane, foe_lane)?;
                let foe_now = self
                    .vehicles
                    .get(f.foe.as_str())
                    .and_then(|n| current.get(&n));
                // The foe's distance comes from where it registered its approach, which
                // mid lane change is not the lane its id names: trust it only inside
                // the junction, where a vehicle follows its link (the rare lane switch
                // on a multi-lane internal edge would show in the spread).
                if let Some(&(l, foe_pos)) =
                    foe_now.filter(|(l, _)| is_internal(self.lanes.name(*l)))
                {
                    let foe_centre = foe_pos + (f.foe_dist + f.foe_exit_dist) / 2.0;
                    self.learn_from(sim, (l, foe_centre), foe_lane, ego_lane)?;
                }
            }
        }
        Ok(())
    }

    /// Learns the centre on `zone_lane` from a vehicle on `on` whose front is
    /// `ahead_of_lane_start` from the start of `on` to the centre, if `zone_lane` is
    /// `on` or the internal lane it drives into next.
    fn learn_from<Q: SimQueries>(
        &mut self,
        sim: &Q,
        (on, ahead_of_lane_start): (Name, f64),
        zone_lane: Name,
        foe_lane: Name,
    ) -> Result<(), Q::Error> {
        if self.zones.contains(zone_lane, foe_lane) && on != zone_lane {
            return Ok(()); // known; re-read only from the zone's own lane (the spread)
        }
        if let Some(offset) = self.book.approach(sim, &mut self.lanes, on, zone_lane)? {
            self.learn(zone_lane, foe_lane, ahead_of_lane_start - offset);
        }
        Ok(())
    }

    fn learn(&mut self, lane: Name, foe_lane: Name, at: f64) {
        self.zones.learn(lane, foe_lane, at);
        self.unlearned.remove(&(lane, foe_lane));
    }
}

/// The lane holding `s` on a path (the later one at a lane joint) and the position on it.
fn lane_at(map: &Map, path: scene::PathId, s: f64) -> Option<(&str, f64)> {
    let lanes = &map.paths.get(path.0 as usize)?.lanes;
    let k = lanes.iter().rposition(|l| l.s_start <= s + 1e-9)?;
    Some((lanes[k].lane.as_str(), s - lanes[k].s_start))
}
