//! The `diabench` binary: exit codes, messages and JSON outputs.

use diabench_tests::support::{self, diabench, stderr, stdout};

#[test]
fn doctor_passes_on_the_built_tree() {
    let out = diabench(&["doctor"]);
    assert!(out.status.success(), "{}{}", stdout(&out), stderr(&out));
    let text = stdout(&out);
    for check in [
        "venv",
        "python",
        "libpython",
        "libsumo",
        "sumo",
        "netconvert",
    ] {
        assert!(
            text.lines()
                .any(|l| l.starts_with("ok") && l.contains(check)),
            "{text}"
        );
    }
}

#[test]
fn doctor_fails_naming_the_fix_without_a_venv() {
    let out = std::process::Command::new(support::diabench_bin())
        .arg("doctor")
        .env("DIABENCH_VENV", "/nonexistent/venv")
        .output()
        .expect("run");
    assert_eq!(out.status.code(), Some(1));
    assert!(stdout(&out).contains("make build"), "{}", stdout(&out));
}

#[test]
fn net_prints_the_contract_summary() {
    let net = support::fixture("t_priority_stop/scene.net.xml");
    let out = diabench(&["net", net.to_str().expect("utf-8 path")]);
    assert!(out.status.success(), "{}", stderr(&out));
    let json: serde_json::Value = serde_json::from_str(&stdout(&out)).expect("JSON");
    for (key, value) in [
        ("edges", 6),
        ("lanes", 6),
        ("junctions", 4),
        ("connections", 6),
    ] {
        assert_eq!(json[key], value, "{key}");
    }
    assert_eq!(json["traffic_lights"], 0);
    assert_eq!(json["roundabouts"], 0);
}

#[test]
fn net_on_a_broken_file_exits_1_with_the_position() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("cut.net.xml");
    std::fs::write(&path, "<net>\n<edge id=\"a\">\n<lane id=\"a_0\"").expect("write");
    let out = diabench(&["net", path.to_str().expect("utf-8")]);
    assert_eq!(out.status.code(), Some(1));
    let err = stderr(&out);
    assert!(
        err.starts_with("error: ") && err.contains("cut.net.xml"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn simulate_reports_counts_and_is_deterministic() {
    let scene = support::fixture("t_priority_stop");
    let args = [
        "simulate",
        "--scenario",
        scene.to_str().expect("utf-8"),
        "--end",
        "120",
    ];
    let a: serde_json::Value = serde_json::from_str(&stdout(&diabench(&args))).expect("JSON");
    let b: serde_json::Value = serde_json::from_str(&stdout(&diabench(&args))).expect("JSON");
    assert_eq!(a["fingerprint"], b["fingerprint"]);
    assert_eq!(a["steps"], 1200);
    assert_eq!(a["collisions"], 0);
    assert_eq!(a["teleports"], 0);
    assert!(a["departed"].as_u64().unwrap_or(0) > 0);
}

#[test]
fn simulate_on_a_missing_folder_exits_1() {
    let out = diabench(&["simulate", "--scenario", "/nonexistent/scene"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        stderr(&out).contains("/nonexistent/scene"),
        "{}",
        stderr(&out)
    );
}

#[test]
fn every_subcommand_has_help() {
    for sub in ["doctor", "net", "simulate", "bench-bridge"] {
        let out = diabench(&[sub, "--help"]);
        assert!(out.status.success(), "{sub} --help");
        assert!(stdout(&out).contains("Usage"), "{sub}");
    }
}
