//! Extraction defaults (DESIGN.md): recorded in every report.

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ExtractConfig {
    /// Observation range along each path, m.
    pub observation_range: f64,
    /// Distance of the default active point ahead of the ego when no point qualifies, m.
    pub d_uo: f64,
    /// Virtual stop line distance before a stop or yield line, m.
    pub d_tr: f64,
    /// Frames are labelled at most this long before their event, s.
    pub t_max: f64,
    /// Graph history length in steps (the paper uses 2).
    pub history: usize,
    /// A boundary slower than this counts as stopped, m/s.
    pub stopped_speed: f64,
}

impl Default for ExtractConfig {
    fn default() -> Self {
        Self {
            observation_range: 80.0,
            d_uo: 30.0,
            d_tr: 3.0,
            t_max: 10.0,
            history: 2,
            stopped_speed: 0.1,
        }
    }
}

impl ExtractConfig {
    /// The longest a frame can wait for its label, s: it stays buffered at most `t_max`
    /// for its event, and a crossing or merge event waits at most `t_max` more for the
    /// first vehicle after the ego from another path (its label's fallback); one second
    /// of margin covers the step on which either wait ends. Whoever stores per-frame
    /// data until the label arrives (the in-loop scorer) may drop it after this.
    pub fn labelling_delay(&self) -> f64 {
        2.0 * self.t_max + 1.0
    }
}
