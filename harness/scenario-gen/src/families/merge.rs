//! Highway on-ramp merges (notes §1.4). The ramp's last segment runs parallel to the main
//! road, offset by the main road's width, so its lane lands on the outermost lane without
//! junction-shape warnings. Variants: an acceleration lane (merge by lane change), a
//! zipper at the lane drop, and a plain yield merge without acceleration lane.

use super::{Approach, Blueprint, Regulation};
use crate::GenError;
use crate::plain::{PlainConnection, PlainEdge, PlainNet, PlainNode};
use crate::sample::Sampler;
use crate::spec::{Range, Spec};
use crate::validate::StaticCheck;

const LANE_WIDTH: f64 = 3.2;
/// Length of the ramp's parallel last segment, m.
const PARALLEL_M: f64 = 120.0;

pub(super) fn build(
    spec: &Spec,
    regulation: Regulation,
    s: &mut Sampler,
) -> Result<Blueprint, GenError> {
    let g = &spec.geometry;
    let lanes = s.integer(
        "geometry.main_lanes",
        g.main_lanes,
        Range::Span([1.0, 2.0]),
        1.0,
        3.0,
    )?;
    let ramp_angle = s.real(
        "geometry.ramp_angle",
        g.ramp_angle,
        Range::Span([4.0, 12.0]),
        2.0,
        30.0,
    )?;
    let ramp_length = s.real(
        "geometry.ramp_length",
        g.ramp_length,
        Range::Span([100.0, 200.0]),
        50.0,
        500.0,
    )?;
    let accel_length = s.real(
        "geometry.accel_length",
        g.accel_length,
        Range::Span([120.0, 250.0]),
        60.0,
        600.0,
    )?;
    let leg_length = s.real(
        "geometry.leg_length",
        g.leg_length,
        Range::Span([250.0, 400.0]),
        100.0,
        2000.0,
    )?;
    let main_speed = s.real(
        "geometry.major_speed",
        g.major_speed,
        Range::Span([22.22, 30.56]),
        10.0,
        40.0,
    )?;
    let ramp_speed = s.real(
        "geometry.minor_speed",
        g.minor_speed,
        Range::Span([16.67, 22.22]),
        8.0,
        30.0,
    )?;
    // A yield merge has no acceleration lane: ramp drivers need real gaps in lane 0, so its
    // default demand is lower than the lane-change variants'.
    let merged = regulation == Regulation::Yield;
    let (main_default, ramp_default) = if merged {
        ([300.0, 600.0], [150.0, 300.0])
    } else {
        ([700.0, 1100.0], [250.0, 450.0])
    };
    let main_rate_per_lane = s.real(
        "demand.main_vph_per_lane",
        spec.demand.major_rate,
        Range::Span(main_default),
        0.0,
        2200.0,
    )?;
    let ramp_rate = s.real(
        "demand.ramp_vph",
        spec.demand.minor_rate,
        Range::Span(ramp_default),
        0.0,
        1500.0,
    )?;

    let y_off = f64::from(lanes) * LANE_WIDTH;
    let phi = ramp_angle.to_radians();
    let ramp_start = [
        -PARALLEL_M - ramp_length * phi.cos(),
        -y_off - ramp_length * phi.sin(),
    ];
    let end_x = if merged {
        leg_length
    } else {
        accel_length + leg_length
    };

    let node = |id: &str, x: f64, y: f64, kind: &'static str| PlainNode {
        id: id.into(),
        x,
        y,
        kind,
    };
    let mut plain = PlainNet::default();
    plain.nodes.extend([
        node("A", -leg_length, 0.0, "priority"),
        node("M", 0.0, 0.0, "priority"),
        node("D", end_x, 0.0, "priority"),
        node("R", ramp_start[0], ramp_start[1], "priority"),
    ]);
    let edge = |id: &str, from: &str, to: &str, priority, lanes, speed, shape| PlainEdge {
        id: id.into(),
        from: from.into(),
        to: to.into(),
        priority,
        lanes,
        speed,
        shape,
    };
    let ramp_shape = vec![ramp_start, [-PARALLEL_M, -y_off], [0.0, -y_off]];
    plain
        .edges
        .push(edge("main_in", "A", "M", 3, lanes, main_speed, Vec::new()));
    plain
        .edges
        .push(edge("ramp", "R", "M", 1, 1, ramp_speed, ramp_shape));
    let connect = |from: &str, to: &str, from_lane, to_lane| PlainConnection {
        from: from.into(),
        to: to.into(),
        from_lane,
        to_lane,
    };
    let (checks, conflict_junctions, lane_change_edges, capacity, through) = if merged {
        plain
            .edges
            .push(edge("main_out", "M", "D", 3, lanes, main_speed, Vec::new()));
        plain.connections.push(connect("ramp", "main_out", 0, 0));
        for k in 0..lanes {
            plain.connections.push(connect("main_in", "main_out", k, k));
        }
        let checks = vec![StaticCheck::LinkStates {
            node: "M".into(),
            from_edges: vec!["ramp".into()],
            allowed: "m".into(),
        }];
        (
            checks,
            vec!["M".to_owned()],
            Vec::new(),
            800.0 + 1400.0 * f64::from(lanes - 1),
            vec!["main_out"],
        )
    } else {
        let zipper = regulation == Regulation::Zipper;
        plain.nodes.push(node(
            "B",
            accel_length,
            0.0,
            if zipper { "zipper" } else { "priority" },
        ));
        plain.edges.push(edge(
            "accel",
            "M",
            "B",
            3,
            lanes + 1,
            main_speed,
            Vec::new(),
        ));
        plain
            .edges
            .push(edge("main_out", "B", "D", 3, lanes, main_speed, Vec::new()));
        plain.connections.push(connect("ramp", "accel", 0, 0));
        for k in 0..lanes {
            plain
                .connections
                .push(connect("main_in", "accel", k, k + 1));
            plain
                .connections
                .push(connect("accel", "main_out", k + 1, k));
        }
        if zipper {
            plain.connections.push(connect("accel", "main_out", 0, 0));
            let checks = vec![StaticCheck::SomeLink {
                node: "B".into(),
                state: 'Z',
            }];
            (
                checks,
                vec!["B".to_owned()],
                Vec::new(),
                1500.0 * f64::from(lanes),
                vec!["accel", "main_out"],
            )
        } else {
            let checks = vec![StaticCheck::AccelerationLane {
                edge: "accel".into(),
            }];
            (
                checks,
                Vec::new(),
                vec!["accel".to_owned()],
                1700.0 * f64::from(lanes),
                vec!["accel", "main_out"],
            )
        }
    };
    let route = |first: &str| -> Vec<String> {
        std::iter::once(first.to_owned())
            .chain(through.iter().map(|e| (*e).to_owned()))
            .collect()
    };
    let approaches = vec![
        Approach {
            name: "main".into(),
            rate_vph: main_rate_per_lane * f64::from(lanes),
            routes: vec![(route("main_in"), 1.0)],
        },
        Approach {
            name: "ramp".into(),
            rate_vph: ramp_rate,
            routes: vec![(route("ramp"), 1.0)],
        },
    ];
    Ok(Blueprint {
        plain,
        netconvert_args: Vec::new(),
        approaches,
        checks,
        conflict_junctions,
        lane_change_edges,
        capacity_vph: capacity,
    })
}
