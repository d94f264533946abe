//! SVG pictures of a map (like the paper's Fig. ref_path): lanes in grey, every reference
//! path as a thin coloured line, reference points as labelled dots. Pure: returns text.

use plot::{Stroke, Svg, TextStyle};

use crate::map::{Map, PointKind};
use crate::math::Point;

/// Extra layers drawn over the map (used by frame pictures).
#[derive(Debug, Clone, Default)]
pub struct Overlay {
    /// (polyline, colour, width in m, opacity).
    pub lines: Vec<(Vec<Point>, String, f64, f64)>,
    /// (centre, radius in m, colour, label).
    pub dots: Vec<(Point, f64, String, String)>,
}

fn kind_colour(kind: PointKind) -> &'static str {
    match kind {
        PointKind::Crossing => "#d62728",
        PointKind::Merge => "#1f77b4",
        PointKind::Diverge => "#17becf",
        PointKind::StopLine => "#8c564b",
        PointKind::TrafficLight => "#2ca02c",
        PointKind::Yield => "#ff7f0e",
        PointKind::AllwayStop => "#9467bd",
        PointKind::VirtualStopLine => "#bcbd22",
    }
}

const PALETTE: [&str; 8] = [
    "#4e79a7", "#f28e2b", "#e15759", "#76b7b2", "#59a14f", "#edc948", "#b07aa1", "#ff9da7",
];

/// Renders the map, zoomed to the junction areas (paths' extents).
pub fn map_svg(map: &Map, overlay: &Overlay) -> String {
    // Frame the junctions (reference points) with some road around them; fall back to
    // the whole network when there are none.
    let around = 40.0;
    let mut all: Vec<Point> = map
        .points
        .iter()
        .flat_map(|p| {
            [
                crate::math::point(p.x - around, p.y - around),
                crate::math::point(p.x + around, p.y + around),
            ]
        })
        .collect();
    if all.is_empty() {
        all = map
            .lanes
            .values()
            .flat_map(|l| l.shape.iter().copied())
            .collect();
    }
    all.extend(overlay.dots.iter().map(|d| d.0));
    let (mut x0, mut y0, mut x1, mut y1) = (
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    );
    for p in &all {
        x0 = x0.min(p.x);
        y0 = y0.min(p.y);
        x1 = x1.max(p.x);
        y1 = y1.max(p.y);
    }
    if !x0.is_finite() {
        (x0, y0, x1, y1) = (0.0, 0.0, 1.0, 1.0);
    }
    let margin = 10.0;
    let (w, h) = (x1 - x0 + 2.0 * margin, y1 - y0 + 2.0 * margin);
    let scale = 1000.0 / w.max(h);
    // SVG's y grows downwards; SUMO's grows upwards.
    let tx = |p: &Point| ((p.x - x0 + margin) * scale, (y1 - p.y + margin) * scale);
    let poly = |pts: &[Point]| pts.iter().map(tx).collect::<Vec<_>>();

    let mut out = Svg::new(w * scale, h * scale);
    let mut lanes: Vec<_> = map.lanes.values().collect();
    lanes.sort_by(|a, b| a.id.cmp(&b.id));
    for lane in lanes {
        out.polyline(
            &poly(&lane.shape),
            Stroke::new("#cccccc", lane.width * scale).round_caps(),
            None,
        );
    }
    for (i, path) in map.paths.iter().enumerate() {
        out.polyline(
            &poly(path.line.points()),
            Stroke::new(PALETTE[i % PALETTE.len()], (0.25 * scale).max(0.6)).opacity(0.8),
            Some(&format!(
                "path {} ({} link {})",
                path.id.0, path.junction, path.link_index
            )),
        );
    }
    for (pts, colour, width, opacity) in &overlay.lines {
        out.polyline(
            &poly(pts),
            Stroke::new(colour, width * scale).opacity(*opacity),
            None,
        );
    }
    for point in &map.points {
        out.circle(
            tx(&crate::math::point(point.x, point.y)),
            (0.6 * scale).max(2.0),
            kind_colour(point.kind),
            Some(&format!(
                "{:?} {} ({} paths)",
                point.kind,
                point.id.0,
                point.paths.len()
            )),
        );
    }
    for (centre, radius, colour, label) in &overlay.dots {
        let (x, y) = tx(centre);
        out.circle((x, y), radius * scale, colour, None).text(
            (x + radius * scale + 2.0, y),
            label,
            TextStyle::new((2.0 * scale).max(9.0).round()),
        );
    }
    // Legend.
    let kinds = [
        PointKind::Crossing,
        PointKind::Merge,
        PointKind::Diverge,
        PointKind::StopLine,
        PointKind::TrafficLight,
        PointKind::Yield,
        PointKind::AllwayStop,
        PointKind::VirtualStopLine,
    ];
    for (i, kind) in kinds.iter().enumerate() {
        let y = 20.0 + 18.0 * i as f64;
        out.circle((15.0, y), 5.0, kind_colour(*kind), None).text(
            (25.0, y + 4.0),
            &format!("{kind:?}"),
            TextStyle::new(13.0),
        );
    }
    out.finish()
}
