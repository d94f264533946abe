//! A run that deadlocks ends early and says so: a signalised ring whose vehicles all
//! drive three quarters of the way round gridlocks within two minutes (every ring node's
//! light lets the entry fill the ring; then each vehicle waits for the one ahead), run as
//! an external scene through `diabench run`.

use std::path::Path;

use diabench_tests::support::{self, diabench, stderr};
use scenario_gen::netconvert::build_net;

/// Ring nodes r0..r3 30 m from the centre, each with a 150 m leg in and out.
const NODES: &str = r#"<nodes>
  <node id="r0" x="30" y="0" type="traffic_light"/>  <node id="o0" x="180" y="0" type="priority"/>
  <node id="r1" x="0" y="30" type="traffic_light"/>  <node id="o1" x="0" y="180" type="priority"/>
  <node id="r2" x="-30" y="0" type="traffic_light"/> <node id="o2" x="-180" y="0" type="priority"/>
  <node id="r3" x="0" y="-30" type="traffic_light"/> <node id="o3" x="0" y="-180" type="priority"/>
</nodes>
"#;

fn edges_xml() -> String {
    let mut xml = String::from("<edges>\n");
    for i in 0..4 {
        let next = (i + 1) % 4;
        xml.push_str(&format!(
            r#"  <edge id="in{i}" from="o{i}" to="r{i}" priority="1" numLanes="1" speed="13.89"/>
  <edge id="out{i}" from="r{i}" to="o{i}" priority="1" numLanes="1" speed="13.89"/>
  <edge id="c{i}" from="r{i}" to="r{next}" priority="2" numLanes="1" speed="8.33"/>
"#
        ));
    }
    xml + "</edges>\n"
}

/// One flow per entry for 300 s, a vehicle every `period_s`, each leaving three ring
/// edges later.
fn routes_xml(period_s: u32) -> String {
    let mut xml = String::from("<routes>\n  <vType id=\"car\" sigma=\"0.5\"/>\n");
    for i in 0..4 {
        let ring = |k: usize| (i + k) % 4;
        xml.push_str(&format!(
            "  <flow id=\"f{i}\" type=\"car\" begin=\"0\" end=\"300\" period=\"{period_s}\" departSpeed=\"max\"><route edges=\"in{i} c{} c{} c{} out{}\"/></flow>\n",
            ring(0),
            ring(1),
            ring(2),
            ring(3)
        ));
    }
    xml + "</routes>\n"
}

const SUMOCFG: &str = r#"<configuration>
    <input>
        <net-file value="scene.net.xml"/>
        <route-files value="scene.rou.xml"/>
    </input>
    <random_number>
        <seed value="7"/>
    </random_number>
</configuration>
"#;

/// Writes the ring scene into `dir` (plain XML, netconvert's net, routes, configuration).
fn ring_scene(dir: &Path, period_s: u32) {
    std::fs::create_dir_all(dir).expect("mkdir");
    std::fs::write(dir.join("scene.nod.xml"), NODES).expect("nodes");
    std::fs::write(dir.join("scene.edg.xml"), edges_xml()).expect("edges");
    let install = support::install();
    let built = build_net(&install.netconvert(), install.sumo_home(), dir, &[], "ring")
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(built.warnings.is_empty(), "{:?}", built.warnings);
    std::fs::write(dir.join("scene.rou.xml"), routes_xml(period_s)).expect("routes");
    std::fs::write(dir.join("scene.sumocfg"), SUMOCFG).expect("sumocfg");
}

fn read_json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// `diabench run` on `scene` (the default end, 3600 s), with extra arguments; its stderr.
fn run(scene: &Path, out: &Path, extra: &[&str]) -> String {
    let (scene, out) = (scene.display().to_string(), out.display().to_string());
    let args = [&["run", "--scenario", &scene, "--out", &out][..], extra].concat();
    let o = diabench(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    stderr(&o)
}

#[test]
fn a_gridlocked_external_scene_ends_early_with_the_deadlock_in_its_results() {
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = dir.path().join("ring");
    ring_scene(&scene, 4);

    let out = dir.path().join("out");
    let err = run(&scene, &out, &[]);
    assert!(err.contains("deadlock: "), "{err}");
    let timing = read_json(&out.join("timing.json"));
    let counts = &timing["counts"];
    let deadlock = &counts["deadlock"];
    let at_s = deadlock["at_s"].as_f64().expect("deadlock.at_s");
    let still_s = deadlock["still_s"].as_f64().expect("deadlock.still_s");
    // Ended where the standstill reached the limit (120 s: the ring's cycle is 90 s),
    // minutes into the run rather than at the 3600 s cap.
    assert!(at_s < 600.0, "{timing}");
    assert!((still_s - 120.0).abs() < 0.15, "{timing}");
    assert_eq!(
        timing["timing"]["simulated_s"].as_f64(),
        Some(at_s),
        "{timing}"
    );
    // Everyone still in the network stands.
    let standing = deadlock["vehicles"].as_u64().expect("deadlock.vehicles");
    let left = counts["departed"].as_u64().unwrap_or(0) - counts["arrived"].as_u64().unwrap_or(0);
    assert!(standing > 0 && standing == left, "{timing}");

    // Scored, the run's result records it for the report.
    let scored = dir.path().join("scored");
    run(&scene, &scored, &["--predictors", "cv"]);
    let metrics = read_json(&scored.join("metrics.json"));
    assert_eq!(metrics["run"]["deadlock"], *deadlock, "{}", metrics["run"]);
}

#[test]
fn the_same_ring_under_light_demand_empties_with_no_deadlock() {
    // A vehicle every 30 s per entry: red waits (42 s phases), but the ring never fills.
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = dir.path().join("ring");
    ring_scene(&scene, 30);
    let out = dir.path().join("out");
    let err = run(&scene, &out, &[]);
    assert!(!err.contains("deadlock"), "{err}");
    let timing = read_json(&out.join("timing.json"));
    assert!(timing["counts"].get("deadlock").is_none(), "{timing}");
    assert_eq!(timing["counts"]["departed"], 40, "{timing}");
    assert_eq!(timing["counts"]["arrived"], 40, "{timing}");
    assert!(timing["timing"]["simulated_s"].as_f64().unwrap_or(3600.0) < 600.0);
}
