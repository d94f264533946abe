//! The static map against SUMO's own geometry: crossing points against the centres of
//! SUMO's conflict zones (`vehicle.getJunctionFoes`), and Frenet s against SUMO's lane
//! positions, on every generated family and regulation; and every shipped network.

use diabench_tests::support;
use scene::math::point;
use scene::{Map, MapConfig, PathId, PointKind};
use sim_api::Simulation;
use sumo_bridge::{SimInput, StartOptions, SumoSession};
use sumo_net::Net;

/// The path of the link whose junction owns this internal lane (":J_…").
fn link_path(map: &Map, internal_lane: &str) -> Option<PathId> {
    let junction = internal_lane.strip_prefix(':')?.rsplitn(3, '_').nth(2)?;
    map.paths_on_lane(internal_lane).iter().copied().find(|&p| {
        let path = map.path(p);
        path.junction == junction
            && path.lanes[path.from_lane + 1..path.to_lane]
                .iter()
                .any(|l| l.lane == internal_lane)
    })
}

#[derive(Debug, Default)]
struct Agreement {
    crossings_compared: usize,
    crossing_max_error: f64,
    s_compared: usize,
    s_max_error: f64,
}

fn compare_scene(scene: &std::path::Path, agreement: &mut Agreement) {
    let net = Net::from_file(&scene.join("scene.net.xml")).expect("net");
    let map = Map::build(&net, MapConfig::default());
    let mut session = SumoSession::start(&StartOptions::new(SimInput::Config(
        scene.join("scene.sumocfg"),
    )))
    .expect("start");
    for step in 0..1500 {
        let vehicles = session.step().expect("step").vehicles.clone();
        if step % 5 != 0 {
            continue;
        }
        for v in &vehicles {
            for &p in map.paths_on_lane(v.lane.as_str()) {
                let path = map.path(p);
                let Some(s_lane) = path.s_of(v.lane.as_str(), v.lane_pos) else {
                    continue;
                };
                let f = path.line.project(point(v.x, v.y));
                if v.lateral_offset.abs() < 1e-6 && f.d.abs() < 0.05 {
                    let error = (f.s - s_lane).abs();
                    assert!(
                        error <= 0.01,
                        "{}: s of {} on path {} is {} by projection, {s_lane} by lane position",
                        scene.display(),
                        v.id,
                        p.0,
                        f.s
                    );
                    agreement.s_compared += 1;
                    agreement.s_max_error = agreement.s_max_error.max(error);
                }
            }
            for foe in session.junction_foes(&v.id, 80.0).expect("foes") {
                let (Some(ego_path), Some(foe_path)) = (
                    link_path(&map, foe.ego_lane.as_str()),
                    link_path(&map, foe.foe_lane.as_str()),
                ) else {
                    continue;
                };
                // The crossing of this lane pair: on both paths, inside both zone lanes.
                let inside = |path: PathId, lane: &str, s: f64| {
                    let p = map.path(path);
                    p.lanes.iter().any(|l| {
                        l.lane == lane && s >= l.s_start - 1e-9 && s <= l.s_start + l.length + 1e-9
                    })
                };
                let crossing = map.points.iter().find(|pt| {
                    let on = |path: PathId, lane: &str| {
                        pt.paths
                            .iter()
                            .any(|&(p, s)| p == path && inside(p, lane, s))
                    };
                    pt.kind == PointKind::Crossing
                        && on(ego_path, foe.ego_lane.as_str())
                        && on(foe_path, foe.foe_lane.as_str())
                });
                let Some(crossing) = crossing else { continue };
                let Some(ego_s) = map.path(ego_path).s_of(v.lane.as_str(), v.lane_pos) else {
                    continue;
                };
                let s_cross = crossing
                    .paths
                    .iter()
                    .find(|x| x.0 == ego_path)
                    .map(|x| x.1)
                    .unwrap_or(f64::NAN);
                let sumo_centre = (foe.ego_dist + foe.ego_exit_dist) / 2.0;
                let error = (s_cross - ego_s - sumo_centre).abs();
                assert!(
                    error <= 0.1,
                    "{}: crossing {} for {} is {:.3} m ahead, SUMO's zone centre {sumo_centre:.3} ({foe:?}, crossing {crossing:?})",
                    scene.display(),
                    crossing.id.0,
                    v.id,
                    s_cross - ego_s
                );
                agreement.crossings_compared += 1;
                agreement.crossing_max_error = agreement.crossing_max_error.max(error);
            }
        }
    }
    session.close().expect("close");
}

#[test]
fn crossings_and_s_agree_with_sumo_on_every_family_and_regulation() {
    let scenes = support::scenes();
    let _sumo = support::sumo_lock();
    let mut total = Agreement::default();
    for scene in scenes {
        compare_scene(scene, &mut total);
    }
    eprintln!("map vs SUMO: {total:?}");
    assert!(total.crossings_compared > 1000, "{total:?}");
    assert!(total.s_compared > 10_000, "{total:?}");
}

#[test]
fn every_shipped_network_builds_a_map_and_lists_what_it_skips() {
    let mut with_paths = 0;
    for path in support::shipped_nets() {
        let net = Net::from_file(&path).expect("parses");
        let map = Map::build(&net, MapConfig::default());
        for p in &map.paths {
            assert!(
                p.line.vertex_s().windows(2).all(|w| w[0] <= w[1]),
                "s monotone on {}",
                path.display()
            );
            for q in &p.points {
                assert!(
                    q.s.is_finite() && q.s >= -1e-9 && q.s <= p.line.length() + 1e-6,
                    "{}: point at s {} outside path",
                    path.display(),
                    q.s
                );
            }
        }
        with_paths += usize::from(!map.paths.is_empty());
        // Pedestrian links exist in some shipped nets; they must be reported, not dropped.
        let pedestrian_links = net
            .connections
            .iter()
            .filter(|c| c.from.contains("_w") && c.from.starts_with(':'))
            .count();
        if pedestrian_links > 0 {
            assert!(
                map.unsupported.keys().any(|k| k.contains("pedestrian")),
                "{}",
                path.display()
            );
        }
    }
    assert!(with_paths >= 20, "{with_paths} nets gave paths");
}
