//! The protocol on recorded traces, without SUMO: every labelled frame scored exactly
//! once, no prediction read before it was stored, pruning after the labelling delay.

use std::sync::Mutex;

use extract::fixtures::{Mover, crossing_map, trace};
use extract::{ExtractConfig, Extractor};
use predict_api::{Gaussian3, Graph, PredictError, Prediction, Predictor};
use sim_api::StepSnapshot;
use sim_api::standstill::MIN_STANDSTILL_S;
use sim_api::trace::RecordedTrace;

use crate::{Scorer, drive};

fn mover(id: &'static str, we: bool, s0: f64, v: f64) -> Mover {
    let (route, lanes) = if we {
        (
            vec!["in_we", "out_we"],
            vec![("in_we_0", 95.0), (":J_0_0", 10.0), ("out_we_0", 95.0)],
        )
    } else {
        (
            vec!["in_sn", "out_sn"],
            vec![("in_sn_0", 95.0), (":J_1_0", 10.0), ("out_sn_0", 95.0)],
        )
    };
    Mover::new(id, route, lanes, s0, v)
}

/// A scene with several crossings, and one (E first, F very slow) whose label waits for
/// F's passage up to T_max after E's: its earliest frame is labelled > T_max after it.
fn busy_trace() -> Vec<StepSnapshot> {
    trace(
        &[
            mover("E", true, 30.0, 10.0),
            mover("F", false, 40.0, 1.0),
            mover("G", true, 0.0, 8.0),
            mover("H", false, 0.0, 6.0),
        ],
        25.0,
        None,
    )
}

/// Uniform probabilities; remembers every frame it was asked about.
#[derive(Default)]
struct Uniform {
    asked: Mutex<Vec<Graph>>,
}

impl Predictor for Uniform {
    fn name(&self) -> &str {
        "uniform"
    }

    fn predict(&self, graphs: &[Graph]) -> Result<Vec<Prediction>, PredictError> {
        if let Ok(mut asked) = self.asked.lock() {
            asked.extend(graphs.iter().cloned());
        }
        Ok(graphs
            .iter()
            .map(|g| Prediction {
                probs: vec![1.0 / g.nodes as f64; g.nodes],
                mixtures: vec![
                    vec![Gaussian3 {
                        weight: 1.0,
                        mean: [1.0; 3],
                        cov: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
                    }];
                    g.nodes
                ],
            })
            .collect())
    }
}

/// The labelled frames an extractor alone writes for the trace: (vehicle, time) each.
fn labelled_by_extractor(steps: &[StepSnapshot]) -> Vec<(u32, i64)> {
    let mut ex = Extractor::new(crossing_map(), ExtractConfig::default());
    let mut out = Vec::new();
    for s in steps {
        out.extend(
            ex.step(s)
                .labelled
                .iter()
                .map(|l| crate::frame_key(&l.frame)),
        );
    }
    out.extend(
        ex.finish()
            .labelled
            .iter()
            .map(|l| crate::frame_key(&l.frame)),
    );
    out
}

fn score(
    steps: Vec<StepSnapshot>,
    predictors: &[Box<dyn Predictor>],
    delay: f64,
) -> anyhow::Result<(crate::Scored, usize)> {
    score_within(steps, predictors, delay, None)
}

/// [`score`] with the scorer's predict limit.
fn score_within(
    steps: Vec<StepSnapshot>,
    predictors: &[Box<dyn Predictor>],
    delay: f64,
    predict_limit: Option<f64>,
) -> anyhow::Result<(crate::Scored, usize)> {
    let mut sim = RecordedTrace::new(steps);
    let mut ex = Extractor::new(crossing_map(), ExtractConfig::default());
    let mut scorer = Scorer::new(predictors, "priority", delay).with_predict_limit(predict_limit);
    let mut held_at_most = 0;
    drive(
        &mut sim,
        &mut ex,
        1e9,
        MIN_STANDSTILL_S,
        |_, _, _| Ok(()),
        |ex, out, _| {
            scorer.on_step(ex, out)?;
            held_at_most = held_at_most.max(scorer.store().len());
            Ok(())
        },
        |_| {},
    )?;
    Ok((scorer.finish(), held_at_most))
}

#[test]
fn every_labelled_frame_is_scored_exactly_once_for_every_predictor() {
    let steps = busy_trace();
    let expected = labelled_by_extractor(&steps);
    assert!(expected.len() > 50, "{} labelled frames", expected.len());
    let predictors: Vec<Box<dyn Predictor>> =
        vec![Box::new(Uniform::default()), Box::new(Uniform::default())];
    let config = ExtractConfig::default();
    let (scored, _) = score(steps, &predictors, config.labelling_delay()).expect("scores");
    assert_eq!(scored.frames, expected.len() as u64);
    // Each predictor's frame cells add up to the labelled frames, once each.
    let per_predictor: u64 = scored
        .cells
        .iter()
        .filter(|(c, _)| c.horizon != "event")
        .map(|(_, s)| s.frames)
        .sum();
    assert_eq!(per_predictor, 2 * expected.len() as u64);
}

#[test]
fn a_label_waits_up_to_twice_t_max_and_the_store_keeps_its_prediction_that_long() {
    let config = ExtractConfig::default();
    let steps = busy_trace();
    // The slowest label: E's first frame (0.1 s) is labelled when E's event resolves,
    // T_max after E passed (7.26 s) with no foe following.
    let mut ex = Extractor::new(crossing_map(), config);
    let mut slowest: f64 = 0.0;
    for s in &steps {
        for l in ex.step(s).labelled {
            slowest = slowest.max(s.time - l.frame.time);
        }
    }
    assert!(
        slowest > config.t_max && slowest <= config.labelling_delay(),
        "{slowest}"
    );
    let predictors: Vec<Box<dyn Predictor>> = vec![Box::new(Uniform::default())];
    assert!(score(steps.clone(), &predictors, config.labelling_delay()).is_ok());
    // A store that forgot after T_max alone would lose that prediction: the scorer says so.
    let err = score(steps, &predictors, config.t_max).expect_err("pruned too early");
    assert!(
        err.to_string().contains("without a stored prediction"),
        "{err}"
    );
}

#[test]
fn pruning_bounds_what_the_store_holds() {
    let config = ExtractConfig::default();
    let predictors: Vec<Box<dyn Predictor>> = vec![Box::new(Uniform::default())];
    let steps = busy_trace();
    let (scored, held) = score(steps, &predictors, config.labelling_delay()).expect("scores");
    // At most one frame per vehicle and step within the delay (4 vehicles, 10 Hz).
    let bound = 4 * ((config.labelling_delay() + 0.1) * 10.0) as usize;
    assert!(held <= bound, "held {held} > {bound}");
    assert!(scored.frames_predicted as usize >= held);
}

#[test]
fn a_labelled_frame_never_predicted_is_an_error_not_a_skip() {
    let steps = busy_trace();
    let mut ex = Extractor::new(crossing_map(), ExtractConfig::default());
    let predictors: Vec<Box<dyn Predictor>> = vec![Box::new(Uniform::default())];
    let mut scorer = Scorer::new(&predictors, "priority", 21.0);
    // Feed the scorer only steps that carry labels: their frames were never predicted.
    let mut failed = None;
    for s in &steps {
        let out = ex.step(s);
        if !out.labelled.is_empty() {
            let only_labels = extract::StepOutput {
                frames: Vec::new(),
                labelled: out.labelled,
                events: out.events,
            };
            failed = scorer.on_step(&ex, &only_labels).err();
            break;
        }
    }
    let err = failed.expect("an error");
    assert!(
        err.to_string().contains("without a stored prediction"),
        "{err}"
    );
}

/// Delegates to a shared [`Uniform`], so the test can read what it was asked.
struct Shared(std::sync::Arc<Uniform>);

impl Predictor for Shared {
    fn name(&self) -> &str {
        self.0.name()
    }

    fn predict(&self, graphs: &[Graph]) -> Result<Vec<Prediction>, PredictError> {
        self.0.predict(graphs)
    }
}

#[test]
fn predictors_are_asked_about_every_frame_once_and_before_its_label_exists() {
    let steps = busy_trace();
    // Labels always refer to frames of earlier steps: a frame is predicted at its own
    // step, so its prediction exists before the outcome does.
    let mut ex = Extractor::new(crossing_map(), ExtractConfig::default());
    let mut frames = 0;
    for s in &steps {
        let out = ex.step(s);
        frames += out.frames.len();
        assert!(out.labelled.iter().all(|l| l.frame.time < s.time - 1e-9));
    }
    let uniform = std::sync::Arc::new(Uniform::default());
    let predictors: Vec<Box<dyn Predictor>> = vec![Box::new(Shared(uniform.clone()))];
    let (scored, _) = score(steps, &predictors, 21.0).expect("scores");
    let asked = uniform.asked.lock().map(|a| a.len()).unwrap_or(0);
    assert_eq!(asked, frames, "each frame asked once");
    assert_eq!(scored.frames_predicted as usize, frames);
}

/// Refuses every batch with an error, or (`short`) answers with one prediction too few;
/// asks for the frames' identity and checks it came.
struct Failing {
    short: bool,
}

impl Predictor for Failing {
    fn name(&self) -> &str {
        "failing"
    }

    fn predict(&self, graphs: &[Graph]) -> Result<Vec<Prediction>, PredictError> {
        Uniform::default().predict(graphs)
    }

    fn wants_frame_info(&self) -> bool {
        true
    }

    fn predict_batch(
        &self,
        batch: &predict_api::Batch<'_>,
    ) -> Result<Vec<Prediction>, predict_api::PredictError> {
        let frames = batch.frames.unwrap_or_default();
        assert_eq!(frames.len(), batch.graphs.len(), "one identity per graph");
        assert_eq!(frames[0].dia_ids.len(), batch.graphs[0].nodes);
        if self.short {
            let mut p = self.predict(batch.graphs)?;
            p.pop();
            return Ok(p);
        }
        Err(predict_api::PredictError::new(format!(
            "refused {}'s frame",
            frames[0].ego
        )))
    }
}

/// Answers like `Uniform`, after a pause of `pause_ms` per batch.
struct Slow {
    pause_ms: u64,
}

impl Predictor for Slow {
    fn name(&self) -> &str {
        "slow"
    }

    fn predict(&self, graphs: &[Graph]) -> Result<Vec<Prediction>, PredictError> {
        std::thread::sleep(std::time::Duration::from_millis(self.pause_ms));
        Uniform::default().predict(graphs)
    }
}

#[test]
fn a_predictor_slower_than_the_predict_timeout_fails_the_scene_naming_it_and_the_time() {
    let predictors: Vec<Box<dyn Predictor>> = vec![Box::new(Slow { pause_ms: 30 })];
    let err = score_within(busy_trace(), &predictors, 21.0, Some(0.01)).expect_err("too slow");
    let text = format!("{err:#}");
    assert!(text.contains("predictor `slow` took "), "{text}");
    assert!(
        text.contains("over the --predict-timeout of 0.01 s"),
        "{text}"
    );
    // Under the limit, it is scored.
    let predictors: Vec<Box<dyn Predictor>> = vec![Box::new(Slow { pause_ms: 1 })];
    let (scored, _) = score_within(busy_trace(), &predictors, 21.0, Some(10.0)).expect("in time");
    assert!(scored.frames > 0);
}

#[test]
fn a_predictor_that_cannot_answer_fails_the_step_naming_it_and_the_time() {
    for (short, says) in [
        (false, "predictor `failing` at t = "),
        (true, "predictor `failing` returned "),
    ] {
        let predictors: Vec<Box<dyn Predictor>> =
            vec![Box::new(Uniform::default()), Box::new(Failing { short })];
        let err = score(busy_trace(), &predictors, 21.0).expect_err("fails");
        let text = format!("{err:#}");
        assert!(text.contains(says), "{text}");
        if !short {
            assert!(
                text.contains("refused "),
                "the predictor's own words: {text}"
            );
        }
    }
}

#[test]
fn cartesian_rows_put_the_ego_at_the_origin_and_the_sampler_is_bounded_and_repeatable() {
    let steps = busy_trace();
    let sample = || {
        let mut ex = Extractor::new(crossing_map(), ExtractConfig::default());
        let mut sampler = crate::InputSampler::new();
        let mut checked = 0;
        for s in &steps {
            let out = ex.step(s);
            for frame in &out.frames {
                let rows = extract::representation::cartesian_rows(ex.map(), frame);
                assert_eq!(rows.len(), frame.dias.len());
                // Node 0's rear boundary is the ego's front bumper: the origin, at rest
                // relative to the ego.
                assert_eq!(rows[0][4..], [0.0; 4]);
                // On the straight approach, the front boundary lies the gap's length ahead.
                let gap = frame.dias[0].front.s - frame.dias[0].rear.s;
                let dist = f64::from(rows[0][0]).hypot(f64::from(rows[0][1]));
                if frame.dias[0].front.s < 90.0 {
                    assert!((dist - gap.abs()).abs() < 1e-3, "{dist} vs {gap}");
                    checked += 1;
                }
            }
            sampler.on_step(&ex, &out);
        }
        assert!(checked > 0);
        sampler.finish()
    };
    let rows = sample();
    assert!(!rows.is_empty() && rows.len() <= crate::MAX_ROWS);
    assert!(
        rows.iter()
            .all(|r| r.generic.len() == 10 && r.cartesian.len() == 8)
    );
    assert_eq!(rows, sample(), "deterministic");
}

#[test]
fn batch_size_bins_are_named_by_their_bounds() {
    use crate::scorer::batch_bin_name;
    let names: Vec<String> = (0..6).map(batch_bin_name).collect();
    assert_eq!(
        names,
        [
            "batch_frames.1",
            "batch_frames.2-4",
            "batch_frames.5-16",
            "batch_frames.17-64",
            "batch_frames.65-256",
            "batch_frames.257+"
        ]
    );
}

/// Two vehicles that drive at 15 m/s (1.5 m a step: each step an advance) until
/// `stop_s`, stand until `resume_s`, then drive on; the trace lasts `duration` s.
fn stop_and_go(stop_s: f64, resume_s: f64, duration: f64) -> Vec<StepSnapshot> {
    let speed = move |t: f64, _: f64| {
        if (stop_s..resume_s).contains(&t) {
            0.0
        } else {
            15.0
        }
    };
    let mut a = mover("A", true, 0.0, 0.0);
    a.speed = Box::new(speed);
    let mut b = mover("B", false, 0.0, 0.0);
    b.speed = Box::new(speed);
    trace(&[a, b], duration, None)
}

/// Drives the trace with the default standstill limit; the counts and steps taken.
fn drive_trace(steps: Vec<StepSnapshot>) -> anyhow::Result<(crate::RunCounts, u64)> {
    let mut sim = RecordedTrace::new(steps);
    let mut ex = Extractor::new(crossing_map(), ExtractConfig::default());
    let (timing, counts) = drive(
        &mut sim,
        &mut ex,
        3600.0,
        MIN_STANDSTILL_S,
        |_, _, _| Ok(()),
        |_, _, _| Ok(()),
        |_| {},
    )?;
    Ok((counts, timing.steps))
}

#[test]
fn a_run_where_nobody_moves_ends_early_as_a_deadlock() -> anyhow::Result<()> {
    // Both stand from 10 s (the last advance at 9.9 s) to the trace's end at 600 s.
    let (counts, steps) = drive_trace(stop_and_go(10.0, 1e9, 600.0))?;
    let deadlock = counts.deadlock.expect("a deadlock");
    assert_eq!(deadlock.vehicles, 2);
    assert!(
        (deadlock.still_s - MIN_STANDSTILL_S).abs() < 0.15,
        "{deadlock:?}"
    );
    assert!(
        (deadlock.at_s - (9.9 + MIN_STANDSTILL_S)).abs() < 0.15,
        "{deadlock:?}"
    );
    // The loop stopped at the deadlock, not at the trace's end (6000 steps).
    assert_eq!(steps, (deadlock.at_s * 10.0).round() as u64);
    Ok(())
}

#[test]
fn a_wait_shorter_than_the_limit_is_no_deadlock() -> anyhow::Result<()> {
    // Standing 100 s (a long red), then driving on to the trace's end.
    let (counts, steps) = drive_trace(stop_and_go(10.0, 110.0, 200.0))?;
    assert!(counts.deadlock.is_none(), "{:?}", counts.deadlock);
    assert_eq!(steps, 2000);
    Ok(())
}

#[test]
fn the_drill_down_keeps_a_few_mispredicted_events_with_every_predictors_probabilities() {
    use bench::drill::{EVENTS_PER_RUN, FRAMES_PER_EVENT};
    // Uniform probabilities are a tie, never a unique top choice: every event is a miss.
    let predictors: Vec<Box<dyn Predictor>> =
        vec![Box::new(Uniform::default()), Box::new(Uniform::default())];
    let delay = ExtractConfig::default().labelling_delay();
    let (scored, _) = score(busy_trace(), &predictors, delay).expect("scores");
    let drill = scored.drill.expect("an event worth drilling into");
    assert_eq!(drill.predictors, ["uniform", "uniform"]);
    assert!(!drill.events.is_empty() && drill.events.len() <= EVENTS_PER_RUN);
    for event in &drill.events {
        assert!(event.mispredicted, "a tie is not a correct prediction");
        assert_eq!(event.correct, [false, false]);
        assert!(event.inserted < event.dias.len());
        assert!(!event.frames.is_empty() && event.frames.len() <= FRAMES_PER_EVENT);
        let times: Vec<f64> = event.frames.iter().map(|f| f.time).collect();
        assert!(
            times.windows(2).all(|w| w[0] < w[1]),
            "frames in time order"
        );
        assert!(times.iter().all(|&t| t <= event.event_time));
        for frame in &event.frames {
            assert_eq!(frame.probs.len(), 2, "one row per predictor");
            for probs in &frame.probs {
                assert_eq!(probs.len(), frame.dias.len());
            }
            for &(ix, rear, front, _) in &frame.dias {
                let dia = &event.dias[usize::from(ix)];
                assert!(
                    drill.paths.iter().any(|p| p.id == dia.path),
                    "{} drawn",
                    dia.id
                );
                assert!(rear.is_finite() && front.is_finite(), "{}", dia.id);
            }
        }
    }
    assert!(!drill.lanes.is_empty());
    // The same trace gives the same drill-down.
    let (again, _) = score(busy_trace(), &predictors, delay).expect("scores");
    assert_eq!(again.drill.as_ref(), Some(&drill));
}

/// Uniform probabilities, and attention (a row of 1/n per node) when `attends`.
struct Attending {
    name: &'static str,
    attends: bool,
}

impl Predictor for Attending {
    fn name(&self) -> &str {
        self.name
    }

    fn predict(&self, graphs: &[Graph]) -> Result<Vec<Prediction>, PredictError> {
        Uniform::default().predict(graphs)
    }

    fn attention(&self, graphs: &[Graph]) -> Option<Vec<Vec<Vec<f64>>>> {
        self.attends.then(|| {
            graphs
                .iter()
                .map(|g| vec![vec![1.0 / g.nodes as f64; g.nodes]; g.nodes])
                .collect()
        })
    }
}

/// The scene's example holds the attention of every predictor that has attention, not
/// only the first predictor's (here the first has none), and each gets its own plot.
#[test]
fn every_predictor_with_attention_gets_an_attention_plot() {
    let predictors: Vec<Box<dyn Predictor>> = vec![
        Box::new(Attending {
            name: "plain",
            attends: false,
        }),
        Box::new(Attending {
            name: "sgn",
            attends: true,
        }),
        Box::new(Attending {
            name: "sgn-in-domain",
            attends: true,
        }),
    ];
    let config = ExtractConfig::default();
    let (scored, _) = score(busy_trace(), &predictors, config.labelling_delay()).expect("scores");
    assert_eq!(scored.examples.len(), 1, "an example event");
    let example = &scored.examples[0];
    assert_eq!(example.predictor, "plain");
    let owners: Vec<&str> = example
        .attention
        .iter()
        .map(|m| m.predictor.as_str())
        .collect();
    assert_eq!(owners, ["sgn", "sgn-in-domain"]);
    for map in &example.attention {
        // One frame, the same for both, at least 1 s before the event.
        assert_eq!(map.time, example.attention[0].time);
        assert!(example.event_time - map.time >= 1.0, "{}", map.time);
        assert_eq!(map.alpha.len(), map.labels.len());
    }
    let run = scored.into_run_result(
        "scene-000",
        "fam",
        "priority",
        0,
        &crate::RunCounts::default(),
        Default::default(),
    );
    let plots: Vec<String> = bench::plots::example_plots(&[run])
        .into_iter()
        .map(|(name, _)| name)
        .collect();
    assert_eq!(
        plots,
        [
            "probability_fam_scene-000.svg",
            "attention_sgn_fam_scene-000.svg",
            "attention_sgn-in-domain_fam_scene-000.svg"
        ]
    );
}
