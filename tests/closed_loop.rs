//! `diabench run --closed-loop`: the gap-acceptance planner acting on a predictor's
//! answers in SUMO. On a hand-built conflict (one controlled minor-road vehicle, one
//! major-road vehicle a second behind it in time), a predictor that says the major
//! vehicle passes ahead makes the planner stop and one that says it passes behind makes
//! it go, and that wrong "go" shows as the PET and the hard braking the scorer reports;
//! runs are deterministic; SUMO's own drivers collide with nobody on the CI scenes.

use std::path::{Path, PathBuf};

use diabench_tests::support::{self, diabench, repo_root, stderr};

/// The stop-sign T of `sumo_nets/t_priority_stop` with two vehicles: `minor` (S → E, a
/// right turn merging into the major road) at t = 0, `major` (W → E) at `offset` s.
fn conflict_scene(dir: &Path, offset: f64) -> PathBuf {
    let scene = dir.join(format!("conflict-{offset}"));
    std::fs::create_dir_all(&scene).expect("scene dir");
    let fixture = support::fixture("t_priority_stop");
    std::fs::copy(fixture.join("scene.net.xml"), scene.join("scene.net.xml")).expect("net");
    let config = std::fs::read_to_string(fixture.join("scene.sumocfg")).expect("sumocfg");
    std::fs::write(
        scene.join("scene.sumocfg"),
        config.replace("<end value=\"600\"/>", "<end value=\"60\"/>"),
    )
    .expect("sumocfg");
    std::fs::write(
        scene.join("scene.rou.xml"),
        format!(
            r#"<routes>
  <vType id="car" vClass="passenger" sigma="0" speedDev="0"/>
  <vehicle id="minor" type="car" depart="0" departSpeed="max"><route edges="SC CE"/></vehicle>
  <vehicle id="major" type="car" depart="{offset}" departSpeed="max"><route edges="WC CE"/></vehicle>
</routes>
"#
        ),
    )
    .expect("routes");
    scene
}

fn gap_sayer(class: &str) -> String {
    let file = repo_root().join("tests/py_predictors/gap_sayers.py");
    format!("{class}=py:{}:{class}", file.display())
}

/// `diabench run --closed-loop` of `scene` into `out` with `more` arguments; its
/// closed_loop.json.
fn closed_loop(scene: &Path, out: &Path, more: &[&str]) -> serde_json::Value {
    let mut args = vec![
        "run",
        "--scenario",
        scene.to_str().expect("utf-8"),
        "--closed-loop",
        "--out",
        out.to_str().expect("utf-8"),
    ];
    args.extend_from_slice(more);
    let run = diabench(&args);
    assert!(run.status.success(), "{}", stderr(&run));
    let text = std::fs::read_to_string(out.join("closed_loop.json")).expect("closed_loop.json");
    serde_json::from_str(&text).expect("JSON")
}

#[test]
fn a_predictor_saying_ahead_stops_the_planner_and_a_wrong_behind_goes_into_the_conflict() {
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = conflict_scene(dir.path(), 1.0);
    let (ahead, behind) = (gap_sayer("PassesAhead"), gap_sayer("PassesBehind"));
    let list = format!("{ahead},{behind}");
    let record = closed_loop(
        &scene,
        &dir.path().join("out"),
        &[
            "--predictors",
            &list,
            "--control-from",
            "SC",
            "--control-every",
            "1",
        ],
    );
    let runs = record["runs"].as_array().expect("runs");
    let drivers: Vec<&str> = runs
        .iter()
        .map(|r| r["driver"].as_str().expect("driver"))
        .collect();
    assert_eq!(drivers, ["sumo", "PassesAhead", "PassesBehind"]);
    for r in runs {
        let vehicles = r["vehicles"].as_array().expect("vehicles");
        assert_eq!(
            vehicles.len(),
            1,
            "only the minor-road vehicle is controlled"
        );
        assert_eq!(vehicles[0]["id"], "minor");
        assert_eq!(r["counts"]["teleports"], 0);
        assert_eq!(r["vehicles"][0]["deadlocked"], false);
    }
    // The reference run scores the predictors open loop (the prior joins them); with two
    // predictors there is no rank correlation to give.
    let scored: Vec<&str> = runs[0]["open_loop"]
        .as_array()
        .expect("open-loop scores")
        .iter()
        .map(|o| o["predictor"].as_str().expect("name"))
        .collect();
    assert_eq!(scored, ["PassesAhead", "PassesBehind", "prior"]);
    assert_eq!(record["agreement"][0]["threshold"], 0.5);
    assert_eq!(record["agreement"][0]["rho"], serde_json::Value::Null);
    let minor = |r: &serde_json::Value| r["vehicles"][0].clone();
    let (by_sumo, stopped, went) = (minor(&runs[0]), minor(&runs[1]), minor(&runs[2]));
    // SUMO's own driver stops at the stop sign and lets the major vehicle by.
    assert_eq!(by_sumo["collided"], false);
    assert!(by_sumo["pet_s"].as_f64().expect("PET") >= 1.5, "{by_sumo}");
    // "The major vehicle passes ahead": the planner stops; nobody brakes hard for it.
    assert!(runs[1]["decisions"]["stop"].as_u64().expect("stops") > 0);
    assert_eq!(stopped["hard_brakes_imposed"], 0, "{stopped}");
    assert!(stopped["pet_s"].as_f64().expect("PET") >= 1.5, "{stopped}");
    // "It passes behind": the planner goes, never stops, and takes the major vehicle's
    // gap: a PET under 1 s, and the major vehicle brakes hard.
    assert_eq!(runs[2]["decisions"]["stop"], 0);
    assert!(went["pet_s"].as_f64().expect("PET") < 1.0, "{went}");
    assert!(
        went["hard_brakes_imposed"].as_u64().expect("brakes") > 0,
        "{went}"
    );
    assert!(
        went["delay_s"].as_f64().expect("delay") < stopped["delay_s"].as_f64().expect("delay"),
        "going is quicker than stopping"
    );
}

/// closed_loop.json without the wall times.
fn without_wall(mut record: serde_json::Value) -> serde_json::Value {
    for r in record["runs"].as_array_mut().expect("runs") {
        r.as_object_mut().expect("run").remove("wall_s");
    }
    record
}

#[test]
fn closed_loop_runs_are_deterministic_and_sumos_drivers_collide_with_nobody_on_the_ci_scenes() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (mut controlled, mut decisions) = (0, 0);
    for (i, scene) in support::scenes().iter().enumerate() {
        let out = dir.path().join(format!("s{i}"));
        let args = ["--predictors", "uniform,cv,nearest", "--end", "120"];
        let record = closed_loop(scene, &out, &args);
        let runs = record["runs"].as_array().expect("runs");
        let reference = &runs[0];
        assert_eq!(reference["driver"], "sumo");
        assert_eq!(
            reference["counts"]["collisions"],
            0,
            "{}: SUMO's own drivers collided",
            scene.display()
        );
        assert_eq!(reference["summary"]["collisions"], 0);
        for r in runs {
            assert_eq!(r["counts"]["teleports"], 0, "{}", scene.display());
            controlled += r["summary"]["vehicles"].as_u64().expect("vehicles");
            decisions += r["decisions"]["go"].as_u64().expect("go")
                + r["decisions"]["stop"].as_u64().expect("stop");
        }
        if i == 0 {
            let again = closed_loop(scene, &dir.path().join("again"), &args);
            assert_eq!(
                without_wall(again),
                without_wall(record),
                "{}",
                scene.display()
            );
        }
    }
    // The checks above were not vacuous: vehicles were controlled and decided for.
    assert!(
        controlled > 0 && decisions > 0,
        "{controlled} vehicles, {decisions} decisions"
    );
}

#[test]
fn a_threshold_outside_zero_exclusive_to_one_exits_1_naming_it() {
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = conflict_scene(dir.path(), 1.0);
    let out = dir.path().join("never");
    for (thresholds, named) in [("0.5,1.5", "--threshold 1.5"), ("0", "--threshold 0")] {
        let run = diabench(&[
            "run",
            "--scenario",
            scene.to_str().expect("utf-8"),
            "--closed-loop",
            "--predictors",
            "uniform",
            "--threshold",
            thresholds,
            "--out",
            out.to_str().expect("utf-8"),
        ]);
        assert_eq!(run.status.code(), Some(1), "{}", stderr(&run));
        assert!(stderr(&run).contains(named), "{}", stderr(&run));
        assert!(!out.join("closed_loop.json").exists());
    }
}
