//! Keeps what report.html's drill-down shows of a run (`bench::drill`): a few insertion
//! events, chosen as they are labelled so the choice needs no second pass, with every
//! predictor's probabilities at each kept frame and the map they happened on.
//!
//! The choice is deterministic: events in the order they are labelled, the first
//! mispredicted ones by the watched predictor (the zero-shot `sgn` when scored, else
//! the first predictor that is not the prior), at most [`CORRECT_EVENTS_PER_RUN`]
//! correctly predicted ones, [`EVENTS_PER_RUN`] in all.

use bench::drill::{
    CORRECT_EVENTS_PER_RUN, Drill, DrillDiaId, DrillEvent, DrillFrame, DrillPath, EVENTS_PER_RUN,
    FRAME_EVERY_STEPS, FRAMES_PER_EVENT, decimetres, simplify, thousandths,
};
use extract::labels::LabelledFrame;
use extract::{BoundaryKind, Extractor};

use crate::store::PredictionStore;

/// Lane lines are drawn to this tolerance, m (a lane is 3.2 m wide).
const LANE_TOLERANCE_M: f64 = 0.15;

/// An event's frames must span at least this many (2 s), with two or more candidates at
/// one of them, for the drill-down to show something to choose between.
const MIN_FRAMES: usize = 20;

/// The frame an event is judged at: the latest at least this long before it.
const JUDGED_AHEAD_S: f64 = 1.0;

pub(crate) struct DrillRecorder {
    drill: Drill,
    watched: Option<usize>,
    correct_kept: usize,
}

impl DrillRecorder {
    pub(crate) fn new(names: &[String]) -> Self {
        let watched = names
            .iter()
            .position(|n| n == "sgn")
            .or_else(|| names.iter().position(|n| n != bench::report::PRIOR))
            .or((!names.is_empty()).then_some(0));
        Self {
            drill: Drill {
                predictors: names.to_vec(),
                watched: watched.map(|w| names[w].clone()).unwrap_or_default(),
                ..Drill::default()
            },
            watched,
            correct_kept: 0,
        }
    }

    fn full(&self) -> bool {
        self.drill.events.len() >= EVENTS_PER_RUN
    }

    /// Considers one labelled event (its frames, any order) for keeping.
    pub(crate) fn observe(
        &mut self,
        ex: &Extractor,
        frames: &[&LabelledFrame],
        store: &PredictionStore,
        event_time: f64,
    ) {
        let Some(watched) = self.watched else { return };
        if self.full() || frames.len() < MIN_FRAMES {
            return;
        }
        let mut frames = frames.to_vec();
        frames.sort_by(|a, b| a.frame.time.total_cmp(&b.frame.time));
        if frames.iter().all(|lf| !lf.frame.is_interactive()) {
            return;
        }
        let judged = frames
            .iter()
            .rev()
            .find(|lf| event_time - lf.frame.time >= JUDGED_AHEAD_S)
            .unwrap_or(&frames[0]);
        let Some(predictions) = store.get(&judged.frame) else {
            return;
        };
        let correct: Vec<bool> = predictions
            .iter()
            .map(|p| bench::metrics::fair_top_k(&p.probs, judged.label.class, 1) == 1.0)
            .collect();
        let mispredicted = !correct.get(watched).copied().unwrap_or(false);
        if !mispredicted && self.correct_kept >= CORRECT_EVENTS_PER_RUN {
            return;
        }
        let Some(event) = self.event(ex, &frames, store, event_time, mispredicted, correct) else {
            return;
        };
        self.correct_kept += usize::from(!mispredicted);
        if self.drill.lanes.is_empty() {
            self.drill.lanes = lanes(ex);
        }
        for dia in &event.dias {
            if !self.drill.paths.iter().any(|p| p.id == dia.path) {
                self.drill.paths.push(path(ex, dia.path));
            }
        }
        self.drill.events.push(event);
    }

    /// The event's last frames (every [`FRAME_EVERY_STEPS`]th, counted back from the
    /// one before the event) with each predictor's probabilities.
    fn event(
        &self,
        ex: &Extractor,
        frames: &[&LabelledFrame],
        store: &PredictionStore,
        event_time: f64,
        mispredicted: bool,
        correct: Vec<bool>,
    ) -> Option<DrillEvent> {
        let last = frames.last()?;
        let kept: Vec<&LabelledFrame> = frames
            .iter()
            .rev()
            .step_by(FRAME_EVERY_STEPS)
            .take(FRAMES_PER_EVENT)
            .rev()
            .copied()
            .collect();
        let mut dias: Vec<DrillDiaId> = Vec::new();
        let mut index_of = |id: String, path: u32| -> u16 {
            let k = dias.iter().position(|d| d.id == id).unwrap_or_else(|| {
                dias.push(DrillDiaId { id, path });
                dias.len() - 1
            });
            u16::try_from(k).unwrap_or(u16::MAX)
        };
        let mut drawn = Vec::with_capacity(kept.len());
        for lf in &kept {
            let predictions = store.get(&lf.frame)?;
            let frame_dias = lf
                .frame
                .dias
                .iter()
                .map(|d| {
                    let vehicle = |k: BoundaryKind| matches!(k, BoundaryKind::Vehicle(_));
                    (
                        index_of(crate::scorer::dia_label(ex, d), d.key.path.0),
                        decimetres(d.rear.s),
                        decimetres(d.front.s),
                        u8::from(vehicle(d.key.rear)) | (u8::from(vehicle(d.key.front)) << 1),
                    )
                })
                .collect();
            drawn.push(DrillFrame {
                time: lf.frame.time,
                active: [decimetres(lf.frame.active.x), decimetres(lf.frame.active.y)],
                dias: frame_dias,
                probs: predictions
                    .iter()
                    .map(|p| p.probs.iter().map(|&q| thousandths(q)).collect())
                    .collect(),
            });
        }
        let inserted_dia = last.frame.dias.get(last.label.class)?;
        let inserted = usize::from(index_of(
            crate::scorer::dia_label(ex, inserted_dia),
            inserted_dia.key.path.0,
        ));
        Some(DrillEvent {
            vehicle: ex.vehicle_name(last.frame.vehicle).to_owned(),
            event_time,
            dias,
            inserted,
            mispredicted,
            correct,
            frames: drawn,
        })
    }

    /// The kept events and their map; `None` when no event was kept.
    pub(crate) fn finish(mut self) -> Option<Drill> {
        if self.drill.events.is_empty() {
            return None;
        }
        self.drill.paths.sort_by_key(|p| p.id);
        Some(self.drill)
    }
}

/// Every lane's centre line, simplified, in lane-id order (the map is a hash map).
fn lanes(ex: &Extractor) -> Vec<Vec<[f32; 2]>> {
    let map = ex.map();
    let mut ids: Vec<&String> = map.lanes.keys().collect();
    ids.sort();
    ids.into_iter()
        .map(|id| {
            let points: Vec<[f64; 2]> = map.lanes[id].shape.iter().map(|p| [p.x, p.y]).collect();
            simplify(&points, LANE_TOLERANCE_M)
                .into_iter()
                .map(|k| [decimetres(points[k][0]), decimetres(points[k][1])])
                .collect()
        })
        .collect()
}

/// A reference path's vertices and s at each, simplified like the lanes.
fn path(ex: &Extractor, id: u32) -> DrillPath {
    let line = &ex.map().path(scene::PathId(id)).line;
    let points: Vec<[f64; 2]> = line.points().iter().map(|p| [p.x, p.y]).collect();
    let kept = simplify(&points, LANE_TOLERANCE_M);
    DrillPath {
        id,
        points: kept
            .iter()
            .map(|&k| [decimetres(points[k][0]), decimetres(points[k][1])])
            .collect(),
        s: kept
            .iter()
            .map(|&k| decimetres(line.vertex_s()[k]))
            .collect(),
    }
}
