//! The report's plots read back from their SVG text: every plot kind labels the ticks of
//! both axes, no legend covers a data mark, axis labels and titles name the predictor,
//! and every predictor with attention gets its own heatmap.

use std::collections::BTreeMap;

use plot::inspect::{self, Axis};

use super::*;
use crate::domain::{DomainShift, Representation};
use crate::metrics::{Cell, FrameInput, FrameScore, Sums};
use crate::report::{ReportContext, build_report, reference_of};

const PREDICTORS: [&str; 3] = ["mine", "cv", "prior"];

/// One run of a family: per predictor and horizon bin a few frames. `mine` is right
/// with high confidence far from the event (accuracy 1 in the top right corner, where
/// legends used to sit), the others less sure; `prior` is also right at a confidence of
/// 0.06 among 20 DIAs (a reliability point in the top left corner).
fn run(family: &str, k: usize) -> RunResult {
    let mut cells = Vec::new();
    for (i, predictor) in PREDICTORS.iter().enumerate() {
        for (b, horizon) in HORIZON_BINS.iter().enumerate() {
            let mut sums = Sums::default();
            let p = (0.95 - 0.2 * i as f64 - 0.05 * (b % 2) as f64).max(0.35);
            for frame in 0..6 {
                let class = usize::from(i > 0 && frame % (2 + i) == 0);
                sums.add(&FrameScore::of(&FrameInput {
                    probs: &[p, 1.0 - p],
                    mixture: &[],
                    class,
                    y: [1.0, 2.0, 3.0],
                }));
            }
            if *predictor == "prior" && b == 0 {
                let mut probs = vec![0.94 / 19.0; 20];
                probs[0] = 0.06;
                for _ in 0..3 {
                    sums.add(&FrameScore::of(&FrameInput {
                        probs: &probs,
                        mixture: &[],
                        class: 0,
                        y: [1.0, 2.0, 3.0],
                    }));
                }
            }
            cells.push((
                Cell {
                    predictor: (*predictor).into(),
                    regulation: "yield".into(),
                    horizon: (*horizon).into(),
                    interactive: true,
                },
                sums,
            ));
        }
    }
    RunResult {
        cells,
        events: 1,
        frames: 6,
        scene: format!("{family}-{k:03}"),
        ..RunResult::empty("s", family, "yield")
    }
}

fn report(runs: &[RunResult]) -> Report {
    let names: Vec<String> = PREDICTORS.iter().map(|p| (*p).to_owned()).collect();
    let mut report = build_report(
        ReportContext {
            suite: "t",
            seed: 1,
            min_runs: 1,
            regulation_order: BTreeMap::new(),
            cache: serde_json::Value::Null,
            versions: BTreeMap::new(),
            config: serde_json::json!({}),
            failed: Vec::new(),
            reference: reference_of(None, &names),
            stopped: false,
            transfer: None,
        },
        runs,
        &names,
    );
    // Nodes over the whole plane, corners included (a legend inside the box would sit
    // on some of them).
    let points: Vec<(String, [f64; 2])> = (0..400)
        .map(|k| {
            let (a, b) = ((k % 20) as f64, (k / 20) as f64);
            let family = if k % 3 == 0 { "train" } else { "fam" };
            (family.to_owned(), [-7.0 + 2.1 * a, 0.3 + 0.05 * b])
        })
        .collect();
    report.domain_shift = Some(DomainShift {
        reference: vec!["train".into()],
        families: Vec::new(),
        rank_correlation: BTreeMap::new(),
        embedding: Representation::ALL
            .into_iter()
            .map(|r| (r, points.clone()))
            .collect(),
    });
    report
}

/// An event of 6 s with three DIAs: the inserted one rises to 1 at the end (where the
/// curves end and the old legend sat), one falls through the middle band; attention of
/// two predictors at one frame.
fn example() -> ExampleEvent {
    let labels = ["p1|a|b", "p2|c|free", "p2|free|c"];
    let frames = (0..60)
        .map(|k| {
            let f = f64::from(k) / 59.0;
            let probs = [
                0.6 * (1.0 - f),
                f * f,
                0.4 * (1.0 - f) + f * (1.0 - f) * 0.8,
            ];
            let total: f64 = probs.iter().sum();
            (
                60.0 + 0.1 * f64::from(k),
                labels
                    .iter()
                    .zip(probs)
                    .map(|(l, p)| ((*l).to_owned(), p / total))
                    .collect(),
            )
        })
        .collect();
    let map = |predictor: &str| AttentionMap {
        predictor: predictor.into(),
        time: 64.0,
        labels: labels.iter().map(|l| (*l).to_owned()).collect(),
        alpha: vec![
            vec![0.6, 0.3, 0.1],
            vec![0.2, 0.5, 0.3],
            vec![0.1, 0.1, 0.8],
        ],
    };
    ExampleEvent {
        predictor: "mine".into(),
        vehicle: "v.1".into(),
        event_time: 66.0,
        inserted: labels[1].into(),
        frames,
        attention: vec![map("mine"), map("mine-in-domain")],
    }
}

fn runs() -> Vec<RunResult> {
    let mut runs = vec![run("fam", 0), run("fam", 1)];
    runs[0].examples.push(example());
    runs
}

fn every_plot() -> Vec<(String, String)> {
    let runs = runs();
    let mut all = plots(&report(&runs));
    all.extend(example_plots(&runs));
    all
}

const KINDS: [&str; 6] = [
    "accuracy_vs_horizon_",
    "reliability_",
    "embedding_",
    "probability_",
    "attention_mine_",
    "attention_mine-in-domain_",
];

#[test]
fn every_plot_kind_labels_the_ticks_of_both_axes() {
    let all = every_plot();
    for kind in KINDS {
        assert!(all.iter().any(|(name, _)| name.starts_with(kind)), "{kind}");
    }
    for (name, svg) in &all {
        let x = inspect::tick_labels(svg, Axis::X);
        let y = inspect::tick_labels(svg, Axis::Y);
        assert!(x.len() >= 2 && y.len() >= 2, "{name}: x {x:?}, y {y:?}");
        // Along its axis, each label has its own place and text, none reads "-0".
        let mut xs: Vec<i64> = x.iter().map(|t| t.0.round() as i64).collect();
        let mut ys: Vec<i64> = y.iter().map(|t| t.1.round() as i64).collect();
        xs.dedup();
        ys.dedup();
        assert_eq!((xs.len(), ys.len()), (x.len(), y.len()), "{name}");
        for (_, _, text) in x.iter().chain(&y) {
            assert!(!text.trim().is_empty(), "{name}: an empty tick label");
            let negative_zero = text.starts_with('-') && text.parse::<f64>() == Ok(0.0);
            assert!(!negative_zero, "{name}: {text}");
        }
    }
    // The probability plot's time axis: round seconds up to the insertion at 0.
    let (_, probability) = all
        .iter()
        .find(|(n, _)| n.starts_with("probability_"))
        .expect("probability plot");
    let times: Vec<String> = inspect::tick_labels(probability, Axis::X)
        .into_iter()
        .map(|t| t.2)
        .collect();
    assert_eq!(times, ["-6", "-5", "-4", "-3", "-2", "-1", "0"]);
}

#[test]
fn no_legend_covers_a_data_mark() {
    let mut covered = Vec::new();
    for (name, svg) in every_plot() {
        if name.starts_with("attention_") {
            // A heatmap's key sits below the matrix; it has no legend box.
            continue;
        }
        assert!(!inspect::legend_boxes(&svg).is_empty(), "{name}: a legend");
        let (segments, circles) = inspect::data_marks(&svg);
        assert!(segments.len() + circles.len() > 3, "{name}: data drawn");
        let overlaps = inspect::legend_overlaps(&svg);
        if !overlaps.is_empty() {
            covered.push(format!(
                "{name}: {} marks, first {}",
                overlaps.len(),
                overlaps[0]
            ));
        }
    }
    assert!(covered.is_empty(), "{covered:#?}");
}

#[test]
fn axis_labels_and_titles_name_the_predictor() {
    let all = every_plot();
    let find = |prefix: &str| {
        all.iter()
            .find(|(n, _)| n.starts_with(prefix))
            .map(|(_, svg)| svg.as_str())
            .unwrap_or_else(|| panic!("{prefix}"))
    };
    assert!(find("probability_").contains(">P(insert) — mine</text>"));
    for predictor in ["mine", "mine-in-domain"] {
        let svg = find(&format!("attention_{predictor}_"));
        assert!(
            svg.contains(&format!(">{predictor}: attention at t = 64.0 s")),
            "{svg}"
        );
    }
    for svg in all.iter().map(|(_, s)| s) {
        assert!(!svg.contains("SGN"), "{svg}");
    }
}

#[test]
fn each_attention_map_gets_its_own_plot_and_old_results_still_draw() {
    let runs = runs();
    let names: Vec<String> = example_plots(&runs)
        .into_iter()
        .map(|(name, _)| name)
        .filter(|name| name.starts_with("attention_"))
        .collect();
    assert_eq!(
        names,
        [
            "attention_mine_fam_fam-000.svg",
            "attention_mine-in-domain_fam_fam-000.svg"
        ]
    );
    // A result written when an example held one unnamed map: the example's predictor.
    let mut old = runs;
    old[0].examples[0].attention.truncate(1);
    old[0].examples[0].attention[0].predictor.clear();
    let names: Vec<String> = example_plots(&old)
        .into_iter()
        .map(|(name, _)| name)
        .filter(|name| name.starts_with("attention_"))
        .collect();
    assert_eq!(names, ["attention_mine_fam_fam-000.svg"]);
    // Only the first EXAMPLES_PER_FAMILY examples of a family are drawn.
    let mut many = old;
    let one = many[0].examples[0].clone();
    many[1].examples = vec![one.clone(), one];
    let drawn = example_plots(&many)
        .into_iter()
        .filter(|(n, _)| n.starts_with("probability_"))
        .count();
    assert_eq!(drawn, EXAMPLES_PER_FAMILY);
}

#[test]
fn a_stretch_without_frames_breaks_every_probability_line() {
    let mut event = example();
    // Drop 2 s of frames in the middle: each of the three DIAs is then two lines.
    event.frames.retain(|(t, _)| !(61.95..63.95).contains(t));
    let mut run = run("fam", 0);
    run.examples.push(event);
    let (_, svg) = example_plots(&[run])
        .into_iter()
        .find(|(name, _)| name.starts_with("probability_"))
        .expect("a probability plot");
    let lines = plot::inspect::elements(&svg)
        .into_iter()
        .filter(|e| e.name == "polyline")
        .count();
    assert_eq!(lines, 6, "{svg}");
}
