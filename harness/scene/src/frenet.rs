//! Frenet frames on reference-path polylines: (x, y) ⇄ (s, d).
//!
//! s is arc length in SUMO's lane-length units: SUMO places a vehicle at
//! shape(pos · geomLen / length) (notes §2.1), so each lane's segments advance s by their
//! geometric length times `length / geomLen`. Gaps between consecutive lane shapes add
//! geometry but no s, as SUMO vehicles do not travel them. d is the signed lateral
//! offset, positive to the left of the direction of travel.

use serde::Serialize;

use crate::math::{Point, Real, Vector, cross};

/// A projected location on a line.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FrenetPoint {
    pub s: Real,
    pub d: Real,
    /// Index of the segment the point projects onto.
    pub segment: usize,
}

/// A polyline with s at every vertex.
#[derive(Debug, Clone, PartialEq)]
pub struct FrenetLine {
    points: Vec<Point>,
    /// s at each vertex (non-decreasing).
    s: Vec<Real>,
}

impl FrenetLine {
    /// A line from pieces: each piece's points and its s-per-metre scale
    /// (SUMO length / geometric length). Consecutive duplicate points are merged.
    pub fn from_pieces<'a>(pieces: impl IntoIterator<Item = (&'a [Point], Real)>) -> Self {
        let mut points: Vec<Point> = Vec::new();
        let mut s: Vec<Real> = Vec::new();
        for (piece, scale) in pieces {
            for (k, p) in piece.iter().enumerate() {
                let Some(last) = points.last().copied() else {
                    points.push(*p);
                    s.push(0.0);
                    continue;
                };
                let step = (p - last).norm();
                if step < 1e-9 {
                    continue;
                }
                // The first point of a piece joins it to the previous one: no s there.
                let ds = if k == 0 { 0.0 } else { step * scale };
                let s_last = s.last().copied().unwrap_or(0.0);
                points.push(*p);
                s.push(s_last + ds);
            }
        }
        Self { points, s }
    }

    /// A plain polyline whose s is its geometric length.
    pub fn from_points(points: &[Point]) -> Self {
        Self::from_pieces([(points, 1.0)])
    }

    pub fn points(&self) -> &[Point] {
        &self.points
    }

    /// s at each vertex.
    pub fn vertex_s(&self) -> &[Real] {
        &self.s
    }

    pub fn length(&self) -> Real {
        self.s.last().copied().unwrap_or(0.0)
    }

    fn segment_count(&self) -> usize {
        self.points.len().saturating_sub(1)
    }

    /// Projects onto the nearest point of the line (clamped to its ends).
    pub fn project(&self, p: Point) -> FrenetPoint {
        self.project_within(p, 0, self.segment_count())
    }

    /// Projects considering only segments `[first, end)`; with a previous result as a
    /// hint this keeps tracking cheap and stops a vehicle jumping between parallel parts.
    pub fn project_within(&self, p: Point, first: usize, end: usize) -> FrenetPoint {
        let end = end.min(self.segment_count());
        let mut best = FrenetPoint {
            s: 0.0,
            d: 0.0,
            segment: 0,
        };
        let mut best_dist2 = Real::INFINITY;
        if end == 0 {
            let d = self.points.first().map_or(0.0, |q| (p - q).norm());
            return FrenetPoint {
                s: 0.0,
                d,
                segment: 0,
            };
        }
        for k in first.min(end - 1)..end {
            let (a, b) = (self.points[k], self.points[k + 1]);
            let ab: Vector = b - a;
            let ap: Vector = p - a;
            let t = (ap.dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
            let q = a + ab * t;
            let dist2 = (p - q).norm_squared();
            if dist2 < best_dist2 {
                best_dist2 = dist2;
                let side = if cross(&ab, &ap) >= 0.0 { 1.0 } else { -1.0 };
                best = FrenetPoint {
                    s: self.s[k] + t * (self.s[k + 1] - self.s[k]),
                    d: side * dist2.sqrt(),
                    segment: k,
                };
            }
        }
        best
    }

    /// The segment that holds s (the last one with s_k ≤ s, skipping zero-s joins).
    fn segment_at(&self, s: Real) -> usize {
        let n = self.segment_count();
        if n == 0 {
            return 0;
        }
        let k = self
            .s
            .partition_point(|&sk| sk <= s)
            .saturating_sub(1)
            .min(n - 1);
        // A join segment has no s: prefer the real segment that follows it.
        if self.s[k + 1] - self.s[k] <= 0.0 && k + 1 < n {
            k + 1
        } else {
            k
        }
    }

    /// The point at (s, d); s is clamped to the line.
    pub fn point_at(&self, s: Real, d: Real) -> Point {
        let Some(&first) = self.points.first() else {
            return Point::origin();
        };
        if self.points.len() == 1
            || !(self.length() >= 0.0 && self.length().is_finite())
            || s.is_nan()
        {
            return first;
        }
        let s = s.clamp(0.0, self.length());
        let k = self.segment_at(s);
        let (a, b) = (self.points[k], self.points[k + 1]);
        let span = self.s[k + 1] - self.s[k];
        let t = if span > 0.0 {
            ((s - self.s[k]) / span).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let dir = (b - a).normalize();
        a + (b - a) * t + Vector::new(-dir.y, dir.x) * d
    }

    /// Heading of the line at s, radians (0 = east, counter-clockwise).
    pub fn heading_at(&self, s: Real) -> Real {
        if self.points.len() < 2 {
            return 0.0;
        }
        let k = self.segment_at(s.clamp(0.0, self.length()));
        let v = self.points[k + 1] - self.points[k];
        v.y.atan2(v.x)
    }
}

/// Every proper crossing of two polylines: (geometric offset along `a`, along `b`, point),
/// ordered by the offset along `a` (as SUMO's `PositionVector::intersectsAtLengths2D`).
pub fn polyline_intersections(a: &[Point], b: &[Point]) -> Vec<(Real, Real, Point)> {
    let offsets = |pts: &[Point]| -> Vec<Real> {
        let mut acc = vec![0.0];
        for w in pts.windows(2) {
            let last = acc.last().copied().unwrap_or(0.0);
            acc.push(last + (w[1] - w[0]).norm());
        }
        acc
    };
    let (oa, ob) = (offsets(a), offsets(b));
    let mut found = Vec::new();
    for i in 0..a.len().saturating_sub(1) {
        for j in 0..b.len().saturating_sub(1) {
            if let Some((t, u)) = segment_intersection(a[i], a[i + 1], b[j], b[j + 1]) {
                let p = a[i] + (a[i + 1] - a[i]) * t;
                found.push((
                    oa[i] + t * (oa[i + 1] - oa[i]),
                    ob[j] + u * (ob[j + 1] - ob[j]),
                    p,
                ));
            }
        }
    }
    found.sort_by(|x, y| x.0.total_cmp(&y.0));
    found
}

/// Heading (radians) of a polyline at a geometric offset along it.
pub fn heading_at_offset(pts: &[Point], offset: Real) -> Real {
    let mut acc = 0.0;
    for w in pts.windows(2) {
        let len = (w[1] - w[0]).norm();
        if acc + len >= offset && len > 0.0 {
            return (w[1].y - w[0].y).atan2(w[1].x - w[0].x);
        }
        acc += len;
    }
    match pts {
        [.., a, b] => (b.y - a.y).atan2(b.x - a.x),
        _ => 0.0,
    }
}

/// Parameters (t on ab, u on cd) of a proper intersection of two segments.
fn segment_intersection(a: Point, b: Point, c: Point, d: Point) -> Option<(Real, Real)> {
    let r = b - a;
    let q = d - c;
    let denom = cross(&r, &q);
    if denom.abs() < 1e-12 {
        return None; // parallel or collinear: not a crossing
    }
    let ac = c - a;
    let t = cross(&ac, &q) / denom;
    let u = cross(&ac, &r) / denom;
    ((0.0..=1.0).contains(&t) && (0.0..=1.0).contains(&u)).then_some((t, u))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::point;
    use proptest::prelude::*;

    fn s_curve() -> FrenetLine {
        let pts: Vec<Point> = (0..=40)
            .map(|i| {
                let x = f64::from(i) * 2.5;
                point(x, 10.0 * (x / 15.0).sin())
            })
            .collect();
        FrenetLine::from_points(&pts)
    }

    #[test]
    fn straight_line_projection_has_known_answers() {
        let line = FrenetLine::from_points(&[point(0.0, 0.0), point(10.0, 0.0)]);
        let f = line.project(point(3.0, 2.0));
        assert!((f.s - 3.0).abs() < 1e-12 && (f.d - 2.0).abs() < 1e-12);
        let f = line.project(point(4.0, -1.5));
        assert!((f.d + 1.5).abs() < 1e-12, "right of travel is negative");
        let f = line.project(point(-5.0, 0.0));
        assert!(f.s.abs() < 1e-12, "clamped at the start");
        assert!((line.heading_at(5.0)).abs() < 1e-12);
    }

    #[test]
    fn sumo_lane_length_scaling_sets_s() {
        // Geometric length 10, SUMO length 12: s runs 0..12 over the piece.
        let pts = [point(0.0, 0.0), point(10.0, 0.0)];
        let next = [point(10.0, 0.0), point(10.0, 5.0)];
        let line = FrenetLine::from_pieces([(&pts[..], 1.2), (&next[..], 1.0)]);
        assert!((line.length() - 17.0).abs() < 1e-12);
        assert!((line.project(point(5.0, 0.0)).s - 6.0).abs() < 1e-12);
        let p = line.point_at(14.0, 0.0);
        assert!((p.x - 10.0).abs() < 1e-12 && (p.y - 2.0).abs() < 1e-12);
    }

    #[test]
    fn a_gap_between_lanes_adds_no_s() {
        let a = [point(0.0, 0.0), point(10.0, 0.0)];
        let b = [point(10.5, 0.0), point(20.5, 0.0)];
        let line = FrenetLine::from_pieces([(&a[..], 1.0), (&b[..], 1.0)]);
        assert!((line.length() - 20.0).abs() < 1e-12);
        let p = line.point_at(15.0, 0.0);
        assert!((p.x - 15.5).abs() < 1e-9, "{p}");
    }

    #[test]
    fn s_curve_headings_follow_the_curve() {
        let line = s_curve();
        // At x≈0 the slope is 10/15: heading atan(2/3) within the first segment's chord.
        assert!((line.heading_at(0.1) - (2.0f64 / 3.0).atan()).abs() < 0.05);
        let mid = line.project(point(15.0 * std::f64::consts::FRAC_PI_2, 10.0));
        assert!(line.heading_at(mid.s).abs() < 0.1, "flat at the crest");
    }

    #[test]
    fn crossings_of_two_polylines() {
        let a = [point(-10.0, 0.0), point(10.0, 0.0)];
        let b = [point(2.0, -5.0), point(2.0, 5.0)];
        let found = polyline_intersections(&a, &b);
        assert_eq!(found.len(), 1);
        let (ga, gb, p) = found[0];
        assert!((ga - 12.0).abs() < 1e-12 && (gb - 5.0).abs() < 1e-12);
        assert!((p.x - 2.0).abs() < 1e-12 && p.y.abs() < 1e-12);
        assert!(polyline_intersections(&a, &[point(-10.0, 1.0), point(10.0, 1.0)]).is_empty());
        // A zig-zag crosses twice; results come ordered along `a`.
        let zig = [point(-5.0, -1.0), point(0.0, 1.0), point(5.0, -1.0)];
        let twice = polyline_intersections(&a, &zig);
        assert_eq!(twice.len(), 2);
        assert!(twice[0].0 < twice[1].0);
        assert!((heading_at_offset(&zig, 1.0) - (2.0f64 / 5.0).atan()).abs() < 1e-12);
    }

    proptest! {
        #[test]
        fn inverse_of_project_round_trips(
            offsets in prop::collection::vec((-3.0f64..3.0, 0.5f64..6.0), 2..30),
            t in 0.0f64..1.0,
            d in -1.0f64..1.0,
        ) {
            // A random polyline with bounded turning (so offsets stay unambiguous).
            let mut pts = vec![point(0.0, 0.0)];
            let mut heading: f64 = 0.0;
            for (turn, step) in &offsets {
                heading += turn * 0.1;
                let last = pts[pts.len() - 1];
                pts.push(point(last.x + step * heading.cos(), last.y + step * heading.sin()));
            }
            let line = FrenetLine::from_points(&pts);
            let s = t * line.length();
            let p = line.point_at(s, d);
            let f = line.project(p);
            let back = line.point_at(f.s, f.d);
            prop_assert!((back - p).norm() < 1e-6, "{p} -> {f:?} -> {back}");
        }

        #[test]
        fn s_is_monotone(offsets in prop::collection::vec((-3.0f64..3.0, 0.0f64..6.0), 1..30), scale in 0.5f64..2.0) {
            let mut pts = vec![point(0.0, 0.0)];
            for (dy, dx) in &offsets {
                let last = pts[pts.len() - 1];
                pts.push(point(last.x + dx, last.y + dy));
            }
            let line = FrenetLine::from_pieces([(&pts[..], scale)]);
            prop_assert!(line.vertex_s().windows(2).all(|w| w[0] <= w[1]));
        }
    }
}
