//! oracle: an independent check of the extractor's insertion events, from SUMO itself.
//!
//! The extractor decides who passed a reference point before whom from its own map
//! (reference paths, Frenet s, its crossing-zone formula). The [`Oracle`] runs beside it,
//! step by step, and derives the same facts from what SUMO says: lane ids, lane positions
//! and speeds from the snapshot, and — through [`sim_api::SimQueries`] — SUMO's own
//! conflict zones (`getJunctionFoes`), the lanes a vehicle's route takes next
//! (`getBestLanes`), leaders and followers (`getLeader`, `getFollower`) and lane links
//! (`lane.getLinks`). [`Oracle::compare`] then matches every harness event against it and
//! returns a [`Validation`]: per kind, how many events the oracle found and how often
//! leader and follower agree, and every disagreement.
//!
//! The map is used only to name things: which lane pair a crossing point id stands for
//! and which lane a merge point starts (DESIGN.md: a merge point is the start of the first
//! lane both paths share). Where a zone lies and who passed it when is SUMO's answer.
//!
//! Glossary:
//! - **zone centre**: the middle of SUMO's conflict zone of two internal lanes, as a
//!   position on one of them; learned from `getJunctionFoes` and cached per ordered pair.
//! - **passage**: a vehicle's front crossing a zone centre (crossings) or the start of a
//!   junction's exit lane (merges), at a time interpolated within the step.
//! - **move**: one vehicle's step, as the chain of lanes it drove from its previous lane
//!   and position to its current ones.
//! - **entry**: a vehicle arriving on a normal lane from a junction's internal lane.
//! - **route leader**: at a lane change, the nearest vehicle ahead on the lanes SUMO's
//!   best lanes give for the ego's new lane (with the links' internal lanes), by lane id,
//!   whose rear is within observation range + d_uo of the ego's front. It is the
//!   oracle's leader; SUMO's `getLeader` is reported beside it (it also names link
//!   leaders off the route and vehicles part-way through a lane change).

mod compare;
mod lanes;
mod names;
mod observe;
#[cfg(test)]
mod tests;
mod validation;
mod zones;

pub use observe::Oracle;
pub use validation::{
    Disagreement, FollowerReasons, GetLeaderCheck, Issue, KINDS, KindRow, OracleCounts, Tally,
    Validation,
};
