//! T-intersections (3 arms) and crosses (4 arms) around one node `C` (notes §1.1–1.2).
//! The major road runs east–west with priority 2; the minor road meets it at the sampled
//! angle with priority 1, so `priority` gives yield signs (`m`) on the minor approach.

use super::{Approach, Blueprint, Regulation, polar, roundabout::signal_args, shares};
use crate::GenError;
use crate::plain::{PlainEdge, PlainNet, PlainNode};
use crate::sample::Sampler;
use crate::spec::{Range, Spec};
use crate::validate::StaticCheck;

/// Length of a turn bay (the approach's widened last part), m.
const TURN_BAY_M: f64 = 50.0;

struct Arm {
    name: &'static str,
    angle_deg: f64,
    major: bool,
}

/// Total entering demand each control carries with queues that stay bounded.
fn capacity_vph(regulation: Regulation) -> f64 {
    match regulation {
        Regulation::Yield => 1500.0,
        Regulation::Stop => 1200.0,
        Regulation::AllwayStop => 900.0,
        Regulation::TrafficLight => 1400.0,
        _ => 1000.0,
    }
}

pub(super) fn build(
    spec: &Spec,
    regulation: Regulation,
    s: &mut Sampler,
    arms: usize,
) -> Result<Blueprint, GenError> {
    let g = &spec.geometry;
    let angle = s.real(
        "geometry.road_angle",
        g.road_angle,
        Range::Span([60.0, 120.0]),
        60.0,
        120.0,
    )?;
    let major_lanes = s.integer(
        "geometry.major_lanes",
        g.major_lanes,
        Range::Span([1.0, 2.0]),
        1.0,
        2.0,
    )?;
    let minor_lanes = s.integer(
        "geometry.minor_lanes",
        g.minor_lanes,
        Range::Span([1.0, 2.0]),
        1.0,
        2.0,
    )?;
    let turn_bays = s.integer(
        "geometry.turn_lanes",
        g.turn_lanes,
        Range::Span([0.0, 1.0]),
        0.0,
        1.0,
    )? == 1;
    let leg_length = s.real(
        "geometry.leg_length",
        g.leg_length,
        Range::Span([150.0, 250.0]),
        60.0,
        1000.0,
    )?;
    let major_speed = s.real(
        "geometry.major_speed",
        g.major_speed,
        Range::Span([11.11, 16.67]),
        5.0,
        25.0,
    )?;
    let minor_speed = s.real(
        "geometry.minor_speed",
        g.minor_speed,
        Range::Span([8.33, 13.89]),
        5.0,
        25.0,
    )?;
    let turn_share = s.real(
        "demand.turn_share",
        spec.demand.turn_share,
        Range::Span([0.15, 0.4]),
        0.0,
        1.0,
    )?;

    let mut layout = vec![
        Arm {
            name: "e",
            angle_deg: 0.0,
            major: true,
        },
        Arm {
            name: "w",
            angle_deg: 180.0,
            major: true,
        },
        Arm {
            name: "s",
            angle_deg: 180.0 + angle,
            major: false,
        },
    ];
    if arms == 4 {
        layout.push(Arm {
            name: "n",
            angle_deg: angle,
            major: false,
        });
    }
    // `families::build` has checked that the family supports the regulation.
    let kind = regulation.junction_type();
    let mut plain = PlainNet::default();
    plain.nodes.push(PlainNode {
        id: "C".into(),
        x: 0.0,
        y: 0.0,
        kind,
    });
    for arm in &layout {
        let o = polar([0.0, 0.0], arm.angle_deg.to_radians(), leg_length);
        let outer = format!("o_{}", arm.name);
        plain.nodes.push(PlainNode {
            id: outer.clone(),
            x: o[0],
            y: o[1],
            kind: "priority",
        });
        let (priority, lanes, speed) = if arm.major {
            (2, major_lanes, major_speed)
        } else {
            (1, minor_lanes, minor_speed)
        };
        // With a turn bay, the approach is split 50 m before the junction and its last
        // part gets one more lane (netconvert assigns it to the turns).
        let approach_start = if turn_bays {
            let bay = format!("t_{}", arm.name);
            let at = polar([0.0, 0.0], arm.angle_deg.to_radians(), TURN_BAY_M);
            plain.nodes.push(PlainNode {
                id: bay.clone(),
                x: at[0],
                y: at[1],
                kind: "priority",
            });
            plain.edges.push(PlainEdge {
                id: format!("in_far_{}", arm.name),
                from: outer.clone(),
                to: bay.clone(),
                priority,
                lanes,
                speed,
                shape: Vec::new(),
            });
            bay
        } else {
            outer.clone()
        };
        let approach_lanes = lanes + u32::from(turn_bays);
        for (id, from, to, n) in [
            (
                format!("in_{}", arm.name),
                approach_start,
                "C".to_owned(),
                approach_lanes,
            ),
            (
                format!("out_{}", arm.name),
                "C".to_owned(),
                outer.clone(),
                lanes,
            ),
        ] {
            plain.edges.push(PlainEdge {
                id,
                from,
                to,
                priority,
                lanes: n,
                speed,
                shape: Vec::new(),
            });
        }
    }

    let mut approaches = Vec::new();
    for (a, arm) in layout.iter().enumerate() {
        let (range, default) = if arm.major {
            (spec.demand.major_rate, Range::Span([200.0, 500.0]))
        } else {
            (spec.demand.minor_rate, Range::Span([100.0, 250.0]))
        };
        let rate = s.real(
            &format!("demand.in_{}_vph", arm.name),
            range,
            default,
            0.0,
            2000.0,
        )?;
        let exits: Vec<usize> = (0..layout.len()).filter(|&b| b != a).collect();
        let straight = exits
            .iter()
            .position(|&b| ((layout[b].angle_deg - arm.angle_deg).abs() - 180.0).abs() < 1e-6);
        let split = shares(s, turn_share, exits.len(), straight);
        let routes = exits
            .iter()
            .zip(split)
            .map(|(&b, share)| {
                (
                    [
                        format!("in_far_{}", arm.name),
                        format!("in_{}", arm.name),
                        format!("out_{}", layout[b].name),
                    ]
                    .into_iter()
                    .skip(usize::from(!turn_bays))
                    .collect(),
                    share,
                )
            })
            .collect();
        approaches.push(Approach {
            name: format!("in_{}", arm.name),
            rate_vph: rate,
            routes,
        });
    }

    let minor_in: Vec<String> = layout
        .iter()
        .filter(|a| !a.major)
        .map(|a| format!("in_{}", a.name))
        .collect();
    let all_in: Vec<String> = layout.iter().map(|a| format!("in_{}", a.name)).collect();
    let node = "C".to_owned();
    let mut netconvert_args = Vec::new();
    let checks = match regulation {
        Regulation::Yield => vec![StaticCheck::LinkStates {
            node,
            from_edges: minor_in,
            allowed: "m".into(),
        }],
        Regulation::Stop => vec![StaticCheck::LinkStates {
            node,
            from_edges: minor_in,
            allowed: "s".into(),
        }],
        Regulation::AllwayStop => vec![StaticCheck::LinkStates {
            node,
            from_edges: all_in,
            allowed: "w".into(),
        }],
        Regulation::RightBeforeLeft => vec![
            StaticCheck::LinkStates {
                node: node.clone(),
                from_edges: all_in,
                allowed: "M=".into(),
            },
            StaticCheck::SomeLink { node, state: '=' },
        ],
        _ => {
            let cycle = s.real(
                "signal.cycle_s",
                None,
                Range::Span([50.0, 90.0]),
                20.0,
                200.0,
            )?;
            netconvert_args = signal_args(cycle);
            vec![
                StaticCheck::Signalised { node },
                StaticCheck::YellowBeforeRed,
            ]
        }
    };
    Ok(Blueprint {
        plain,
        netconvert_args,
        approaches,
        checks,
        conflict_junctions: vec!["C".into()],
        lane_change_edges: Vec::new(),
        capacity_vph: capacity_vph(regulation),
    })
}
