//! What report.html's drill-down draws of one scene run: the map once, and a few of the
//! run's insertion events frame by frame with every predictor's probabilities.
//!
//! Bounded by construction: at most [`EVENTS_PER_RUN`] events a run, each with at most
//! [`FRAMES_PER_EVENT`] frames [`FRAME_EVERY_STEPS`] steps apart, positions in decimetres
//! and probabilities in thousandths. `arena::drill` fills it while the scene runs.

use serde::{Deserialize, Serialize};

/// Events kept per run: the first mispredicted ones first (see [`DrillEvent::mispredicted`]).
pub const EVENTS_PER_RUN: usize = 3;
/// Of those, at most this many correctly predicted ones, so failures are always shown.
pub const CORRECT_EVENTS_PER_RUN: usize = 1;
/// The frames kept of an event: the last ones before it.
pub const FRAMES_PER_EVENT: usize = 40;
/// One frame kept every this many steps (0.2 s).
pub const FRAME_EVERY_STEPS: usize = 2;

/// One scene run's drawing and events.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Drill {
    /// Lane centre lines (simplified, metres to 0.1 m), in lane-id order.
    pub lanes: Vec<Vec<[f32; 2]>>,
    /// The reference paths the kept events' DIAs lie on.
    pub paths: Vec<DrillPath>,
    /// The predictors whose probabilities each frame holds, in order.
    pub predictors: Vec<String>,
    /// The predictor whose mistakes choose the events.
    pub watched: String,
    pub events: Vec<DrillEvent>,
}

/// A reference path: its vertices and the path coordinate s at each (so a DIA's
/// boundaries, given in s, are placed exactly as the extractor placed them).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DrillPath {
    pub id: u32,
    pub points: Vec<[f32; 2]>,
    pub s: Vec<f32>,
}

/// One insertion event as the predictors saw it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DrillEvent {
    pub vehicle: String,
    pub event_time: f64,
    /// The DIAs of any of the event's frames: their stable ids and paths.
    pub dias: Vec<DrillDiaId>,
    /// Index into `dias` of the DIA the vehicle inserted into.
    pub inserted: usize,
    /// The watched predictor's unique top choice was not the inserted DIA at the frame
    /// closest to 1 s before the event.
    pub mispredicted: bool,
    /// Per predictor (in [`Drill::predictors`] order), whether its unique top choice at
    /// that frame was the inserted DIA.
    pub correct: Vec<bool>,
    pub frames: Vec<DrillFrame>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DrillDiaId {
    pub id: String,
    pub path: u32,
}

/// One frame: the active point, each candidate DIA as (index into the event's `dias`,
/// s of its rear boundary, s of its front boundary, bit 0: the rear is a vehicle, bit 1:
/// the front is a vehicle), and per predictor the probability of each candidate in that
/// order, in thousandths (integers: a third of the JSON of decimals). The ego's front
/// bumper is the rear boundary of node 0 (the reference DIA).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DrillFrame {
    pub time: f64,
    pub active: [f32; 2],
    pub dias: Vec<(u16, f32, f32, u8)>,
    pub probs: Vec<Vec<u16>>,
}

/// A run result's drill-down, or `None` where it does not parse (an older layout).
pub fn lenient<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<Drill>, D::Error> {
    let value = Option::<serde_json::Value>::deserialize(d)?;
    Ok(value.and_then(|v| serde_json::from_value(v).ok()))
}

/// A coordinate to 0.1 m (what a drawing needs; a third of the JSON of full precision).
pub fn decimetres(v: f64) -> f32 {
    // `+ 0.0` turns -0.0 into 0.0, so JSON never reads "-0.0".
    ((v * 10.0).round() / 10.0 + 0.0) as f32
}

/// A probability in thousandths (0 … 1000; a value outside [0, 1] is clamped to it).
pub fn thousandths(p: f64) -> u16 {
    if p.is_finite() {
        (p.clamp(0.0, 1.0) * 1000.0).round() as u16
    } else {
        0
    }
}

/// Douglas–Peucker: the vertices of `points` that keep the line within `tolerance`
/// metres (the ends always kept); returns their indices in order.
pub fn simplify(points: &[[f64; 2]], tolerance: f64) -> Vec<usize> {
    if points.len() <= 2 {
        return (0..points.len()).collect();
    }
    let mut keep = vec![false; points.len()];
    keep[0] = true;
    keep[points.len() - 1] = true;
    let mut stack = vec![(0, points.len() - 1)];
    while let Some((a, b)) = stack.pop() {
        let (far, dist) = (a + 1..b)
            .map(|k| (k, distance_to_segment(points[k], points[a], points[b])))
            .fold((a, -1.0), |best, c| if c.1 > best.1 { c } else { best });
        if dist > tolerance {
            keep[far] = true;
            stack.push((a, far));
            stack.push((far, b));
        }
    }
    (0..points.len()).filter(|&k| keep[k]).collect()
}

fn distance_to_segment(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (ab, ap) = ([b[0] - a[0], b[1] - a[1]], [p[0] - a[0], p[1] - a[1]]);
    let len2 = ab[0] * ab[0] + ab[1] * ab[1];
    let t = if len2 > 0.0 {
        ((ap[0] * ab[0] + ap[1] * ab[1]) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let q = [a[0] + t * ab[0] - p[0], a[1] + t * ab[1] - p[1]];
    (q[0] * q[0] + q[1] * q[1]).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn simplify_keeps_corners_and_drops_collinear_points() {
        let line = [
            [0.0, 0.0],
            [1.0, 0.0],
            [2.0, 0.0],
            [2.0, 1.0],
            [2.05, 2.0],
            [2.0, 3.0],
        ];
        assert_eq!(simplify(&line, 0.1), vec![0, 2, 5]);
        assert_eq!(simplify(&line, 0.01), vec![0, 2, 3, 4, 5]);
        assert_eq!(simplify(&line[..2], 0.1), vec![0, 1]);
    }

    #[test]
    fn an_unreadable_drill_down_is_dropped_and_the_rest_of_the_run_kept() {
        let json = r#"{"scene":"s","family":"f","regulation":"r","cells":[],"events":3,"frames":0,
            "dropped_frames":0,"collisions":0,"teleports":0,"timing":{},"drill":{"lanes":"old"}}"#;
        let run: crate::RunResult = serde_json::from_str(json).expect("the run still reads");
        assert_eq!((run.events, run.drill), (3, None));
    }

    #[test]
    fn rounding_is_to_the_stated_unit() {
        assert_eq!(decimetres(12.345), 12.3);
        assert_eq!(decimetres(-0.04).to_bits(), 0.0f32.to_bits());
        assert_eq!(thousandths(0.12345), 123);
        assert_eq!(thousandths(1.0000001), 1000);
    }
}
