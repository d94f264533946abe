//! The per-step loop: world update, passages, active points, DIAs, graphs, labels.

use std::collections::VecDeque;
use std::sync::Arc;

use rayon::prelude::*;
use rustc_hash::FxHashMap as HashMap;
use scene::{Map, PathId, PointId, PointKind};
use sim_api::StepSnapshot;

use crate::config::ExtractConfig;
use crate::dia::{Boundary, BoundaryKind, Dia, DiaKey, Features, Relation, state_of};
pub use crate::frame::{ActiveKind, ActivePoint, DropReason, Frame};
use crate::index::{LaneIx, MapIndex};
pub use crate::labels::StepOutput;
use crate::labels::{Detector, LaneChange, Passage};
use crate::world::{VehIx, World, follows_route};

/// Egos per step from which frames are built on the rayon pool.
const PARALLEL_FRAMES_FROM: usize = 64;

/// A past step's DIAs of one ego: (time, [(key, features)]). A frame has a handful of
/// DIAs, so a list searched in order beats a hash map (one per frame and step).
type PastFrame = (f64, Vec<(DiaKey, Features)>);

/// The ego's lanes along its route through the next junctions.
#[derive(Debug, Clone)]
struct Chain {
    /// (path, offset: chain s = path s + offset).
    segments: Vec<(PathId, f64)>,
    /// Lanes ahead of (and including) the ego's lane, with their chain start s.
    lanes: Vec<(LaneIx, f64)>,
    /// s of the ego lane's start on the chain.
    lane_start: f64,
    /// The route continues from a neighbour lane: the ego must change lanes first.
    needs_lane_change: bool,
}

#[derive(Debug)]
pub struct Extractor {
    index: MapIndex,
    config: ExtractConfig,
    world: World,
    signals: HashMap<String, Vec<char>>,
    two_stage_yield: HashMap<PointId, bool>,
    chains: HashMap<VehIx, (LaneIx, i32, Option<Chain>)>,
    /// Per path, vehicles on it (route-aware) by front-bumper s; rebuilt every step.
    path_occupancy: Vec<Vec<(f64, VehIx)>>,
    touched_paths: Vec<PathId>,
    /// Per vehicle, the DIA features of its last frames (newest last) and their times.
    history: HashMap<VehIx, VecDeque<PastFrame>>,
    detector: Detector,
}

impl Extractor {
    pub fn new(map: Map, config: ExtractConfig) -> Self {
        let index = MapIndex::new(map);
        let two_stage_yield = yield_points_two_stage(&index);
        let paths = index.paths.len();
        Self {
            detector: Detector::new(config),
            index,
            config,
            world: World::default(),
            signals: HashMap::default(),
            two_stage_yield,
            chains: HashMap::default(),
            path_occupancy: vec![Vec::new(); paths],
            touched_paths: Vec::new(),
            history: HashMap::default(),
        }
    }

    pub fn config(&self) -> &ExtractConfig {
        &self.config
    }

    pub fn map(&self) -> &Map {
        &self.index.map
    }

    pub fn vehicle_name(&self, v: u32) -> &str {
        self.world.name(v)
    }

    /// (x, y, name) of every vehicle in the network now.
    pub fn vehicle_positions(&self) -> impl Iterator<Item = (f64, f64, &str)> {
        self.world.present.iter().map(|&v| {
            let veh = self.world.vehicle(v);
            (veh.x, veh.y, veh.name.as_str())
        })
    }

    /// Vehicles seen so far (interned indices run from 0 to this).
    pub fn vehicle_count(&self) -> u32 {
        u32::try_from(self.world.vehicles.len()).unwrap_or(u32::MAX)
    }

    /// Frames dropped so far, by reason.
    pub fn dropped(&self) -> &std::collections::BTreeMap<DropReason, u64> {
        self.detector.dropped()
    }

    /// Processes one snapshot.
    pub fn step(&mut self, snapshot: &StepSnapshot) -> StepOutput {
        self.world.update(&self.index, snapshot);
        for s in &snapshot.signals {
            self.signals
                .insert(s.tls_id.clone(), s.state.chars().collect());
        }
        self.fill_path_occupancy();
        let passages = self.passages();
        let mut out = StepOutput::default();
        self.detector.record_passages(
            &passages,
            &self.world,
            &self.index,
            &self.path_occupancy,
            &mut out,
        );
        let egos: Vec<VehIx> = self.world.present.clone();
        for &v in &egos {
            self.refresh_chain(v);
        }
        // Frames only read the world: build them in parallel; `collect` keeps the order,
        // so the output is the same whatever the thread count. A step with few egos (most
        // steps: 14 vehicles on average in the default suite) is built on this thread:
        // handing it to the pool and waiting costs more than the frames.
        let this = &*self;
        let built: Vec<Frame> = if egos.len() < PARALLEL_FRAMES_FROM {
            egos.iter().filter_map(|&v| this.frame(v)).collect()
        } else {
            egos.par_iter()
                .with_min_len(PARALLEL_FRAMES_FROM / 2)
                .filter_map(|&v| this.frame(v))
                .collect()
        };
        let frames = self.attach_history(built);
        for v in snapshot
            .arrived
            .iter()
            .filter_map(|a| self.world.lookup(a.as_str()))
        {
            self.history.remove(&v);
            self.chains.remove(&v);
        }
        let lane_changes = self.lane_changes();
        self.detector.after_frames(
            &frames,
            &lane_changes,
            &self.world,
            &self.index,
            &snapshot.arrived,
            &mut out,
        );
        out.frames = frames;
        out
    }

    /// Ends the run: resolves what can be resolved, drops the rest.
    pub fn finish(&mut self) -> StepOutput {
        let mut out = StepOutput::default();
        self.detector.finish(&self.world, &mut out);
        out
    }

    fn fill_path_occupancy(&mut self) {
        for p in self.touched_paths.drain(..) {
            self.path_occupancy[p.0 as usize].clear();
        }
        for &v in &self.world.present {
            for &(p, s) in &self.world.vehicle(v).on_paths {
                let list = &mut self.path_occupancy[p.0 as usize];
                if list.is_empty() {
                    self.touched_paths.push(p);
                }
                list.push((s, v));
            }
        }
        for &p in &self.touched_paths {
            self.path_occupancy[p.0 as usize]
                .sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        }
    }

    /// Front bumpers crossing topological points since the last step, with interpolated times.
    fn passages(&self) -> Vec<Passage> {
        let mut found = Vec::new();
        // Paths a vehicle is on now but was not on a step ago (checked below for merges
        // entered from beside).
        let mut gained: Vec<(VehIx, PathId, f64)> = Vec::new();
        let (t, dt) = (self.world.time, self.world.dt);
        for &v in &self.world.present {
            let veh = self.world.vehicle(v);
            for &(path, s_now) in &veh.on_paths {
                let Some(&(_, s_prev)) = veh.prev_on_paths.iter().find(|(p, _)| *p == path) else {
                    gained.push((v, path, s_now));
                    continue;
                };
                if s_now <= s_prev {
                    continue;
                }
                for &(point, s_pt, kind) in &self.index.path(path).points {
                    if matches!(kind, PointKind::Crossing | PointKind::Merge)
                        && s_prev < s_pt
                        && s_pt <= s_now
                    {
                        let time = t - dt + dt * (s_pt - s_prev) / (s_now - s_prev);
                        found.push(Passage {
                            vehicle: v,
                            point,
                            path,
                            time,
                        });
                    }
                }
            }
        }
        // Then the merges entered from beside, once per vehicle and point (a vehicle on
        // the shared lane is on every path through it, so it gains all but one of them).
        for (v, path, s_now) in gained {
            if let Some(p) = self.merge_entered_beside(v, path, s_now)
                && !found.iter().any(|q| q.vehicle == v && q.point == p.point)
            {
                found.push(p);
            }
        }
        found.sort_by(|a, b| {
            a.time
                .total_cmp(&b.time)
                .then_with(|| self.world.name(a.vehicle).cmp(self.world.name(b.vehicle)))
        });
        found
    }

    /// A vehicle that leaves a junction on one lane and is put onto the neighbouring lane
    /// in the same step (SUMO moves it, then changes its lane) first appears on `path`
    /// already past the path's merge point at the start of its lane. It joined that lane's
    /// merged stream there, so the passage is logged, at the time its front reached the
    /// lane start. Only merge points: a crossing point of that path lies on another link's
    /// internal lane, which the vehicle never drove (ARCHITECTURE.md, "Decisions").
    fn merge_entered_beside(&self, v: VehIx, path: PathId, s_now: f64) -> Option<Passage> {
        let veh = self.world.vehicle(v);
        let (prev, lane) = (veh.prev_lane?, veh.lane?);
        if !self.index.lane(prev).internal || self.index.lane(lane).internal {
            return None;
        }
        let lane_start = self.index.lane_start_on(lane, path)?;
        let travel = veh.speed * self.world.dt;
        let (t, dt) = (self.world.time, self.world.dt);
        self.index
            .path(path)
            .points
            .iter()
            .find(|&&(_, s_pt, kind)| {
                kind == PointKind::Merge
                    && (s_pt - lane_start).abs() < 1e-6
                    && s_now - s_pt <= travel + 1e-9
            })
            .map(|&(point, s_pt, _)| {
                let back = if travel > 0.0 {
                    dt * (s_now - s_pt) / travel
                } else {
                    0.0
                };
                Passage {
                    vehicle: v,
                    point,
                    path,
                    time: t - back.clamp(0.0, dt),
                }
            })
    }

    /// This step's lane changes (the lane id switched to a neighbour lane of the same edge),
    /// each with the vehicles then around the ego on the target lane, read along its route.
    fn lane_changes(&self) -> Vec<LaneChange> {
        let mut out = Vec::new();
        for &v in &self.world.present {
            let veh = self.world.vehicle(v);
            let (Some(prev), Some(lane)) = (veh.prev_lane, veh.lane) else {
                continue;
            };
            let prev_info = self.index.lane(prev);
            if prev == lane || (prev_info.left != Some(lane) && prev_info.right != Some(lane)) {
                continue;
            }
            out.push(LaneChange {
                vehicle: v,
                target: lane,
                ahead: self.vehicles_ahead_on_route(v, lane),
                follower: self.follower_on_lane(v, lane),
            });
        }
        out
    }

    /// Vehicles ahead of the ego, nearest first, along its route: on its lane, then
    /// across internal lanes into the next edges (the chain). A vehicle on a branch the
    /// route does not take is on no lane of the chain. The window is the target path's
    /// DIA window: the lane-change point lies d_uo ahead and its first gap reaches the
    /// observation range past it, so a vehicle whose rear is within range + d_uo of the
    /// ego's front counts.
    fn vehicles_ahead_on_route(&self, v: VehIx, lane: LaneIx) -> Vec<VehIx> {
        let window = self.config.observation_range + self.config.d_uo;
        let veh = self.world.vehicle(v);
        let own_lane = [(lane, 0.0)];
        let (lanes, s_ego): (&[(LaneIx, f64)], f64) = match self.chains.get(&v) {
            Some((_, _, Some(chain))) if chain.lanes.first().map(|l| l.0) == Some(lane) => {
                (&chain.lanes, self.ego_s(v, chain))
            }
            _ => (&own_lane, veh.lane_pos),
        };
        let mut ahead = Vec::new();
        for &(l, start) in on_route_prefix(
            lanes,
            &self.index,
            self.route_from(v, &self.index.lane(lane).edge),
        ) {
            let Some(list) = self.world.lane_occupancy.get(&l) else {
                continue;
            };
            for &(pos, u) in list {
                let d = start + pos - s_ego;
                let rear_gap = d - self.world.vehicle(u).length;
                if u != v && d > 0.0 && rear_gap <= window && !ahead.contains(&u) {
                    ahead.push(u);
                }
            }
        }
        ahead
    }

    /// The vehicle directly behind the ego on `lane` whose front is within the observation
    /// range of the ego's rear, else the nearest one on the lanes upstream of it whose
    /// route continues onto it.
    fn follower_on_lane(&self, v: VehIx, lane: LaneIx) -> Option<VehIx> {
        let range = self.config.observation_range;
        let ego = self.world.vehicle(v);
        let (pos, rear) = (ego.lane_pos, ego.lane_pos - ego.length);
        if let Some(&(p, u)) = self
            .world
            .lane_occupancy
            .get(&lane)
            .and_then(|list| list.iter().rev().find(|(p, u)| *u != v && *p < pos))
        {
            return (rear - p <= range).then_some(u);
        }
        let mut best: Option<(f64, VehIx)> = None;
        for &(path, lane_start) in &self.index.lane(lane).on_paths {
            let s_ego = lane_start + rear;
            for &(s, u) in &self.path_occupancy[path.0 as usize] {
                let d = s_ego - s;
                if u != v && s < lane_start && d <= range && best.is_none_or(|(bd, _)| d < bd) {
                    best = Some((d, u));
                }
            }
        }
        best.map(|(_, u)| u)
    }

    fn refresh_chain(&mut self, v: VehIx) {
        let veh = self.world.vehicle(v);
        let Some(lane) = veh.lane else {
            self.chains.remove(&v);
            return;
        };
        let key = (lane, veh.route_index);
        if self.chains.get(&v).is_some_and(|(l, r, _)| (*l, *r) == key) {
            return;
        }
        let chain = self.build_chain(v, lane);
        self.chains.insert(v, (key.0, key.1, chain));
    }

    fn route_from(&self, v: VehIx, edge: &str) -> &[String] {
        let veh = self.world.vehicle(v);
        let start = usize::try_from(veh.route_index.max(0)).unwrap_or(0);
        let route = veh.route.get(start..).unwrap_or(&[]);
        route
            .iter()
            .position(|e| e == edge)
            .map_or(&[], |k| &route[k..])
    }

    /// The path of the next junction along the route, then the paths after it.
    fn build_chain(&self, v: VehIx, lane: LaneIx) -> Option<Chain> {
        let veh = self.world.vehicle(v);
        let lane_pos_on =
            |p: PathId, l: LaneIx| self.index.path(p).lanes.iter().position(|(x, _)| *x == l);
        let ahead = |p: &PathId, l: LaneIx| {
            lane_pos_on(*p, l).is_some_and(|k| k < self.index.path(*p).to_lane)
        };
        // On the path itself, or (needing a lane change first) on a neighbour lane's path.
        let mut start: Option<(PathId, LaneIx)> = veh
            .on_paths
            .iter()
            .map(|(p, _)| *p)
            .filter(|p| ahead(p, lane))
            .min_by_key(|p| self.index.path(*p).to_lane - lane_pos_on(*p, lane).unwrap_or(0))
            .map(|p| (p, lane));
        if start.is_none() && !self.index.lane(lane).internal {
            let route = self.route_from(v, &self.index.lane(lane).edge);
            let mut frontier = vec![lane];
            for _ in 0..3 {
                let next: Vec<LaneIx> = frontier
                    .iter()
                    .flat_map(|l| [self.index.lane(*l).left, self.index.lane(*l).right])
                    .flatten()
                    .collect();
                for nb in &next {
                    if let Some(&(p, _)) =
                        self.index.lane(*nb).on_paths.iter().find(|(p, _)| {
                            ahead(p, *nb) && follows_route(&self.index, *p, *nb, route)
                        })
                    {
                        start = Some((p, *nb));
                        break;
                    }
                }
                if start.is_some() || next.is_empty() {
                    break;
                }
                frontier = next;
            }
        }
        let (first, on_lane) = start?;
        let first_info = self.index.path(first);
        let k0 = lane_pos_on(first, on_lane)?;
        let lane_start = first_info.lanes[k0].1;
        let mut chain = Chain {
            segments: vec![(first, 0.0)],
            lanes: first_info.lanes[k0..].to_vec(),
            lane_start,
            needs_lane_change: on_lane != lane,
        };
        if on_lane != lane {
            chain.lanes[0].0 = lane; // the ego drives its own lane until it changes over
        }
        let reach = lane_start + veh.lane_pos + self.config.observation_range + 20.0;
        while chain.segments.len() < 5 {
            let &(p, offset) = chain.segments.last()?;
            let info = self.index.path(p);
            if offset + self.index.map.path(p).line.length() >= reach {
                break;
            }
            // The next junction's path starts on the to-lane or a lane after it.
            let mut next = None;
            for &(l, s_on_p) in &info.lanes[info.to_lane..] {
                let route = self.route_from(v, &self.index.lane(l).edge);
                if let Some(&(q, s_on_q)) = self.index.lane(l).on_paths.iter().find(|(q, _)| {
                    *q != p && ahead(q, l) && follows_route(&self.index, *q, l, route)
                }) {
                    next = Some((q, l, offset + s_on_p - s_on_q));
                    break;
                }
            }
            let Some((q, join, q_offset)) = next else {
                break;
            };
            let join_s = self
                .index
                .lane_start_on(join, q)
                .map_or(0.0, |s| s + q_offset);
            chain.lanes.retain(|(_, s)| *s < join_s - 1e-9);
            let q_info = self.index.path(q);
            let kj = lane_pos_on(q, join).unwrap_or(0);
            chain
                .lanes
                .extend(q_info.lanes[kj..].iter().map(|&(l, s)| (l, s + q_offset)));
            chain.segments.push((q, q_offset));
        }
        Some(chain)
    }

    fn signal(&self, tl: &(String, usize)) -> char {
        self.signals
            .get(&tl.0)
            .and_then(|s| s.get(tl.1).copied())
            .unwrap_or('O')
    }

    fn ego_s(&self, v: VehIx, chain: &Chain) -> f64 {
        chain.lane_start + self.world.vehicle(v).lane_pos
    }

    /// Paper Algorithm 1, part 1.
    fn active_point(&self, v: VehIx, chain: &Chain) -> Option<(ActivePoint, f64, PathId)> {
        let s_ego = self.ego_s(v, chain);
        let range = self.config.observation_range;
        let mut ahead: Vec<(f64, PointId, PointKind, PathId)> = Vec::new();
        for &(p, offset) in &chain.segments {
            for &(point, s, kind) in &self.index.path(p).points {
                let cs = s + offset;
                if cs > s_ego && cs - s_ego <= range {
                    ahead.push((cs, point, kind, p));
                }
            }
        }
        let must_change = chain.needs_lane_change
            || self
                .world
                .vehicle(v)
                .lane
                .is_some_and(|l| self.index.lane(l).acceleration);
        if ahead.is_empty() && !must_change {
            return None; // not approaching any reference point, and no lane change to make
        }
        ahead.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let d_tr = self.config.d_tr;
        for &(cs, point, kind, path) in &ahead {
            let active = match kind {
                PointKind::StopLine | PointKind::AllwayStop => s_ego < cs - d_tr,
                PointKind::Yield => {
                    self.two_stage_yield.get(&point).copied().unwrap_or(false) && s_ego < cs - d_tr
                }
                PointKind::TrafficLight => self
                    .index
                    .map
                    .point(point)
                    .tl
                    .as_ref()
                    .is_some_and(|tl| matches!(self.signal(tl), 'r' | 'u')),
                PointKind::Crossing | PointKind::Merge => self.has_foe_in_range(point, path, v),
                PointKind::Diverge | PointKind::VirtualStopLine => false,
            };
            if active {
                let rp = self.index.map.point(point);
                let kind_tag = if kind.is_regulatory() {
                    ActiveKind::Regulatory(point)
                } else {
                    ActiveKind::Topological(point)
                };
                return Some((
                    ActivePoint {
                        kind: kind_tag,
                        point_kind: Some(kind),
                        distance: cs - s_ego,
                        x: rp.x,
                        y: rp.y,
                    },
                    cs,
                    path,
                ));
            }
        }
        let cs = s_ego + self.config.d_uo;
        let (p, offset) = chain.segments[0];
        let at = self.index.map.path(p).line.point_at(cs - offset, 0.0);
        Some((
            ActivePoint {
                kind: ActiveKind::Default,
                point_kind: None,
                distance: self.config.d_uo,
                x: at.x,
                y: at.y,
            },
            cs,
            p,
        ))
    }

    /// Another path through the point has a vehicle within range before it (or still in it).
    fn has_foe_in_range(&self, point: PointId, ego_path: PathId, ego: VehIx) -> bool {
        let range = self.config.observation_range;
        let ego_from = self.approach_lane(ego_path);
        self.index.map.point(point).paths.iter().any(|&(y, s_y)| {
            y != ego_path
                && self.approach_lane(y) != ego_from
                && self.path_occupancy[y.0 as usize].iter().any(|&(s, u)| {
                    let d = s_y - s;
                    u != ego && d <= range && d > -self.world.vehicle(u).length
                })
        })
    }

    fn approach_lane(&self, p: PathId) -> LaneIx {
        let info = self.index.path(p);
        info.lanes[info.from_lane].0
    }

    fn boundary_of(&self, u: VehIx, s_front: f64, as_front: bool) -> Boundary {
        let veh = self.world.vehicle(u);
        let s = if as_front {
            s_front - veh.length
        } else {
            s_front
        };
        Boundary {
            kind: BoundaryKind::Vehicle(u),
            s,
            v: veh.speed,
            a: veh.accel,
            d_lat: veh.lateral,
        }
    }

    /// The gaps along one path around a point at `s_p` on it (Algorithm 1, part 2):
    /// at most one vehicle past the point bounds the first gap, then every vehicle before
    /// the point within range, then the range limit.
    fn path_dias(
        &self,
        path: PathId,
        s_p: f64,
        vehicles: &[(f64, VehIx)],
        ego: VehIx,
        relation: Relation,
        out: &mut Vec<Dia>,
    ) {
        let range = self.config.observation_range;
        let line = &self.index.map.path(path).line;
        let past = vehicles
            .iter()
            .filter(|(s, u)| *u != ego && *s > s_p && *s <= s_p + range)
            .min_by(|a, b| a.0.total_cmp(&b.0));
        let mut front = match past {
            Some(&(s, u)) => self.boundary_of(u, s, true),
            None => Boundary {
                kind: BoundaryKind::Free,
                s: s_p + range,
                v: self.index.speed_limit_at(path, s_p),
                a: 0.0,
                d_lat: 0.0,
            },
        };
        let before = vehicles
            .iter()
            .rev()
            .filter(|(s, u)| *u != ego && *s <= s_p && *s >= s_p - range);
        let mut push = |front: Boundary, rear: Boundary| {
            let mid = 0.5 * (front.s + rear.s);
            out.push(Dia {
                key: DiaKey {
                    path,
                    front: front.kind,
                    rear: rear.kind,
                },
                front,
                rear,
                theta: line.heading_at(mid.clamp(0.0, line.length())),
                point_s: s_p,
                state: state_of(front.v, rear.v, self.config.stopped_speed),
                relation,
            });
        };
        for &(s, u) in before {
            push(front, self.boundary_of(u, s, false));
            front = self.boundary_of(u, s, true);
        }
        // The last gap ends at the range limit, when one is left: a vehicle whose front
        // bumper is within range but whose rear bumper is not leaves no gap within range
        // behind it (DESIGN.md: the gaps "within the observation range"), and a
        // candidate of negative length would be a gap nobody can insert into.
        let limit_s = s_p - range;
        if front.s > limit_s {
            push(
                front,
                Boundary {
                    kind: BoundaryKind::Range,
                    s: limit_s,
                    v: self.index.speed_limit_at(path, limit_s.max(0.0)),
                    a: 0.0,
                    d_lat: 0.0,
                },
            );
        }
    }

    /// The gap in front of the ego on its chain: the reference DIA (node 0).
    fn reference_dia(&self, v: VehIx, chain: &Chain, active: &ActivePoint, point_s: f64) -> Dia {
        let veh = self.world.vehicle(v);
        let s_ego = self.ego_s(v, chain);
        let range = self.config.observation_range;
        let rear = Boundary {
            kind: BoundaryKind::Vehicle(v),
            s: s_ego,
            v: veh.speed,
            a: veh.accel,
            d_lat: veh.lateral,
        };
        let leader = self
            .world
            .next_on_lanes(&chain.lanes, s_ego, v)
            .filter(|(_, s)| *s - s_ego <= range);
        let leader_bound = leader.map(|(u, s)| self.boundary_of(u, s, true));
        let front = match active.kind {
            ActiveKind::Regulatory(point) => {
                let red = active.point_kind == Some(PointKind::TrafficLight);
                let bound_s = if red {
                    point_s
                } else {
                    point_s - self.config.d_tr
                };
                let kind = if red {
                    BoundaryKind::RedLight(point)
                } else {
                    BoundaryKind::StopLine(point)
                };
                match leader_bound {
                    Some(b) if b.s < bound_s => b,
                    _ => Boundary {
                        kind,
                        s: bound_s,
                        v: 0.0,
                        a: 0.0,
                        d_lat: 0.0,
                    },
                }
            }
            _ => leader_bound.unwrap_or(Boundary {
                kind: BoundaryKind::Free,
                s: point_s + range,
                v: self.index.lane(chain.lanes[0].0).speed,
                a: 0.0,
                d_lat: 0.0,
            }),
        };
        let (path, offset) = chain
            .segments
            .iter()
            .rev()
            .find(|(p, off)| {
                let mid = 0.5 * (front.s + rear.s) - off;
                mid >= 0.0 && mid <= self.index.map.path(*p).line.length()
            })
            .copied()
            .unwrap_or(chain.segments[0]);
        let line = &self.index.map.path(path).line;
        let mid = (0.5 * (front.s + rear.s) - offset).clamp(0.0, line.length());
        Dia {
            key: DiaKey {
                path: chain.segments[0].0,
                front: front.kind,
                rear: rear.kind,
            },
            front,
            rear,
            theta: line.heading_at(mid),
            point_s,
            state: state_of(front.v, rear.v, self.config.stopped_speed),
            relation: Relation::Reference,
        }
    }

    /// Builds the ego's frame, or `None` when it approaches no reference point.
    fn frame(&self, v: VehIx) -> Option<Frame> {
        let chain = self.chains.get(&v)?.2.as_ref()?;
        let (active, point_s, point_path) = self.active_point(v, chain)?;
        // Room for the usual count, so the pushes below do not regrow it.
        let mut dias = Vec::with_capacity(8);
        dias.push(self.reference_dia(v, chain, &active, point_s));
        let ego_path = chain.segments[0].0;
        let ego_from = self.approach_lane(point_path);
        let mut through: Vec<PathId> = Vec::new();
        if let ActiveKind::Topological(point) = active.kind {
            let mut others: Vec<(PathId, f64)> = self
                .index
                .map
                .point(point)
                .paths
                .iter()
                .copied()
                .filter(|(y, _)| {
                    *y != point_path && *y != ego_path && self.approach_lane(*y) != ego_from
                })
                .collect();
            others.sort_by_key(|(y, _)| *y);
            for (y, s_y) in others {
                through.push(y);
                self.path_dias(
                    y,
                    s_y,
                    &self.path_occupancy[y.0 as usize],
                    v,
                    Relation::ThroughPoint,
                    &mut dias,
                );
            }
        }
        self.parallel_dias(v, chain, point_s, &through, &mut dias);
        dedup_keys(&mut dias);
        let veh = self.world.vehicle(v);
        Some(Frame {
            time: self.world.time,
            vehicle: v,
            active,
            history: Vec::new(),
            history_mask: Vec::new(),
            dias,
            odometer: veh.odometer,
            ego_length: veh.length,
            lane: veh.lane,
        })
    }

    /// DIAs on the lanes beside the ego's (undecided overlaps: lane changes), measured
    /// to the active point's position carried over to that lane.
    fn parallel_dias(
        &self,
        v: VehIx,
        chain: &Chain,
        point_s: f64,
        skip: &[PathId],
        out: &mut Vec<Dia>,
    ) {
        let _ = &chain.segments;
        let veh = self.world.vehicle(v);
        let Some(lane) = veh.lane else { return };
        let info = self.index.lane(lane);
        if info.internal {
            return;
        }
        let route = self.route_from(v, &info.edge);
        for nb in [info.right, info.left].into_iter().flatten() {
            let nb_info = self.index.lane(nb);
            let Some(&(z, z_start)) = nb_info
                .on_paths
                .iter()
                .find(|(z, _)| follows_route(&self.index, *z, nb, route))
                .or(nb_info.on_paths.first())
            else {
                continue;
            };
            // A path the ego is on is no parallel path; the chain's path is one when the ego
            // must change onto it (its lane is then not on that path).
            if skip.contains(&z) || self.index.lane_start_on(lane, z).is_some() {
                continue;
            }
            let s_p = z_start + veh.lane_pos + (point_s - self.ego_s(v, chain));
            let mut vehicles: Vec<(f64, VehIx)> = Vec::new();
            for &(l, start) in &self.index.path(z).lanes {
                if let Some(list) = self.world.lane_occupancy.get(&l) {
                    vehicles.extend(list.iter().map(|&(pos, u)| (start + pos, u)));
                }
            }
            vehicles.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            self.path_dias(z, s_p, &vehicles, v, Relation::Parallel, out);
        }
    }

    /// Attaches history to this step's frames and remembers their features: the DIA with
    /// the same key at each of the previous `history − 1` steps, or (masked) a repeat of
    /// the nearest newer entry when the DIA did not exist then.
    fn attach_history(&mut self, frames: Vec<Frame>) -> Vec<Arc<Frame>> {
        let h = self.config.history.max(1);
        let (now, dt) = (self.world.time, self.world.dt.max(1e-9));
        frames
            .into_iter()
            .map(|mut frame| {
                let past = self.history.entry(frame.vehicle).or_default();
                frame.history.reserve_exact(frame.dias.len());
                frame.history_mask.reserve_exact(frame.dias.len());
                for dia in &frame.dias {
                    let mut seq = vec![dia.features(); h];
                    let mut mask = vec![false; h];
                    mask[h - 1] = true;
                    for k in (0..h - 1).rev() {
                        let target = now - (h - 1 - k) as f64 * dt;
                        let found = past
                            .iter()
                            .find(|(t, _)| (t - target).abs() < 0.25 * dt)
                            .and_then(|(_, past)| {
                                // The last entry of a key, as a map collected from the list keeps.
                                past.iter()
                                    .rev()
                                    .find(|(key, _)| *key == dia.key)
                                    .map(|(_, f)| f)
                            });
                        match found {
                            Some(features) => {
                                seq[k] = *features;
                                mask[k] = true;
                            }
                            None => seq[k] = seq[k + 1],
                        }
                    }
                    frame.history.push(seq);
                    frame.history_mask.push(mask);
                }
                if h > 1 {
                    // The window keeps h − 1 steps; the list of the one leaving it is reused.
                    let mut entry = Vec::new();
                    while past.len() >= h - 1 {
                        if let Some((_, list)) = past.pop_front() {
                            entry = list;
                        }
                    }
                    entry.clear();
                    entry.extend(frame.dias.iter().map(|d| (d.key, d.features())));
                    past.push_back((now, entry));
                }
                Arc::new(frame)
            })
            .collect()
    }
}

/// The chain's lanes up to the last normal lane on the route: a path is extended past its
/// junction along unique successor lanes, which can leave the route where the ego must
/// change lanes again before its exit; the lanes from there (and the internal lanes
/// leading to them) are cut.
fn on_route_prefix<'a>(
    lanes: &'a [(LaneIx, f64)],
    index: &MapIndex,
    route: &[String],
) -> &'a [(LaneIx, f64)] {
    let mut next = 0; // index in `route` of the edge the next normal lane must be on
    let mut end = lanes.len();
    let mut last_on_route = 0;
    for (k, &(l, _)) in lanes.iter().enumerate() {
        let info = index.lane(l);
        if info.internal {
            continue;
        }
        if route.get(next).is_some_and(|e| *e == info.edge) {
            next += 1;
        } else if next == 0 || route.get(next - 1) != Some(&info.edge) {
            end = last_on_route + 1;
            break;
        }
        last_on_route = k;
    }
    &lanes[..end.min(lanes.len())]
}

/// Keeps the first DIA of each key (a path seen both through the point and beside the ego).
fn dedup_keys(dias: &mut Vec<Dia>) {
    // A frame has a handful of DIAs: a list beats a hash set.
    let mut seen: Vec<DiaKey> = Vec::with_capacity(dias.len());
    dias.retain(|d| {
        let new = !seen.contains(&d.key);
        if new {
            seen.push(d.key);
        }
        new
    });
}

/// A yield line is two-stage when the yielding path's approach is slower than the paths it
/// yields to there (paper §IV-C, "Traffic signs").
fn yield_points_two_stage(index: &MapIndex) -> HashMap<PointId, bool> {
    let mut out = HashMap::default();
    for point in index
        .map
        .points
        .iter()
        .filter(|p| p.kind == PointKind::Yield)
    {
        let junction = &point.junction;
        let yielding: Vec<PathId> = point.paths.iter().map(|(p, _)| *p).collect();
        let own = yielding
            .iter()
            .map(|p| index.approach_speed(*p))
            .fold(f64::INFINITY, f64::min);
        // Main paths: the paths at this junction that yielding paths yield to at crossings or merges.
        let main = index
            .map
            .points
            .iter()
            .filter(|q| {
                &q.junction == junction && matches!(q.kind, PointKind::Crossing | PointKind::Merge)
            })
            .filter(|q| q.yielding.iter().any(|y| yielding.contains(y)))
            .flat_map(|q| {
                q.paths
                    .iter()
                    .map(|(p, _)| *p)
                    .filter(|p| !q.yielding.contains(p))
            })
            .map(|p| index.approach_speed(p))
            .fold(f64::NEG_INFINITY, f64::max);
        out.insert(point.id, main.is_finite() && own < main - 1e-6);
    }
    out
}
