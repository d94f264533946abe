//! arena: the benchmark's in-the-loop protocol as a library.
//!
//! Each step, [`drive`] advances any [`sim_api::Simulation`] (SUMO through
//! `sumo-bridge`, or a [`sim_api::trace::RecordedTrace`]) and hands the snapshot to the
//! [`extract::Extractor`]. The [`Scorer`] then asks every predictor about every frame of
//! the step — before the outcome exists — and keeps the predictions in a
//! [`PredictionStore`] until the frame's label arrives (at most
//! [`extract::ExtractConfig::labelling_delay`] later); a labelled frame is scored against
//! the prediction stored for it, exactly once, and a labelled frame without one is an
//! error, never a silent skip. The result is a [`bench::RunResult`] for the report.
//!
//! Glossary:
//! - **frame key**: (ego vehicle, step number) — a frame's identity across the protocol.
//! - **cell**: (predictor, regulation, horizon bin, interactive) — what scores add into.

mod drill;
mod driver;
mod graph;
mod inputs;
mod scorer;
mod store;

pub use driver::{LoopTiming, RunCounts, drive};
pub use graph::graph_of;
pub use inputs::{InputSampler, MAX_ROWS, SAMPLE_EVERY_STEPS};
pub use scorer::{Scored, Scorer, ScoringStages, ask};
pub use store::{FrameKey, PredictionStore, frame_key};

#[cfg(test)]
mod tests;
