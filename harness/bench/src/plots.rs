//! SVG plots of a report: accuracy against horizon per family, and reliability diagrams.

use std::fmt::Write;

use crate::metrics::HORIZON_BINS;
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
                    let v = row.metrics.get("accuracy")?.value;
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
