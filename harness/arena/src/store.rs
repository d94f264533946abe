//! Predictions kept from the step a frame is taken until its label arrives.

use std::collections::{HashMap, VecDeque};

use extract::Frame;
use predict_api::Prediction;
use sim_api::step_of;

/// A frame's identity: (ego vehicle, step number at 10 Hz).
pub type FrameKey = (u32, i64);

pub fn frame_key(frame: &Frame) -> FrameKey {
    (frame.vehicle, step_of(frame.time))
}

/// Every predictor's prediction per stored frame, in predictor order.
#[derive(Debug, Default)]
pub struct PredictionStore {
    by_frame: HashMap<FrameKey, Vec<Prediction>>,
    /// The keys stored at each step, oldest first: pruning visits only what it removes.
    by_step: VecDeque<(i64, Vec<FrameKey>)>,
    stored: u64,
}

impl PredictionStore {
    /// Stores one step's predictions: `per_frame[k]` belongs to `frames[k]`.
    pub fn insert_step(
        &mut self,
        frames: &[std::sync::Arc<Frame>],
        per_frame: Vec<Vec<Prediction>>,
    ) {
        let Some(first) = frames.first() else {
            return;
        };
        let mut keys = Vec::with_capacity(frames.len());
        for (frame, preds) in frames.iter().zip(per_frame) {
            let key = frame_key(frame);
            keys.push(key);
            self.by_frame.insert(key, preds);
            self.stored += 1;
        }
        self.by_step.push_back((step_of(first.time), keys));
    }

    pub fn get(&self, frame: &Frame) -> Option<&[Prediction]> {
        self.by_frame.get(&frame_key(frame)).map(Vec::as_slice)
    }

    /// Drops the predictions of frames taken before `time`.
    pub fn prune_before(&mut self, time: f64) {
        let horizon = step_of(time);
        while let Some((_, keys)) = self.by_step.front().filter(|(t, _)| *t < horizon) {
            for key in keys {
                self.by_frame.remove(key);
            }
            self.by_step.pop_front();
        }
    }

    /// Frames whose predictions are held now.
    pub fn len(&self) -> usize {
        self.by_frame.len()
    }

    pub fn is_empty(&self) -> bool {
        self.by_frame.is_empty()
    }

    /// Frames stored since the start.
    pub fn stored(&self) -> u64 {
        self.stored
    }
}
