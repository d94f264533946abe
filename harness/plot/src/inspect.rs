//! Reading back what an SVG of this crate draws, for tests of figures: its tick labels
//! per axis, its legends' boxes, and whether any data mark (a polyline, path or circle
//! outside a legend) runs through a legend.
//!
//! It reads the writer's own output ([`crate::Svg`]): elements with double-quoted
//! attributes, texts escaped, groups only as `<g class="…">`.

use crate::chart::{TICK_X, TICK_Y};
use crate::legend::{LEGEND_CLASS, text_width};

/// One element: its name, attributes, text (a `<text>`'s raw, still escaped character
/// data) and the groups around it, outermost first, as (number of the group in
/// document order, class).
#[derive(Debug, Clone, PartialEq)]
pub struct Element {
    pub name: String,
    pub attributes: Vec<(String, String)>,
    pub text: String,
    pub groups: Vec<(usize, String)>,
}

impl Element {
    pub fn attribute(&self, key: &str) -> Option<&str> {
        self.attributes
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }

    fn number(&self, key: &str) -> f64 {
        self.attribute(key)
            .and_then(|v| v.parse().ok())
            .unwrap_or(f64::NAN)
    }

    /// The number of the legend group around the element, if any.
    fn legend(&self) -> Option<usize> {
        self.groups
            .iter()
            .find(|(_, class)| class == LEGEND_CLASS)
            .map(|(n, _)| *n)
    }
}

/// Every element of `svg` in document order (closing tags and `<title>`s left out; a
/// `<text>`'s character data in its `text`).
pub fn elements(svg: &str) -> Vec<Element> {
    let mut out: Vec<Element> = Vec::new();
    let mut groups: Vec<(usize, String)> = Vec::new();
    let mut opened = 0;
    let mut rest = svg;
    while let Some(open) = rest.find('<') {
        rest = &rest[open + 1..];
        let Some(close) = rest.find('>') else { break };
        let tag = &rest[..close];
        rest = &rest[close + 1..];
        if let Some(name) = tag.strip_prefix('/') {
            if name.trim() == "g" {
                groups.pop();
            }
            continue;
        }
        let self_closing = tag.ends_with('/');
        let tag = tag.trim_end_matches('/');
        let (name, attrs) = tag.split_once(' ').unwrap_or((tag, ""));
        let attributes = parse_attributes(attrs);
        if name == "g" {
            let class = attributes
                .iter()
                .find(|(k, _)| k == "class")
                .map(|(_, v)| v.clone())
                .unwrap_or_default();
            if !self_closing {
                groups.push((opened, class));
                opened += 1;
            }
            continue;
        }
        if name == "title" {
            continue;
        }
        let text = if name == "text" && !self_closing {
            rest.find('<')
                .map(|end| rest[..end].to_owned())
                .unwrap_or_default()
        } else {
            String::new()
        };
        out.push(Element {
            name: name.to_owned(),
            attributes,
            text,
            groups: groups.clone(),
        });
    }
    out
}

fn parse_attributes(mut s: &str) -> Vec<(String, String)> {
    let mut out = Vec::new();
    while let Some(eq) = s.find("=\"") {
        let key = s[..eq].trim().to_owned();
        let after = &s[eq + 2..];
        let Some(end) = after.find('"') else { break };
        out.push((key, after[..end].to_owned()));
        s = &after[end + 1..];
    }
    out
}

/// A chart axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Axis {
    X,
    Y,
}

/// The tick labels of `axis`: (x, y, text) of each text of the axis's tick class.
pub fn tick_labels(svg: &str, axis: Axis) -> Vec<(f64, f64, String)> {
    let class = match axis {
        Axis::X => TICK_X,
        Axis::Y => TICK_Y,
    };
    elements(svg)
        .into_iter()
        .filter(|e| e.name == "text" && e.attribute("class") == Some(class))
        .map(|e| (e.number("x"), e.number("y"), e.text))
        .collect()
}

/// A box: `[left, top, right, bottom]`.
pub type Rect = [f64; 4];

/// The box of each legend: the union of what its group draws (rectangles, lines,
/// circles, and its texts at a conservative width for their length).
pub fn legend_boxes(svg: &str) -> Vec<Rect> {
    let mut boxes: Vec<(usize, Rect)> = Vec::new();
    for e in elements(svg) {
        let (Some(group), Some(b)) = (e.legend(), extent(&e)) else {
            continue;
        };
        match boxes.iter_mut().find(|(g, _)| *g == group) {
            Some((_, acc)) => {
                acc[0] = acc[0].min(b[0]);
                acc[1] = acc[1].min(b[1]);
                acc[2] = acc[2].max(b[2]);
                acc[3] = acc[3].max(b[3]);
            }
            None => boxes.push((group, b)),
        }
    }
    boxes.into_iter().map(|(_, b)| b).collect()
}

/// What an element covers, roughly (texts at [`text_width`]).
fn extent(e: &Element) -> Option<Rect> {
    let n = |k| e.number(k);
    let b = match e.name.as_str() {
        "rect" => [n("x"), n("y"), n("x") + n("width"), n("y") + n("height")],
        "line" => [
            n("x1").min(n("x2")),
            n("y1").min(n("y2")),
            n("x1").max(n("x2")),
            n("y1").max(n("y2")),
        ],
        "circle" => [
            n("cx") - n("r"),
            n("cy") - n("r"),
            n("cx") + n("r"),
            n("cy") + n("r"),
        ],
        "text" => {
            let size = e
                .attribute("font-size")
                .and_then(|v| v.parse().ok())
                .unwrap_or(10.0);
            let w = text_width(&e.text, size);
            let (x, y) = (n("x"), n("y"));
            let left = match e.attribute("text-anchor") {
                Some("middle") => x - w / 2.0,
                Some("end") => x - w,
                _ => x,
            };
            [left, y - size, left + w, y + 0.25 * size]
        }
        _ => return None,
    };
    b.iter().all(|v| v.is_finite()).then_some(b)
}

/// A segment's two ends.
pub type Segment = [(f64, f64); 2];
/// A circle's centre and radius.
pub type Circle = ((f64, f64), f64);

/// The data marks outside legends: each polyline's (and path's M/L) segments — a single
/// point as a zero-length segment — and each circle.
pub fn data_marks(svg: &str) -> (Vec<Segment>, Vec<Circle>) {
    let mut segments = Vec::new();
    let mut circles = Vec::new();
    for e in elements(svg).iter().filter(|e| e.legend().is_none()) {
        match e.name.as_str() {
            "polyline" | "path" => {
                let raw = e.attribute("points").or(e.attribute("d")).unwrap_or("");
                let numbers: Vec<f64> = raw
                    .split(|c: char| c == ',' || c.is_whitespace() || c.is_ascii_alphabetic())
                    .filter_map(|t| t.parse().ok())
                    .collect();
                let points: Vec<(f64, f64)> =
                    numbers.chunks_exact(2).map(|p| (p[0], p[1])).collect();
                match points.as_slice() {
                    [p] => segments.push([*p, *p]),
                    _ => segments.extend(points.windows(2).map(|w| [w[0], w[1]])),
                }
            }
            "circle" => circles.push(((e.number("cx"), e.number("cy")), e.number("r"))),
            _ => {}
        }
    }
    (segments, circles)
}

/// Whether segment `a`–`b` meets box `r` (Liang–Barsky clipping).
pub fn segment_meets(r: Rect, a: (f64, f64), b: (f64, f64)) -> bool {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [
        (-dx, a.0 - r[0]),
        (dx, r[2] - a.0),
        (-dy, a.1 - r[1]),
        (dy, r[3] - a.1),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return false;
            }
        } else {
            let t = q / p;
            if p < 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
            if t0 > t1 {
                return false;
            }
        }
    }
    true
}

/// Every data mark that meets a legend's box, described (empty: no legend covers data).
pub fn legend_overlaps(svg: &str) -> Vec<String> {
    let (segments, circles) = data_marks(svg);
    let mut out = Vec::new();
    for r in legend_boxes(svg) {
        for [a, b] in &segments {
            if segment_meets(r, *a, *b) {
                out.push(format!("segment {a:?}–{b:?} meets the legend {r:?}"));
            }
        }
        for (c, radius) in &circles {
            let nearest = (c.0.clamp(r[0], r[2]), c.1.clamp(r[1], r[3]));
            if (nearest.0 - c.0).hypot(nearest.1 - c.1) <= *radius {
                out.push(format!("circle at {c:?} meets the legend {r:?}"));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::legend::{Entry, Legend};
    use crate::{Chart, Labels, Stroke};

    const LABELS: Labels<'static> = Labels {
        title: "t",
        x: "x",
        y: "y",
    };

    fn legend() -> Legend {
        Legend::new(vec![
            Entry::line("first series", "#0072b2", 2.0),
            Entry::dot("second", "#d55e00"),
        ])
    }

    /// A line across the whole box: one legend inside the box meets it, one in the
    /// chart's legend column does not.
    #[test]
    fn a_legend_over_a_line_is_found_and_one_beside_the_box_is_not() {
        let chart = Chart::unit(300.0, 200.0, 40.0).with_legend(&legend());
        let across = [chart.at(0.0, 0.5), chart.at(1.0, 0.5)];
        let mut s = chart.svg(LABELS, 4);
        s.polyline(&across, Stroke::new("red", 1.0), None);
        let beside = chart.legend(&mut s, &legend());
        let svg = s.finish();
        assert_eq!(legend_overlaps(&svg), Vec::<String>::new(), "{svg}");
        let boxes = legend_boxes(&svg);
        assert_eq!(boxes.len(), 1);
        assert!(
            boxes[0][0] >= beside[0] - 0.1 && boxes[0][2] <= beside[2] + 0.1,
            "{boxes:?} {beside:?}"
        );
        assert!(beside[0] > chart.plot_box()[2], "right of the box");

        let mut s = chart.svg(LABELS, 4);
        s.polyline(&across, Stroke::new("red", 1.0), None);
        let (_, y) = chart.at(0.5, 0.55);
        legend().draw(&mut s, (chart.at(0.5, 0.0).0, y), 100.0);
        let svg = s.finish();
        assert_eq!(legend_overlaps(&svg).len(), 1, "{svg}");
        // Texts alone (no box) still make a legend's extent.
        let mut s = chart.svg(LABELS, 4);
        s.polyline(&across, Stroke::new("red", 1.0), None)
            .open_group(LEGEND_CLASS)
            .text(
                (across[1].0 - 5.0, across[1].1 + 3.0),
                "label",
                crate::TextStyle::new(10.0).anchor(crate::Anchor::End),
            )
            .close_group();
        assert_eq!(legend_overlaps(&s.finish()).len(), 1);
    }

    #[test]
    fn segments_meet_boxes_they_cross_without_a_point_inside() {
        let r = [10.0, 10.0, 20.0, 20.0];
        assert!(segment_meets(r, (0.0, 15.0), (30.0, 15.0)));
        assert!(segment_meets(r, (15.0, 15.0), (15.0, 15.0)));
        assert!(!segment_meets(r, (0.0, 0.0), (30.0, 5.0)));
        assert!(!segment_meets(r, (0.0, 25.0), (25.0, 50.0)));
    }

    #[test]
    fn tick_labels_are_read_per_axis() {
        let chart = Chart::unit(300.0, 200.0, 40.0);
        let svg = chart
            .frame(
                LABELS,
                &[(0.0, "a".into()), (1.0, "b".into())],
                &[(0.5, "0.5".into())],
            )
            .finish();
        let x: Vec<String> = tick_labels(&svg, Axis::X)
            .into_iter()
            .map(|t| t.2)
            .collect();
        assert_eq!(x, ["a", "b"]);
        assert_eq!(tick_labels(&svg, Axis::Y).len(), 1);
    }
}
