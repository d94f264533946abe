//! The extractor's insertion events against the oracle that asks SUMO itself (passing
//! orders from SUMO's conflict zones and lane entries, lane-change leaders along SUMO's
//! best lanes with getLeader beside them, followers from getFollower), on every generated
//! family × regulation and on SUMO's own example networks of three kinds: a motorway
//! ramp, a signalised city grid, an OSM import.

use std::path::{Path, PathBuf};
use std::time::Instant;

use diabench_tests::support;
use extract::{EventKind, ExtractConfig, Extractor};
use oracle::{Oracle, Validation};
use scene::{Map, MapConfig};
use sim_api::Simulation;
use sumo_bridge::{SimInput, StartOptions, SumoSession};

/// The targets of issue 12: found by the oracle, and leader agreement over found.
const TARGET: f64 = 0.995;

/// One scene run for `seconds` (earlier if it empties) with the extractor and the
/// oracle side by side, as `diabench validate` runs it.
fn validate(input: SimInput, net: &Path, seconds: f64) -> Validation {
    let config = ExtractConfig::default();
    let map = Map::build(
        &sumo_net::Net::from_file(net).expect("net parses"),
        MapConfig {
            observation_range: config.observation_range,
            d_tr: config.d_tr,
        },
    );
    let mut oracle = Oracle::new(&map, config);
    let mut extractor = Extractor::new(map, config);
    let mut session = SumoSession::start(&StartOptions::new(input)).expect("SUMO starts");
    let mut events = Vec::new();
    loop {
        session.step().expect("step");
        let snapshot = session.snapshot();
        events.extend(extractor.step(snapshot).events);
        oracle.observe(snapshot, &session).expect("SUMO answers");
        if snapshot.time >= seconds - 1e-9 || !session.has_pending_vehicles() {
            break;
        }
    }
    events.extend(extractor.finish().events);
    session.close().expect("close");
    oracle.compare(&events)
}

/// A scene's row: events / found / leader-agree / follower-agree per compared kind.
fn row(name: &str, v: &Validation, seconds: f64) -> String {
    let mut line = format!("{name:<42} {seconds:>5.1}s");
    for kind in [EventKind::Crossing, EventKind::Merge, EventKind::LaneChange] {
        let t = v.row(kind);
        line.push_str(&format!(
            "  {:>5}/{:>5}/{:>5}/{:>5}",
            t.events, t.found, t.leader_agree, t.follower_agree
        ));
    }
    let g = &v.oracle.get_leader;
    line.push_str(&format!("  {:>5}/{:>5}", g.agree, g.lane_changes));
    line
}

/// SUMO's example configurations (tools/game): a motorway on-ramp, two signalised city
/// grids (twelve and six traffic lights) and the A10 ring near Berlin imported from
/// OpenStreetMap. (`bs3Dosm.sumocfg`, the Braunschweig import, sets the GUI-only
/// `osg-view`, which plain `sumo` rejects.)
fn sumo_examples() -> Vec<(String, PathBuf, f64)> {
    let game = support::install().sumo_home().join("tools/game");
    ["ramp", "square", "grid6", "A10KW"]
        .into_iter()
        .map(|name| (name.to_owned(), game.join(format!("{name}.sumocfg")), 300.0))
        .collect()
}

#[test]
fn insertion_events_agree_with_sumo_itself() {
    let scenes = support::scenes();
    let _sumo = support::sumo_lock();
    let started = Instant::now();
    let mut all = Validation::default();
    let mut rows = vec![format!(
        "{:<42} {:>6}  {:>23}  {:>23}  {:>23}  {:>11}",
        "scene (events/found/leader/follower)",
        "run",
        "crossing",
        "merge",
        "lane_change",
        "getLeader=",
    )];
    let mut runs: Vec<(String, SimInput, PathBuf, f64)> = scenes
        .iter()
        .map(|s| {
            let name = s
                .file_name()
                .map_or("?".into(), |n| n.to_string_lossy().into_owned());
            (
                name,
                SimInput::Config(s.join("scene.sumocfg")),
                s.join("scene.net.xml"),
                300.0,
            )
        })
        .collect();
    for (name, cfg, seconds) in sumo_examples() {
        let net = SimInput::Config(cfg.clone()).net_file().expect("net-file");
        runs.push((format!("sumo:{name}"), SimInput::Config(cfg), net, seconds));
    }
    for (name, input, net, seconds) in runs {
        eprintln!("oracle: {name} …");
        let t0 = Instant::now();
        let v = validate(input, &net, seconds);
        rows.push(row(&name, &v, t0.elapsed().as_secs_f64()));
        all.merge(&name, &v);
    }
    eprintln!("{}", rows.join("\n"));
    eprintln!("{}", all.to_table());
    // The whole verdict, for reading disagreements beyond the table.
    let json = support::repo_root().join("target/test-oracle.json");
    let _ = std::fs::write(
        &json,
        serde_json::to_string_pretty(&all).unwrap_or_default(),
    );
    eprintln!("oracle test: {:.1} s", started.elapsed().as_secs_f64());
    let mut failures = Vec::new();
    for kind in [EventKind::Crossing, EventKind::Merge, EventKind::LaneChange] {
        let t = all.row(kind);
        if t.events < 50 {
            failures.push(format!("{kind:?}: only {} events", t.events));
        }
        if t.found_rate() < TARGET || t.leader_rate() < TARGET {
            failures.push(format!(
                "{kind:?}: found {:.2} %, leader {:.2} % (target {:.1} % each)",
                100.0 * t.found_rate(),
                100.0 * t.leader_rate(),
                100.0 * TARGET
            ));
        }
    }
    if all.all.found_rate() < TARGET || all.all.leader_rate() < TARGET {
        failures.push("all kinds together below target".into());
    }
    assert_eq!(
        all.oracle.unresolved_moves, 0,
        "lane switches no link explains"
    );
    assert!(
        failures.is_empty(),
        "{}\nevery disagreement:\n{}",
        failures.join("\n"),
        all.disagreements
            .iter()
            .map(|d| d.line())
            .collect::<Vec<_>>()
            .join("\n")
    );
}

#[test]
fn validate_prints_the_table_and_writes_json() {
    let scene = support::scenes()
        .iter()
        .find(|s| s.to_string_lossy().contains("cross-yield"))
        .expect("a cross-yield scene");
    let dir = tempfile::tempdir().expect("tempdir");
    let json = dir.path().join("validation.json");
    let out = support::diabench(&[
        "validate",
        "--scenario",
        scene.to_str().expect("utf-8"),
        "--end",
        "120",
        "--json",
        json.to_str().expect("utf-8"),
    ]);
    assert!(out.status.success(), "{}", support::stderr(&out));
    let table = support::stdout(&out);
    for row in [
        "crossing",
        "merge",
        "lane_change",
        "not compared",
        "all compared",
    ] {
        assert!(table.contains(row), "{row} missing:\n{table}");
    }
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).expect("json written")).expect("JSON");
    assert_eq!(v["family"], "cross");
    assert_eq!(v["validation"]["kinds"][0]["kind"], "crossing");
    assert!(
        v["validation"]["kinds"][0]["events"].as_u64() > Some(10),
        "{v}"
    );
}

#[test]
fn validate_on_a_missing_folder_names_it() {
    let out = support::diabench(&["validate", "--scenario", "/nonexistent/scene"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        support::stderr(&out).contains("/nonexistent/scene"),
        "{}",
        support::stderr(&out)
    );
}
