//! scenario-gen through `diabench generate` and its library, against the real netconvert
//! and SUMO.

use std::path::{Path, PathBuf};
use std::process::Command;

use diabench_tests::support::{self, diabench, stderr, stdout};
use scenario_gen::demand::routes_xml;
use scenario_gen::families::{self, Family};
use scenario_gen::netconvert::build_net;
use scenario_gen::sample::Sampler;
use scenario_gen::validate::check_net;
use scenario_gen::{Regulation, Spec, Suite, generate_scene};
use sumo_bridge::{SimInput, StartOptions, StateFields, SumoSession};

fn generate(args: &[&str]) -> Vec<PathBuf> {
    let out = diabench(&[&["generate"], args].concat());
    assert!(out.status.success(), "generate {args:?}: {}", stderr(&out));
    stdout(&out).lines().map(PathBuf::from).collect()
}

fn read_json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// (inserted, running, collisions) after `end` s from the plain `sumo` binary's statistics.
fn sumo_binary_counts(scene: &Path, end: u32) -> (u64, u64, u64) {
    let stats = scene.join("stats.xml");
    let install = support::install();
    let out = Command::new(install.sumo_binary())
        .current_dir(scene)
        .env("SUMO_HOME", install.sumo_home())
        .args([
            "-c",
            "scene.sumocfg",
            "--end",
            &end.to_string(),
            "--statistic-output",
        ])
        .arg(&stats)
        .output()
        .expect("run sumo");
    assert!(out.status.success(), "{}", stderr(&out));
    let text = std::fs::read_to_string(&stats).expect("statistics");
    let attr = |element: &str, name: &str| -> u64 {
        let start = text
            .find(&format!("<{element} "))
            .unwrap_or_else(|| panic!("no <{element}>"));
        let rest = &text[start..];
        let key = format!(" {name}=\"");
        let at = rest.find(&key).unwrap_or_else(|| panic!("no {name}")) + key.len();
        rest[at..]
            .split('"')
            .next()
            .and_then(|v| v.parse().ok())
            .expect("number")
    };
    (
        attr("vehicles", "inserted"),
        attr("vehicles", "running"),
        attr("safety", "collisions"),
    )
}

#[test]
fn every_family_and_regulation_generates_validates_and_runs_like_plain_sumo() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().to_str().expect("utf-8");
    for family in Family::ALL {
        let scenes = generate(&["--family", family.name(), "--seed", "11", "--out", out]);
        assert_eq!(
            scenes.len(),
            family.regulations().len(),
            "{}",
            family.name()
        );
        for (scene, regulation) in scenes.iter().zip(family.regulations()) {
            for file in [
                "scene.net.xml",
                "scene.rou.xml",
                "scene.sumocfg",
                "scenario.json",
            ] {
                assert!(scene.join(file).is_file(), "{}/{file}", scene.display());
            }
            let record = read_json(&scene.join("scenario.json"));
            assert_eq!(record["family"], family.name());
            assert_eq!(record["regulation"], regulation.name());
            let checks = record["validation"]["checks"].as_array().expect("checks");
            assert!(checks.len() >= 5, "static and run checks recorded");
            assert!(checks.iter().all(|c| c["passed"] == true), "{checks:?}");
            assert_eq!(record["validation"]["run"]["collisions"], 0);
        }
        // The harness and `sumo -c scene.sumocfg` simulate the same thing.
        let scene = &scenes[0];
        let summary: serde_json::Value = serde_json::from_str(&stdout(&diabench(&[
            "simulate",
            "--scenario",
            scene.to_str().expect("utf-8"),
            "--end",
            "90",
        ])))
        .expect("simulate JSON");
        let (inserted, running, collisions) = sumo_binary_counts(scene, 90);
        let departed = summary["departed"].as_u64().expect("departed");
        let arrived = summary["arrived"].as_u64().expect("arrived");
        assert_eq!(
            (departed, departed - arrived, 0),
            (inserted, running, collisions),
            "{}",
            scene.display()
        );
        assert!(departed > 0);
    }
}

#[test]
fn same_spec_and_seed_give_byte_identical_files_and_other_seeds_differ() {
    let dir = tempfile::tempdir().expect("tempdir");
    let run = |name: &str, seed: &str| {
        let out = dir.path().join(name);
        generate(&[
            "--family",
            "roundabout",
            "--regulation",
            "yield",
            "--seed",
            seed,
            "--out",
            out.to_str().expect("utf-8"),
        ])
    };
    let (a, b, c) = (run("a", "5"), run("b", "5"), run("c", "6"));
    let read = |scene: &Path, file: &str| std::fs::read(scene.join(file)).expect("read");
    for file in [
        "scene.net.xml",
        "scene.rou.xml",
        "scene.sumocfg",
        "scenario.json",
        "scene.nod.xml",
        "scene.edg.xml",
    ] {
        assert_eq!(
            read(&a[0], file),
            read(&b[0], file),
            "{file} differs between identical runs"
        );
    }
    for file in ["scene.net.xml", "scene.rou.xml", "scene.nod.xml"] {
        assert_ne!(
            read(&a[0], file),
            read(&c[0], file),
            "{file} is the same for another seed"
        );
    }
}

#[test]
fn sampled_nets_build_without_warnings_and_pass_static_checks_over_many_seeds() {
    let install = support::install();
    let dir = tempfile::tempdir().expect("tempdir");
    let mut built = 0;
    for family in Family::ALL {
        let spec = Spec::for_family(family, vec![], 0, 1).expect("spec");
        for seed in 0..6u64 {
            for &regulation in family.regulations() {
                let mut sampler = Sampler::new(seed * 7919 + 13);
                let bp = families::build(&spec, regulation, &mut sampler)
                    .expect("default ranges sample");
                routes_xml(&bp.approaches, &spec.drivers, 60.0, &mut sampler).expect("demand");
                let scene =
                    dir.path()
                        .join(format!("{}-{}-{seed}", family.name(), regulation.name()));
                std::fs::create_dir_all(&scene).expect("mkdir");
                std::fs::write(scene.join("scene.nod.xml"), bp.plain.nodes_xml()).expect("write");
                std::fs::write(scene.join("scene.edg.xml"), bp.plain.edges_xml()).expect("write");
                if let Some(c) = bp.plain.connections_xml() {
                    std::fs::write(scene.join("scene.con.xml"), c).expect("write");
                }
                let run = build_net(
                    &install.netconvert(),
                    install.sumo_home(),
                    &scene,
                    &bp.netconvert_args,
                    "t",
                )
                .expect("netconvert");
                assert!(
                    run.warnings.is_empty(),
                    "{}: {:?}",
                    scene.display(),
                    run.warnings
                );
                let net = sumo_net::Net::from_file(&scene.join("scene.net.xml")).expect("parse");
                for outcome in check_net(&net, &bp.checks) {
                    assert!(outcome.passed, "{}: {outcome:?}", scene.display());
                }
                built += 1;
            }
        }
    }
    assert_eq!(built, 6 * 16);
}

#[test]
fn shipped_specs_and_suites_parse() {
    let root = support::repo_root().join("scenarios");
    let mut specs = 0;
    for entry in std::fs::read_dir(&root).expect("scenarios/") {
        let path = entry.expect("entry").path();
        if path.extension().is_some_and(|e| e == "toml") {
            Spec::load(&path).unwrap_or_else(|e| panic!("{e}"));
            specs += 1;
        }
    }
    assert_eq!(specs, 4, "one spec per family");
    for suite in ["default", "ci"] {
        let path = root.join("suites").join(format!("{suite}.toml"));
        let suite = Suite::load(&path).unwrap_or_else(|e| panic!("{e}"));
        assert!(
            suite
                .sets
                .iter()
                .any(|s| s.role == scenario_gen::Role::Train)
        );
        assert!(
            suite
                .sets
                .iter()
                .any(|s| s.role == scenario_gen::Role::Test)
        );
    }
}

#[test]
fn a_malformed_spec_exits_1_naming_file_line_and_field() {
    let dir = tempfile::tempdir().expect("tempdir");
    let spec = dir.path().join("bad.toml");
    std::fs::write(
        &spec,
        "family = \"roundabout\"\n[geometry]\nlegs = [3, 12]\n",
    )
    .expect("write");
    let out = diabench(&[
        "generate",
        "--spec",
        spec.to_str().expect("utf-8"),
        "--out",
        dir.path().to_str().expect("utf-8"),
    ]);
    assert_eq!(out.status.code(), Some(1));
    let err = stderr(&out);
    for needle in ["bad.toml", "line 3", "geometry.legs"] {
        assert!(err.contains(needle), "{err}");
    }
    let out = diabench(&[
        "generate",
        "--family",
        "roundabout",
        "--regulation",
        "zipper",
        "--out",
        "x",
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(stderr(&out).contains("zipper"), "{}", stderr(&out));
}

#[test]
fn an_external_folder_with_net_and_routes_runs() {
    let dir = tempfile::tempdir().expect("tempdir");
    for file in ["scene.net.xml", "scene.rou.xml"] {
        std::fs::copy(
            support::fixture("t_priority_stop").join(file),
            dir.path().join(file),
        )
        .expect("copy");
    }
    let out = diabench(&[
        "simulate",
        "--scenario",
        dir.path().to_str().expect("utf-8"),
        "--end",
        "30",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let summary: serde_json::Value = serde_json::from_str(&stdout(&out)).expect("JSON");
    assert_eq!(summary["steps"], 300);
}

/// Issue 33's case: the first draw of the default suite's traffic-light roundabout 0
/// (`roundabout-3to5`) gridlocks after its demand ends (41 vehicles from 318.4 s), which
/// a fixed 200 s validation run never saw; it trained the shipped model. The validation
/// run now goes on until the network empties, so the draw is rejected and redrawn.
#[test]
fn the_default_suites_gridlocking_draw_is_redrawn_with_the_reason_recorded() {
    let suite = Suite::load(&support::repo_root().join("scenarios/suites/default.toml"))
        .unwrap_or_else(|e| panic!("{e}"));
    let spec = suite
        .sets
        .iter()
        .find(|s| s.name == "roundabout-3to5")
        .and_then(|s| s.spec())
        .expect("the roundabout-3to5 set");
    let dir = tempfile::tempdir().expect("tempdir");
    let install = support::install();
    let _sumo = support::sumo_lock();
    // As `diabench generate` validates: positions for the interaction count.
    let fields = StateFields {
        pose: true,
        next_signal: false,
    };
    let start = |cfg: &Path| {
        SumoSession::start(
            &StartOptions::new(SimInput::Config(cfg.to_path_buf())).with_fields(fields),
        )
        .map_err(|e| e.to_string())
    };
    let scene = generate_scene(
        spec,
        Regulation::TrafficLight,
        0,
        dir.path(),
        &install,
        start,
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        scene.record.rejected_attempts,
        [
            "scene roundabout-traffic-light-s4075658508349199204-000 failed validation: \
             empties: gridlock: 41 vehicles stood still from 318.4 s for 120 s"
        ]
    );
    // The draw kept empties, and scenario.json says when.
    let record = read_json(&scene.dir.join("scenario.json"));
    let drain = &record["validation"]["drain"];
    let emptied = drain["emptied_s"].as_f64().expect("emptied_s");
    assert!(
        emptied > 300.0 && emptied < drain["bound_s"].as_f64().unwrap_or(0.0),
        "{drain}"
    );
    assert!(drain["standstill"].is_null(), "{drain}");
}
