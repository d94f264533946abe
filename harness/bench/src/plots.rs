//! SVG plots of a report: accuracy against horizon per family, reliability diagrams,
//! the embeddings of the domain-shift measure, and per-event examples (insertion
//! probability over time, one attention heatmap per predictor that has attention).
//!
//! Every chart labels the ticks of both axes and keeps its legend in a column right of
//! the plot box (`plot::Chart::with_legend`), so no legend covers data.

use plot::{Anchor, Chart, Entry, Labels, Legend, Mark, Stroke, Svg, TextStyle, colour};

use crate::metric::Metric;
use crate::metrics::{AttentionMap, ExampleEvent, HORIZON_BINS, RunResult};
use crate::report::Report;

const W: f64 = 560.0;
const H: f64 = 360.0;
const PAD: f64 = 48.0;
const CHART: Chart = Chart::unit(W, H, PAD);

/// The y ticks of a probability or rate axis: 0 … 1 in quarters.
fn unit_ticks() -> Vec<(f64, String)> {
    [0.0, 0.25, 0.5, 0.75, 1.0]
        .into_iter()
        .map(|v| (v, plot::tick_label(v, 2)))
        .collect()
}

/// Ticks at round values of `lo ..= hi` for an axis that maps `lo` … `hi` onto 0 … 1:
/// (fraction, label) for x, or (value, label) with `as_fraction = false` for y.
fn value_ticks(lo: f64, hi: f64, count: usize, as_fraction: bool) -> Vec<(f64, String)> {
    let (values, decimals) = plot::nice_ticks(lo, hi, count);
    let span = (hi - lo).max(1e-12);
    values
        .into_iter()
        .map(|v| {
            let at = if as_fraction { (v - lo) / span } else { v };
            (at, plot::tick_label(v, decimals))
        })
        .collect()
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
        out.push((
            format!("accuracy_vs_horizon_{family}.svg"),
            accuracy_plot(report, family, &predictors),
        ));
        out.push((
            format!("reliability_{family}.svg"),
            reliability_plot(report, family, &predictors),
        ));
    }
    out.extend(embedding_plots(report));
    out
}

/// Top-1 accuracy against the horizon bin, one line per predictor.
fn accuracy_plot(report: &Report, family: &str, predictors: &[&str]) -> String {
    let legend = Legend::titled(
        "predictor",
        predictors
            .iter()
            .enumerate()
            .map(|(i, p)| Entry::line(*p, colour(i), 2.0).mark(Mark::LineDot { width: 2.0 }))
            .collect(),
    );
    let chart = CHART.with_legend(&legend);
    let bin_x = |k: usize| (k as f64 + 0.5) / HORIZON_BINS.len() as f64;
    let x_ticks: Vec<(f64, String)> = HORIZON_BINS
        .iter()
        .enumerate()
        .map(|(k, h)| (bin_x(k), (*h).to_owned()))
        .collect();
    let mut s = chart.frame(
        Labels {
            title: &format!("{family}: top-1 accuracy by time to the event"),
            x: "time to the event, horizon bin (s)",
            y: "top-1 accuracy",
        },
        &x_ticks,
        &unit_ticks(),
    );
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
                v.is_finite().then(|| chart.at(bin_x(k), v))
            })
            .collect();
        let c = colour(i);
        s.polyline(&pts, Stroke::new(c, 2.0), None);
        for at in &pts {
            s.circle(*at, 2.5, c, None);
        }
    }
    chart.legend(&mut s, &legend);
    s.finish()
}

/// Accuracy against the top-1 confidence per bin, a dot per bin sized by its frames.
fn reliability_plot(report: &Report, family: &str, predictors: &[&str]) -> String {
    let mut entries: Vec<Entry> = predictors
        .iter()
        .enumerate()
        .map(|(i, p)| Entry::line(*p, colour(i), 1.5).mark(Mark::LineDot { width: 1.5 }))
        .collect();
    entries.push(
        Entry::line("perfectly calibrated", "#999", 1.0).mark(Mark::Line {
            width: 1.0,
            dash: Some("4 3"),
        }),
    );
    let legend = Legend::titled("predictor", entries);
    let chart = CHART.with_legend(&legend);
    let ticks = unit_ticks();
    let mut s = chart.frame(
        Labels {
            title: &format!("{family}: reliability (confidence vs accuracy)"),
            x: "confidence of the top-1 DIA (dot area ∝ frames in the bin)",
            y: "top-1 accuracy",
        },
        &ticks,
        &ticks,
    );
    s.line(
        chart.at(0.0, 0.0),
        chart.at(1.0, 1.0),
        Stroke::new("#999", 1.0).dash("4 3"),
    );
    for (i, p) in predictors.iter().enumerate() {
        let Some(row) = report.results.iter().find(|r| {
            r.predictor == *p && r.family == family && r.regulation == "all" && r.horizon == "all"
        }) else {
            continue;
        };
        let c = colour(i);
        let total: f64 = row.reliability.iter().map(|b| b[2]).sum::<f64>().max(1.0);
        let pts: Vec<(f64, f64)> = row
            .reliability
            .iter()
            .map(|b| chart.at(b[0], b[1]))
            .collect();
        s.polyline(&pts, Stroke::new(c, 1.5), None);
        for (b, at) in row.reliability.iter().zip(&pts) {
            s.circle(*at, 2.0 + 6.0 * (b[2] / total).sqrt(), c, None);
        }
    }
    chart.legend(&mut s, &legend);
    s.finish()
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
        if !(lo[0].is_finite() && lo[1].is_finite()) {
            (lo, hi) = ([0.0; 2], [1.0; 2]);
        }
        // A flat component still gets a box to draw in.
        for k in 0..2 {
            if hi[k] - lo[k] < 1e-9 {
                (lo[k], hi[k]) = (lo[k] - 0.5, lo[k] + 0.5);
            }
        }
        let mut families: Vec<&str> = Vec::new();
        for (f, _) in points {
            if !families.contains(&f.as_str()) {
                families.push(f);
            }
        }
        let legend = Legend::titled(
            "family",
            families
                .iter()
                .enumerate()
                .map(|(i, f)| Entry::dot(*f, colour(i)))
                .collect(),
        );
        let chart = CHART.with_legend(&legend).with_y_range(lo[1], hi[1]);
        let mut s = chart.frame(
            Labels {
                title: &format!("sampled nodes, {} representation (PCA)", repr.name()),
                x: "first principal component",
                y: "second principal component",
            },
            &value_ticks(lo[0], hi[0], 5, true),
            &value_ticks(lo[1], hi[1], 4, false),
        );
        for (family, p) in points {
            let i = families.iter().position(|f| f == family).unwrap_or(0);
            let at = chart.at((p[0] - lo[0]) / (hi[0] - lo[0]), p[1]);
            s.circle(at, 1.8, colour(i), None);
        }
        chart.legend(&mut s, &legend);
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

/// Frames of an example are one step (0.1 s) apart; a longer step is a gap.
const FRAME_GAP_S: f64 = 1.5 * sim_api::STEP_LENGTH;

fn probability_plot(run: &RunResult, e: &ExampleEvent) -> String {
    let start = e.frames.first().map_or(e.event_time, |f| f.0);
    let span = (e.event_time - start).max(0.1);
    let mut labels: Vec<&str> = Vec::new();
    for (_, probs) in &e.frames {
        for (label, _) in probs {
            if !labels.contains(&label.as_str()) {
                labels.push(label);
            }
        }
    }
    let width = |label: &str| if label == e.inserted { 3.0 } else { 1.5 };
    let legend = Legend::titled(
        "DIA (path|front|rear)",
        labels
            .iter()
            .enumerate()
            .map(|(i, label)| {
                let text = if *label == e.inserted {
                    format!("{label} (inserted)")
                } else {
                    (*label).to_owned()
                };
                Entry::line(text, colour(i), width(label))
            })
            .collect(),
    );
    let chart = CHART.with_legend(&legend);
    // Time relative to the insertion: round values from the first frame to 0.
    let x_ticks = value_ticks(-span, 0.0, 6, true);
    let mut s = chart.frame(
        Labels {
            title: &format!(
                "{}: P(insert) per DIA until its insertion at t = {:.1} s",
                e.vehicle, e.event_time
            ),
            x: "time relative to the insertion (s)",
            y: &format!("P(insert) — {}", e.predictor),
        },
        &x_ticks,
        &unit_ticks(),
    );
    s.text((PAD, 36.0), &run.scene, TextStyle::new(10.0).fill("#555"));
    for (i, label) in labels.iter().enumerate() {
        // A DIA that disappears and comes back, or a stretch where the ego had no frame
        // (frames are one step apart), is drawn as separate segments: no line is drawn
        // where nothing was predicted.
        let mut segments: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
        let mut last = f64::NEG_INFINITY;
        for (t, probs) in &e.frames {
            if t - last > FRAME_GAP_S && segments.last().is_some_and(|seg| !seg.is_empty()) {
                segments.push(Vec::new());
            }
            last = *t;
            match probs.iter().find(|(l, _)| l == label) {
                Some((_, p)) => {
                    if let Some(seg) = segments.last_mut() {
                        seg.push(chart.at((t - start) / span, *p));
                    }
                }
                None if segments.last().is_some_and(|seg| !seg.is_empty()) => {
                    segments.push(Vec::new())
                }
                None => {}
            }
        }
        for seg in &segments {
            s.polyline(seg, Stroke::new(colour(i), width(label)), None);
        }
    }
    chart.legend(&mut s, &legend);
    s.finish()
}

fn attention_heatmap(run: &RunResult, e: &ExampleEvent, map: &AttentionMap) -> String {
    let predictor = e.attention_of(map);
    let n = map.labels.len().max(1);
    let left = 64.0;
    let top = 92.0;
    let cell = (300.0 / n as f64).clamp(24.0, 56.0);
    let grid = cell * n as f64;
    let inserted = map.labels.iter().position(|l| *l == e.inserted);
    let title = format!(
        "{predictor}: attention at t = {:.1} s, {:.1} s before the insertion",
        map.time,
        e.event_time - map.time
    );
    let note = format!(
        "row j attends over columns k (α_jk, eq. 6); DIA {} is where {} inserted",
        inserted.map_or("–".into(), |k| k.to_string()),
        e.vehicle
    );
    let key: Vec<String> = map
        .labels
        .iter()
        .enumerate()
        .map(|(k, label)| {
            let mark = if Some(k) == inserted {
                " (inserted)"
            } else {
                ""
            };
            format!("{k}: {label}{mark}")
        })
        .collect();
    let text_w = std::iter::once(plot::legend::text_width(&title, 13.0))
        .chain([plot::legend::text_width(&note, 11.0)])
        .chain(key.iter().map(|k| plot::legend::text_width(k, 10.0)))
        .fold(0.0, f64::max);
    let w = (left + grid + 24.0).max(10.0 + text_w + 10.0);
    let h = top + grid + 30.0 + 14.0 * n as f64;
    let mut s = Svg::new(w, h);
    s.text((10.0, 18.0), &title, TextStyle::new(13.0))
        .text((10.0, 34.0), &run.scene, TextStyle::new(10.0).fill("gray"))
        .text((10.0, 50.0), &note, TextStyle::new(11.0))
        .text(
            (left + grid / 2.0, top - 22.0),
            "attended DIA k",
            TextStyle::new(11.0).anchor(Anchor::Middle),
        )
        .text(
            (left - 30.0, top + grid / 2.0),
            "attending DIA j",
            TextStyle::new(11.0).anchor(Anchor::Middle).rotate(-90.0),
        );
    for (j, row) in map.alpha.iter().enumerate() {
        let y = top + cell * j as f64;
        s.text(
            (left - 6.0, y + cell / 2.0 + 3.0),
            &j.to_string(),
            TextStyle::new(10.0)
                .anchor(Anchor::End)
                .class(plot::chart::TICK_Y),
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
    for (k, line) in key.iter().enumerate() {
        let x = left + cell * k as f64 + cell / 2.0;
        s.text(
            (x, top - 6.0),
            &k.to_string(),
            TextStyle::new(10.0)
                .anchor(Anchor::Middle)
                .class(plot::chart::TICK_X),
        )
        .text(
            (10.0, top + grid + 20.0 + 14.0 * k as f64),
            line,
            TextStyle::new(10.0),
        );
    }
    s.finish()
}

#[cfg(test)]
#[path = "plots_tests.rs"]
mod tests;
