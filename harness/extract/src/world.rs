//! The per-step world: interned vehicles with their lanes, path memberships (route-aware),
//! odometers, and lane occupancy.

use rustc_hash::FxHashMap as HashMap;

use scene::PathId;
use sim_api::{StepSnapshot, VehicleState};

use crate::index::{LaneIx, MapIndex};

pub type VehIx = u32;

/// What the world keeps of a vehicle.
#[derive(Debug, Clone)]
pub struct Vehicle {
    pub name: String,
    pub length: f64,
    pub route: Vec<String>,
    pub present: bool,
    /// `None` when the vehicle is on a lane the map does not know.
    pub lane: Option<LaneIx>,
    pub lane_pos: f64,
    pub speed: f64,
    pub accel: f64,
    pub lateral: f64,
    pub x: f64,
    pub y: f64,
    pub route_index: i32,
    /// Distance travelled since departure: SUMO's default (Euler) update moves a vehicle by
    /// its new speed times the step, so summing speed·dt reproduces its arc length exactly.
    pub odometer: f64,
    /// Route-consistent paths through the current lane: (path, s of the front bumper).
    pub on_paths: Vec<(PathId, f64)>,
    /// The same for the previous step (for passage detection).
    pub prev_on_paths: Vec<(PathId, f64)>,
    pub prev_lane: Option<LaneIx>,
    /// `on_paths` less the lane position: (path, s of the lane's start). They depend only
    /// on the lane, the route index and the route, so they are found again only when
    /// `paths_of` (the lane and route index they were found for) changes.
    path_starts: Vec<(PathId, f64)>,
    paths_of: Option<(LaneIx, i32)>,
}

#[derive(Debug, Default)]
pub struct World {
    pub vehicles: Vec<Vehicle>,
    by_name: HashMap<String, VehIx>,
    /// Vehicles present this step, in snapshot order.
    pub present: Vec<VehIx>,
    /// Per lane: (lane_pos, vehicle), sorted by position.
    pub lane_occupancy: HashMap<LaneIx, Vec<(f64, VehIx)>>,
    pub time: f64,
    pub dt: f64,
}

impl World {
    pub fn name(&self, v: VehIx) -> &str {
        &self.vehicles[v as usize].name
    }

    pub fn vehicle(&self, v: VehIx) -> &Vehicle {
        &self.vehicles[v as usize]
    }

    pub fn lookup(&self, name: &str) -> Option<VehIx> {
        self.by_name.get(name).copied()
    }

    /// Applies one snapshot.
    pub fn update(&mut self, index: &MapIndex, snapshot: &StepSnapshot) {
        self.dt = if self.time > 0.0 || snapshot.time > 0.0 {
            (snapshot.time - self.time).max(0.0)
        } else {
            0.0
        };
        self.time = snapshot.time;
        for d in &snapshot.departed {
            let ix = self.intern(d.id.as_str());
            let v = &mut self.vehicles[ix as usize];
            v.length = d.length;
            v.route.clone_from(&d.route);
            v.odometer = 0.0;
            v.paths_of = None;
            v.path_starts.clear();
        }
        for &v in &self.present {
            self.vehicles[v as usize].present = false;
        }
        let previous = std::mem::take(&mut self.present);
        // Emptied, not dropped: a lane's list keeps its buffer from step to step.
        for list in self.lane_occupancy.values_mut() {
            list.clear();
        }
        // SUMO lists vehicles in id order, so a vehicle is mostly where it was in the last
        // step's list, or one further on (one left before it): found by comparing names,
        // without hashing.
        let mut hint = 0;
        for state in &snapshot.vehicles {
            let id = state.id.as_str();
            let near = previous.get(hint..hint + 2).or(previous.get(hint..));
            let ix = match near.and_then(|n| n.iter().position(|&p| self.name(p) == id)) {
                Some(k) => {
                    hint += k + 1;
                    previous[hint - 1]
                }
                None => self.intern(id),
            };
            self.present.push(ix);
            let dt = self.dt;
            let vehicle = &mut self.vehicles[ix as usize];
            apply_state(vehicle, state, index, dt);
            if let Some(lane) = vehicle.lane {
                self.lane_occupancy
                    .entry(lane)
                    .or_default()
                    .push((vehicle.lane_pos, ix));
            }
        }
        for list in self.lane_occupancy.values_mut() {
            list.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        }
        for &ix in &self.present {
            let vehicle = &mut self.vehicles[ix as usize];
            let key = vehicle.lane.map(|lane| (lane, vehicle.route_index));
            if key != vehicle.paths_of {
                vehicle.path_starts = route_path_starts(index, vehicle);
                vehicle.paths_of = key;
            }
            // Last step's paths become the previous ones; their buffer is refilled.
            std::mem::swap(&mut vehicle.on_paths, &mut vehicle.prev_on_paths);
            let lane_pos = vehicle.lane_pos;
            vehicle.on_paths.clear();
            vehicle.on_paths.extend(
                vehicle
                    .path_starts
                    .iter()
                    .map(|&(path, s0)| (path, s0 + lane_pos)),
            );
        }
    }

    fn intern(&mut self, name: &str) -> VehIx {
        if let Some(&ix) = self.by_name.get(name) {
            return ix;
        }
        let ix = u32::try_from(self.vehicles.len()).unwrap_or(u32::MAX);
        self.vehicles.push(Vehicle {
            name: name.to_owned(),
            length: 5.0,
            route: Vec::new(),
            present: false,
            lane: None,
            lane_pos: 0.0,
            speed: 0.0,
            accel: 0.0,
            lateral: 0.0,
            x: 0.0,
            y: 0.0,
            route_index: 0,
            odometer: 0.0,
            on_paths: Vec::new(),
            prev_on_paths: Vec::new(),
            prev_lane: None,
            path_starts: Vec::new(),
            paths_of: None,
        });
        self.by_name.insert(name.to_owned(), ix);
        ix
    }

    /// The vehicle directly ahead on `lane` beyond `pos` (and on the lanes after it that
    /// `next_lanes` yields), with the gap start s measured from `lane`'s start.
    pub fn next_on_lanes(
        &self,
        lanes: &[(LaneIx, f64)],
        from: f64,
        exclude: VehIx,
    ) -> Option<(VehIx, f64)> {
        for &(lane, start) in lanes {
            let Some(list) = self.lane_occupancy.get(&lane) else {
                continue;
            };
            let local = from - start;
            let k = list.partition_point(|(pos, _)| *pos <= local);
            if let Some(&(pos, v)) = list[k..].iter().find(|(_, v)| *v != exclude) {
                return Some((v, start + pos));
            }
        }
        None
    }
}

fn apply_state(vehicle: &mut Vehicle, state: &VehicleState, index: &MapIndex, dt: f64) {
    vehicle.present = true;
    vehicle.prev_lane = vehicle.lane;
    // Mostly the lane of the last step: compared by name before it is looked up.
    let same_lane = vehicle
        .lane
        .filter(|&l| index.lane(l).id == state.lane.as_str());
    vehicle.lane = same_lane.or_else(|| index.lane_ix.get(state.lane.as_str()).copied());
    vehicle.lane_pos = state.lane_pos;
    vehicle.speed = state.speed;
    vehicle.accel = state.accel;
    vehicle.lateral = state.lateral_offset;
    vehicle.x = state.x;
    vehicle.y = state.y;
    vehicle.route_index = state.route_index;
    vehicle.odometer += state.speed * dt;
}

/// Paths through the vehicle's lane that its route follows up to the path's junction exit,
/// with the s of the lane's start on each.
fn route_path_starts(index: &MapIndex, vehicle: &Vehicle) -> Vec<(PathId, f64)> {
    let Some(lane) = vehicle.lane else {
        return Vec::new();
    };
    let info = index.lane(lane);
    let start = usize::try_from(vehicle.route_index.max(0)).unwrap_or(0);
    let route = vehicle.route.get(start..).unwrap_or(&[]);
    info.on_paths
        .iter()
        .filter(|(path, _)| follows_route(index, *path, lane, route))
        .copied()
        .collect()
}

/// The path's normal edges from the vehicle's edge up to the path's to-lane edge must be
/// the next edges of the route (from the route index on).
pub fn follows_route(index: &MapIndex, path: PathId, lane: LaneIx, route: &[String]) -> bool {
    let p = index.path(path);
    let Some(pos) = p.lanes.iter().position(|(l, _)| *l == lane) else {
        return false;
    };
    let lane_info = index.lane(lane);
    // The edge the route index points at: on an internal lane, the edge before the junction.
    let Some(current) = route.first() else {
        return false;
    };
    if !lane_info.internal && &lane_info.edge != current {
        return false;
    }
    let to_edge = &index.lane(p.lanes[p.to_lane].0).edge;
    let before: Vec<&String> = p.lanes[..=pos]
        .iter()
        .filter(|(l, _)| !index.lane(*l).internal)
        .map(|(l, _)| &index.lane(*l).edge)
        .collect();
    let Some(k) = p.edges.iter().position(|e| Some(&e) == before.last()) else {
        return false;
    };
    let Some(end) = p.edges.iter().position(|e| e == to_edge) else {
        return false;
    };
    if end < k {
        return false;
    }
    let needed = &p.edges[k..=end];
    route.len() >= needed.len()
        && route[..needed.len()]
            .iter()
            .zip(needed)
            .all(|(a, b)| a == b)
}
