//! Dynamic Insertion Areas: boundaries, identity, the ten Table I features, and state.

use scene::{PathId, PointId};
use serde::Serialize;

/// What bounds a DIA. Vehicles are interned indices (see `Extractor::vehicle_name`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(tag = "kind", content = "ref", rename_all = "snake_case")]
pub enum BoundaryKind {
    Vehicle(u32),
    /// Free road ahead: a virtual front moving at the speed limit (paper Fig. interact_DIA(a), A2).
    Free,
    /// The observation-range limit behind the active point.
    Range,
    /// A (virtual) stop line, speed 0.
    StopLine(PointId),
    /// A red light's stop line, speed 0.
    RedLight(PointId),
}

/// A boundary with its kinematics in the DIA's path frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Boundary {
    pub kind: BoundaryKind,
    /// s on the DIA's path (front boundary: the vehicle's rear bumper; rear boundary: its front bumper).
    pub s: f64,
    pub v: f64,
    pub a: f64,
    /// Lateral offset from the path's centre line, m (+ left).
    pub d_lat: f64,
}

/// A DIA is identified across steps by (path, front boundary, rear boundary) (DESIGN.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
pub struct DiaKey {
    pub path: PathId,
    pub front: BoundaryKind,
    pub rear: BoundaryKind,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DiaState {
    Moving,
    PartiallyMoving,
    Stopped,
}

/// Table I, in this order (the layout is defined once, in `predict-api`).
pub use predict_api::FEATURE_NAMES;

pub type Features = [f64; 10];

/// How a DIA relates to the ego (Algorithm 1, part 2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Relation {
    /// The gap in front of the ego on its own path (node 0).
    Reference,
    /// On another path through the active point.
    ThroughPoint,
    /// On a lane beside the ego's (undecided overlap).
    Parallel,
}

/// One DIA of a frame.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Dia {
    pub key: DiaKey,
    pub front: Boundary,
    pub rear: Boundary,
    /// Orientation of the path at the area's centre, radians (global frame).
    pub theta: f64,
    /// s of the active point on this DIA's path.
    pub point_s: f64,
    pub state: DiaState,
    pub relation: Relation,
}

impl Dia {
    /// Table I features: l, θ, v_f, v_r, a_f, a_r, d_lon_f, d_lon_r, d_lat_f, d_lat_r, with
    /// d_lon signed along the DIA's own path relative to the active point (negative before
    /// it), so that l = d_lon_f − d_lon_r as in the paper.
    pub fn features(&self) -> Features {
        let (f, r) = (&self.front, &self.rear);
        [
            f.s - r.s,
            self.theta,
            f.v,
            r.v,
            f.a,
            r.a,
            f.s - self.point_s,
            r.s - self.point_s,
            f.d_lat,
            r.d_lat,
        ]
    }
}

pub fn state_of(front_v: f64, rear_v: f64, stopped: f64) -> DiaState {
    match (front_v > stopped, rear_v > stopped) {
        (true, true) => DiaState::Moving,
        (false, false) => DiaState::Stopped,
        _ => DiaState::PartiallyMoving,
    }
}
