//! External test sets: a suite set with `scenes = "DIR"` runs the user's own scenes (here
//! the arterial shipped in sumo_nets/) and reports them as a family of their own.

use std::path::Path;

use diabench_tests::support::{self, stderr};

use crate::bench::{bench_suite, report};

fn external_suite(dir: &Path, scenes: &Path) -> std::path::PathBuf {
    let suite = dir.join("external.toml");
    let text = format!(
        "name = \"external\"\nseed = 1\n\n[[set]]\nrole = \"test\"\nname = \"arterial\"\nscenes = \"{}\"\n",
        scenes.display()
    );
    std::fs::write(&suite, text).expect("suite");
    suite
}

#[test]
fn the_shipped_arterial_runs_as_a_family_with_its_regulation_read_from_the_net() {
    let dir = tempfile::tempdir().expect("tempdir");
    let arterial = support::repo_root().join("sumo_nets/arterial");
    let suite = external_suite(dir.path(), &arterial);
    let out = dir.path().join("out");
    let args = ["--predictors", "cv,nearest", "--end", "120", "--jobs", "2"];
    let o = bench_suite(&suite, &out, &args);
    assert!(o.status.success(), "{}", stderr(&o));
    let r = report(&out);
    let rows = r["results"].as_array().expect("rows");
    let all = rows
        .iter()
        .find(|row| {
            row["predictor"] == "cv"
                && row["family"] == "arterial"
                && row["regulation"] == "all"
                && row["horizon"] == "all"
        })
        .expect("an arterial row");
    // peak/ and offpeak/ are scenes; src/ (plain XML) is not.
    assert_eq!(all["counts"]["runs"], 2, "{all}");
    assert!(all["counts"]["events"].as_u64().unwrap_or(0) > 0, "{all}");
    // Two runs are fewer than the default min_runs (5): a value, no interval.
    assert!(all["metrics"]["accuracy"]["value"].is_number());
    assert!(all["metrics"]["accuracy"]["ci"].is_null());
    assert!(
        rows.iter()
            .any(|row| row["family"] == "arterial" && row["regulation"] == "priority+traffic-light"),
        "the regulation comes from the net's junction types"
    );
}

#[test]
fn an_external_folder_without_a_runnable_scene_fails_naming_what_is_wrong() {
    let dir = tempfile::tempdir().expect("tempdir");
    let empty = dir.path().join("empty");
    std::fs::create_dir_all(empty.join("notes")).expect("mkdir");
    let out = dir.path().join("out");
    let o = bench_suite(
        &external_suite(dir.path(), &empty),
        &out,
        &["--predictors", "cv"],
    );
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("holds no scene"), "{}", stderr(&o));
    assert!(
        stderr(&o).contains(&empty.display().to_string()),
        "{}",
        stderr(&o)
    );

    // A scene whose network SUMO (and our parser) rejects: that scene fails, named.
    let broken = dir.path().join("broken");
    let scene = broken.join("bad");
    std::fs::create_dir_all(&scene).expect("mkdir");
    std::fs::write(scene.join("bad.net.xml"), "<net><edge id=").expect("net");
    std::fs::write(scene.join("bad.rou.xml"), "<routes/>").expect("routes");
    let out = dir.path().join("out2");
    let o = bench_suite(
        &external_suite(dir.path(), &broken),
        &out,
        &["--predictors", "cv"],
    );
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(stderr(&o).contains("bad.net.xml"), "{}", stderr(&o));

    // A net that parses, with routes SUMO rejects: the scene fails with SUMO's reason
    // and both files named.
    let rejected = dir.path().join("rejected");
    let scene = rejected.join("s1");
    std::fs::create_dir_all(&scene).expect("mkdir");
    std::fs::copy(
        support::repo_root().join("sumo_nets/arterial/arterial.net.xml"),
        scene.join("arterial.net.xml"),
    )
    .expect("net");
    std::fs::write(
        scene.join("r.rou.xml"),
        r#"<routes><vType id="car"/><flow id="f" type="car" from="NO_SUCH_EDGE" to="J2_E" begin="0" end="60" period="2"/></routes>"#,
    )
    .expect("routes");
    let out = dir.path().join("out3");
    let args = ["--predictors", "cv", "--end", "30"];
    let o = bench_suite(&external_suite(dir.path(), &rejected), &out, &args);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    for named in ["r.rou.xml", "arterial.net.xml", "NO_SUCH_EDGE"] {
        assert!(stderr(&o).contains(named), "{named}: {}", stderr(&o));
    }
}
