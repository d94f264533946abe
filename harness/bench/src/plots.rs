//! SVG plots of a report: accuracy against horizon per family, reliability diagrams,
//! and per-event examples (insertion probability over time, attention heatmaps).

use std::fmt::Write;

use crate::metric::Metric;
use crate::metrics::{AttentionMap, ExampleEvent, HORIZON_BINS, RunResult};
use crate::report::Report;

const COLOURS: [&str; 6] = [
    "#e15759", "#4e79a7", "#59a14f", "#f28e2b", "#b07aa1", "#76b7b2",
];
const W: f64 = 560.0;
const H: f64 = 360.0;
const PAD: f64 = 48.0;

fn frame(title: &str, x_label: &str, y_label: &str) -> String {
    let mut s = format!(
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" font-family="sans-serif"><rect width="100%" height="100%" fill="white"/>"#
    );
    let _ = write!(
        s,
        r##"<text x="{PAD}" y="22" font-size="14">{title}</text><line x1="{PAD}" y1="{}" x2="{}" y2="{}" stroke="#333"/><line x1="{PAD}" y1="{PAD}" x2="{PAD}" y2="{}" stroke="#333"/>"##,
        H - PAD,
        W - PAD,
        H - PAD,
        H - PAD
    );
    let _ = write!(
        s,
        r#"<text x="{}" y="{}" font-size="11" text-anchor="middle">{x_label}</text><text x="14" y="{}" font-size="11" transform="rotate(-90 14 {})" text-anchor="middle">{y_label}</text>"#,
        W / 2.0,
        H - 10.0,
        H / 2.0,
        H / 2.0
    );
    for k in 0..=4 {
        let v = f64::from(k) / 4.0;
        let y = H - PAD - v * (H - 2.0 * PAD);
        let _ = write!(
            s,
            r##"<text x="{}" y="{}" font-size="10" text-anchor="end">{v:.2}</text><line x1="{PAD}" y1="{y}" x2="{}" y2="{y}" stroke="#eee"/>"##,
            PAD - 4.0,
            y + 3.0,
            W - PAD
        );
    }
    s
}

fn xy(fx: f64, fy: f64) -> (f64, f64) {
    (PAD + fx * (W - 2.0 * PAD), H - PAD - fy * (H - 2.0 * PAD))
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
        for (k, h) in HORIZON_BINS.iter().enumerate() {
            let (x, _) = xy((k as f64 + 0.5) / HORIZON_BINS.len() as f64, 0.0);
            let _ = write!(
                s,
                r#"<text x="{x}" y="{}" font-size="10" text-anchor="middle">{h}</text>"#,
                H - PAD + 14.0
            );
        }
        for (i, p) in predictors.iter().enumerate() {
            let pts: Vec<String> = HORIZON_BINS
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
                    v.is_finite().then(|| {
                        let (x, y) = xy((k as f64 + 0.5) / HORIZON_BINS.len() as f64, v);
                        format!("{x:.1},{y:.1}")
                    })
                })
                .collect();
            let c = COLOURS[i % COLOURS.len()];
            let _ = write!(
                s,
                r#"<polyline points="{}" fill="none" stroke="{c}" stroke-width="2"/><text x="{}" y="{}" font-size="11" fill="{c}">{p}</text>"#,
                pts.join(" "),
                W - PAD - 70.0,
                PAD + 14.0 * i as f64
            );
        }
        s.push_str("</svg>\n");
        out.push((format!("accuracy_vs_horizon_{family}.svg"), s));
        // Reliability diagram.
        let mut s = frame(
            &format!("{family}: reliability (confidence vs accuracy)"),
            "confidence of the top-1 DIA",
            "accuracy",
        );
        let (x0, y0) = xy(0.0, 0.0);
        let (x1, y1) = xy(1.0, 1.0);
        let _ = write!(
            s,
            r##"<line x1="{x0}" y1="{y0}" x2="{x1}" y2="{y1}" stroke="#999" stroke-dasharray="4 3"/>"##
        );
        for (i, p) in predictors.iter().enumerate() {
            let Some(row) = report.results.iter().find(|r| {
                r.predictor == *p
                    && r.family == family
                    && r.regulation == "all"
                    && r.horizon == "all"
            }) else {
                continue;
            };
            let c = COLOURS[i % COLOURS.len()];
            let total: f64 = row.reliability.iter().map(|b| b[2]).sum::<f64>().max(1.0);
            let pts: Vec<String> = row
                .reliability
                .iter()
                .map(|b| {
                    let (x, y) = xy(b[0], b[1]);
                    format!("{x:.1},{y:.1}")
                })
                .collect();
            let _ = write!(
                s,
                r#"<polyline points="{}" fill="none" stroke="{c}" stroke-width="1.5"/>"#,
                pts.join(" ")
            );
            for b in &row.reliability {
                let (x, y) = xy(b[0], b[1]);
                let _ = write!(
                    s,
                    r#"<circle cx="{x:.1}" cy="{y:.1}" r="{:.1}" fill="{c}"/>"#,
                    2.0 + 6.0 * (b[2] / total).sqrt()
                );
            }
            let _ = write!(
                s,
                r#"<text x="{}" y="{}" font-size="11" fill="{c}">{p}</text>"#,
                PAD + 10.0,
                PAD + 14.0 * i as f64
            );
        }
        s.push_str("</svg>\n");
        out.push((format!("reliability_{family}.svg"), s));
    }
    out
}

/// Example plots per family (up to [`EXAMPLES_PER_FAMILY`]): the first predictor's
/// insertion probability per DIA over the frames before an event (like the paper's
/// Fig. test_result_122), and its attention heatmap at one frame.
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
            if let Some(map) = &example.attention {
                out.push((
                    format!("attention_{stem}.svg"),
                    attention_heatmap(run, example, map),
                ));
            }
        }
    }
    out
}

/// Example events drawn per family.
pub const EXAMPLES_PER_FAMILY: usize = 2;

fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

fn probability_plot(run: &RunResult, e: &ExampleEvent) -> String {
    let start = e.frames.first().map_or(e.event_time, |f| f.0);
    let span = (e.event_time - start).max(0.1);
    let mut s = frame(
        &escape(&format!(
            "{}: P(insert) per DIA until its insertion at t = {:.1} s",
            e.vehicle, e.event_time
        )),
        "time to the event (s)",
        &format!("{} insertion probability", escape(&e.predictor)),
    );
    let _ = write!(
        s,
        r##"<text x="{PAD}" y="36" font-size="10" fill="#555">{}</text>"##,
        escape(&run.scene)
    );
    for q in [0.0, 0.5, 1.0] {
        let (x, _) = xy(q, 0.0);
        let _ = write!(
            s,
            r#"<text x="{x:.1}" y="{}" font-size="10" text-anchor="middle">{:.1}</text>"#,
            H - PAD + 14.0,
            (start - e.event_time) * (1.0 - q)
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
        let mut segments: Vec<Vec<String>> = vec![Vec::new()];
        for (t, probs) in &e.frames {
            match probs.iter().find(|(l, _)| l == label) {
                Some((_, p)) => {
                    let (x, y) = xy((t - start) / span, *p);
                    if let Some(seg) = segments.last_mut() {
                        seg.push(format!("{x:.1},{y:.1}"));
                    }
                }
                None if segments.last().is_some_and(|seg| !seg.is_empty()) => {
                    segments.push(Vec::new())
                }
                None => {}
            }
        }
        let inserted = *label == e.inserted;
        let c = COLOURS[i % COLOURS.len()];
        let width = if inserted { 3.0 } else { 1.5 };
        for seg in segments.iter().filter(|seg| !seg.is_empty()) {
            let _ = write!(
                s,
                r#"<polyline points="{}" fill="none" stroke="{c}" stroke-width="{width}"/>"#,
                seg.join(" ")
            );
        }
        // The legend sits in the middle band, where probabilities rarely are.
        let _ = write!(
            s,
            r#"<text x="{}" y="{}" font-size="10" fill="{c}" text-anchor="end">{}{}</text>"#,
            W - PAD - 4.0,
            H / 2.0 - 30.0 + 12.0 * i as f64,
            escape(label),
            if inserted { " (inserted)" } else { "" }
        );
    }
    s.push_str("</svg>\n");
    s
}

fn attention_heatmap(run: &RunResult, e: &ExampleEvent, map: &AttentionMap) -> String {
    let n = map.labels.len().max(1);
    let left = 190.0;
    let top = 72.0;
    let cell = (300.0 / n as f64).min(48.0);
    let w = (left + cell * n as f64 + 40.0).max(640.0);
    let h = top + cell * n as f64 + 30.0 + 14.0 * n as f64;
    let mut s = format!(
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w:.0}" height="{h:.0}" font-family="sans-serif"><rect width="100%" height="100%" fill="white"/><text x="10" y="18" font-size="13">{}</text><text x="10" y="34" font-size="10" fill="gray">{}</text><text x="10" y="48" font-size="11">row j attends over columns k (α_jk, eq. 6); DIA {} is where {} inserted</text>"#,
        escape(&format!(
            "{} attention at t = {:.1} s, {:.1} s before the insertion",
            e.predictor,
            map.time,
            e.event_time - map.time
        )),
        escape(&run.scene),
        map.labels
            .iter()
            .position(|l| *l == e.inserted)
            .map_or("–".into(), |k| k.to_string()),
        escape(&e.vehicle)
    );
    for (j, row) in map.alpha.iter().enumerate() {
        let y = top + cell * j as f64;
        let _ = write!(
            s,
            r#"<text x="{}" y="{:.1}" font-size="10" text-anchor="end">{j}</text>"#,
            left - 6.0,
            y + cell / 2.0 + 3.0
        );
        for (k, a) in row.iter().enumerate() {
            let x = left + cell * k as f64;
            // White (0) to dark blue (1).
            let shade = |full: f64| (255.0 - (255.0 - full) * a.clamp(0.0, 1.0)).round();
            let _ = write!(
                s,
                r##"<rect x="{x:.1}" y="{y:.1}" width="{cell:.1}" height="{cell:.1}" fill="rgb({},{},{})" stroke="#ccc"/><text x="{:.1}" y="{:.1}" font-size="9" text-anchor="middle" fill="{}">{a:.2}</text>"##,
                shade(33.0),
                shade(72.0),
                shade(140.0),
                x + cell / 2.0,
                y + cell / 2.0 + 3.0,
                if *a > 0.5 { "white" } else { "black" }
            );
        }
    }
    for (k, label) in map.labels.iter().enumerate() {
        let x = left + cell * k as f64 + cell / 2.0;
        let _ = write!(
            s,
            r#"<text x="{x:.1}" y="{:.1}" font-size="10" text-anchor="middle">{k}</text><text x="10" y="{:.1}" font-size="10">{k}: {}</text>"#,
            top - 6.0,
            top + cell * n as f64 + 20.0 + 14.0 * k as f64,
            escape(label)
        );
    }
    s.push_str("</svg>\n");
    s
}
