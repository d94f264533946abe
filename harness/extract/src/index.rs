//! Integer-indexed views of the map for the per-step hot loop: lanes and paths by u32,
//! each path's normal edges, and its points by kind.

use rustc_hash::FxHashMap as HashMap;

use scene::{Map, PathId, PointId, PointKind};

pub type LaneIx = u32;

#[derive(Debug, Clone)]
pub struct LaneInfo {
    pub id: String,
    pub edge: String,
    pub internal: bool,
    pub length: f64,
    pub speed: f64,
    /// An acceleration lane: its vehicles must change lanes (an undecided overlap).
    pub acceleration: bool,
    /// Adjacent lanes of the same normal edge: (right, left).
    pub right: Option<LaneIx>,
    pub left: Option<LaneIx>,
    /// (path, s of this lane's start on it) for every path through the lane.
    pub on_paths: Vec<(PathId, f64)>,
}

#[derive(Debug, Clone)]
pub struct PathInfo {
    /// Lanes in order with their start s.
    pub lanes: Vec<(LaneIx, f64)>,
    /// The normal edges the path follows, in order (internal lanes skipped).
    pub edges: Vec<String>,
    /// Index in `lanes` of the lane before the junction and after it.
    pub from_lane: usize,
    pub to_lane: usize,
    /// Points on the path, by s.
    pub points: Vec<(PointId, f64, PointKind)>,
}

/// The map plus integer indices.
#[derive(Debug)]
pub struct MapIndex {
    pub map: Map,
    pub lanes: Vec<LaneInfo>,
    pub lane_ix: HashMap<String, LaneIx>,
    pub paths: Vec<PathInfo>,
}

impl MapIndex {
    pub fn new(map: Map) -> Self {
        let mut ids: Vec<&String> = map.lanes.keys().collect();
        ids.sort();
        let lane_ix: HashMap<String, LaneIx> = ids
            .iter()
            .enumerate()
            .map(|(i, id)| ((*id).clone(), i as LaneIx))
            .collect();
        let mut lanes: Vec<LaneInfo> = ids
            .iter()
            .map(|id| {
                let g = &map.lanes[*id];
                LaneInfo {
                    id: g.id.clone(),
                    edge: g.edge.clone(),
                    internal: g.internal,
                    length: g.length,
                    speed: g.speed,
                    acceleration: g.acceleration,
                    right: None,
                    left: None,
                    on_paths: Vec::new(),
                }
            })
            .collect();
        for pair in &map.parallel {
            if let (Some(&r), Some(&l)) = (lane_ix.get(&pair.right), lane_ix.get(&pair.left)) {
                lanes[r as usize].left = Some(l);
                lanes[l as usize].right = Some(r);
            }
        }
        let mut paths = Vec::with_capacity(map.paths.len());
        for path in &map.paths {
            let mut path_lanes = Vec::with_capacity(path.lanes.len());
            let mut edges: Vec<String> = Vec::new();
            for lane in &path.lanes {
                let Some(&ix) = lane_ix.get(&lane.lane) else {
                    continue;
                };
                path_lanes.push((ix, lane.s_start));
                lanes[ix as usize].on_paths.push((path.id, lane.s_start));
                let info = &lanes[ix as usize];
                if !info.internal && edges.last() != Some(&info.edge) {
                    edges.push(info.edge.clone());
                }
            }
            let points = path
                .points
                .iter()
                .map(|p| (p.point, p.s, map.point(p.point).kind))
                .collect();
            paths.push(PathInfo {
                lanes: path_lanes,
                edges,
                from_lane: path.from_lane,
                to_lane: path.to_lane,
                points,
            });
        }
        Self {
            map,
            lanes,
            lane_ix,
            paths,
        }
    }

    pub fn path(&self, id: PathId) -> &PathInfo {
        &self.paths[id.0 as usize]
    }

    pub fn lane(&self, ix: LaneIx) -> &LaneInfo {
        &self.lanes[ix as usize]
    }

    /// s of `lane`'s start on `path`, if the lane is on it.
    pub fn lane_start_on(&self, lane: LaneIx, path: PathId) -> Option<f64> {
        self.lanes[lane as usize]
            .on_paths
            .iter()
            .find(|(p, _)| *p == path)
            .map(|(_, s)| *s)
    }

    /// The speed limit on a path at s (the lane holding s).
    pub fn speed_limit_at(&self, path: PathId, s: f64) -> f64 {
        let info = self.path(path);
        let k = info
            .lanes
            .partition_point(|(_, start)| *start <= s)
            .saturating_sub(1);
        info.lanes
            .get(k)
            .map_or(13.89, |(l, _)| self.lanes[*l as usize].speed)
    }

    /// Speed limit of the lane before the junction (the approach).
    pub fn approach_speed(&self, path: PathId) -> f64 {
        let info = self.path(path);
        info.lanes
            .get(info.from_lane)
            .map_or(13.89, |(l, _)| self.lanes[*l as usize].speed)
    }
}
