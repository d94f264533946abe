//! Asks every predictor about every frame of a step, stores the answers, and scores them
//! when the frames' labels arrive (DESIGN.md, "Benchmark protocol").

use std::collections::{BTreeMap, HashMap};
use std::time::Instant;

use bench::metrics::{AttentionMap, ExampleEvent};
use bench::{Cell, FrameInput, FrameScore, RunResult, Sums, horizon_bin};
use extract::{Extractor, LabelledFrame, StepOutput};
use predict_api::{Batch, FrameInfo, Graph, Prediction, Predictor};

use crate::drill::DrillRecorder;
use crate::graph::graph_of;
use crate::store::PredictionStore;

/// Example events kept per scene for the plots.
const EXAMPLES_PER_SCENE: usize = 1;

/// An event: (ego, event time bits).
type EventKey = (u32, u64);
/// A labelled frame of an event: (index in the step's labels, predictor, frame time).
type EventFrame = (usize, usize, f64);

/// One scene's scoring, step by step.
pub struct Scorer<'p> {
    predictors: &'p [Box<dyn Predictor>],
    names: Vec<String>,
    regulation: String,
    labelling_delay: f64,
    store: PredictionStore,
    cells: HashMap<Cell, Sums>,
    events: u64,
    frames_scored: u64,
    /// Building graphs, predicting and storing, s.
    predict_s: f64,
    /// Each predictor's own `predict` calls, s.
    predictor_s: Vec<f64>,
    /// The rest of a step's scoring work, by stage.
    stages: ScoringStages,
    examples: Vec<ExampleEvent>,
    /// What report.html's drill-down shows of this run.
    drill: DrillRecorder,
    /// Steps by how many frames the step's batch held ([`BATCH_BINS`]).
    batch_sizes: [u64; BATCH_BINS.len()],
    /// The most seconds one predictor may take on one step's batch (`--predict-timeout`).
    predict_limit: Option<f64>,
}

/// Where a step's scoring time goes besides the predictors' own calls (s, summed over
/// the run): the timing keys of [`ScoringStages::named`].
#[derive(Debug, Clone, Copy, Default)]
pub struct ScoringStages {
    /// Turning the step's frames into predictor graphs (and frame infos).
    pub graph_building_s: f64,
    /// Regrouping the answers per frame, storing them, dropping what can no longer be
    /// labelled.
    pub prediction_store_s: f64,
    /// Scoring the frames labelled this step against their stored predictions.
    pub scoring_s: f64,
    /// Keeping the plots' example events, the drill-down's frames and the event sums.
    pub keeping_s: f64,
}

impl ScoringStages {
    /// (timing key, seconds) of each stage.
    pub fn named(&self) -> [(&'static str, f64); 4] {
        [
            ("graph_building_s", self.graph_building_s),
            ("prediction_store_s", self.prediction_store_s),
            ("scoring_s", self.scoring_s),
            ("keeping_s", self.keeping_s),
        ]
    }
}

/// Upper bounds of the batch-size bins the timing reports (frames per step's batch).
pub const BATCH_BINS: [usize; 6] = [1, 4, 16, 64, 256, usize::MAX];

/// The bin of a batch of `n` frames.
fn batch_bin(n: usize) -> usize {
    BATCH_BINS
        .iter()
        .position(|&hi| n <= hi)
        .unwrap_or(BATCH_BINS.len() - 1)
}

/// The timing key of a batch-size bin: `batch_frames.1`, `batch_frames.2-4`, …
pub fn batch_bin_name(bin: usize) -> String {
    let lo = if bin == 0 { 1 } else { BATCH_BINS[bin - 1] + 1 };
    match BATCH_BINS[bin] {
        usize::MAX => format!("batch_frames.{lo}+"),
        hi if hi == lo => format!("batch_frames.{lo}"),
        hi => format!("batch_frames.{lo}-{hi}"),
    }
}

impl std::fmt::Debug for Scorer<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Scorer")
            .field("predictors", &self.names)
            .field("frames_scored", &self.frames_scored)
            .finish_non_exhaustive()
    }
}

/// What a scene's scoring produced, before the report's metadata is attached.
#[derive(Debug, Clone)]
pub struct Scored {
    pub cells: Vec<(Cell, Sums)>,
    pub events: u64,
    /// Labelled frames scored (each once, for every predictor).
    pub frames: u64,
    /// Frames whose predictions were stored.
    pub frames_predicted: u64,
    pub predict_s: f64,
    /// (predictor name, its own `predict` seconds).
    pub predictor_s: Vec<(String, f64)>,
    /// The scoring's other stages.
    pub stages: ScoringStages,
    pub examples: Vec<ExampleEvent>,
    /// The drill-down's events of this run (`None`: none worth showing).
    pub drill: Option<bench::drill::Drill>,
    /// Steps with frames, by the size of their batch ([`BATCH_BINS`]).
    pub batch_sizes: [u64; BATCH_BINS.len()],
}

impl<'p> Scorer<'p> {
    /// `labelling_delay`: how long a stored prediction may wait for its label (the
    /// extractor's [`extract::ExtractConfig::labelling_delay`]).
    pub fn new(
        predictors: &'p [Box<dyn Predictor>],
        regulation: &str,
        labelling_delay: f64,
    ) -> Self {
        let names: Vec<String> = predictors.iter().map(|p| p.name().to_owned()).collect();
        Self {
            predictors,
            drill: DrillRecorder::new(&names),
            names,
            regulation: regulation.to_owned(),
            labelling_delay,
            store: PredictionStore::default(),
            cells: HashMap::new(),
            events: 0,
            frames_scored: 0,
            predict_s: 0.0,
            predictor_s: vec![0.0; predictors.len()],
            stages: ScoringStages::default(),
            examples: Vec::new(),
            batch_sizes: [0; BATCH_BINS.len()],
            predict_limit: None,
        }
    }

    /// Fails the scene when one predictor takes more than `seconds` on one step's batch
    /// (a call cannot be interrupted, so it is judged when it returns).
    pub fn with_predict_limit(mut self, seconds: Option<f64>) -> Self {
        self.predict_limit = seconds;
        self
    }

    /// The store (for tests and diagnostics).
    pub fn store(&self) -> &PredictionStore {
        &self.store
    }

    /// One step: predict this step's frames, then score the frames this step labelled.
    pub fn on_step(&mut self, ex: &Extractor, out: &StepOutput) -> anyhow::Result<()> {
        let t0 = Instant::now();
        self.predict(ex, out)?;
        let t1 = Instant::now();
        self.predict_s += (t1 - t0).as_secs_f64();
        self.events += out.events.len() as u64;
        let by_event = self.score_labelled(out)?;
        let t2 = Instant::now();
        self.keep_example(ex, out, &by_event);
        self.keep_drill(ex, out, &by_event);
        self.add_events(out, &by_event);
        let t3 = Instant::now();
        // Nothing taken before this can still be labelled.
        if let Some(first) = out.frames.first() {
            self.store.prune_before(first.time - self.labelling_delay);
        }
        self.stages.scoring_s += (t2 - t1).as_secs_f64();
        self.stages.keeping_s += (t3 - t2).as_secs_f64();
        self.stages.prediction_store_s += t3.elapsed().as_secs_f64();
        Ok(())
    }

    /// Every predictor, once per step, on all of the step's frames as one batch. A
    /// predictor that cannot answer fails the scene: its error names it and the time.
    fn predict(&mut self, ex: &Extractor, out: &StepOutput) -> anyhow::Result<()> {
        if out.frames.is_empty() {
            return Ok(());
        }
        self.batch_sizes[batch_bin(out.frames.len())] += 1;
        let building = Instant::now();
        let graphs: Vec<Graph> = out.frames.iter().map(|f| graph_of(f)).collect();
        let infos: Option<Vec<FrameInfo>> = self
            .predictors
            .iter()
            .any(|p| p.wants_frame_info())
            .then(|| frame_infos(ex, out));
        self.stages.graph_building_s += building.elapsed().as_secs_f64();
        let batch = Batch {
            graphs: &graphs,
            frames: infos.as_deref(),
        };
        let time = out.frames[0].time;
        let mut per_predictor: Vec<std::vec::IntoIter<Prediction>> =
            Vec::with_capacity(self.predictors.len());
        for ((p, seconds), name) in self
            .predictors
            .iter()
            .zip(self.predictor_s.iter_mut())
            .zip(&self.names)
        {
            let t = Instant::now();
            let predictions = p
                .predict_batch(&batch)
                .map_err(|e| anyhow::anyhow!("predictor `{name}` at t = {time:.1} s: {e}"))?;
            let took = t.elapsed().as_secs_f64();
            *seconds += took;
            if let Some(limit) = self.predict_limit.filter(|&limit| took > limit) {
                anyhow::bail!(
                    "predictor `{name}` took {took:.2} s on the batch of {} frames at t = {time:.1} s, over the --predict-timeout of {limit} s",
                    graphs.len()
                );
            }
            check_sizes(name, &graphs, &predictions)?;
            per_predictor.push(predictions.into_iter());
        }
        let storing = Instant::now();
        let per_frame: Vec<Vec<Prediction>> = out
            .frames
            .iter()
            .map(|_| {
                per_predictor
                    .iter_mut()
                    .filter_map(Iterator::next)
                    .collect()
            })
            .collect();
        self.store.insert_step(&out.frames, per_frame);
        self.stages.prediction_store_s += storing.elapsed().as_secs_f64();
        Ok(())
    }

    /// Scores each labelled frame against its stored predictions; groups them by event.
    fn score_labelled(
        &mut self,
        out: &StepOutput,
    ) -> anyhow::Result<Vec<(EventKey, Vec<EventFrame>)>> {
        let mut by_event: Vec<(EventKey, Vec<EventFrame>)> = Vec::new();
        for (i, lf) in out.labelled.iter().enumerate() {
            let Some(preds) = self.store.get(&lf.frame) else {
                anyhow::bail!(
                    "internal error: vehicle {}'s frame at {:.1} s was labelled without a stored prediction",
                    lf.frame.vehicle,
                    lf.frame.time
                );
            };
            self.frames_scored += 1;
            let y = [lf.label.y_s1, lf.label.y_s2, lf.label.y_t];
            for (p, pred) in preds.iter().enumerate() {
                let score = FrameScore::of(&FrameInput {
                    probs: &pred.probs,
                    mixture: pred.mixtures.get(lf.label.class).map_or(&[], Vec::as_slice),
                    class: lf.label.class,
                    y,
                });
                let cell = Cell {
                    predictor: self.names[p].clone(),
                    regulation: self.regulation.clone(),
                    horizon: horizon_bin(lf.label.y_t).to_owned(),
                    interactive: lf.frame.is_interactive(),
                };
                self.cells.entry(cell).or_default().add(&score);
                let key = (lf.frame.vehicle, lf.label.event_time.to_bits());
                match by_event.iter_mut().find(|(k, _)| *k == key) {
                    Some((_, list)) => list.push((i, p, lf.frame.time)),
                    None => by_event.push((key, vec![(i, p, lf.frame.time)])),
                }
            }
        }
        Ok(by_event)
    }

    /// Keeps the scene's first event worth plotting, as the first predictor saw it, with
    /// the attention of every predictor that has attention.
    fn keep_example(
        &mut self,
        ex: &Extractor,
        out: &StepOutput,
        by_event: &[(EventKey, Vec<EventFrame>)],
    ) {
        if self.examples.len() >= EXAMPLES_PER_SCENE {
            return;
        }
        for ((_, event_bits), list) in by_event {
            let frames = event_frames(out, list);
            if let Some(example) = example_event(
                ex,
                &frames,
                &self.store,
                self.predictors,
                f64::from_bits(*event_bits),
            ) {
                self.examples.push(example);
                break;
            }
        }
    }

    /// Offers each event labelled this step to the drill-down's recorder.
    fn keep_drill(
        &mut self,
        ex: &Extractor,
        out: &StepOutput,
        by_event: &[(EventKey, Vec<EventFrame>)],
    ) {
        for ((_, event_bits), list) in by_event {
            let frames = event_frames(out, list);
            self.drill
                .observe(ex, &frames, &self.store, f64::from_bits(*event_bits));
        }
    }

    /// Anticipation time and flips per event and predictor (the `event` horizon cells).
    fn add_events(&mut self, out: &StepOutput, by_event: &[(EventKey, Vec<EventFrame>)]) {
        for ((_, event_bits), list) in by_event {
            for (p, name) in self.names.iter().enumerate() {
                let mut seq: Vec<(bool, String, f64, bool)> = list
                    .iter()
                    .filter(|(_, q, _)| *q == p)
                    .filter_map(|&(i, _, t)| {
                        let lf = &out.labelled[i];
                        let pred = self.store.get(&lf.frame)?.get(p)?;
                        let (top, _) = bench::metrics::top_choice(&pred.probs);
                        // Correct only as the unique top choice: a tie is a guess, so
                        // it does not count towards anticipation (the fair tie rule).
                        Some((
                            bench::metrics::fair_top_k(&pred.probs, lf.label.class, 1) == 1.0,
                            format!("{:?}", lf.frame.dias.get(top)?.key),
                            t,
                            lf.frame.is_interactive(),
                        ))
                    })
                    .collect();
                seq.sort_by(|a, b| a.2.total_cmp(&b.2));
                if let Some(first) = seq.first() {
                    let cell = Cell {
                        predictor: name.clone(),
                        regulation: self.regulation.clone(),
                        horizon: "event".into(),
                        interactive: first.3,
                    };
                    let frames: Vec<(bool, String, f64)> =
                        seq.into_iter().map(|(a, b, c, _)| (a, b, c)).collect();
                    self.cells
                        .entry(cell)
                        .or_default()
                        .add_event(&frames, f64::from_bits(*event_bits));
                }
            }
        }
    }

    /// The scene's scores, cells in a fixed order.
    pub fn finish(self) -> Scored {
        let mut cells: Vec<(Cell, Sums)> = self.cells.into_iter().collect();
        cells.sort_by(|a, b| a.0.cmp(&b.0));
        Scored {
            cells,
            events: self.events,
            frames: self.frames_scored,
            frames_predicted: self.store.stored(),
            predict_s: self.predict_s,
            predictor_s: self.names.into_iter().zip(self.predictor_s).collect(),
            stages: self.stages,
            examples: self.examples,
            drill: self.drill.finish(),
            batch_sizes: self.batch_sizes,
        }
    }
}

impl Scored {
    /// The run's result file: these scores with the scene's identity, the run's counts
    /// and the timing table.
    pub fn into_run_result(
        self,
        scene: &str,
        family: &str,
        regulation: &str,
        dropped_frames: u64,
        counts: &crate::RunCounts,
        mut timing: BTreeMap<String, f64>,
    ) -> RunResult {
        for (name, v) in &self.predictor_s {
            timing.insert(format!("prediction_s.{name}"), *v);
        }
        for (key, v) in self.stages.named() {
            timing.insert(key.to_owned(), v);
        }
        for (bin, steps) in self.batch_sizes.iter().enumerate() {
            timing.insert(batch_bin_name(bin), *steps as f64);
        }
        RunResult {
            scene: scene.to_owned(),
            family: family.to_owned(),
            regulation: regulation.to_owned(),
            cells: self.cells,
            events: self.events,
            frames: self.frames,
            dropped_frames,
            collisions: counts.collisions,
            teleports: counts.teleports,
            timing,
            examples: self.examples,
            layout_seed: None,
            reference: false,
            inputs: Vec::new(),
            provenance: None,
            deadlock: counts.deadlock.clone(),
            drill: self.drill,
        }
    }
}

/// An event's labelled frames, once each (the list holds one entry per predictor).
fn event_frames<'o>(out: &'o StepOutput, list: &[EventFrame]) -> Vec<&'o LabelledFrame> {
    list.iter()
        .filter(|(_, q, _)| *q == 0)
        .map(|&(i, _, _)| &out.labelled[i])
        .collect()
}

/// One predictor's answers for a step's frames, in their order, checked as the scorer
/// checks them (one prediction per frame, one probability per node, within `limit`
/// seconds): what a closed loop's planner reads.
pub fn ask(
    predictor: &dyn Predictor,
    ex: &Extractor,
    out: &StepOutput,
    limit: Option<f64>,
) -> anyhow::Result<Vec<Prediction>> {
    if out.frames.is_empty() {
        return Ok(Vec::new());
    }
    let graphs: Vec<Graph> = out.frames.iter().map(|f| graph_of(f)).collect();
    let infos = predictor.wants_frame_info().then(|| frame_infos(ex, out));
    let batch = Batch {
        graphs: &graphs,
        frames: infos.as_deref(),
    };
    let name = predictor.name();
    let time = out.frames[0].time;
    let started = Instant::now();
    let predictions = predictor
        .predict_batch(&batch)
        .map_err(|e| anyhow::anyhow!("predictor `{name}` at t = {time:.1} s: {e}"))?;
    let took = started.elapsed().as_secs_f64();
    if let Some(limit) = limit.filter(|&limit| took > limit) {
        anyhow::bail!(
            "predictor `{name}` took {took:.2} s on the batch of {} frames at t = {time:.1} s, over the --predict-timeout of {limit} s",
            graphs.len()
        );
    }
    check_sizes(name, &graphs, &predictions)?;
    Ok(predictions)
}

/// Who and when each frame of the step is about, for predictors that ask.
fn frame_infos(ex: &Extractor, out: &StepOutput) -> Vec<FrameInfo> {
    out.frames
        .iter()
        .map(|f| FrameInfo {
            ego: ex.vehicle_name(f.vehicle).to_owned(),
            time: f.time,
            dia_ids: f.dias.iter().map(|d| dia_label(ex, d)).collect(),
        })
        .collect()
}

/// One prediction per graph and one probability per node: a short answer would shift
/// every later frame's predictions onto the wrong frame.
fn check_sizes(name: &str, graphs: &[Graph], predictions: &[Prediction]) -> anyhow::Result<()> {
    anyhow::ensure!(
        predictions.len() == graphs.len(),
        "predictor `{name}` returned {} predictions for {} graphs",
        predictions.len(),
        graphs.len()
    );
    if let Some((g, (graph, p))) = graphs
        .iter()
        .zip(predictions)
        .enumerate()
        .find(|(_, (graph, p))| p.probs.len() != graph.nodes)
    {
        anyhow::bail!(
            "predictor `{name}` returned {} probabilities for graph {g} of {} nodes",
            p.probs.len(),
            graph.nodes
        );
    }
    Ok(())
}

/// A DIA's label in plots: its stable id, as in events.jsonl (`p<path>|<front>|<rear>`).
pub(crate) fn dia_label(ex: &Extractor, dia: &extract::Dia) -> String {
    extract::labels::dia_id(dia, |v| ex.vehicle_name(v).to_owned())
}

/// An event worth plotting: at least 2 s of frames, at least three candidate DIAs at
/// some frame. Holds the first predictor's probabilities per frame and, at one frame at
/// least 1 s before the event, the attention of each predictor that has attention (in
/// order, at most [`bench::metrics::ATTENTION_MAPS`]).
fn example_event(
    ex: &Extractor,
    frames: &[&LabelledFrame],
    store: &PredictionStore,
    predictors: &[Box<dyn Predictor>],
    event_time: f64,
) -> Option<ExampleEvent> {
    let predictor = predictors.first()?;
    let mut frames = frames.to_vec();
    frames.sort_by(|a, b| a.frame.time.total_cmp(&b.frame.time));
    let widest = frames.iter().map(|lf| lf.frame.dias.len()).max()?;
    if frames.len() < 20 || widest < 3 {
        return None;
    }
    let last = frames.last()?;
    let series = frames
        .iter()
        .filter_map(|lf| {
            let pred = store.get(&lf.frame)?.first()?;
            let probs = lf
                .frame
                .dias
                .iter()
                .zip(&pred.probs)
                .map(|(d, p)| (dia_label(ex, d), *p))
                .collect();
            Some((lf.frame.time, probs))
        })
        .collect();
    // Attention a little ahead of the event (≥ 1 s when the event has such frames), at
    // the frame with the most candidates (the latest of them).
    let ahead: Vec<&&LabelledFrame> = frames
        .iter()
        .filter(|lf| event_time - lf.frame.time >= 1.0)
        .collect();
    let pool = if ahead.is_empty() {
        frames.iter().collect()
    } else {
        ahead
    };
    let most = pool.iter().map(|lf| lf.frame.dias.len()).max()?;
    let at = pool.iter().rev().find(|lf| lf.frame.dias.len() == most)?;
    let graph = [graph_of(&at.frame)];
    let labels: Vec<String> = at.frame.dias.iter().map(|d| dia_label(ex, d)).collect();
    let attention = predictors
        .iter()
        .filter_map(|p| {
            let alpha = p.attention(&graph)?.pop()?;
            Some(AttentionMap {
                predictor: p.name().to_owned(),
                time: at.frame.time,
                labels: labels.clone(),
                alpha,
            })
        })
        .take(bench::metrics::ATTENTION_MAPS)
        .collect();
    Some(ExampleEvent {
        predictor: predictor.name().to_owned(),
        vehicle: ex.vehicle_name(last.frame.vehicle).to_owned(),
        event_time,
        inserted: dia_label(ex, last.frame.dias.get(last.label.class)?),
        frames: series,
        attention,
    })
}
