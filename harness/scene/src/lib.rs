//! scene: the static map of a SUMO network — reference paths, reference points and
//! Frenet frames — built from a parsed [`sumo_net::Net`]. Pure: no IO, no Python, and it
//! never fails on an odd network: what it cannot model is listed in [`Map::unsupported`].
//!
//! Glossary (paper §IV; definitions in DESIGN.md):
//! - **reference path**: the centre line of one movement through a junction, from the lane
//!   before it through the junction's internal lanes to the lane after it, extended up- and
//!   downstream to cover the observation range.
//! - **reference point**: a point on a path where interaction happens: a crossing of two
//!   paths, a merge (start of the first shared lane), a diverge, or a regulatory point
//!   (stop line, traffic light, yield line, all-way stop, the virtual stop line d_tr before
//!   a stop or yield line).
//! - **undecided overlap**: parallel lanes (and acceleration lanes), where no fixed point
//!   exists; recorded as lane pairs in [`Map::parallel`].
//! - **Frenet s/d**: arc length along a path in SUMO's lane-length units, and signed
//!   lateral offset (+ left).

pub mod fixtures;
pub mod frenet;
pub mod map;
#[cfg(test)]
mod map_tests;
pub mod math;
pub mod render;
pub mod speed;

pub use frenet::{FrenetLine, FrenetPoint};
pub use map::{
    LaneGeom, Map, MapConfig, ParallelLanes, PathId, PathLane, PathPoint, PointId, PointKind,
    RefPath, RefPoint,
};
