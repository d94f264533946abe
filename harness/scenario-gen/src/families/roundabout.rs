//! Roundabouts of 3–8 legs (notes §1.3): ring nodes at radius R, ring edges
//! counter-clockwise with arc shapes, priority 2 on the ring and 1 on the legs, and an
//! explicit `<roundabout>` element so entries yield (`m`) to circulating traffic.

use std::f64::consts::TAU;

use super::{Approach, Blueprint, Regulation, polar, shares};
use crate::GenError;
use crate::plain::{PlainEdge, PlainNet, PlainNode};
use crate::sample::Sampler;
use crate::spec::{Range, Spec};
use crate::validate::StaticCheck;

/// Entering demand a single-lane ring carries without growing queues (notes: < ~1500 veh/h).
const RING_LANE_CAPACITY_VPH: f64 = 1100.0;

pub(super) fn build(
    spec: &Spec,
    regulation: Regulation,
    s: &mut Sampler,
) -> Result<Blueprint, GenError> {
    let g = &spec.geometry;
    let legs = s.integer("geometry.legs", g.legs, Range::Span([3.0, 8.0]), 3.0, 8.0)? as usize;
    let per_leg = s.real(
        "geometry.radius_per_leg",
        g.radius_per_leg,
        Range::Span([4.5, 6.0]),
        3.0,
        15.0,
    )?;
    let radius = (per_leg * legs as f64).max(15.0);
    s.record("geometry.radius", radius);
    let ring_lanes = s.integer(
        "geometry.ring_lanes",
        g.ring_lanes,
        Range::Span([1.0, 2.0]),
        1.0,
        2.0,
    )?;
    let jitter = s.real(
        "geometry.angle_jitter",
        g.angle_jitter,
        Range::Span([0.0, 0.2]),
        0.0,
        0.3,
    )?;
    let leg_length = s.real(
        "geometry.leg_length",
        g.leg_length,
        Range::Span([150.0, 250.0]),
        60.0,
        1000.0,
    )?;
    let ring_speed = s.real(
        "geometry.major_speed",
        g.major_speed,
        Range::Span([7.0, 10.0]),
        3.0,
        20.0,
    )?;
    let leg_speed = s.real(
        "geometry.minor_speed",
        g.minor_speed,
        Range::Span([11.11, 13.89]),
        5.0,
        25.0,
    )?;

    let spacing = TAU / legs as f64;
    let angles: Vec<f64> = (0..legs)
        .map(|i| i as f64 * spacing + (2.0 * s.unit() - 1.0) * jitter * spacing)
        .collect();

    // `families::build` has checked that the family supports the regulation.
    let node_kind = regulation.junction_type();
    let mut plain = PlainNet::default();
    for (i, &a) in angles.iter().enumerate() {
        let r = polar([0.0, 0.0], a, radius);
        let o = polar([0.0, 0.0], a, radius + leg_length);
        plain.nodes.push(PlainNode {
            id: format!("r{i}"),
            x: r[0],
            y: r[1],
            kind: node_kind,
        });
        plain.nodes.push(PlainNode {
            id: format!("o{i}"),
            x: o[0],
            y: o[1],
            kind: "priority",
        });
        let leg = |id: String, from: String, to: String| PlainEdge {
            id,
            from,
            to,
            priority: 1,
            lanes: 1,
            speed: leg_speed,
            shape: Vec::new(),
        };
        plain
            .edges
            .push(leg(format!("in{i}"), format!("o{i}"), format!("r{i}")));
        plain
            .edges
            .push(leg(format!("out{i}"), format!("r{i}"), format!("o{i}")));
    }
    for i in 0..legs {
        let j = (i + 1) % legs;
        let (a0, mut a1) = (angles[i], angles[j]);
        if a1 <= a0 {
            a1 += TAU;
        }
        let steps = (((a1 - a0) / 10f64.to_radians()).ceil() as usize).max(2);
        let shape = (0..=steps)
            .map(|k| polar([0.0, 0.0], a0 + (a1 - a0) * k as f64 / steps as f64, radius))
            .collect();
        plain.edges.push(PlainEdge {
            id: format!("c{i}"),
            from: format!("r{i}"),
            to: format!("r{j}"),
            priority: 2,
            lanes: ring_lanes,
            speed: ring_speed,
            shape,
        });
    }
    let ring_nodes: Vec<String> = (0..legs).map(|i| format!("r{i}")).collect();
    let ring_edges: Vec<String> = (0..legs).map(|i| format!("c{i}")).collect();
    plain.roundabouts.push((ring_nodes.clone(), ring_edges));

    let mut approaches = Vec::new();
    for i in 0..legs {
        let rate = s.real(
            &format!("demand.entry{i}_vph"),
            spec.demand.major_rate,
            Range::Span([150.0, 400.0]),
            0.0,
            2000.0,
        )?;
        let exits: Vec<usize> = (1..legs).map(|k| (i + k) % legs).collect();
        let split = shares(s, 0.0, exits.len(), None);
        let routes = exits
            .iter()
            .zip(split)
            .map(|(&j, share)| {
                let mut edges = vec![format!("in{i}")];
                let mut k = i;
                while k != j {
                    edges.push(format!("c{k}"));
                    k = (k + 1) % legs;
                }
                edges.push(format!("out{j}"));
                (edges, share)
            })
            .collect();
        approaches.push(Approach {
            name: format!("in{i}"),
            rate_vph: rate,
            routes,
        });
    }

    let mut checks = vec![StaticCheck::Roundabout];
    let mut netconvert_args = Vec::new();
    for i in 0..legs {
        let node = format!("r{i}");
        let entry = vec![format!("in{i}")];
        match regulation {
            Regulation::Yield => checks.push(StaticCheck::LinkStates {
                node,
                from_edges: entry,
                allowed: "m".into(),
            }),
            Regulation::Stop => checks.push(StaticCheck::LinkStates {
                node,
                from_edges: entry,
                allowed: "s".into(),
            }),
            _ => checks.push(StaticCheck::Signalised { node }),
        }
        let prev = format!("c{}", (i + legs - 1) % legs);
        if regulation != Regulation::TrafficLight {
            checks.push(StaticCheck::LinkStates {
                node: format!("r{i}"),
                from_edges: vec![prev],
                allowed: "M".into(),
            });
        }
    }
    if regulation == Regulation::TrafficLight {
        let cycle = s.real(
            "signal.cycle_s",
            None,
            Range::Span([40.0, 70.0]),
            20.0,
            200.0,
        )?;
        netconvert_args = signal_args(cycle);
        checks.push(StaticCheck::YellowBeforeRed);
    }
    Ok(Blueprint {
        plain,
        netconvert_args,
        approaches,
        checks,
        conflict_junctions: ring_nodes,
        lane_change_edges: Vec::new(),
        capacity_vph: RING_LANE_CAPACITY_VPH * f64::from(ring_lanes),
    })
}

/// netconvert's fixed-time program with yellow and all-red phases.
pub(super) fn signal_args(cycle_s: f64) -> Vec<String> {
    [
        "--tls.default-type",
        "static",
        "--tls.yellow.time",
        "3",
        "--tls.allred.time",
        "2",
        "--tls.cycle.time",
    ]
    .into_iter()
    .map(str::to_owned)
    .chain([format!("{}", cycle_s.round())])
    .collect()
}
