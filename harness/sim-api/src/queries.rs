//! Questions a caller may ask the running simulation between steps, beyond the snapshot:
//! SUMO's own leaders, followers and conflict zones, the lanes a vehicle's route takes
//! next, and the lane links it drives along.
//!
//! The insertion-event oracle (crate `oracle`) asks these so that its answers come from
//! SUMO rather than from the harness's map; as a trait, a hand-built fake can answer them
//! in unit tests. Implemented by `sumo_bridge::SumoSession`.

use serde::{Deserialize, Serialize};

use crate::state::{JunctionFoe, LaneId, VehicleId};

/// One outgoing link of a lane (libsumo `lane.getLinks`): the lane it leads to and, when
/// the link runs through a junction, the first internal lane on the way.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct LaneLink {
    /// The normal lane the link ends on (for an internal lane: the junction's exit lane).
    pub to: LaneId,
    /// The next internal lane on the way to `to`, if any.
    pub via: Option<LaneId>,
}

impl LaneLink {
    /// The lane a vehicle on the link's lane drives onto next.
    pub fn next_lane(&self) -> &LaneId {
        self.via.as_ref().unwrap_or(&self.to)
    }
}

/// One entry of libsumo `vehicle.getBestLanes`: a lane of the vehicle's current edge and
/// the normal lanes it would drive from there along its route without changing lanes.
///
/// As SUMO 1.28 answers it (checked on a generated roundabout): one entry per lane of the
/// current edge, right to left (lane index order); `continuation` starts with `lane`
/// itself and holds normal lanes only — the internal lanes between two of them are those
/// of the link joining them. A lane whose links do not follow the route has
/// `continuation == [lane]` and `allows_continuation == false`; a lane that follows the
/// route for a while ends its `continuation` where a lane change becomes necessary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BestLanes {
    pub lane: LaneId,
    /// How far the vehicle can drive along `continuation` from the start of `lane`, m.
    pub length: f64,
    /// Summed length of the vehicles on `continuation`, m.
    pub occupation: f64,
    /// Lane changes to the best lane: negative to the right, positive to the left.
    pub offset: i32,
    /// Whether `lane` leads on along the route.
    pub allows_continuation: bool,
    /// The normal lanes along the route from `lane` on (`lane` first).
    pub continuation: Vec<LaneId>,
}

/// Queries on the current simulation state. Every distance is in SUMO lane-length metres.
pub trait SimQueries {
    /// The error a query can fail with (an unknown vehicle or lane, a broken session).
    type Error: std::error::Error + Send + Sync + 'static;

    /// SUMO's conflict zones with approaching foes, looking at least `distance` ahead.
    fn junction_foes(
        &self,
        vehicle: &VehicleId,
        distance: f64,
    ) -> Result<Vec<JunctionFoe>, Self::Error>;

    /// The vehicle ahead along the vehicle's best lanes (across junctions into the next
    /// edges) and the gap from the ego's front plus its minGap to the leader's back.
    /// `distance` is a minimum look-ahead, not a cap: filter by the gap.
    fn leader(
        &self,
        vehicle: &VehicleId,
        distance: f64,
    ) -> Result<Option<(VehicleId, f64)>, Self::Error>;

    /// The vehicle behind and the gap from its front plus its minGap to the ego's back.
    /// `distance` is a minimum look-back, not a cap.
    fn follower(
        &self,
        vehicle: &VehicleId,
        distance: f64,
    ) -> Result<Option<(VehicleId, f64)>, Self::Error>;

    /// The vehicle's best lanes (libsumo `vehicle.getBestLanes`): one entry per lane of
    /// its current edge (inside a junction: of the edge after it, as SUMO 1.28 answers).
    fn best_lanes(&self, vehicle: &VehicleId) -> Result<Vec<BestLanes>, Self::Error>;

    /// The vehicle's length, m (a vType attribute).
    fn vehicle_length(&self, vehicle: &VehicleId) -> Result<f64, Self::Error>;

    /// The vehicle's minimum gap to its leader, m (a vType attribute).
    fn min_gap(&self, vehicle: &VehicleId) -> Result<f64, Self::Error>;

    /// The lane's outgoing links, in SUMO's order.
    fn lane_links(&self, lane: &LaneId) -> Result<Vec<LaneLink>, Self::Error>;

    /// The lane's length in SUMO's units (what lane positions are measured in).
    fn lane_length(&self, lane: &LaneId) -> Result<f64, Self::Error>;
}
