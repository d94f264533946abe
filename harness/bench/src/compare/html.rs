//! compare.html: the comparison as one self-contained page — inline CSS and a few
//! lines of script (click a column head to sort, type to filter a table), no network,
//! no library. Every text is escaped.

use std::fmt::Write;

use super::{
    Change, Compared, Difference, LEADERBOARD_METRICS, Pairwise, headline, num, signed, skill,
    skill_title, with_ci,
};
use crate::metric::Metric;

const STYLE: &str = "
body { font: 14px/1.45 system-ui, -apple-system, 'Segoe UI', sans-serif; margin: 1.5em auto; max-width: 1400px; padding: 0 1em; color: #222; }
h1 { font-size: 1.5em; } h2 { font-size: 1.2em; margin-top: 1.8em; } h3 { font-size: 1.05em; }
table { border-collapse: collapse; margin: 0.5em 0 1em; }
th, td { border: 1px solid #ccc; padding: 3px 8px; text-align: left; vertical-align: top; }
th { background: #f2f2f2; }
table.sortable th { cursor: pointer; user-select: none; }
table.sortable th[data-dir='asc']::after { content: ' \\25B2'; }
table.sortable th[data-dir='desc']::after { content: ' \\25BC'; }
td.num { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
td.better { background: #dcefdc; } td.worse { background: #f6d5d5; }
td.within, td.moved, td.no_interval { color: #555; }
.bad { background: #f6d5d5; padding: 0.6em 1em; border-left: 4px solid #b33; }
.ok { background: #dcefdc; padding: 0.6em 1em; border-left: 4px solid #383; }
input.filter { margin: 0.3em 0; padding: 3px 6px; width: 24em; }
code { background: #f2f2f2; padding: 0 3px; }
";

/// Sorting by a column (numbers by `data-v`, else the text) and filtering by a row's text.
const SCRIPT: &str = "
document.querySelectorAll('table.sortable').forEach(function (table) {
  table.querySelectorAll('th').forEach(function (th, col) {
    th.addEventListener('click', function () {
      var desc = th.getAttribute('data-dir') === 'asc';
      table.querySelectorAll('th').forEach(function (h) { h.removeAttribute('data-dir'); });
      th.setAttribute('data-dir', desc ? 'desc' : 'asc');
      var body = table.tBodies[0];
      var rows = Array.prototype.slice.call(body.rows);
      var key = function (row) {
        var c = row.cells[col];
        var v = c.getAttribute('data-v');
        return v === null ? c.textContent : parseFloat(v);
      };
      rows.sort(function (a, b) {
        var x = key(a), y = key(b), r;
        if (typeof x === 'number' && typeof y === 'number') { r = x - y; }
        else { r = String(x).localeCompare(String(y)); }
        return desc ? -r : r;
      });
      rows.forEach(function (row) { body.appendChild(row); });
    });
  });
});
document.querySelectorAll('input.filter').forEach(function (input) {
  input.addEventListener('input', function () {
    var table = document.getElementById(input.getAttribute('data-table'));
    var words = input.value.toLowerCase().split(/\\s+/).filter(Boolean);
    Array.prototype.forEach.call(table.tBodies[0].rows, function (row) {
      var text = row.textContent.toLowerCase();
      row.style.display = words.every(function (w) { return text.indexOf(w) >= 0; }) ? '' : 'none';
    });
  });
});
";

/// Text for HTML (one escape for every page the crate writes).
pub(super) use crate::report::escape;

/// One table cell: its text, the number it sorts by, its class.
struct Td {
    text: String,
    sort: Option<f64>,
    class: Option<&'static str>,
}

fn td(text: impl Into<String>) -> Td {
    Td {
        text: text.into(),
        sort: None,
        class: None,
    }
}

fn td_num(text: impl Into<String>, sort: Option<f64>) -> Td {
    Td {
        text: text.into(),
        sort: sort.filter(|v| v.is_finite()),
        class: Some("num"),
    }
}

/// A sortable table with a filter box above it when it has more than a few rows.
fn table(out: &mut String, id: &str, heads: &[&str], rows: &[Vec<Td>]) {
    if rows.len() > 8 {
        let _ = writeln!(
            out,
            "<input class=\"filter\" data-table=\"{id}\" placeholder=\"filter rows (words, all must match)\">"
        );
    }
    let _ = writeln!(out, "<table class=\"sortable\" id=\"{id}\"><thead><tr>");
    for h in heads {
        let _ = write!(out, "<th>{}</th>", escape(h));
    }
    let _ = writeln!(out, "</tr></thead><tbody>");
    for row in rows {
        out.push_str("<tr>");
        for c in row {
            out.push_str("<td");
            if let Some(class) = c.class {
                let _ = write!(out, " class=\"{class}\"");
            }
            if let Some(v) = c.sort {
                let _ = write!(out, " data-v=\"{v}\"");
            }
            let _ = write!(out, ">{}</td>", escape(&c.text));
        }
        out.push_str("</tr>\n");
    }
    let _ = writeln!(out, "</tbody></table>");
}

fn change_td(d: &Difference) -> Td {
    let class = match d.change {
        Change::Better => "better",
        Change::Worse => "worse",
        Change::Within => "within",
        Change::Moved => "moved",
        Change::NoInterval => "no_interval",
    };
    let text = match (&d.no_interval, d.change) {
        (Some(why), Change::NoInterval) => format!("no interval: {why}"),
        (_, c) => c.word().to_owned(),
    };
    Td {
        text,
        sort: None,
        class: Some(class),
    }
}

fn difference_rows<'a>(differences: impl Iterator<Item = &'a Difference>) -> Vec<Vec<Td>> {
    differences
        .map(|d| {
            vec![
                td(d.predictor.as_str()),
                td(d.family.as_str()),
                td(d.regulation.as_str()),
                td(d.horizon.as_str()),
                td(d.metric.as_str()),
                td_num(num(d.a), d.a),
                td_num(num(d.b), d.b),
                td_num(with_ci(d), d.difference),
                change_td(d),
            ]
        })
        .collect()
}

const DIFFERENCE_HEADS: [&str; 9] = [
    "predictor",
    "family",
    "regulation",
    "horizon",
    "metric",
    "A",
    "B",
    "B − A [95 %]",
    "change",
];

fn pairwise_html(out: &mut String, p: &Pairwise) {
    let _ = writeln!(
        out,
        "<h2>Summary</h2>\n<p>{}</p>",
        escape(&headline(p)).replace("**", "")
    );
    for (change, title, id) in [
        (Change::Better, "Better in B", "better"),
        (Change::Worse, "Worse in B", "worse"),
    ] {
        let rows = difference_rows(p.differences.iter().filter(|d| d.change == change));
        if rows.is_empty() {
            continue;
        }
        let _ = writeln!(out, "<h3>{title} ({})</h3>", rows.len());
        table(out, id, &DIFFERENCE_HEADS, &rows);
    }
    if !p.unpaired_rows.is_empty() {
        let _ = writeln!(
            out,
            "<h3>Rows without a paired interval ({})</h3>",
            p.unpaired_rows.len()
        );
        let rows: Vec<Vec<Td>> = p
            .unpaired_rows
            .iter()
            .map(|u| vec![td(u.row.as_str()), td(u.why.as_str())])
            .collect();
        table(out, "unpaired", &["row", "why its runs do not pair"], &rows);
    }
    if !p.differences.is_empty() {
        let _ = writeln!(out, "<h2>Every changed cell ({})</h2>", p.differences.len());
        table(
            out,
            "changed",
            &DIFFERENCE_HEADS,
            &difference_rows(p.differences.iter()),
        );
    }
    for (rows, side) in [(&p.only_in_a, "A"), (&p.only_in_b, "B")] {
        if rows.is_empty() {
            continue;
        }
        let _ = writeln!(
            out,
            "<h3>Rows only in {side} ({}; not compared)</h3>",
            rows.len()
        );
        let rows: Vec<Vec<Td>> = rows.iter().map(|r| vec![td(r.as_str())]).collect();
        table(out, &format!("only-{side}"), &["row"], &rows);
    }
}

fn leaderboard_html(out: &mut String, c: &Compared) {
    let _ = writeln!(
        out,
        "<h2>Leaderboards: skill over the prior</h2>\n<p>Each report's own value over its rows of all regulations and horizons, with its paired interval (both predictors on the same resampled runs); 0 is the prior's level, higher is better. Predictors are ranked by the mean over the reports that have them.</p>"
    );
    let mut heads: Vec<&str> = vec!["family", "rank", "predictor"];
    heads.extend(c.reports.iter().map(|r| r.label.as_str()));
    heads.push("mean");
    for metric in LEADERBOARD_METRICS.map(Metric::name) {
        let rows: Vec<Vec<Td>> = c
            .leaderboards
            .iter()
            .filter(|b| b.metric == metric)
            .flat_map(|b| {
                b.standings.iter().enumerate().map(move |(rank, s)| {
                    let mut row = vec![
                        td(b.family.as_str()),
                        td_num((rank + 1).to_string(), Some(rank as f64 + 1.0)),
                        td(s.predictor.as_str()),
                    ];
                    row.extend(
                        s.values
                            .iter()
                            .map(|v| td_num(skill(v.as_ref()), v.as_ref().map(|v| v.value))),
                    );
                    row.push(td_num(s.mean.map_or("—".into(), signed), s.mean));
                    row
                })
            })
            .collect();
        if rows.is_empty() {
            continue;
        }
        let _ = writeln!(
            out,
            "<h3>{}</h3>",
            escape(&skill_title(metric).replace('`', ""))
        );
        table(out, &format!("leaderboard-{metric}"), &heads, &rows);
    }
}

/// The page.
pub(super) fn page(c: &Compared) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n<title>diabench compare</title>\n<style>{STYLE}</style>\n</head>\n<body>\n<h1>diabench compare</h1>"
    );
    let rows: Vec<Vec<Td>> = c
        .reports
        .iter()
        .map(|r| {
            vec![
                td(r.label.as_str()),
                td(r.path.as_str()),
                td(r.suite.as_str()),
                td_num(r.seed.to_string(), Some(r.seed as f64)),
                td_num(
                    r.runs.map_or("no runs/".into(), |n| n.to_string()),
                    r.runs.map(|n| n as f64),
                ),
            ]
        })
        .collect();
    table(
        &mut out,
        "reports",
        &["", "report", "suite", "seed", "runs"],
        &rows,
    );
    if c.comparable {
        let _ = writeln!(
            out,
            "<p class=\"ok\">Comparable: the same suite, seed, extraction settings and <code>--end</code>.</p>"
        );
    } else {
        let _ = writeln!(
            out,
            "<div class=\"bad\"><p><strong>Not comparable</strong>: the reports come from different runs, so their rows do not pair and nothing is compared:</p><ul>"
        );
        for d in &c.not_comparable {
            let _ = writeln!(out, "<li>{}</li>", escape(d));
        }
        let _ = writeln!(out, "</ul></div>");
    }
    if !c.also_different.is_empty() {
        let _ = writeln!(out, "<p>Also different:</p><ul>");
        for d in &c.also_different {
            let _ = writeln!(out, "<li>{}</li>", escape(d));
        }
        let _ = writeln!(out, "</ul>");
    }
    if let Some(p) = &c.pairwise {
        pairwise_html(&mut out, p);
    }
    if !c.leaderboards.is_empty() {
        leaderboard_html(&mut out, c);
    }
    let _ = writeln!(out, "<script>{SCRIPT}</script>\n</body>\n</html>");
    out
}
