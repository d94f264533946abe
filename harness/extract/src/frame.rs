//! What the extractor makes of one vehicle at one step: its active point and its
//! semantic graph (the frame), and why a frame may go unlabelled.

use scene::{PointId, PointKind};
use serde::Serialize;

use crate::dia::{Dia, Features};
use crate::index::LaneIx;

/// Which active reference point a frame has (paper Algorithm 1, part 1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(tag = "kind", content = "point", rename_all = "snake_case")]
pub enum ActiveKind {
    /// Stage one of a stop sign or two-stage yield, or a red light.
    Regulatory(PointId),
    /// A crossing or merge shared with a path that has a vehicle in range.
    Topological(PointId),
    /// No point qualifies: the point d_uo ahead (undecided overlap).
    Default,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ActivePoint {
    pub kind: ActiveKind,
    /// The point's kind in the map (`None` for the default point).
    pub point_kind: Option<PointKind>,
    /// Distance ahead of the ego's front bumper along its chain, m.
    pub distance: f64,
    pub x: f64,
    pub y: f64,
}

/// One vehicle at one step: its active point and semantic graph (node 0 = reference DIA).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Frame {
    pub time: f64,
    pub vehicle: u32,
    pub active: ActivePoint,
    pub dias: Vec<Dia>,
    /// Per node, `history` feature vectors, oldest first; the last is the current step.
    pub history: Vec<Vec<Features>>,
    /// Per node and history step: whether the DIA existed then (else the entry repeats
    /// the nearest newer one).
    pub history_mask: Vec<Vec<bool>>,
    /// The ego's odometer at this step, m.
    pub odometer: f64,
    pub ego_length: f64,
    /// Lane the ego is on (for lane-change labels).
    #[serde(skip)]
    pub(crate) lane: Option<LaneIx>,
}

impl Frame {
    /// Frames with one candidate DIA are scored apart from interactive ones.
    pub fn is_interactive(&self) -> bool {
        self.dias.len() >= 2
    }

    /// The graph's features as a predictor reads them and sample files store them:
    /// node-major, then history (oldest first), then the Table I features, as f32.
    pub fn features_f32(&self) -> Vec<f32> {
        self.history
            .iter()
            .flatten()
            .flatten()
            .map(|&x| x as f32)
            .collect()
    }
}

/// Why a frame got no label.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DropReason {
    /// No event of its active point within T_max.
    NoEventWithinTMax,
    /// The run ended before an event.
    RunEnded,
    /// The vehicle left the network before an event.
    VehicleLeft,
    /// The event happened but no DIA of the frame matches it (DESIGN.md fallback failed).
    NoInsertedDia,
    /// A lane change onto a lane the frame had no DIAs for.
    TargetLaneNotInGraph,
}
