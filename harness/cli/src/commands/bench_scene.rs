//! `diabench bench-scene` (a worker; `diabench bench` starts one per scene): one scene in
//! the loop with every predictor asked about every frame each step — before the outcome
//! exists — and scored when the labels arrive. Writes one RunResult JSON atomically.

use std::collections::HashMap;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use bench::metrics::{AttentionMap, ExampleEvent};
use bench::{Cell, FrameInput, FrameScore, RunResult, Sums, horizon_bin};
use extract::{ExtractConfig, Frame};
use sgn::{Graph, Prediction};

use crate::atomic::write_atomic;
use crate::scene_loop;

#[derive(Debug, clap::Args)]
pub struct Args {
    #[arg(long)]
    scenario: PathBuf,
    /// The family label in the report (the suite set).
    #[arg(long)]
    family: String,
    #[arg(long)]
    out: PathBuf,
    #[arg(long, default_value = "sgn,mlp3,cv,nearest")]
    predictors: String,
    #[arg(long, default_value_t = 3600.0)]
    end: f64,
}

/// Wall time of the plain `sumo` binary simulating the same scene for the same time
/// (the baseline of the in-the-loop speed target).
fn plain_sumo_wall(input: &sumo_bridge::SimInput, end: f64) -> anyhow::Result<f64> {
    let install = sim_api::install::SumoInstall::locate()?;
    let options = sumo_bridge::StartOptions::new(input.clone());
    let args = options.to_args();
    let started = Instant::now();
    let status = std::process::Command::new(install.sumo_binary())
        .args(&args[1..])
        .args(["--end", &format!("{end}")])
        .env("SUMO_HOME", install.sumo_home())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()?;
    anyhow::ensure!(status.success(), "the plain sumo run failed ({status})");
    Ok(started.elapsed().as_secs_f64())
}

/// The model's view of a frame: nodes × history × features, f32.
pub fn graph_of(frame: &Frame) -> Graph {
    Graph {
        nodes: frame.dias.len(),
        history: frame.history.first().map_or(1, Vec::len),
        features_per_step: extract::FEATURE_NAMES.len(),
        features: frame
            .history
            .iter()
            .flatten()
            .flatten()
            .map(|&x| x as f32)
            .collect(),
    }
}

/// An event: (ego, event time bits).
type EventKey = (u32, u64);
/// A labelled frame of an event: (index in the step's labels, predictor, frame time).
type EventFrame = (usize, usize, f64);

fn frame_key(frame: &Frame) -> (u32, i64) {
    (frame.vehicle, (frame.time * 10.0).round() as i64)
}

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let scene = scene_loop::open(&args.scenario)?;
    let result = score_scene(&scene, &args.family, &args.predictors, args.end, |_| {})?;
    write_atomic(&args.out, serde_json::to_string(&result)?.as_bytes())?;
    Ok(ExitCode::SUCCESS)
}

/// Runs one scene with every predictor in the loop and scores it; `observe` sees each
/// step's output too (for `diabench run --predictors`, which also writes the events).
pub fn score_scene(
    scene: &scene_loop::Scene,
    family: &str,
    predictor_list: &str,
    end: f64,
    mut observe: impl FnMut(&extract::StepOutput),
) -> anyhow::Result<RunResult> {
    let predictors = super::score::predictors(predictor_list)?;
    let names: Vec<String> = predictors.iter().map(|p| p.name().to_owned()).collect();
    let config = ExtractConfig::default();
    let mut stored: HashMap<(u32, i64), Vec<Prediction>> = HashMap::new();
    // The keys stored at each step, oldest first: pruning visits only what it removes.
    let mut stored_by_step: std::collections::VecDeque<(i64, Vec<(u32, i64)>)> =
        std::collections::VecDeque::new();
    let mut cells: HashMap<Cell, Sums> = HashMap::new();
    let mut events = 0u64;
    let mut frames_scored = 0u64;
    let mut predict_s = 0.0;
    // Each predictor's own `predict` calls (prediction_s adds building the graphs and
    // storing the predictions).
    let mut predictor_s = vec![0.0; predictors.len()];
    let mut examples: Vec<ExampleEvent> = Vec::new();
    let (timing, counts, extractor) = scene_loop::run(scene, end, None, config, |ex, out| {
        observe(out);
        let t0 = Instant::now();
        if !out.frames.is_empty() {
            let graphs: Vec<Graph> = out.frames.iter().map(|f| graph_of(f)).collect();
            let mut per_predictor: Vec<std::vec::IntoIter<Prediction>> = predictors
                .iter()
                .zip(predictor_s.iter_mut())
                .map(|(p, seconds)| {
                    let t = Instant::now();
                    let predictions = p.predict(&graphs);
                    *seconds += t.elapsed().as_secs_f64();
                    predictions.into_iter()
                })
                .collect();
            let mut keys = Vec::with_capacity(out.frames.len());
            for frame in &out.frames {
                let preds: Vec<Prediction> = per_predictor
                    .iter_mut()
                    .filter_map(Iterator::next)
                    .collect();
                let key = frame_key(frame);
                keys.push(key);
                stored.insert(key, preds);
            }
            stored_by_step.push_back((frame_key(&out.frames[0]).1, keys));
        }
        predict_s += t0.elapsed().as_secs_f64();
        events += out.events.len() as u64;
        // Group the labelled frames of each event (for anticipation and flips).
        let mut by_event: Vec<(EventKey, Vec<EventFrame>)> = Vec::new();
        for (i, lf) in out.labelled.iter().enumerate() {
            let Some(preds) = stored.get(&frame_key(&lf.frame)) else {
                anyhow::bail!(
                    "internal error: vehicle {}'s frame at {:.1} s was labelled without a stored prediction",
                    lf.frame.vehicle,
                    lf.frame.time
                );
            };
            frames_scored += 1;
            let y = [lf.label.y_s1, lf.label.y_s2, lf.label.y_t];
            for (p, pred) in preds.iter().enumerate() {
                let mixture: Vec<bench::metrics::Component> = pred.mixtures[lf.label.class]
                    .iter()
                    .map(|g| (g.weight, g.mean, g.cov))
                    .collect();
                let score = FrameScore::of(&FrameInput {
                    probs: &pred.probs,
                    mixture: &mixture,
                    class: lf.label.class,
                    y,
                });
                let cell = Cell {
                    predictor: names[p].clone(),
                    regulation: scene.regulation.clone(),
                    horizon: horizon_bin(lf.label.y_t).to_owned(),
                    interactive: lf.frame.is_interactive(),
                };
                cells.entry(cell).or_default().add(&score);
                let key = (lf.frame.vehicle, lf.label.event_time.to_bits());
                match by_event.iter_mut().find(|(k, _)| *k == key) {
                    Some((_, list)) => list.push((i, p, lf.frame.time)),
                    None => by_event.push((key, vec![(i, p, lf.frame.time)])),
                }
            }
        }
        if examples.len() < EXAMPLES_PER_SCENE {
            for ((_, event_bits), list) in &by_event {
                let frames: Vec<&extract::LabelledFrame> = list
                    .iter()
                    .filter(|(_, q, _)| *q == 0)
                    .map(|&(i, _, _)| &out.labelled[i])
                    .collect();
                if let Some(example) = example_event(
                    ex,
                    &frames,
                    &stored,
                    predictors.first().map(AsRef::as_ref),
                    f64::from_bits(*event_bits),
                ) {
                    examples.push(example);
                    break;
                }
            }
        }
        for ((_, event_bits), list) in &by_event {
            for (p, name) in names.iter().enumerate() {
                let mut seq: Vec<(bool, String, f64, bool)> = list
                    .iter()
                    .filter(|(_, q, _)| *q == p)
                    .filter_map(|&(i, _, t)| {
                        let lf = &out.labelled[i];
                        let pred = &stored.get(&frame_key(&lf.frame))?[p];
                        let top = (0..pred.probs.len())
                            .max_by(|&a, &b| {
                                pred.probs[a].total_cmp(&pred.probs[b]).then(b.cmp(&a))
                            })
                            .unwrap_or(0);
                        Some((
                            top == lf.label.class,
                            format!("{:?}", lf.frame.dias[top].key),
                            t,
                            lf.frame.is_interactive(),
                        ))
                    })
                    .collect();
                seq.sort_by(|a, b| a.2.total_cmp(&b.2));
                if let Some(first) = seq.first() {
                    let cell = Cell {
                        predictor: name.clone(),
                        regulation: scene.regulation.clone(),
                        horizon: "event".into(),
                        interactive: first.3,
                    };
                    let frames: Vec<(bool, String, f64)> =
                        seq.into_iter().map(|(a, b, c, _)| (a, b, c)).collect();
                    cells
                        .entry(cell)
                        .or_default()
                        .add_event(&frames, f64::from_bits(*event_bits));
                }
            }
        }
        // A frame is labelled at most 2·T_max after it was taken: it waits at most T_max
        // in the buffer for an event, and the event at most T_max for its follower.
        let horizon = ((out.frames.first().map_or(0.0, |f| f.time) - 2.0 * config.t_max - 1.0)
            * 10.0)
            .round() as i64;
        while let Some((_, keys)) = stored_by_step.front().filter(|(t, _)| *t < horizon) {
            for key in keys {
                stored.remove(key);
            }
            stored_by_step.pop_front();
        }
        Ok(())
    })?;
    let plain_sumo_s = plain_sumo_wall(&scene.input, timing.simulated_s)?;
    let mut cells: Vec<(Cell, Sums)> = cells.into_iter().collect();
    cells.sort_by(|a, b| a.0.cmp(&b.0));
    let mut timing_map = std::collections::BTreeMap::new();
    for (k, v) in [
        ("sumo_step_s", timing.sumo_step_s),
        ("state_read_s", timing.state_read_s),
        ("extraction_s", timing.extraction_s),
        ("prediction_and_scoring_s", timing.consumer_s),
        ("prediction_s", predict_s),
        ("wall_s", timing.wall_s),
        ("simulated_s", timing.simulated_s),
        ("steps", timing.steps as f64),
        ("step_p50_ms", timing.step_p50_ms),
        ("step_p99_ms", timing.step_p99_ms),
        ("plain_sumo_wall_s", plain_sumo_s),
    ] {
        timing_map.insert(k.to_owned(), v);
    }
    for (name, v) in names.iter().zip(&predictor_s) {
        timing_map.insert(format!("prediction_s.{name}"), *v);
    }
    Ok(RunResult {
        scene: scene.id.clone(),
        family: family.to_owned(),
        regulation: scene.regulation.clone(),
        cells,
        events,
        frames: frames_scored,
        dropped_frames: extractor.dropped().values().sum(),
        collisions: counts.collisions,
        teleports: counts.teleports,
        timing: timing_map,
        examples,
    })
}

/// Example events kept per scene for the plots.
const EXAMPLES_PER_SCENE: usize = 1;

/// A DIA's label in plots: its stable id, as in events.jsonl (`p<path>|<front>|<rear>`).
fn dia_label(ex: &extract::Extractor, dia: &extract::Dia) -> String {
    extract::labels::dia_id(dia, |v| ex.vehicle_name(v).to_owned())
}

/// An event worth plotting: at least 2 s of frames, at least three candidate DIAs at
/// some frame. Holds the first predictor's probabilities per frame and its attention at
/// one frame at least 1 s before the event.
fn example_event(
    ex: &extract::Extractor,
    frames: &[&extract::LabelledFrame],
    stored: &HashMap<(u32, i64), Vec<Prediction>>,
    predictor: Option<&dyn sgn::Predictor>,
    event_time: f64,
) -> Option<ExampleEvent> {
    let predictor = predictor?;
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
            let pred = stored.get(&frame_key(&lf.frame))?.first()?;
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
    let ahead: Vec<&&extract::LabelledFrame> = frames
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
    let attention = predictor
        .attention(std::slice::from_ref(&graph_of(&at.frame)))
        .and_then(|mut a| a.pop())
        .map(|alpha| AttentionMap {
            time: at.frame.time,
            labels: at.frame.dias.iter().map(|d| dia_label(ex, d)).collect(),
            alpha,
        });
    Some(ExampleEvent {
        predictor: predictor.name().to_owned(),
        vehicle: ex.vehicle_name(last.frame.vehicle).to_owned(),
        event_time,
        inserted: dia_label(ex, last.frame.dias.get(last.label.class)?),
        frames: series,
        attention,
    })
}
