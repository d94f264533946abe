//! closed-loop: predictions that drive (issue 32). A deterministic share of the vehicles
//! is driven by the harness instead of SUMO's junction model ([`control`]); each step the
//! gap-acceptance [`planner`] reads a predictor's answers about the vehicles that conflict
//! with a controlled vehicle at its active point and decides whether it goes or stops;
//! [`outcome`] scores what then happened per controlled vehicle (collisions,
//! post-encroachment time, hard braking imposed on others, delay, deadlock);
//! [`agreement`] ranks open-loop skill against closed-loop safety across predictors.
//!
//! Pure: the simulation is reached through the caller (the speed commands are returned,
//! not sent), so every decision and score here is unit-tested on hand-built frames.
//!
//! Glossary:
//! - **controlled vehicle**: one the planner drives (SUMO's right-of-way checks off, its
//!   car-following on, so it cannot drive into a leader but can cause a conflict).
//! - **conflicting vehicle**: another vehicle whose active point is the controlled
//!   vehicle's (the same topological reference point: a crossing or merge).
//! - **passes ahead**: a conflicting vehicle inserts into a DIA, on the controlled
//!   vehicle's path, that lies ahead of the controlled vehicle.

pub mod agreement;
pub mod control;
pub mod outcome;
pub mod planner;

pub use control::{ControlRule, SpeedMode};
pub use outcome::{Observed, Outcomes, Passage, Summary, VehicleOutcome};
pub use planner::{Decision, PlannerConfig, Seen, decide, p_passes_ahead, speed_command};
