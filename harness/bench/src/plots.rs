//! SVG plots of a report: accuracy against horizon per family, reliability diagrams,
//! and per-event examples (insertion probability over time, attention heatmaps).

use plot::{Anchor, Chart, Labels, Stroke, Svg, TextStyle, colour};

use crate::metric::Metric;
use crate::metrics::{AttentionMap, ExampleEvent, HORIZON_BINS, RunResult};
use crate::report::Report;

const W: f64 = 560.0;
const H: f64 = 360.0;
const PAD: f64 = 48.0;
const CHART: Chart = Chart::unit(W, H, PAD);

/// A report chart's frame: values 0 … 1, five labelled grid lines.
fn frame(title: &str, x: &str, y: &str) -> Svg {
    CHART.svg(Labels { title, x, y }, 4)
}

/// (file name, SVG) for every family of the report.
pub fn plots(report: &Report) -> Vec<(String, String)> {
    let mut predictors: Vec<&str> = Vec::new();
    let mut families: Vec<&str> = Vec::new();
    for r in &report.results {
        if !predictors.contains(&r.predictor.as_str()) {
            predictors.push(&r.predictor);
        }
        if r.family != "macro" && !families.contains(&r.family.as_str()) {
            families.push(&r.family);
        }
    }
    let mut out = Vec::new();
    for family in families {
        // Accuracy against horizon to the event.
        let mut s = frame(
            &format!("{family}: top-1 accuracy by time to the event"),
            "horizon bin (s)",
            "accuracy",
        );
        let bin_x = |k: usize| (k as f64 + 0.5) / HORIZON_BINS.len() as f64;
        for (k, h) in HORIZON_BINS.iter().enumerate() {
            let (x, _) = CHART.at(bin_x(k), 0.0);
            s.text(
                (x, H - PAD + 14.0),
                h,
                TextStyle::new(10.0).anchor(Anchor::Middle),
            );
        }
        for (i, p) in predictors.iter().enumerate() {
            let pts: Vec<(f64, f64)> = HORIZON_BINS
                .iter()
                .enumerate()
                .filter_map(|(k, h)| {
                    let row = report.results.iter().find(|r| {
                        r.predictor == *p
                            && r.family == family
                            && r.regulation == "all"
                            && r.horizon == *h
                    })?;
                    let v = row.metrics.get(Metric::Accuracy.name())?.value;
                    v.is_finite().then(|| CHART.at(bin_x(k), v))
                })
                .collect();
            let c = colour(i);
            s.polyline(&pts, Stroke::new(c, 2.0), None).text(
                (W - PAD - 70.0, PAD + 14.0 * i as f64),
                p,
                TextStyle::new(11.0).fill(c),
            );
        }
        out.push((format!("accuracy_vs_horizon_{family}.svg"), s.finish()));
        // Reliability diagram.
        let mut s = frame(
            &format!("{family}: reliability (confidence vs accuracy)"),
            "confidence of the top-1 DIA",
            "accuracy",
        );
        s.line(
            CHART.at(0.0, 0.0),
            CHART.at(1.0, 1.0),
            Stroke::new("#999", 1.0).dash("4 3"),
        );
        // The confidence axis's ticks (the frame labels only the y axis).
        for q in [0.0, 0.25, 0.5, 0.75, 1.0] {
            let (x, _) = CHART.at(q, 0.0);
            s.text(
                (x, H - PAD + 14.0),
                &plot::tick_label(q, 2),
                TextStyle::new(10.0).anchor(Anchor::Middle),
            );
        }
        for (i, p) in predictors.iter().enumerate() {
            let Some(row) = report.results.iter().find(|r| {
                r.predictor == *p
                    && r.family == family
                    && r.regulation == "all"
                    && r.horizon == "all"
            }) else {
                continue;
            };
            let c = colour(i);
            let total: f64 = row.reliability.iter().map(|b| b[2]).sum::<f64>().max(1.0);
            let pts: Vec<(f64, f64)> = row
                .reliability
                .iter()
                .map(|b| CHART.at(b[0], b[1]))
                .collect();
            s.polyline(&pts, Stroke::new(c, 1.5), None);
            for (b, at) in row.reliability.iter().zip(&pts) {
                s.circle(*at, 2.0 + 6.0 * (b[2] / total).sqrt(), c, None);
            }
            s.text(
                (PAD + 10.0, PAD + 14.0 * i as f64),
                p,
                TextStyle::new(11.0).fill(c),
            );
        }
        out.push((format!("reliability_{family}.svg"), s.finish()));
    }
    out.extend(embedding_plots(report));
    out
}

/// The sampled nodes of every family in the first two principal components of each
/// representation (like the paper's t-SNE figure; PCA, since no maintained t-SNE crate
/// fits the stack), coloured by family.
fn embedding_plots(report: &Report) -> Vec<(String, String)> {
    let Some(shift) = &report.domain_shift else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for (repr, points) in &shift.embedding {
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for (_, p) in points {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        let span = |k: usize| (hi[k] - lo[k]).max(1e-9);
        let mut families: Vec<&str> = Vec::new();
        for (f, _) in points {
            if !families.contains(&f.as_str()) {
                families.push(f);
            }
        }
        let mut s = frame(
            &format!("sampled nodes, {} representation (PCA)", repr.name()),
            "first principal component (scaled to the box)",
            "second principal component (scaled)",
        );
        for (family, p) in points {
            let i = families.iter().position(|f| f == family).unwrap_or(0);
            let at = CHART.at((p[0] - lo[0]) / span(0), (p[1] - lo[1]) / span(1));
            s.circle(at, 1.8, colour(i), None);
        }
        for (i, family) in families.iter().enumerate() {
            s.text(
                (W - PAD - 110.0, PAD + 14.0 * i as f64),
                family,
                TextStyle::new(11.0).fill(colour(i)),
            );
        }
        out.push((format!("embedding_{}.svg", repr.name()), s.finish()));
    }
    out
}

/// Example plots per family (up to [`EXAMPLES_PER_FAMILY`] events): the first
/// predictor's insertion probability per DIA over the frames before an event (like the
/// paper's Fig. test_result_122), and one attention heatmap at one frame per predictor
/// that has attention (`attention_<predictor>_<family>_<scene>.svg`).
pub fn example_plots(runs: &[RunResult]) -> Vec<(String, String)> {
    let mut out = Vec::new();
    let mut per_family: std::collections::BTreeMap<&str, usize> = Default::default();
    for run in runs {
        for example in &run.examples {
            let seen = per_family.entry(run.family.as_str()).or_default();
            if *seen >= EXAMPLES_PER_FAMILY {
                continue;
            }
            *seen += 1;
            let stem = format!("{}_{}", run.family, run.scene);
            out.push((
                format!("probability_{stem}.svg"),
                probability_plot(run, example),
            ));
            for map in &example.attention {
                let predictor = example.attention_of(map);
                out.push((
                    format!("attention_{}_{stem}.svg", file_safe(predictor)),
                    attention_heatmap(run, example, map),
                ));
            }
        }
    }
    out
}

/// A name as a file name's part: letters, digits, `-`, `_` and `.` kept, others `_`.
fn file_safe(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.') {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// Example events drawn per family.
pub const EXAMPLES_PER_FAMILY: usize = 2;

fn probability_plot(run: &RunResult, e: &ExampleEvent) -> String {
    let start = e.frames.first().map_or(e.event_time, |f| f.0);
    let span = (e.event_time - start).max(0.1);
    let mut s = frame(
        &format!(
            "{}: P(insert) per DIA until its insertion at t = {:.1} s",
            e.vehicle, e.event_time
        ),
        "time to the event (s)",
        &format!("{} insertion probability", e.predictor),
    );
    s.text((PAD, 36.0), &run.scene, TextStyle::new(10.0).fill("#555"));
    for q in [0.0, 0.5, 1.0] {
        let (x, _) = CHART.at(q, 0.0);
        s.text(
            (x, H - PAD + 14.0),
            &plot::tick_label((start - e.event_time) * (1.0 - q), 1),
            TextStyle::new(10.0).anchor(Anchor::Middle),
        );
    }
    let mut labels: Vec<&str> = Vec::new();
    for (_, probs) in &e.frames {
        for (label, _) in probs {
            if !labels.contains(&label.as_str()) {
                labels.push(label);
            }
        }
    }
    for (i, label) in labels.iter().enumerate() {
        // A DIA that disappears and comes back is drawn as separate segments.
        let mut segments: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
        for (t, probs) in &e.frames {
            match probs.iter().find(|(l, _)| l == label) {
                Some((_, p)) => {
                    if let Some(seg) = segments.last_mut() {
                        seg.push(CHART.at((t - start) / span, *p));
                    }
                }
                None if segments.last().is_some_and(|seg| !seg.is_empty()) => {
                    segments.push(Vec::new())
                }
                None => {}
            }
        }
        let inserted = *label == e.inserted;
        let c = colour(i);
        let width = if inserted { 3.0 } else { 1.5 };
        for seg in &segments {
            s.polyline(seg, Stroke::new(c, width), None);
        }
        // The legend sits in the middle band, where probabilities rarely are.
        s.text(
            (W - PAD - 4.0, H / 2.0 - 30.0 + 12.0 * i as f64),
            &format!("{label}{}", if inserted { " (inserted)" } else { "" }),
            TextStyle::new(10.0).fill(c).anchor(Anchor::End),
        );
    }
    s.finish()
}

fn attention_heatmap(run: &RunResult, e: &ExampleEvent, map: &AttentionMap) -> String {
    let n = map.labels.len().max(1);
    let left = 190.0;
    let top = 72.0;
    let cell = (300.0 / n as f64).min(48.0);
    let w = (left + cell * n as f64 + 40.0).max(640.0);
    let h = top + cell * n as f64 + 30.0 + 14.0 * n as f64;
    let mut s = Svg::new(w, h);
    let inserted = map
        .labels
        .iter()
        .position(|l| *l == e.inserted)
        .map_or("–".into(), |k| k.to_string());
    s.text(
        (10.0, 18.0),
        &format!(
            "{}: attention at t = {:.1} s, {:.1} s before the insertion",
            e.attention_of(map),
            map.time,
            e.event_time - map.time
        ),
        TextStyle::new(13.0),
    )
    .text((10.0, 34.0), &run.scene, TextStyle::new(10.0).fill("gray"))
    .text(
        (10.0, 48.0),
        &format!(
            "row j attends over columns k (α_jk, eq. 6); DIA {inserted} is where {} inserted",
            e.vehicle
        ),
        TextStyle::new(11.0),
    );
    let centred = TextStyle::new(10.0).anchor(Anchor::Middle);
    for (j, row) in map.alpha.iter().enumerate() {
        let y = top + cell * j as f64;
        s.text(
            (left - 6.0, y + cell / 2.0 + 3.0),
            &j.to_string(),
            TextStyle::new(10.0).anchor(Anchor::End),
        );
        for (k, a) in row.iter().enumerate() {
            let x = left + cell * k as f64;
            // White (0) to dark blue (1).
            let shade = |full: f64| (255.0 - (255.0 - full) * a.clamp(0.0, 1.0)).round();
            let fill = format!("rgb({},{},{})", shade(33.0), shade(72.0), shade(140.0));
            s.rect((x, y), (cell, cell), &fill, Some("#ccc")).text(
                (x + cell / 2.0, y + cell / 2.0 + 3.0),
                &format!("{a:.2}"),
                TextStyle::new(9.0)
                    .anchor(Anchor::Middle)
                    .fill(if *a > 0.5 { "white" } else { "black" }),
            );
        }
    }
    for (k, label) in map.labels.iter().enumerate() {
        let x = left + cell * k as f64 + cell / 2.0;
        s.text((x, top - 6.0), &k.to_string(), centred).text(
            (10.0, top + cell * n as f64 + 20.0 + 14.0 * k as f64),
            &format!("{k}: {label}"),
            TextStyle::new(10.0),
        );
    }
    s.finish()
}
