//! Hand-built networks with known answers: a right-angle and an oblique crossing, a merge,
//! a diverge, a roundabout entry, and the stop-line family of regulatory points.

use sumo_net::Net;

use crate::fixtures::NetBuilder;
use crate::map::{Map, MapConfig, PointKind};
use crate::math::{Point, point};

/// One link of the test junction `J`: approach lane, internal lane, exit lane.
struct TestLink {
    name: &'static str,
    approach: Vec<Point>,
    internal: Vec<Point>,
    exit: Vec<Point>,
    state: &'static str,
    /// SUMO length of the internal lane per geometric metre (1 = as drawn).
    internal_scale: f64,
}

/// Builds a net where link i drives `in_<name>` → its internal lane → `out_<name>`; links
/// that share an approach or exit shape (same points) share the lane. `foes[i]` /
/// `response[i]` list link indices; link order is request order.
fn net(links: &[TestLink], foes: &[&[usize]], response: &[&[usize]]) -> Net {
    let mut b = NetBuilder::new("priority");
    let mut edges: Vec<(String, Vec<Point>)> = Vec::new();
    let mut edge_for = |prefix: &str, name: &str, pts: &Vec<Point>| -> String {
        if let Some((id, _)) = edges
            .iter()
            .find(|(id, p)| p == pts && id.starts_with(prefix))
        {
            return id.clone();
        }
        let id = format!("{prefix}_{name}");
        edges.push((id.clone(), pts.clone()));
        id
    };
    let ids: Vec<(String, String)> = links
        .iter()
        .map(|l| {
            (
                edge_for("in", l.name, &l.approach),
                edge_for("out", l.name, &l.exit),
            )
        })
        .collect();
    // Approach edges first, so that request order is link order.
    for (id, pts) in edges
        .iter()
        .filter(|(id, _)| id.starts_with("in"))
        .chain(edges.iter().filter(|(id, _)| id.starts_with("out")))
    {
        b.edge(id, std::slice::from_ref(pts), 13.89);
    }
    let handles: Vec<usize> = links
        .iter()
        .zip(&ids)
        .map(|(l, (from, to))| {
            let h = b.link((from, 0), (to, 0), l.internal.clone(), l.state);
            b.via_scale(h, l.internal_scale);
            h
        })
        .collect();
    for (i, row) in foes.iter().enumerate() {
        for &j in row.iter().filter(|&&j| j > i) {
            let yields = if response[i].contains(&j) {
                Some(handles[i])
            } else if response[j].contains(&i) {
                Some(handles[j])
            } else {
                None
            };
            b.conflict(handles[i], handles[j], yields);
        }
    }
    b.build()
}

fn straight(from: Point, to: Point) -> Vec<Point> {
    vec![from, to]
}

fn points_of(map: &Map, kind: PointKind) -> Vec<&crate::map::RefPoint> {
    map.points.iter().filter(|p| p.kind == kind).collect()
}

#[test]
fn right_angle_crossing() {
    // West→east along y = −1.6 and south→north along x = 1.6; junction box ±5 m.
    let links = [
        TestLink {
            name: "we",
            approach: straight(point(-100.0, -1.6), point(-5.0, -1.6)),
            internal: straight(point(-5.0, -1.6), point(5.0, -1.6)),
            exit: straight(point(5.0, -1.6), point(100.0, -1.6)),
            state: "M",
            internal_scale: 1.0,
        },
        TestLink {
            name: "sn",
            approach: straight(point(1.6, -100.0), point(1.6, -5.0)),
            internal: straight(point(1.6, -5.0), point(1.6, 5.0)),
            exit: straight(point(1.6, 5.0), point(1.6, 100.0)),
            state: "m",
            internal_scale: 1.0,
        },
    ];
    let map = Map::build(
        &net(&links, &[&[1], &[0]], &[&[], &[0]]),
        MapConfig::default(),
    );
    assert_eq!(map.paths.len(), 2);
    let crossings = points_of(&map, PointKind::Crossing);
    assert_eq!(crossings.len(), 1);
    let c = crossings[0];
    assert!(
        (c.x - 1.6).abs() < 1e-9 && (c.y + 1.6).abs() < 1e-9,
        "({}, {})",
        c.x,
        c.y
    );
    // s on WE: 95 m approach + 6.6 m into the junction; on SN: 95 + 3.4.
    let s_we = c
        .paths
        .iter()
        .find(|(p, _)| p.0 == 0)
        .map(|x| x.1)
        .unwrap_or(f64::NAN);
    let s_sn = c
        .paths
        .iter()
        .find(|(p, _)| p.0 == 1)
        .map(|x| x.1)
        .unwrap_or(f64::NAN);
    assert!(
        (s_we - 101.6).abs() < 1e-9 && (s_sn - 98.4).abs() < 1e-9,
        "{s_we} {s_sn}"
    );
    assert_eq!(
        c.yielding,
        vec![crate::map::PathId(1)],
        "the minor link yields"
    );
    // The minor link has a yield line at its stop line and a virtual one d_tr before it.
    let yield_line = points_of(&map, PointKind::Yield);
    assert_eq!(yield_line.len(), 1);
    assert!((yield_line[0].x - 1.6).abs() < 1e-9 && (yield_line[0].y + 5.0).abs() < 1e-9);
    let virtual_line = points_of(&map, PointKind::VirtualStopLine);
    assert_eq!(virtual_line.len(), 1);
    assert!((virtual_line[0].paths[0].1 - 92.0).abs() < 1e-9);
    assert!((virtual_line[0].y + 8.0).abs() < 1e-9);
}

#[test]
fn a_crossing_on_a_rescaled_internal_lane_sits_at_sumos_zone_centre() {
    // As right_angle_crossing, but the minor internal lane is 20 % longer in SUMO units
    // than drawn. SUMO's zone (width 3.2 m at 90°) starts at 1.2 × (3.4 − 1.6) = 2.16 m
    // into the lane, so its centre is 2.16 + 1.6 = 3.76 m in (not 1.2 × 3.4 = 4.08).
    let mut links = [
        TestLink {
            name: "we",
            approach: straight(point(-100.0, -1.6), point(-5.0, -1.6)),
            internal: straight(point(-5.0, -1.6), point(5.0, -1.6)),
            exit: straight(point(5.0, -1.6), point(100.0, -1.6)),
            state: "M",
            internal_scale: 1.0,
        },
        TestLink {
            name: "sn",
            approach: straight(point(1.6, -100.0), point(1.6, -5.0)),
            internal: straight(point(1.6, -5.0), point(1.6, 5.0)),
            exit: straight(point(1.6, 5.0), point(1.6, 100.0)),
            state: "m",
            internal_scale: 1.0,
        },
    ];
    links[1].internal_scale = 1.2;
    let map = Map::build(
        &net(&links, &[&[1], &[0]], &[&[], &[0]]),
        MapConfig::default(),
    );
    let c = points_of(&map, PointKind::Crossing)[0];
    let s_sn = c
        .paths
        .iter()
        .find(|(p, _)| p.0 == 1)
        .map(|x| x.1)
        .unwrap_or(f64::NAN);
    assert!((s_sn - (95.0 + 3.76)).abs() < 1e-3, "{s_sn}");
    let s_we = c
        .paths
        .iter()
        .find(|(p, _)| p.0 == 0)
        .map(|x| x.1)
        .unwrap_or(f64::NAN);
    assert!(
        (s_we - 101.6).abs() < 1e-9,
        "unscaled lane: the centre-line intersection"
    );
}

#[test]
fn oblique_crossing() {
    // A 60-degree crossing through the origin.
    let dir = point(60f64.to_radians().cos(), 60f64.to_radians().sin());
    let along = |t: f64| point(dir.x * t, dir.y * t);
    let links = [
        TestLink {
            name: "we",
            approach: straight(point(-100.0, 0.0), point(-6.0, 0.0)),
            internal: straight(point(-6.0, 0.0), point(6.0, 0.0)),
            exit: straight(point(6.0, 0.0), point(100.0, 0.0)),
            state: "M",
            internal_scale: 1.0,
        },
        TestLink {
            name: "ob",
            approach: straight(along(-100.0), along(-6.0)),
            internal: straight(along(-6.0), along(6.0)),
            exit: straight(along(6.0), along(100.0)),
            state: "M",
            internal_scale: 1.0,
        },
    ];
    let map = Map::build(
        &net(&links, &[&[1], &[0]], &[&[], &[]]),
        MapConfig::default(),
    );
    let c = points_of(&map, PointKind::Crossing);
    assert_eq!(c.len(), 1);
    assert!(c[0].x.abs() < 1e-9 && c[0].y.abs() < 1e-9);
    for &(_, s) in &c[0].paths {
        assert!((s - 100.0).abs() < 1e-4, "{s}");
    }
    assert!(c[0].yielding.is_empty());
    assert!(
        points_of(&map, PointKind::Yield).is_empty(),
        "no regulatory point on M links"
    );
}

#[test]
fn merge_and_diverge() {
    // Two approaches merge onto one exit lane (line-overlap at its start); one approach
    // splits to two exits (diverge at its end).
    let exit = straight(point(10.0, 0.0), point(100.0, 0.0));
    let main = straight(point(-100.0, 0.0), point(-10.0, 0.0));
    let links = [
        TestLink {
            name: "main",
            approach: main.clone(),
            internal: straight(point(-10.0, 0.0), point(10.0, 0.0)),
            exit: exit.clone(),
            state: "M",
            internal_scale: 1.0,
        },
        TestLink {
            name: "main2",
            approach: main,
            internal: vec![point(-10.0, 0.0), point(0.0, 5.0), point(10.0, 10.0)],
            exit: straight(point(10.0, 10.0), point(100.0, 10.0)),
            state: "M",
            internal_scale: 1.0,
        },
        TestLink {
            name: "ramp",
            approach: straight(point(-100.0, -20.0), point(-10.0, -10.0)),
            internal: vec![point(-10.0, -10.0), point(10.0, 0.0)],
            exit,
            state: "m",
            internal_scale: 1.0,
        },
    ];
    let map = Map::build(
        &net(&links, &[&[2], &[], &[0]], &[&[], &[], &[0]]),
        MapConfig::default(),
    );
    let merges = points_of(&map, PointKind::Merge);
    assert_eq!(merges.len(), 1);
    assert!((merges[0].x - 10.0).abs() < 1e-9 && merges[0].y.abs() < 1e-9);
    assert_eq!(merges[0].paths.len(), 2);
    assert_eq!(
        merges[0].yielding,
        vec![crate::map::PathId(2)],
        "the ramp yields"
    );
    let diverges = points_of(&map, PointKind::Diverge);
    assert_eq!(diverges.len(), 1);
    assert!((diverges[0].x + 10.0).abs() < 1e-9 && diverges[0].y.abs() < 1e-9);
    for &(_, s) in &diverges[0].paths {
        assert!((s - 90.0).abs() < 1e-9);
    }
    // The merge lies at the start of the shared lane on both paths.
    for &(p, s) in &merges[0].paths {
        let path = map.path(p);
        assert!((s - path.lanes[path.to_lane].s_start).abs() < 1e-9);
        let at = path.line.point_at(s, 0.0);
        assert!((at.x - 10.0).abs() < 1e-6 && at.y.abs() < 1e-6);
    }
}

#[test]
fn roundabout_entry_yields_to_the_ring() {
    // Circulating traffic on an arc of radius 20 meets the entry at the ring lane's start.
    let arc = |a0: f64, a1: f64| -> Vec<Point> {
        (0..=8)
            .map(|k| {
                let a = (a0 + (a1 - a0) * f64::from(k) / 8.0).to_radians();
                point(20.0 * a.cos(), 20.0 * a.sin())
            })
            .collect()
    };
    let ring_in = arc(-60.0, -10.0);
    let ring_out = arc(10.0, 60.0);
    let junction_arc = arc(-10.0, 10.0);
    let entry_end = point(26.0, -3.0);
    let links = [
        TestLink {
            name: "ring",
            approach: ring_in,
            internal: junction_arc,
            exit: ring_out.clone(),
            state: "M",
            internal_scale: 1.0,
        },
        TestLink {
            name: "entry",
            approach: straight(point(100.0, -3.0), entry_end),
            internal: vec![entry_end, ring_out[0]],
            exit: ring_out,
            state: "m",
            internal_scale: 1.0,
        },
    ];
    let map = Map::build(
        &net(&links, &[&[1], &[0]], &[&[], &[0]]),
        MapConfig::default(),
    );
    let merges = points_of(&map, PointKind::Merge);
    assert_eq!(
        merges.len(),
        1,
        "entry and ring share the ring lane after the junction"
    );
    assert!((merges[0].x - 20.0 * 10f64.to_radians().cos()).abs() < 1e-3);
    assert_eq!(merges[0].yielding, vec![crate::map::PathId(1)]);
    assert_eq!(points_of(&map, PointKind::Yield).len(), 1);
    assert!(
        points_of(&map, PointKind::Crossing).is_empty(),
        "a merge is not a crossing"
    );
}

#[test]
fn stop_allway_and_signal_points_are_typed_by_link_state() {
    let mk = |state: &'static str| TestLink {
        name: "a",
        approach: straight(point(-50.0, 0.0), point(-5.0, 0.0)),
        internal: straight(point(-5.0, 0.0), point(5.0, 0.0)),
        exit: straight(point(5.0, 0.0), point(50.0, 0.0)),
        state,
        internal_scale: 1.0,
    };
    for (state, kind) in [
        ("s", PointKind::StopLine),
        ("w", PointKind::AllwayStop),
        ("=", PointKind::Yield),
    ] {
        let map = Map::build(&net(&[mk(state)], &[&[]], &[&[]]), MapConfig::default());
        assert_eq!(points_of(&map, kind).len(), 1, "{state}");
        assert_eq!(
            points_of(&map, PointKind::VirtualStopLine).len(),
            1,
            "{state}"
        );
        let s = points_of(&map, kind)[0].paths[0].1;
        assert!((s - 45.0).abs() < 1e-9);
    }
}

#[test]
fn an_upstream_chain_extends_to_the_observation_range() {
    // A short 20 m approach: the path should not invent lanes that do not exist.
    let links = [TestLink {
        name: "a",
        approach: straight(point(-25.0, 0.0), point(-5.0, 0.0)),
        internal: straight(point(-5.0, 0.0), point(5.0, 0.0)),
        exit: straight(point(5.0, 0.0), point(100.0, 0.0)),
        state: "M",
        internal_scale: 1.0,
    }];
    let map = Map::build(&net(&links, &[&[]], &[&[]]), MapConfig::default());
    let path = &map.paths[0];
    assert_eq!(path.lanes.len(), 3);
    assert_eq!(path.from_lane, 0);
    assert!((path.line.length() - 125.0).abs() < 1e-9);
    assert_eq!(path.s_of("out_a_0", 10.0), Some(40.0));
}
