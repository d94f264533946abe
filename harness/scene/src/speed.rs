//! What the map costs (`diabench bench-map`): Frenet projection per call on synthetic
//! lines, and a map build. Pure timing: the caller reads the network.

use std::hint::black_box;
use std::time::Instant;

use crate::math::point;
use crate::{FrenetLine, Map, MapConfig};

/// Nanoseconds per projection on a line of `points` points.
#[derive(Debug, Clone, Copy)]
pub struct Projection {
    pub points: usize,
    /// `FrenetLine::project`, over all segments.
    pub full_ns: f64,
    /// `FrenetLine::project_within` a 4-segment window, as tracking a vehicle does.
    pub tracked_ns: f64,
}

/// Times `calls` projections each way on a gentle S-curve of `points` points (every
/// segment is a plausible nearest one for some query), over 1,024 fixed queries.
pub fn projection(points: usize, calls: u32) -> Projection {
    let pts: Vec<_> = (0..points)
        .map(|i| {
            let x = i as f64 * 2.0;
            point(x, 8.0 * (x / 20.0).sin())
        })
        .collect();
    let line = FrenetLine::from_points(&pts);
    let queries: Vec<_> = (0..1024)
        .map(|i| {
            let x = (i as f64 * 7.31) % (points as f64 * 2.0);
            point(x, 8.0 * (x / 20.0).sin() + ((i % 7) as f64 - 3.0))
        })
        .collect();
    let full_ns = time_ns(calls, |i| {
        black_box(line.project(queries[i % queries.len()])).s
    });
    let tracked_ns = time_ns(calls, |i| {
        let q = queries[i % queries.len()];
        let seg = ((q.x / 2.0) as usize).saturating_sub(2);
        black_box(line.project_within(q, seg, seg + 4)).s
    });
    Projection {
        points,
        full_ns,
        tracked_ns,
    }
}

/// The map of `net` with the default settings, and the milliseconds building it took.
pub fn map_build(net: &sumo_net::Net) -> (Map, f64) {
    let started = Instant::now();
    let map = Map::build(net, MapConfig::default());
    (map, started.elapsed().as_secs_f64() * 1e3)
}

fn time_ns(calls: u32, mut f: impl FnMut(usize) -> f64) -> f64 {
    let mut sink = 0.0;
    let t = Instant::now();
    for i in 0..calls as usize {
        sink += f(i);
    }
    black_box(sink);
    t.elapsed().as_nanos() as f64 / f64::from(calls.max(1))
}
