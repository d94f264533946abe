//! report.html: the report as one self-contained page (styles, script, data and plots
//! inline; it opens from disk with no network). The data is report.json plus, per scene
//! run, its metrics per predictor and its drill-down events (`crate::drill`); the plots
//! are report.md's SVGs, inline. `report.js` draws the tables, the headline heat map and
//! the drill-down from the data; nothing is computed there that the report does not
//! already hold, except sorting and filtering.

use std::collections::BTreeMap;

use serde::Serialize;

use super::aggregate::cell_sums;
use super::{PRIOR, Report};
use crate::drill::Drill;
use crate::metric::Metric;
use crate::metrics::RunResult;

const STYLE: &str = include_str!("report.css");
const SCRIPT: &str = include_str!("report.js");

/// The metrics the drill-down lists per run and predictor.
const RUN_METRICS: [Metric; 5] = [
    Metric::Accuracy,
    Metric::Top2Accuracy,
    Metric::NllClass,
    Metric::Brier,
    Metric::FlipRate,
];

/// One scene run as the page lists it.
#[derive(Serialize)]
struct PageRun<'a> {
    scene: &'a str,
    family: &'a str,
    regulation: &'a str,
    events: u64,
    frames: u64,
    collisions: u64,
    teleports: u64,
    /// Simulated second the run stopped on a deadlock.
    deadlock_at_s: Option<f64>,
    /// Per predictor: metric name → value over the run's interactive frames (`null`
    /// where undefined), the skill scores over the prior included.
    metrics: BTreeMap<&'a str, BTreeMap<&'static str, Option<f64>>>,
    drill: Option<&'a Drill>,
}

#[derive(Serialize)]
struct Page<'a> {
    report: &'a Report,
    predictors: &'a [String],
    runs: Vec<PageRun<'a>>,
}

/// The page for `report`, its test `runs` and its `plots` ((file name, SVG) pairs).
pub fn html(
    report: &Report,
    runs: &[RunResult],
    predictors: &[String],
    plots: &[(String, String)],
) -> String {
    let page = Page {
        report,
        predictors,
        runs: runs
            .iter()
            .filter(|r| !r.reference)
            .map(|r| page_run(r, predictors))
            .collect(),
    };
    let mut data = serde_json::to_value(&page).expect("a report serialises");
    round_floats(&mut data);
    let data = data.to_string();
    let mut out = String::with_capacity(data.len() + 64 * 1024);
    out.push_str("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n");
    out.push_str("<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n");
    out.push_str(&format!(
        "<title>diabench report: {}</title>\n",
        escape(&report.suite)
    ));
    out.push_str(&format!("<style>\n{STYLE}</style>\n</head>\n<body>\n"));
    out.push_str(&format!(
        "<header><h1>diabench report: <span id=\"suite\">{}</span></h1><p id=\"meta\"></p></header>\n",
        escape(&report.suite)
    ));
    out.push_str("<main id=\"app\"></main>\n");
    for (group, title) in PLOT_GROUPS {
        let chosen: Vec<&(String, String)> =
            plots.iter().filter(|(n, _)| n.starts_with(group)).collect();
        if chosen.is_empty() {
            continue;
        }
        out.push_str(&format!(
            "<template class=\"plots\" data-group=\"{group}\" data-title=\"{}\">",
            escape(title)
        ));
        for (name, svg) in chosen {
            out.push_str(&format!(
                "<figure data-name=\"{}\">{}<figcaption>{}</figcaption></figure>",
                escape(name),
                svg_body(svg),
                escape(name)
            ));
        }
        out.push_str("</template>\n");
    }
    out.push_str("<script type=\"application/json\" id=\"data\">");
    out.push_str(&script_safe(&data));
    out.push_str("</script>\n<script>\n");
    out.push_str(SCRIPT);
    out.push_str("</script>\n</body>\n</html>\n");
    out
}

/// The plot groups in page order: file-name prefix and section title.
const PLOT_GROUPS: [(&str, &str); 5] = [
    ("accuracy_vs_horizon_", "Accuracy by time to the event"),
    ("reliability_", "Reliability diagrams"),
    ("embedding_", "Domain shift: the sampled inputs"),
    ("probability_", "Examples: insertion probability over time"),
    ("attention_", "Examples: attention"),
];

fn page_run<'a>(run: &'a RunResult, predictors: &'a [String]) -> PageRun<'a> {
    let prior = cell_sums(run, PRIOR, "all", "all", Some(true));
    let has_prior = predictors.iter().any(|p| p == PRIOR) && prior.frames > 0;
    let metrics = predictors
        .iter()
        .map(|p| {
            let own = cell_sums(run, p, "all", "all", Some(true));
            let mut values: BTreeMap<&'static str, Option<f64>> = RUN_METRICS
                .iter()
                .map(|&m| (m.name(), finite(own.metric(m))))
                .collect();
            if has_prior {
                for m in Metric::SKILL {
                    values.insert(m.name(), finite(own.skill_over(&prior, m)));
                }
            }
            (p.as_str(), values)
        })
        .collect();
    PageRun {
        scene: &run.scene,
        family: &run.family,
        regulation: &run.regulation,
        events: run.events,
        frames: run.frames,
        collisions: run.collisions,
        teleports: run.teleports,
        deadlock_at_s: run.deadlock.as_ref().map(|d| d.at_s),
        metrics,
        drill: run.drill.as_ref(),
    }
}

/// Every non-integer number to [`PAGE_DECIMALS`] decimals: the page shows three, and
/// full precision (report.json keeps it) would double its size.
fn round_floats(v: &mut serde_json::Value) {
    match v {
        serde_json::Value::Number(n) if n.is_f64() => {
            let scale = 10f64.powi(PAGE_DECIMALS);
            if let Some(rounded) = n
                .as_f64()
                .map(|x| (x * scale).round() / scale + 0.0)
                .and_then(serde_json::Number::from_f64)
            {
                *n = rounded;
            }
        }
        serde_json::Value::Array(items) => items.iter_mut().for_each(round_floats),
        serde_json::Value::Object(fields) => fields.values_mut().for_each(round_floats),
        _ => {}
    }
}

/// Decimals of the numbers in the page's data.
const PAGE_DECIMALS: i32 = 4;

fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

/// The `<svg …>…</svg>` element of an SVG file (without an XML declaration, which
/// inline SVG must not carry).
fn svg_body(svg: &str) -> &str {
    svg.find("<svg").map_or(svg, |k| &svg[k..]).trim_end()
}

/// Text for HTML content and attribute values.
pub(crate) use plot::escape;

/// JSON that cannot end its `<script>` element: every `</` (only possible inside a
/// string) becomes `<\/`, which JSON reads back as the same text.
fn script_safe(json: &str) -> String {
    json.replace("</", "<\\/")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn script_data_cannot_close_its_element() {
        let json = serde_json::to_string(&"a</script><b>").expect("json");
        let safe = script_safe(&json);
        assert!(!safe.contains("</"), "{safe}");
        let back: String = serde_json::from_str(&safe).expect("still JSON");
        assert_eq!(back, "a</script><b>");
    }

    #[test]
    fn the_page_data_is_rounded_but_integers_and_text_are_kept() {
        let mut v =
            serde_json::json!({"a": 0.123456789, "b": [12, -0.00001, "0.123456"], "c": 1e-9});
        round_floats(&mut v);
        assert_eq!(
            v.to_string(),
            r#"{"a":0.1235,"b":[12,0.0,"0.123456"],"c":0.0}"#
        );
    }

    #[test]
    fn escape_covers_markup_and_quotes() {
        assert_eq!(
            escape(r#"<a href="x">&'"#),
            "&lt;a href=&quot;x&quot;&gt;&amp;&#39;"
        );
    }

    #[test]
    fn inline_svg_drops_the_xml_declaration() {
        assert_eq!(
            svg_body("<?xml version=\"1.0\"?>\n<svg x=\"1\"></svg>\n"),
            "<svg x=\"1\"></svg>"
        );
    }
}
