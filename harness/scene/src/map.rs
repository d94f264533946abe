//! Building reference paths and points from a network (paper §IV-A, DESIGN.md).

use std::collections::{BTreeMap, HashMap};

use serde::Serialize;
use sumo_net::{Connection, EdgeFunction, Net};

use crate::frenet::{FrenetLine, heading_at_offset, polyline_intersections};
use crate::math::{Point, Real, point};

/// Distances that shape the map (DESIGN.md defaults).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MapConfig {
    /// Paths are extended up- and downstream to cover this range, m.
    pub observation_range: Real,
    /// Distance of the virtual stop line before a stop or yield line, m (paper: d_tr).
    pub d_tr: Real,
}

impl Default for MapConfig {
    fn default() -> Self {
        Self {
            observation_range: 80.0,
            d_tr: 3.0,
        }
    }
}

/// Index of a path in [`Map::paths`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(transparent)]
pub struct PathId(pub u32);

/// Index of a point in [`Map::points`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(transparent)]
pub struct PointId(pub u32);

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PointKind {
    Crossing,
    Merge,
    Diverge,
    StopLine,
    TrafficLight,
    Yield,
    AllwayStop,
    VirtualStopLine,
}

impl PointKind {
    /// Regulatory points come from link states; the others from geometry.
    pub fn is_regulatory(self) -> bool {
        matches!(
            self,
            PointKind::StopLine
                | PointKind::TrafficLight
                | PointKind::Yield
                | PointKind::AllwayStop
                | PointKind::VirtualStopLine
        )
    }
}

/// What the map keeps of a lane.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LaneGeom {
    pub id: String,
    pub edge: String,
    pub internal: bool,
    pub length: Real,
    pub speed: Real,
    pub width: Real,
    pub acceleration: bool,
    #[serde(skip)]
    pub shape: Vec<Point>,
}

impl LaneGeom {
    /// SUMO length per geometric metre (notes §2.1).
    pub fn s_scale(&self) -> Real {
        let geometric: Real = self.shape.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
        if geometric > 1e-9 {
            self.length / geometric
        } else {
            1.0
        }
    }
}

/// A lane on a path: s of its start, in the path's frame.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PathLane {
    pub lane: String,
    pub s_start: Real,
    pub length: Real,
}

/// A point on a path, at `s` along it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PathPoint {
    pub point: PointId,
    pub s: Real,
}

/// The reference path of one link (movement) through a junction.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RefPath {
    pub id: PathId,
    pub junction: String,
    pub link_index: usize,
    /// The link's static state letter (`M`, `m`, `s`, `w`, `=`, `Z`, `O`, ...).
    pub state: char,
    /// Controlling traffic light and link index into its state string.
    pub tl: Option<(String, usize)>,
    pub lanes: Vec<PathLane>,
    /// Positions in `lanes` of the lane before the junction and the lane after it.
    pub from_lane: usize,
    pub to_lane: usize,
    /// Reference points on this path, by s.
    pub points: Vec<PathPoint>,
    #[serde(skip)]
    pub line: FrenetLine,
}

impl RefPath {
    /// s of the junction entry (the stop line: end of the lane before the junction).
    pub fn stop_line_s(&self) -> Real {
        let lane = &self.lanes[self.from_lane];
        lane.s_start + lane.length
    }

    /// s of a vehicle at `lane_pos` on `lane`, if the lane is on this path.
    pub fn s_of(&self, lane: &str, lane_pos: Real) -> Option<Real> {
        self.lanes
            .iter()
            .find(|l| l.lane == lane)
            .map(|l| l.s_start + lane_pos)
    }
}

/// A reference point and every path through it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RefPoint {
    pub id: PointId,
    pub kind: PointKind,
    pub junction: String,
    pub x: Real,
    pub y: Real,
    /// (path, s on it) for every path through the point.
    pub paths: Vec<(PathId, Real)>,
    /// Paths that must yield at this point to another one through it (from `response`).
    pub yielding: Vec<PathId>,
    /// The signal, for traffic-light points.
    pub tl: Option<(String, usize)>,
}

/// Two adjacent lanes of one edge: an undecided overlap (lane changes).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ParallelLanes {
    pub edge: String,
    pub right: String,
    pub left: String,
    /// The right lane is an acceleration lane.
    pub acceleration: bool,
}

/// The static map of one network.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Map {
    pub config: MapConfig,
    pub paths: Vec<RefPath>,
    pub points: Vec<RefPoint>,
    pub parallel: Vec<ParallelLanes>,
    pub lanes: HashMap<String, LaneGeom>,
    /// What the network holds that the map does not model, with counts.
    pub unsupported: BTreeMap<String, usize>,
    lane_paths: HashMap<String, Vec<PathId>>,
}

impl Map {
    pub fn path(&self, id: PathId) -> &RefPath {
        &self.paths[id.0 as usize]
    }

    pub fn point(&self, id: PointId) -> &RefPoint {
        &self.points[id.0 as usize]
    }

    /// Paths that contain `lane`.
    pub fn paths_on_lane(&self, lane: &str) -> &[PathId] {
        self.lane_paths.get(lane).map_or(&[], Vec::as_slice)
    }

    /// A Frenet line along any chain of lanes (a vehicle's route across junctions).
    pub fn chain_line(&self, lanes: &[String]) -> Option<(FrenetLine, Vec<PathLane>)> {
        let geoms: Vec<&LaneGeom> = lanes
            .iter()
            .map(|l| self.lanes.get(l))
            .collect::<Option<_>>()?;
        Some(chain(&geoms))
    }

    /// Builds the map. Never fails: what it cannot model goes to `unsupported`.
    pub fn build(net: &Net, config: MapConfig) -> Map {
        let mut map = Map {
            config,
            ..Map::default()
        };
        for (name, count) in &net.ignored_elements {
            map.unsupported
                .insert(format!("element <{name}> (ignored by the parser)"), *count);
        }
        map.lanes = lane_geoms(net);
        let mut builder = Builder { net, map: &mut map };
        builder.paths();
        builder.points();
        builder.parallel_lanes();
        map.index();
        map
    }

    fn index(&mut self) {
        for path in &mut self.paths {
            path.points
                .sort_by(|a, b| a.s.total_cmp(&b.s).then(a.point.cmp(&b.point)));
        }
        for path in &self.paths {
            for lane in &path.lanes {
                self.lane_paths
                    .entry(lane.lane.clone())
                    .or_default()
                    .push(path.id);
            }
        }
    }
}

fn lane_geoms(net: &Net) -> HashMap<String, LaneGeom> {
    let mut lanes = HashMap::new();
    for edge in &net.edges {
        for lane in &edge.lanes {
            lanes.insert(
                lane.id.clone(),
                LaneGeom {
                    id: lane.id.clone(),
                    edge: edge.id.clone(),
                    internal: edge.function == EdgeFunction::Internal,
                    length: lane.length,
                    speed: lane.speed,
                    width: lane.width,
                    acceleration: lane.acceleration,
                    shape: lane.shape.iter().map(|&[x, y]| point(x, y)).collect(),
                },
            );
        }
    }
    lanes
}

fn chain(geoms: &[&LaneGeom]) -> (FrenetLine, Vec<PathLane>) {
    let mut s = 0.0;
    let lanes = geoms
        .iter()
        .map(|g| {
            let lane = PathLane {
                lane: g.id.clone(),
                s_start: s,
                length: g.length,
            };
            s += g.length;
            lane
        })
        .collect();
    let line = FrenetLine::from_pieces(geoms.iter().map(|g| (g.shape.as_slice(), g.s_scale())));
    (line, lanes)
}

struct Builder<'a> {
    net: &'a Net,
    map: &'a mut Map,
}

/// A link of a junction, as the builder sees it.
struct Link<'a> {
    index: usize,
    connection: &'a Connection,
    path: PathId,
}

impl Builder<'_> {
    fn unsupported(&mut self, what: String) {
        *self.map.unsupported.entry(what).or_default() += 1;
    }

    fn is_pedestrian(&self, edge: &str) -> bool {
        self.net.edge(edge).is_some_and(|e| {
            matches!(
                e.function,
                EdgeFunction::Crossing | EdgeFunction::WalkingArea
            )
        })
    }

    /// One path per vehicle link of every junction, in junction then link-index order.
    fn paths(&mut self) {
        for junction in self
            .net
            .junctions
            .iter()
            .filter(|j| !j.is_internal() && !j.requests.is_empty())
        {
            let links = self.net.junction_links(junction);
            if links.len() != junction.requests.len() {
                self.unsupported(format!(
                    "junction {}: {} links for {} requests (skipped)",
                    junction.id,
                    links.len(),
                    junction.requests.len()
                ));
                continue;
            }
            for (index, connection) in links.into_iter().enumerate() {
                if self.is_pedestrian(&connection.from) || self.is_pedestrian(&connection.to) {
                    self.unsupported("pedestrian crossing link".into());
                    continue;
                }
                if connection.via.is_none() {
                    self.unsupported(
                        "link without internal lanes (net built without internal links)".into(),
                    );
                    continue;
                }
                self.add_path(&junction.id, index, connection);
            }
        }
    }

    fn add_path(&mut self, junction: &str, link_index: usize, c: &Connection) {
        let range = self.map.config.observation_range;
        let mut lanes = self.upstream(&c.from_lane_id(), range);
        let from_lane = lanes.len();
        lanes.push(c.from_lane_id());
        lanes.extend(self.net.via_chain(c));
        let to_lane = lanes.len();
        lanes.push(c.to_lane_id());
        lanes.extend(self.downstream(&c.to_lane_id(), range));
        let Some(geoms) = lanes
            .iter()
            .map(|l| self.map.lanes.get(l))
            .collect::<Option<Vec<_>>>()
        else {
            self.unsupported("link through a lane missing from the net".into());
            return;
        };
        let (line, path_lanes) = chain(&geoms);
        let id = PathId(u32::try_from(self.map.paths.len()).unwrap_or(u32::MAX));
        self.map.paths.push(RefPath {
            id,
            junction: junction.to_owned(),
            link_index,
            state: c.state.chars().next().unwrap_or('?'),
            tl: c.tl.clone().zip(c.link_index),
            lanes: path_lanes,
            from_lane,
            to_lane,
            points: Vec::new(),
            line,
        });
    }

    /// The single link (and its via chain) entering `lane`, if exactly one does.
    fn unique_predecessor(&self, lane: &str) -> Option<Vec<String>> {
        let (edge, index) = lane.rsplit_once('_')?;
        let index: usize = index.parse().ok()?;
        let mut incoming = self.net.connections.iter().filter(|c| {
            c.to == edge
                && c.to_lane == index
                && self
                    .net
                    .edge(&c.from)
                    .is_some_and(|e| e.function == EdgeFunction::Normal)
        });
        let first = incoming.next()?;
        if incoming.next().is_some() {
            return None;
        }
        let mut lanes = vec![first.from_lane_id()];
        lanes.extend(self.net.via_chain(first));
        Some(lanes)
    }

    fn unique_successor(&self, lane: &str) -> Option<Vec<String>> {
        let mut outgoing = self
            .net
            .outgoing(lane)
            .filter(|c| !self.is_pedestrian(&c.to));
        let first = outgoing.next()?;
        if outgoing.next().is_some() {
            return None;
        }
        let mut lanes = self.net.via_chain(first);
        lanes.push(first.to_lane_id());
        Some(lanes)
    }

    fn length(&self, lane: &str) -> Real {
        self.map.lanes.get(lane).map_or(0.0, |l| l.length)
    }

    /// Lanes before `lane`, nearest last, until `range` is covered or the way back forks.
    fn upstream(&self, lane: &str, range: Real) -> Vec<String> {
        let mut lanes: Vec<String> = Vec::new();
        let mut covered = self.length(lane);
        let mut current = lane.to_owned();
        while covered < range {
            let Some(before) = self.unique_predecessor(&current) else {
                break;
            };
            if before.iter().any(|l| lanes.contains(l) || *l == lane) {
                break; // a loop (a ring): stop rather than go round
            }
            covered += before.iter().map(|l| self.length(l)).sum::<Real>();
            current.clone_from(&before[0]);
            lanes.splice(0..0, before);
        }
        lanes
    }

    /// Lanes after `lane` until `range` is covered or the way on forks.
    fn downstream(&self, lane: &str, range: Real) -> Vec<String> {
        let mut lanes: Vec<String> = Vec::new();
        let mut covered = self.length(lane);
        let mut current = lane.to_owned();
        while covered < range {
            let Some(after) = self.unique_successor(&current) else {
                break;
            };
            if after.iter().any(|l| lanes.contains(l) || *l == lane) {
                break;
            }
            covered += after.iter().map(|l| self.length(l)).sum::<Real>();
            if let Some(last) = after.last() {
                current.clone_from(last);
            }
            lanes.extend(after);
        }
        lanes
    }

    fn links_of(&self, junction: &str) -> Vec<Link<'_>> {
        let Some(j) = self.net.junction(junction) else {
            return Vec::new();
        };
        let links = self.net.junction_links(j);
        self.map
            .paths
            .iter()
            .filter(|p| p.junction == junction)
            .filter_map(|p| {
                links.get(p.link_index).map(|c| Link {
                    index: p.link_index,
                    connection: c,
                    path: p.id,
                })
            })
            .collect()
    }

    fn add_point(
        &mut self,
        kind: PointKind,
        junction: &str,
        at: Point,
        paths: Vec<(PathId, Real)>,
        yielding: Vec<PathId>,
        tl: Option<(String, usize)>,
    ) {
        let id = PointId(u32::try_from(self.map.points.len()).unwrap_or(u32::MAX));
        for &(path, s) in &paths {
            self.map.paths[path.0 as usize]
                .points
                .push(PathPoint { point: id, s });
        }
        self.map.points.push(RefPoint {
            id,
            kind,
            junction: junction.to_owned(),
            x: at.x,
            y: at.y,
            paths,
            yielding,
            tl,
        });
    }

    fn points(&mut self) {
        let junctions: Vec<String> = {
            let mut js: Vec<String> = self.map.paths.iter().map(|p| p.junction.clone()).collect();
            js.dedup();
            js
        };
        for junction in junctions {
            let links = self.links_of(&junction);
            let requests = self
                .net
                .junction(&junction)
                .map(|j| j.requests.clone())
                .unwrap_or_default();
            let mut found = Vec::new();
            self.crossings(&links, &requests, &mut found);
            self.shared_lanes(&links, &requests, &mut found);
            self.regulatory(&links, &mut found);
            for (kind, at, paths, yielding, tl) in found {
                self.add_point(kind, &junction, at, paths, yielding, tl);
            }
        }
    }

    /// Point-overlaps of foe links inside the junction. The point is where the centre
    /// lines cross; its s on each path is the centre of the conflict zone as SUMO computes
    /// it (MSLink::setRequestInformation): the zone is the foe's width divided by the
    /// crossing angle's sine (`2/max(sin, 0.2) − 1` lane widths), centred on the
    /// intersection in geometric length, but its start is mapped to lane length before
    /// the width is added back. On internal lanes whose SUMO length differs from their
    /// geometry this moves the centre by up to ~0.5 m from the centre-line intersection;
    /// taking SUMO's centre keeps passing order at the point SUMO's own (ARCHITECTURE.md).
    fn crossings(
        &self,
        links: &[Link<'_>],
        requests: &[sumo_net::Request],
        found: &mut Vec<Found>,
    ) {
        for (a, la) in links.iter().enumerate() {
            for lb in &links[a + 1..] {
                let foes = requests
                    .get(la.index)
                    .is_some_and(|r| r.foes.get(lb.index).copied().unwrap_or(false));
                let (ca, cb) = (la.connection, lb.connection);
                if !foes
                    || ca.to_lane_id() == cb.to_lane_id()
                    || ca.from_lane_id() == cb.from_lane_id()
                {
                    continue;
                }
                // One point per crossing pair of internal lanes: a split left turn can
                // cross a foe with both parts, and SUMO keeps one conflict per lane pair.
                for (sa, sb, at) in self.conflict_centres(la.path, lb.path) {
                    let yielding = yielders(requests, la, lb);
                    found.push((
                        PointKind::Crossing,
                        at,
                        vec![(la.path, sa), (lb.path, sb)],
                        yielding,
                        None,
                    ));
                }
            }
        }
    }

    /// Every pair of internal lanes of two paths whose shapes cross, with SUMO's
    /// conflict-zone centre on each path and the centre-line intersection.
    fn conflict_centres(&self, a: PathId, b: PathId) -> Vec<(Real, Real, Point)> {
        let mut out = Vec::new();
        let (pa, pb) = (&self.map.paths[a.0 as usize], &self.map.paths[b.0 as usize]);
        for la in &pa.lanes[pa.from_lane + 1..pa.to_lane] {
            for lb in &pb.lanes[pb.from_lane + 1..pb.to_lane] {
                let (Some(ga), Some(gb)) =
                    (self.map.lanes.get(&la.lane), self.map.lanes.get(&lb.lane))
                else {
                    continue;
                };
                let along_a = polyline_intersections(&ga.shape, &gb.shape);
                let along_b = polyline_intersections(&gb.shape, &ga.shape);
                let (Some(&(oa, _, at)), Some(&(ob, _, _))) = (along_a.last(), along_b.last())
                else {
                    continue;
                };
                let diff = angle_diff_deg(
                    heading_at_offset(&ga.shape, oa),
                    heading_at_offset(&gb.shape, ob),
                );
                let width_factor = 2.0 / diff.to_radians().sin().max(0.2) - 1.0;
                let centre = |lane: &PathLane, geom: &LaneGeom, offset: Real, foe_width: Real| {
                    let size = (foe_width * width_factor).min(geom.length);
                    lane.s_start + geom.s_scale() * (offset - size / 2.0).max(0.0) + size / 2.0
                };
                out.push((
                    centre(la, ga, oa, gb.width),
                    centre(lb, gb, ob, ga.width),
                    at,
                ));
            }
        }
        out
    }

    /// Line-overlaps (links onto one lane: a merge at that lane's start) and diverges
    /// (links from one lane: at its end).
    fn shared_lanes(
        &self,
        links: &[Link<'_>],
        requests: &[sumo_net::Request],
        found: &mut Vec<Found>,
    ) {
        let mut by_to: BTreeMap<String, Vec<&Link<'_>>> = BTreeMap::new();
        let mut by_from: BTreeMap<String, Vec<&Link<'_>>> = BTreeMap::new();
        for link in links {
            by_to
                .entry(link.connection.to_lane_id())
                .or_default()
                .push(link);
            by_from
                .entry(link.connection.from_lane_id())
                .or_default()
                .push(link);
        }
        for (lane, group) in by_to {
            let from_lanes: std::collections::BTreeSet<String> =
                group.iter().map(|l| l.connection.from_lane_id()).collect();
            if from_lanes.len() < 2 {
                continue;
            }
            let Some(at) = self
                .map
                .lanes
                .get(&lane)
                .and_then(|g| g.shape.first().copied())
            else {
                continue;
            };
            let paths = group
                .iter()
                .map(|l| {
                    (
                        l.path,
                        self.map.paths[l.path.0 as usize].lanes
                            [self.map.paths[l.path.0 as usize].to_lane]
                            .s_start,
                    )
                })
                .collect();
            let mut yielding: Vec<PathId> = Vec::new();
            for (i, a) in group.iter().enumerate() {
                for b in &group[i + 1..] {
                    yielding.extend(yielders(requests, a, b));
                }
            }
            yielding.sort();
            yielding.dedup();
            found.push((PointKind::Merge, at, paths, yielding, None));
        }
        for (lane, group) in by_from {
            let to_lanes: std::collections::BTreeSet<String> =
                group.iter().map(|l| l.connection.to_lane_id()).collect();
            if to_lanes.len() < 2 {
                continue;
            }
            let Some(at) = self
                .map
                .lanes
                .get(&lane)
                .and_then(|g| g.shape.last().copied())
            else {
                continue;
            };
            let paths = group
                .iter()
                .map(|l| (l.path, self.map.paths[l.path.0 as usize].stop_line_s()))
                .collect();
            found.push((PointKind::Diverge, at, paths, Vec::new(), None));
        }
    }

    /// Stop lines typed by link state, signal stop lines, and the virtual stop line d_tr
    /// before stop and yield lines (the paper's two-stage process).
    fn regulatory(&self, links: &[Link<'_>], found: &mut Vec<Found>) {
        let mut groups: BTreeMap<RegulatoryKey, Vec<&Link<'_>>> = BTreeMap::new();
        for link in links {
            let c = link.connection;
            let kind = match (&c.tl, c.state.chars().next()) {
                (Some(_), _) => PointKind::TrafficLight,
                (None, Some('s')) => PointKind::StopLine,
                (None, Some('w')) => PointKind::AllwayStop,
                (None, Some('m' | '=')) => PointKind::Yield,
                _ => continue,
            };
            let tl = if kind == PointKind::TrafficLight {
                c.tl.clone().zip(c.link_index)
            } else {
                None
            };
            groups
                .entry((c.from_lane_id(), kind, tl))
                .or_default()
                .push(link);
        }
        for ((lane, kind, tl), group) in groups {
            let Some(geom) = self.map.lanes.get(&lane) else {
                continue;
            };
            let Some(at) = geom.shape.last().copied() else {
                continue;
            };
            let paths: Vec<(PathId, Real)> = group
                .iter()
                .map(|l| (l.path, self.map.paths[l.path.0 as usize].stop_line_s()))
                .collect();
            let yielding = if kind == PointKind::TrafficLight {
                Vec::new()
            } else {
                paths.iter().map(|(p, _)| *p).collect()
            };
            if kind != PointKind::TrafficLight {
                let d_tr = self.map.config.d_tr.min(geom.length);
                let virtual_paths: Vec<(PathId, Real)> =
                    paths.iter().map(|&(p, s)| (p, s - d_tr)).collect();
                let (first, s) = virtual_paths[0];
                let at_virtual = self.map.paths[first.0 as usize].line.point_at(s, 0.0);
                found.push((
                    PointKind::VirtualStopLine,
                    at_virtual,
                    virtual_paths,
                    yielding.clone(),
                    None,
                ));
            }
            found.push((kind, at, paths, yielding, tl));
        }
    }

    /// Lanes side by side on one edge: where lane changes happen (undecided overlaps).
    fn parallel_lanes(&mut self) {
        for edge in self
            .net
            .edges
            .iter()
            .filter(|e| e.function == EdgeFunction::Normal)
        {
            for pair in edge.lanes.windows(2) {
                self.map.parallel.push(ParallelLanes {
                    edge: edge.id.clone(),
                    right: pair[0].id.clone(),
                    left: pair[1].id.clone(),
                    acceleration: pair[0].acceleration,
                });
            }
        }
    }
}

/// A stop line is shared by the links from one lane with one kind (and signal index).
type RegulatoryKey = (String, PointKind, Option<(String, usize)>);

type Found = (
    PointKind,
    Point,
    Vec<(PathId, Real)>,
    Vec<PathId>,
    Option<(String, usize)>,
);

/// The smaller angle between two headings, degrees in [0, 180].
fn angle_diff_deg(a: Real, b: Real) -> Real {
    let d = (a - b).to_degrees().rem_euclid(360.0);
    if d > 180.0 { 360.0 - d } else { d }
}

/// Which of two links yields to the other (`response` bits; notes §2.1).
fn yielders(requests: &[sumo_net::Request], a: &Link<'_>, b: &Link<'_>) -> Vec<PathId> {
    let yields = |x: &Link<'_>, y: &Link<'_>| {
        requests
            .get(x.index)
            .is_some_and(|r| r.response.get(y.index).copied().unwrap_or(false))
    };
    let mut out = Vec::new();
    if yields(a, b) {
        out.push(a.path);
    }
    if yields(b, a) {
        out.push(b.path);
    }
    out
}
