//! A bounded, deterministic sample of what a scene showed the predictors, for the
//! report's domain-shift measures: per node of an interactive frame, its current Table I
//! features (the SGN's generic representation) and the same DIA in plain Cartesian
//! coordinates relative to the ego ([`extract::representation`]).

use bench::InputRow;
use extract::representation::cartesian_rows;
use extract::{Extractor, StepOutput};
use sim_api::step_of;

/// Frames are sampled every this many steps (2 s): frames of one vehicle a step apart
/// are nearly the same.
pub const SAMPLE_EVERY_STEPS: i64 = 20;
/// Rows a scene keeps at most, spread evenly over the run.
pub const MAX_ROWS: usize = 400;

/// Collects [`InputRow`]s step by step.
#[derive(Debug, Default)]
pub struct InputSampler {
    rows: Vec<InputRow>,
    /// Keep every `stride`-th row offered (doubles whenever the buffer fills).
    stride: usize,
    offered: usize,
}

impl InputSampler {
    pub fn new() -> Self {
        Self {
            rows: Vec::new(),
            stride: 1,
            offered: 0,
        }
    }

    pub fn on_step(&mut self, ex: &Extractor, out: &StepOutput) {
        for frame in out
            .frames
            .iter()
            .filter(|f| f.is_interactive() && step_of(f.time) % SAMPLE_EVERY_STEPS == 0)
        {
            let cartesian = cartesian_rows(ex.map(), frame);
            for (history, cartesian) in frame.history.iter().zip(cartesian) {
                let Some(current) = history.last() else {
                    continue;
                };
                self.offer(InputRow {
                    generic: current.map(|v| v as f32).to_vec(),
                    cartesian: cartesian.to_vec(),
                });
            }
        }
    }

    fn offer(&mut self, row: InputRow) {
        if self.offered.is_multiple_of(self.stride) {
            self.rows.push(row);
        }
        self.offered += 1;
        // Memory stays bounded on long runs: drop every other kept row, sample half as
        // often from here on.
        if self.rows.len() >= 4 * MAX_ROWS {
            self.rows = std::mem::take(&mut self.rows)
                .into_iter()
                .step_by(2)
                .collect();
            self.stride *= 2;
        }
    }

    /// At most [`MAX_ROWS`] rows, evenly spread over what was kept.
    pub fn finish(self) -> Vec<InputRow> {
        let n = self.rows.len();
        if n <= MAX_ROWS {
            return self.rows;
        }
        (0..MAX_ROWS)
            .filter_map(|k| self.rows.get(k * n / MAX_ROWS).cloned())
            .collect()
    }
}
