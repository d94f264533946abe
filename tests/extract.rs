//! Extraction against real SUMO: the recorded leaders against an independent reading of
//! SUMO's own lane occupancy and positions, on every generated family and on SUMO's own
//! example networks; byte-identical outputs with 1 and 2 rayon threads.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use diabench_tests::support::{self, diabench, stderr};
use extract::{EventKind, ExtractConfig, Extractor};
use scene::{Map, MapConfig, PointKind};
use sim_api::{Simulation, StepSnapshot};
use sumo_bridge::{SimInput, StartOptions, SumoSession};

/// Where a vehicle is "past" a point, read from SUMO's lane ids and positions alone:
/// for a merge, once it is on the shared lane; for a crossing, once it is beyond the
/// crossing's offset on the link's internal lane (or on a later lane of that link) —
/// having come along the link (a lane change onto the shared lane passes no point).
struct PointWatch {
    point: u32,
    gates: Vec<Gate>,
}

struct Gate {
    lane: String,
    offset: f64,
    /// Lanes of the link after the gate lane.
    after: Vec<String>,
    /// Lanes of the link before the gate lane: where a passer must have come from.
    before: Vec<String>,
}

fn watches(map: &Map) -> Vec<PointWatch> {
    let mut out = Vec::new();
    for point in map
        .points
        .iter()
        .filter(|p| matches!(p.kind, PointKind::Crossing | PointKind::Merge))
    {
        let mut gates = Vec::new();
        for &(path_id, s) in &point.paths {
            let path = map.path(path_id);
            let k = path
                .lanes
                .iter()
                .rposition(|l| l.s_start <= s + 1e-9)
                .unwrap_or(0);
            let lane = &path.lanes[k];
            let after = path.lanes[k + 1..=path.to_lane.max(k)]
                .iter()
                .map(|l| l.lane.clone())
                .collect();
            let before = path.lanes[..k].iter().map(|l| l.lane.clone()).collect();
            gates.push(Gate {
                lane: lane.lane.clone(),
                offset: s - lane.s_start,
                after,
                before,
            });
        }
        out.push(PointWatch {
            point: point.id.0,
            gates,
        });
    }
    out
}

/// Passage times per point from the snapshots: (time, vehicle), interpolated by speed.
fn independent_passages(
    watches: &[PointWatch],
    snapshots: &[StepSnapshot],
) -> HashMap<u32, Vec<(f64, String)>> {
    let mut passed: HashMap<(u32, String), f64> = HashMap::new();
    let mut previous: HashMap<String, (String, f64)> = HashMap::new();
    for snap in snapshots {
        for v in &snap.vehicles {
            let prev = previous.insert(
                v.id.as_str().to_owned(),
                (v.lane.as_str().to_owned(), v.lane_pos),
            );
            for w in watches {
                if passed.contains_key(&(w.point, v.id.as_str().to_owned())) {
                    continue;
                }
                for g in &w.gates {
                    // Coming along the link: from a lane before the gate, or from before the
                    // offset on the gate lane itself.
                    let came_along = prev.as_ref().is_some_and(|(lane, pos)| {
                        g.before.contains(lane) || (*lane == g.lane && *pos < g.offset)
                    });
                    let beyond = if !came_along {
                        None
                    } else if v.lane.as_str() == g.lane {
                        (v.lane_pos >= g.offset).then_some(v.lane_pos - g.offset)
                    } else {
                        g.after
                            .iter()
                            .any(|l| l == v.lane.as_str())
                            .then_some(v.lane_pos)
                    };
                    if let Some(d) = beyond {
                        let back = if v.speed > 0.0 {
                            (d / v.speed).min(0.1)
                        } else {
                            0.0
                        };
                        passed.insert((w.point, v.id.as_str().to_owned()), snap.time - back);
                        break;
                    }
                }
            }
        }
    }
    let mut by_point: HashMap<u32, Vec<(f64, String)>> = HashMap::new();
    for ((point, vehicle), t) in passed {
        by_point.entry(point).or_default().push((t, vehicle));
    }
    for list in by_point.values_mut() {
        list.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    }
    by_point
}

/// (events compared, leaders that agree) for one scene run for `seconds`.
fn leader_agreement(input: SimInput, net: &Path, seconds: f64) -> (usize, usize) {
    let map = Map::build(
        &sumo_net::Net::from_file(net).expect("net"),
        MapConfig::default(),
    );
    let watch = watches(&map);
    let mut extractor = Extractor::new(map, ExtractConfig::default());
    let mut session = SumoSession::start(&StartOptions::new(input)).expect("start");
    let mut snapshots = Vec::new();
    let mut events = Vec::new();
    while snapshots.last().map_or(0.0, |s: &StepSnapshot| s.time) < seconds {
        let snap = session.step().expect("step").clone();
        events.extend(extractor.step(&snap).events);
        snapshots.push(snap);
    }
    events.extend(extractor.finish().events);
    session.close().expect("close");
    let truth = independent_passages(&watch, &snapshots);
    let (mut compared, mut agree) = (0, 0);
    for e in events
        .iter()
        .filter(|e| matches!(e.kind, EventKind::Crossing | EventKind::Merge))
    {
        let Some(list) = e.point.and_then(|p| truth.get(&p)) else {
            continue;
        };
        let Some(k) = list.iter().position(|(_, v)| *v == e.vehicle) else {
            continue;
        };
        let expected = k.checked_sub(1).map(|j| list[j].1.clone());
        compared += 1;
        agree += usize::from(expected == e.leader);
        if expected != e.leader && std::env::var_os("DEBUG_LEADERS").is_some() {
            let around: Vec<_> = list[k.saturating_sub(3)..(k + 2).min(list.len())].to_vec();
            eprintln!(
                "{}: point {:?} {} at {:.2}: extractor {:?}, truth {:?} {around:?}",
                net.display(),
                e.point,
                e.vehicle,
                e.time,
                e.leader,
                expected
            );
        }
    }
    (compared, agree)
}

#[test]
fn recorded_leaders_are_the_vehicles_that_really_passed_before() {
    let scenes = support::scenes();
    let _sumo = support::sumo_lock();
    let (mut compared, mut agree) = (0, 0);
    for scene in scenes {
        let (c, a) = leader_agreement(
            SimInput::Config(scene.join("scene.sumocfg")),
            &scene.join("scene.net.xml"),
            400.0,
        );
        compared += c;
        agree += a;
    }
    // SUMO's own example networks (external scenes).
    let game = support::install().sumo_home().join("tools/game");
    for name in ["cross", "ramp"] {
        let dir = game.join(name);
        let net = dir.join(format!("{name}.net.xml"));
        let routes = vec![dir.join(format!("{name}.rou.xml"))];
        let (c, a) = leader_agreement(
            SimInput::NetRoutes {
                net: net.clone(),
                routes,
            },
            &net,
            300.0,
        );
        compared += c;
        agree += a;
    }
    eprintln!("leaders: {agree} of {compared} agree with SUMO's lane occupancy");
    assert!(compared > 1000, "{compared} events compared");
    assert!(
        agree as f64 >= 0.99 * compared as f64,
        "{agree} of {compared}"
    );
}

fn outputs(dir: &Path, scene: &Path, threads: &str) -> Vec<Vec<u8>> {
    let run_out = dir.join(format!("run-{threads}"));
    let samples_bin = dir.join(format!("s-{threads}.diab"));
    let samples_json = dir.join(format!("s-{threads}.jsonl"));
    let s = scene.to_str().expect("utf-8");
    for args in [
        vec![
            "run",
            "--scenario",
            s,
            "--out",
            run_out.to_str().expect("utf-8"),
            "--end",
            "300",
        ],
        vec![
            "extract",
            "--scenario",
            s,
            "--out",
            samples_bin.to_str().expect("utf-8"),
            "--end",
            "300",
        ],
        vec![
            "extract",
            "--scenario",
            s,
            "--out",
            samples_json.to_str().expect("utf-8"),
            "--end",
            "300",
        ],
    ] {
        let out = std::process::Command::new(support::diabench_bin())
            .args(&args)
            .env("RAYON_NUM_THREADS", threads)
            .output()
            .expect("run");
        assert!(out.status.success(), "{args:?}: {}", stderr(&out));
    }
    [run_out.join("events.jsonl"), samples_bin, samples_json]
        .iter()
        .map(|p| std::fs::read(p).expect("read"))
        .collect()
}

#[test]
fn events_and_samples_are_byte_identical_with_one_and_two_threads() {
    let scenes: Vec<PathBuf> = support::scenes()
        .iter()
        .filter(|s| {
            s.to_string_lossy().contains("roundabout-yield")
                || s.to_string_lossy().contains("cross-traffic-light")
        })
        .cloned()
        .collect();
    let dir = tempfile::tempdir().expect("tempdir");
    for scene in &scenes {
        let one = outputs(dir.path(), scene, "1");
        let two = outputs(dir.path(), scene, "2");
        let again = outputs(dir.path(), scene, "2");
        assert!(
            one[0].len() > 1000 && one[1].len() > 1000,
            "non-trivial outputs"
        );
        assert_eq!(one, two, "{}", scene.display());
        assert_eq!(two, again);
    }
}

#[test]
fn run_accepts_sumo_example_networks_as_external_scenes() {
    let dir = support::install().sumo_home().join("tools/game/cross");
    let out = tempfile::tempdir().expect("tempdir");
    let o = diabench(&[
        "run",
        "--scenario",
        dir.to_str().expect("utf-8"),
        "--out",
        out.path().to_str().expect("utf-8"),
        "--end",
        "120",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let events = std::fs::read_to_string(out.path().join("events.jsonl")).expect("events");
    assert!(events.lines().count() > 5, "{events}");
    for line in events.lines() {
        let e: serde_json::Value = serde_json::from_str(line).expect("JSON");
        for key in [
            "vehicle", "time", "kind", "x", "y", "leader", "follower", "dia",
        ] {
            assert!(e.get(key).is_some(), "{key} missing in {line}");
        }
    }
    let timing: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.path().join("timing.json")).expect("timing"),
    )
    .expect("JSON");
    assert!(
        timing["timing"]["extraction_us_per_vehicle_step"]
            .as_f64()
            .is_some()
    );
}
