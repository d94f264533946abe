//! A plain Cartesian view of a frame, for measuring domain shift (issue: the paper's
//! t-SNE argument that Frenet, semantic features make domains look alike): per node, the
//! DIA's front and rear boundaries as positions and velocities relative to the ego in the
//! map's x, y — what a predictor without the semantic representation would read.

use scene::Map;

use crate::dia::{Boundary, Dia};
use crate::extractor::Frame;

/// The Cartesian row's columns.
pub const CARTESIAN_NAMES: [&str; 8] = [
    "dx_f", "dy_f", "dvx_f", "dvy_f", "dx_r", "dy_r", "dvx_r", "dvy_r",
];

/// A boundary's position and velocity in the map frame: the point at its s and lateral
/// offset on the DIA's path, moving along the path's heading there.
fn state(map: &Map, dia: &Dia, b: &Boundary) -> [f64; 4] {
    let line = &map.path(dia.key.path).line;
    let p = line.point_at(b.s, b.d_lat);
    let heading = line.heading_at(b.s);
    [p.x, p.y, b.v * heading.cos(), b.v * heading.sin()]
}

/// Per node of the frame, [`CARTESIAN_NAMES`] relative to the ego (whose front bumper is
/// the reference DIA's rear boundary); empty for a frame without nodes.
pub fn cartesian_rows(map: &Map, frame: &Frame) -> Vec<[f32; 8]> {
    let Some(reference) = frame.dias.first() else {
        return Vec::new();
    };
    let ego = state(map, reference, &reference.rear);
    frame
        .dias
        .iter()
        .map(|dia| {
            let (f, r) = (state(map, dia, &dia.front), state(map, dia, &dia.rear));
            let mut row = [0f32; 8];
            for k in 0..4 {
                row[k] = (f[k] - ego[k]) as f32;
                row[4 + k] = (r[k] - ego[k]) as f32;
            }
            row
        })
        .collect()
}
