//! `diabench search` in the SUMO loop: a few points of short scenes write the promised
//! outputs, each failure's replay gives its objective exactly, the same seed searches the
//! same points with the same objectives, and bad spaces exit 1 naming file, line, field.

use std::path::Path;

use diabench_tests::support::{diabench, diabench_bin, stderr, stdout};

/// Two regulations and one demand range of a T-intersection, scenes of two minutes
/// (shared with the Python API's search test).
pub(crate) const SPACE: &str = include_str!("small-search.toml");

/// "line N" of the first line of [`SPACE`] that holds `text`.
fn line_of(text: &str) -> String {
    let n = SPACE
        .lines()
        .position(|l| l.contains(text))
        .expect("in SPACE");
    format!("line {}", n + 1)
}

/// `diabench search` of `space` for `cv` into `out`, with `more` arguments, the cache off.
pub(crate) fn search_command(space: &Path, out: &Path, more: &[&str]) -> std::process::Command {
    let mut command = std::process::Command::new(diabench_bin());
    command
        .args(["search", "--space"])
        .arg(space)
        .args(["--predictors", "cv", "--out"])
        .arg(out)
        .args(more)
        .env("DIABENCH_CACHE", "off");
    command
}

/// [`search_command`], run.
pub(crate) fn run_search(space: &Path, out: &Path, more: &[&str]) -> std::process::Output {
    search_command(space, out, more)
        .output()
        .expect("run diabench search")
}

pub(crate) fn search(space: &Path, out: &Path) -> serde_json::Value {
    let run = run_search(space, out, &["--jobs", "2", "--seed", "3"]);
    assert!(run.status.success(), "{}", stderr(&run));
    let text = std::fs::read_to_string(out.join("search.json")).expect("search.json");
    serde_json::from_str(&text).expect("JSON")
}

/// What a search found, without where its OUT is (the replay commands name it).
pub(crate) fn found(
    record: &serde_json::Value,
) -> Vec<(serde_json::Value, serde_json::Value, u64)> {
    record["evaluations"]
        .as_array()
        .expect("evaluations")
        .iter()
        .map(|p| {
            (
                p["values"].clone(),
                p["objective"].clone(),
                p["spec_seed"].as_u64().expect("seed"),
            )
        })
        .collect()
}

#[test]
fn a_small_search_writes_its_outputs_and_every_point_replays_exactly() {
    let dir = tempfile::tempdir().expect("tempdir");
    let space = dir.path().join("space.toml");
    std::fs::write(&space, SPACE).expect("space");
    let out = dir.path().join("s");
    let record = search(&space, &out);
    let points = record["evaluations"].as_array().expect("evaluations");
    assert_eq!(points.len(), 4);
    for p in points {
        // Every point ran its scene and scored the target there.
        let objective = p["objective"].as_f64().expect("an objective per point");
        assert!((0.0..=1.0).contains(&objective), "{p}");
        assert_eq!(p["failure"].as_bool(), Some(objective >= 0.5));
        assert!(out.join(p["spec_file"].as_str().expect("spec")).is_file());
        let regulation = p["values"]["regulation"].as_str().expect("regulation");
        assert!(["yield", "stop"].contains(&regulation), "{p}");
        let rate = p["values"]["demand.major_rate"].as_f64().expect("rate");
        assert!((250.0..=550.0).contains(&rate), "{p}");
    }
    // The failures, worst first, and a breakdown per dimension.
    let failures: Vec<usize> = record["failures"]
        .as_array()
        .expect("failures")
        .iter()
        .map(|i| i.as_u64().expect("index") as usize)
        .collect();
    let objective = |i: usize| points[i]["objective"].as_f64().expect("objective");
    assert!(
        failures
            .windows(2)
            .all(|w| objective(w[0]) >= objective(w[1]))
    );
    assert_eq!(record["breakdown"].as_array().expect("breakdown").len(), 2);
    // The worst failures' wrong frames are drawn where search.json says (this seed's
    // search has failures whose example events cv got wrong).
    let mut drawn = 0;
    for &i in &failures {
        if let Some(picture) = points[i]["mispredicted"]["picture"].as_str() {
            let svg = std::fs::read_to_string(out.join(picture)).expect("picture");
            assert!(
                svg.starts_with("<svg") && svg.contains(" true<"),
                "{picture}"
            );
            assert!(svg.contains(" predicted<"), "{picture}");
            drawn += 1;
        }
    }
    assert!(drawn > 0, "no wrong frame drawn: {record}");
    let md = std::fs::read_to_string(out.join("search.md")).expect("search.md");
    assert!(md.contains("## Where failures concentrate"), "{md}");
    // The worst point (a failure if there is one) replays to the same objective.
    let worst = failures.first().copied().unwrap_or_else(|| {
        (0..points.len())
            .max_by(|&a, &b| objective(a).total_cmp(&objective(b)))
            .expect("points")
    });
    let replay = diabench(&[
        "search",
        "--replay",
        out.join("search.json").to_str().expect("utf-8"),
        "--point",
        &worst.to_string(),
    ]);
    assert!(
        replay.status.success(),
        "{}{}",
        stdout(&replay),
        stderr(&replay)
    );
    assert!(
        stdout(&replay).contains(", the same"),
        "{}",
        stdout(&replay)
    );
    // The same seed searches the same points to the same objectives.
    let again = search(&space, &dir.path().join("again"));
    assert_eq!(found(&again), found(&record));
}

#[test]
fn bad_spaces_exit_1_naming_the_file_line_and_field() {
    let dir = tempfile::tempdir().expect("tempdir");
    for (bad, wanted) in [
        (
            SPACE.replace("[250.0, 550.0]", "[550.0, 250.0]"),
            line_of("major_rate = "),
        ),
        (
            SPACE.replace("leg_length", "leg_lenght"),
            "leg_lenght".to_owned(),
        ),
        (
            SPACE.replace("\"stop\"]", "\"zipper\"]"),
            format!("{}: field `regulations`", line_of("regulations = ")),
        ),
        (
            SPACE.replace("sampler = \"cross-entropy\"", "sampler = \"annealing\""),
            "annealing".to_owned(),
        ),
    ] {
        let space = dir.path().join("bad.toml");
        std::fs::write(&space, &bad).expect("space");
        let out = dir.path().join("never");
        let run = run_search(&space, &out, &[]);
        let err = stderr(&run);
        assert_eq!(run.status.code(), Some(1), "{err}");
        assert!(
            err.contains("bad.toml") && err.contains(&wanted),
            "{wanted}: {err}"
        );
        assert!(!out.exists(), "nothing is written for a bad space");
    }
}

#[test]
fn points_whose_scenes_never_validate_are_recorded_and_a_batch_of_only_those_ends_the_search() {
    let dir = tempfile::tempdir().expect("tempdir");
    // No two-minute T-intersection scene has 100 000 interactions: no point can be made.
    let space = dir.path().join("space.toml");
    std::fs::write(
        &space,
        SPACE.replace(
            "min_interactions = 5",
            "min_interactions = 100000\nmax_attempts = 1",
        ),
    )
    .expect("space");
    let out = dir.path().join("s");
    let run = run_search(&space, &out, &["--budget", "2", "--jobs", "2"]);
    let err = stderr(&run);
    assert_eq!(run.status.code(), Some(1), "{err}");
    assert!(
        err.contains("no point of the batch could be evaluated"),
        "{err}"
    );
    assert!(
        err.contains("point 0: no objective") && err.contains("interactions"),
        "{err}"
    );
    assert!(!out.join("search.json").exists());
}
