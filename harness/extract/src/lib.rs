//! extract: per-step DIA extraction, semantic graphs, and ground-truth insertion events
//! with their labels — computed online, one simulation step at a time.
//!
//! Every step the [`Extractor`] takes a [`sim_api::StepSnapshot`] and, for every vehicle
//! approaching a reference point, finds its **active reference point** (paper Algorithm 1,
//! part 1), its **DIAs** (part 2) with the ten Table I features, and the 2-D **semantic
//! graph** (reference DIA first). A streaming detector records when vehicles pass
//! topological points, emits **insertion events**, and back-labels the buffered frames of
//! that vehicle (y_s1, y_s2, y_t and the class) — no second pass over the run. Frames that
//! cannot be labelled are dropped and counted by reason. Definitions: DESIGN.md.
//!
//! Glossary:
//! - **ego**: the vehicle a frame is about.
//! - **chain**: the ego's lanes along its route through the next junctions; s on it is the
//!   ego's own Frenet frame.
//! - **boundary**: what bounds a DIA at the front or rear: a vehicle, or a virtual bound
//!   (free road at the speed limit, the observation-range limit, a stop line, a red light).
//! - **stage one**: the ego's active point is regulatory (stop sign, two-stage yield, red
//!   light); its only own-path candidate is the reference DIA, bounded by the stop line.

pub mod config;
pub mod dia;
mod extractor;
pub mod fixtures;
mod frame;
pub mod index;
pub mod labels;
pub mod representation;
#[cfg(test)]
mod trace_tests;
mod world;

pub use config::ExtractConfig;
pub use dia::{Boundary, BoundaryKind, Dia, DiaKey, DiaState, FEATURE_NAMES, Features, Relation};
pub use extractor::{ActiveKind, ActivePoint, DropReason, Extractor, Frame, StepOutput};
pub use labels::{EventKind, InsertionEvent, Label, LabelledFrame};
