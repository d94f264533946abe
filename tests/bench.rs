//! The benchmark end to end on the tiny CI suite: determinism across worker counts,
//! resume after a lost worker, the regression gate, and clear errors on bad input.

use std::path::Path;

use diabench_tests::support::{self, diabench, stderr, stdout};

pub(crate) fn suite() -> String {
    support::repo_root()
        .join("scenarios/suites/ci.toml")
        .to_string_lossy()
        .into_owned()
}

fn bench(out: &Path, extra: &[&str]) -> std::process::Output {
    bench_suite(Path::new(&suite()), out, extra)
}

pub(crate) fn bench_suite(suite: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    let (suite_s, out_s) = (suite.to_string_lossy(), out.to_string_lossy());
    let mut args = vec!["bench", "--suite", &suite_s, "--out", &out_s];
    args.extend_from_slice(extra);
    diabench(&args)
}

pub(crate) fn report(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("report.json")).expect("report.json");
    serde_json::from_str(&text).expect("JSON")
}

/// The parts of a report that must not depend on how it was run.
pub(crate) fn stable(
    r: &serde_json::Value,
) -> (
    serde_json::Value,
    serde_json::Value,
    serde_json::Value,
    serde_json::Value,
) {
    (
        r["results"].clone(),
        r["comparisons"].clone(),
        r["suite"].clone(),
        r["seed"].clone(),
    )
}

/// The loop's stages (bench::speed::STAGES) are all in the timing, they are disjoint
/// parts of each run's wall (so they never sum past it), and `speed` shows what is left.
fn every_second_of_the_wall_is_in_a_named_stage(report: &serde_json::Value) {
    let timing = &report["timing"];
    let stages = [
        "setup_s",
        "sumo_start_s",
        "sumo_step_s",
        "state_read_s",
        "bridge_other_s",
        "extraction_s",
        "input_sampling_s",
        "graph_building_s",
        "prediction_store_s",
        "scoring_s",
        "keeping_s",
        "sumo_close_s",
    ];
    let get = |k: &str| {
        timing[k]
            .as_f64()
            .unwrap_or_else(|| panic!("timing has no {k}: {timing}"))
    };
    let predictors: f64 = timing
        .as_object()
        .expect("timing")
        .iter()
        .filter(|(k, _)| k.starts_with("prediction_s."))
        .map(|(_, v)| v.as_f64().expect("seconds"))
        .sum();
    let named = stages.iter().map(|k| get(k)).sum::<f64>() + predictors;
    let wall = get("wall_s");
    assert!(predictors > 0.0 && named > 0.0, "{timing}");
    assert!(
        named <= wall + 1e-6 * wall.max(1.0),
        "named {named} > wall {wall}: {timing}"
    );
}

#[test]
fn one_and_two_workers_give_the_same_report_and_resume_completes_a_lost_scene() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    let o = bench(&a, &["--jobs", "1"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = bench(&b, &["--jobs", "2"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (ra, rb) = (report(&a), report(&b));
    assert_eq!(stable(&ra), stable(&rb));
    // Schema of the contract.
    for key in ["suite", "seed", "versions", "results", "timing"] {
        assert!(ra.get(key).is_some(), "{key}");
    }
    every_second_of_the_wall_is_in_a_named_stage(&ra);
    let row = &ra["results"][0];
    for key in [
        "predictor",
        "family",
        "regulation",
        "horizon",
        "counts",
        "metrics",
    ] {
        assert!(row.get(key).is_some(), "{key}");
    }
    for key in [
        "runs",
        "events",
        "frames",
        "dropped_frames",
        "collisions",
        "teleports",
    ] {
        assert!(row["counts"].get(key).is_some(), "{key}");
    }
    for metric in [
        "accuracy",
        "top2_accuracy",
        "nll_class",
        "brier",
        "ece",
        "rmse_t",
        "std_t",
        "rmse_s1",
        "std_s1",
        "rmse_s2",
        "std_s2",
        "nll_gmm",
        "coverage_50",
        "coverage_90",
        "anticipation_s",
        "flip_rate",
    ] {
        assert!(
            row["metrics"][metric]["ci"]
                .as_array()
                .is_some_and(|c| c.len() == 2),
            "{metric}"
        );
    }
    assert!(
        std::fs::read_to_string(a.join("report.md"))
            .expect("md")
            .contains("## Reading")
    );
    // report.html: one file with its data inline and nothing fetched; its drill-down
    // comes from the simulation alone, so it is the same whatever the worker count.
    let html = std::fs::read_to_string(a.join("report.html")).expect("html");
    assert!(html.contains("<script type=\"application/json\" id=\"data\">"));
    assert!(!html.contains("src=\"http") && !html.contains("href=\"http"));
    let drills = |out: &std::path::Path| -> Vec<serde_json::Value> {
        let mut files: Vec<_> = std::fs::read_dir(out.join("runs/t-intersection"))
            .expect("runs")
            .filter_map(Result::ok)
            .map(|e| e.path())
            .collect();
        files.sort();
        files
            .iter()
            .map(|f| {
                let run: serde_json::Value =
                    serde_json::from_slice(&std::fs::read(f).expect("run")).expect("json");
                run["drill"].clone()
            })
            .collect()
    };
    assert!(
        drills(&a)
            .iter()
            .any(|d| d["events"].as_array().is_some_and(|e| !e.is_empty()))
    );
    assert_eq!(drills(&a), drills(&b));
    // A worker lost its scene: its result is gone. --resume runs only that scene.
    let runs: Vec<_> = std::fs::read_dir(b.join("runs/t-intersection"))
        .expect("runs")
        .filter_map(Result::ok)
        .map(|e| e.path())
        .collect();
    assert_eq!(runs.len(), 2);
    let kept_before = std::fs::read(&runs[1]).expect("kept");
    std::fs::remove_file(&runs[0]).expect("remove");
    let o = bench(&b, &["--jobs", "2", "--resume"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("scene runs: 1 run, 1 resumed"),
        "{}",
        stderr(&o)
    );
    assert_eq!(
        std::fs::read(&runs[1]).expect("kept"),
        kept_before,
        "the finished scene was left alone"
    );
    assert_eq!(stable(&report(&b)), stable(&ra));
}

#[test]
fn the_gate_passes_on_the_report_itself_and_fails_on_a_better_baseline() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("r");
    assert!(bench(&out, &["--jobs", "2"]).status.success());
    let report_path = out.join("report.json");
    let o = run_check(&report_path, &report_path, &[]);
    assert_eq!(o.status.code(), Some(0), "{}", stdout(&o));
    let mut better = report(&out);
    for row in better["results"].as_array_mut().expect("rows") {
        if let Some(v) = row["metrics"]["accuracy"]["value"].as_f64() {
            row["metrics"]["accuracy"]["value"] = serde_json::json!(v + 0.1);
        }
    }
    let baseline = dir.path().join("better.json");
    std::fs::write(&baseline, serde_json::to_string(&better).expect("JSON")).expect("write");
    let o = run_check(&report_path, &baseline, &[]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stdout(&o).contains("accuracy") && stdout(&o).contains("regression"),
        "{}",
        stdout(&o)
    );
    assert!(
        stdout(&o)
            .lines()
            .next()
            .is_some_and(|l| l.contains(" row(s) against ") && l.ends_with("; the worst:")),
        "a summary first: {}",
        stdout(&o)
    );
    // The same outcome as data (what Python's diabench.check reads), worst first.
    let o = run_check(&report_path, &baseline, &["--json"]);
    assert_eq!(o.status.code(), Some(1));
    let gate: serde_json::Value = serde_json::from_str(&stdout(&o)).expect("one JSON object");
    assert_eq!(gate["ok"], false);
    assert_eq!(gate["comparable"], true);
    let listed = gate["regressions"].as_array().expect("regressions");
    assert!(!listed.is_empty());
    assert!(
        listed
            .iter()
            .all(|g| g["text"].as_str().is_some_and(|t| t.contains("accuracy")))
    );
    let excess: Vec<f64> = listed.iter().filter_map(|g| g["excess"].as_f64()).collect();
    assert!(
        excess.windows(2).all(|w| w[0] >= w[1]),
        "worst first: {excess:?}"
    );
    // A baseline of another suite is named as such, not compared row by row.
    let mut other = report(&out);
    other["suite"] = serde_json::json!("default");
    let other_path = dir.path().join("other.json");
    std::fs::write(&other_path, serde_json::to_string(&other).expect("JSON")).expect("write");
    let o = run_check(&report_path, &other_path, &[]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stdout(&o).contains("come from different runs")
            && stdout(&o).contains("suite: \"ci\" in the report, \"default\" in the baseline")
            && !stdout(&o).contains("row missing"),
        "{}",
        stdout(&o)
    );
    let o = run_check(&report_path, &other_path, &["--json"]);
    assert_eq!(o.status.code(), Some(1));
    let gate: serde_json::Value = serde_json::from_str(&stdout(&o)).expect("one JSON object");
    assert_eq!(gate["comparable"], false);
    assert_eq!(gate["differences"][0]["what"], "suite");
    assert_eq!(gate["regressions"].as_array().map(Vec::len), Some(0));
}

/// `diabench check --report REPORT --baseline BASELINE EXTRA…`.
fn run_check(report: &Path, baseline: &Path, extra: &[&str]) -> std::process::Output {
    let (r, b) = (report.to_string_lossy(), baseline.to_string_lossy());
    let mut args = vec!["check", "--report", &r, "--baseline", &b];
    args.extend_from_slice(extra);
    diabench(&args)
}

#[test]
fn bad_suites_predictors_and_models_fail_clearly_without_a_report() {
    let dir = tempfile::tempdir().expect("tempdir");
    let broken = dir.path().join("broken.toml");
    std::fs::write(&broken, "name = \"x\"\nseed = [\n").expect("write");
    let out = dir.path().join("out");
    let o = diabench(&[
        "bench",
        "--suite",
        broken.to_str().expect("utf-8"),
        "--out",
        out.to_str().expect("utf-8"),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("broken.toml"), "{}", stderr(&o));
    let sgn_dir = support::repo_root().join("models/sgn-roundabout");
    let wrong_kind = format!("mlp3:{}", sgn_dir.display());
    for (predictors, says) in [
        ("oracle", "unknown predictor"),
        ("sgn:/nonexistent/model", "cannot load the model"),
        ("bad label=sgn", "must be letters"),
        (wrong_kind.as_str(), "not an mlp3 one"),
    ] {
        let o = bench(&out, &["--predictors", predictors]);
        assert_eq!(o.status.code(), Some(1), "{predictors}");
        assert!(stderr(&o).contains(says), "{predictors}: {}", stderr(&o));
        assert!(!stderr(&o).contains("panicked"), "{}", stderr(&o));
    }
    assert!(!out.join("report.json").exists(), "no half-written report");
    let o = diabench(&[
        "check",
        "--report",
        "/nonexistent.json",
        "--baseline",
        "/nonexistent.json",
    ]);
    assert_eq!(o.status.code(), Some(1));
}

/// The pids of running `diabench bench-scene` workers whose command line mentions `out`.
pub(crate) fn workers_of(out: &Path, subcommand: &str) -> Vec<String> {
    let needle = out.to_string_lossy().into_owned();
    std::fs::read_dir("/proc")
        .map(|dir| {
            dir.filter_map(Result::ok)
                .filter_map(|e| {
                    let pid = e.file_name().to_string_lossy().into_owned();
                    let cmd = std::fs::read(e.path().join("cmdline")).ok()?;
                    let cmd = String::from_utf8_lossy(&cmd).into_owned();
                    let args: Vec<&str> = cmd.split('\0').collect();
                    let ours = args.get(1) == Some(&subcommand)
                        && args.iter().any(|a| a.contains(&needle));
                    ours.then_some(pid)
                })
                .collect()
        })
        .unwrap_or_default()
}

/// Waits (at most `limit_s`) for a `subcommand` worker of the bench writing to `out` for
/// which `ready(pid)` holds; its pid.
fn a_worker_under_way(
    out: &Path,
    subcommand: &str,
    ready: impl Fn(&str) -> bool,
    limit_s: u64,
) -> String {
    let started = std::time::Instant::now();
    loop {
        if let Some(pid) = workers_of(out, subcommand).into_iter().find(|p| ready(p)) {
            return pid;
        }
        assert!(
            started.elapsed().as_secs() < limit_s,
            "no {subcommand} worker got under way within {limit_s} s"
        );
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
}

/// [`a_worker_under_way`], then kills it with SIGKILL.
fn kill_a_worker(out: &Path, subcommand: &str, ready: impl Fn(&str) -> bool, limit_s: u64) {
    let victim = a_worker_under_way(out, subcommand, ready, limit_s);
    let killed = std::process::Command::new("kill")
        .args(["-9", &victim])
        .status()
        .expect("kill");
    assert!(killed.success());
}

/// User + system CPU time of a process, in clock ticks (1/100 s on Linux).
pub(crate) fn cpu_ticks(pid: &str) -> Option<u64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // Fields after the command name (which may hold spaces) start after its ')'.
    let rest = &stat[stat.rfind(')')? + 2..];
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let utime: u64 = fields.get(11)?.parse().ok()?;
    let stime: u64 = fields.get(12)?.parse().ok()?;
    Some(utime + stime)
}

/// `bench` of `suite` into `out`, one worker, no cache, running in the background.
fn spawn_bench(suite: &str, out: &str) -> std::process::Child {
    std::process::Command::new(support::diabench_bin())
        .args(["bench", "--suite", suite, "--out", out, "--jobs", "1"])
        .env("DIABENCH_CACHE", "off")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawn bench")
}

/// A suite whose two test scenes run long enough (several seconds each) to be killed
/// mid-run, and no training set (so no reference runs).
pub(crate) fn long_scenes_suite(dir: &Path) -> String {
    let spec = support::repo_root().join("scenarios/t-intersection.toml");
    let text = format!(
        r#"name = "long-scenes"
seed = 11

[report]
min_runs = 1

[[set]]
role = "test"
name = "t-intersection"
spec = "{}"
regulations = ["yield"]
count = 2
duration_s = 900.0
validate_s = 120.0
min_interactions = 5
"#,
        spec.display()
    );
    let path = dir.join("long-scenes.toml");
    std::fs::write(&path, text).expect("suite");
    path.to_string_lossy().into_owned()
}

#[test]
fn killing_a_worker_loses_only_its_scene_and_resume_completes_the_run() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("killed");
    let out_s = out.to_string_lossy().into_owned();
    let s = long_scenes_suite(dir.path());
    let bench_run = spawn_bench(&s, &out_s);
    // Kill the first worker in the middle of its simulation: once it has spent 0.4 s of
    // CPU (starting Python and libsumo takes ~0.2 s; these scenes take several seconds).
    kill_a_worker(
        &out,
        "bench-scene",
        |pid| cpu_ticks(pid).is_some_and(|t| t >= 40),
        120,
    );
    let o = bench_run.wait_with_output().expect("bench");
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let r = report(&out);
    let failed = r["failed_runs"].as_array().expect("failed_runs");
    assert_eq!(failed.len(), 1, "{failed:?}");
    let runs: Vec<_> = std::fs::read_dir(out.join("runs/t-intersection"))
        .expect("runs")
        .filter_map(Result::ok)
        .map(|e| e.path())
        .collect();
    assert_eq!(runs.len(), 1, "the other scene's result is intact");
    let kept = std::fs::read(&runs[0]).expect("kept");
    let o = bench_suite(Path::new(&s), &out, &["--jobs", "1", "--resume"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("scene runs: 1 run, 1 resumed"),
        "{}",
        stderr(&o)
    );
    assert_eq!(std::fs::read(&runs[0]).expect("kept"), kept);
    let r = report(&out);
    assert_eq!(r["failed_runs"].as_array().map(Vec::len), Some(0));
    // The same report as an uninterrupted run.
    let clean = dir.path().join("clean");
    assert!(
        bench_suite(Path::new(&s), &clean, &["--jobs", "2"])
            .status
            .success()
    );
    assert_eq!(stable(&r), stable(&report(&clean)));
}

#[test]
fn a_worker_past_the_task_timeout_is_ended_and_fails_naming_the_limit() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("slow");
    // Every worker takes more than 0.05 s (starting SUMO alone does): the first batch
    // (scene generation) fails, and bench stops there.
    let o = bench(&out, &["--jobs", "2", "--task-timeout", "0.05"]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains(": over the --task-timeout of 0.05 s"), "{err}");
    assert!(err.contains("scene generation failed"), "{err}");
    assert!(
        workers_of(&out, "generate-scene").is_empty(),
        "no worker left running"
    );
}

#[test]
fn sigint_mid_run_ends_every_worker_writes_a_partial_report_and_resume_completes_it() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("stopped");
    let out_s = out.to_string_lossy().into_owned();
    let s = long_scenes_suite(dir.path());
    let bench_run = spawn_bench(&s, &out_s);
    // Once the first scene's worker is well under way (0.4 s of CPU), interrupt bench
    // itself, as `kill -INT` does (a terminal's Ctrl-C would reach the workers too).
    let worker = a_worker_under_way(
        &out,
        "bench-scene",
        |pid| cpu_ticks(pid).is_some_and(|t| t >= 40),
        180,
    );
    let sent = std::process::Command::new("kill")
        .args(["-INT", &bench_run.id().to_string()])
        .status()
        .expect("kill");
    assert!(sent.success());
    let o = bench_run.wait_with_output().expect("bench");
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(130), "{err}");
    assert!(err.contains("a partial report"), "{err}");
    assert!(
        !Path::new(&format!("/proc/{worker}")).exists(),
        "the running worker was ended, not orphaned"
    );
    assert!(workers_of(&out, "bench-scene").is_empty());
    let r = report(&out);
    assert_eq!(r["stopped"], true, "{r}");
    let failed = r["failed_runs"].as_array().cloned().unwrap_or_default();
    assert_eq!(
        failed.len(),
        2,
        "the killed scene and the one never started: {failed:?}"
    );
    assert!(
        failed.iter().any(|f| f["reason"]
            .as_str()
            .is_some_and(|w| w.contains("not run: bench was stopped"))),
        "{failed:?}"
    );
    assert!(
        std::fs::read_to_string(out.join("report.md"))
            .expect("md")
            .contains("**Partial: the run was stopped by a signal")
    );
    // --resume carries on to the report of an uninterrupted run.
    let o = bench_suite(Path::new(&s), &out, &["--jobs", "1", "--resume"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let resumed = report(&out);
    assert_eq!(resumed["stopped"], false);
    let clean = dir.path().join("clean");
    assert!(
        bench_suite(Path::new(&s), &clean, &["--jobs", "2"])
            .status
            .success()
    );
    assert_eq!(stable(&resumed), stable(&report(&clean)));
}

/// A suite that trains its zero-shot model and an in-domain one (two epochs, small).
fn training_suite(dir: &Path) -> std::path::PathBuf {
    let specs = support::repo_root().join("scenarios");
    let text = format!(
        r#"name = "train-test"
seed = 3

[training]
zero_shot = "train"
epochs = 2
max_samples = 3000
max_growth = 3

[[set]]
role = "train"
name = "roundabout"
spec = "{r}"
regulations = ["yield"]
count = 2
duration_s = 120.0
validate_s = 120.0
min_interactions = 5
geometry = {{ legs = [4, 4] }}

[[set]]
role = "test"
name = "t-intersection"
spec = "{t}"
regulations = ["yield"]
count = 1
duration_s = 120.0
validate_s = 120.0
min_interactions = 5

[[set]]
role = "in-domain"
name = "t-intersection-train"
pairs_with = "t-intersection"
spec = "{t}"
regulations = ["yield"]
count = 2
duration_s = 120.0
validate_s = 120.0
min_interactions = 5
"#,
        r = specs.join("roundabout.toml").display(),
        t = specs.join("t-intersection.toml").display()
    );
    let path = dir.join("suite.toml");
    std::fs::write(&path, text).expect("write suite");
    path
}

#[test]
fn a_suite_trains_its_models_and_reports_the_transfer_gap_with_example_plots() {
    let dir = tempfile::tempdir().expect("tempdir");
    let suite = training_suite(dir.path());
    let out = dir.path().join("out");
    let scored = ["--predictors", "sgn,mlp3,cv,nearest"];
    let o = bench_suite(&suite, &out, &[&scored[..], &["--jobs", "2"]].concat());
    assert!(o.status.success(), "{}", stderr(&o));
    for model in ["zero-shot", "t-intersection-train"] {
        for file in ["config.json", "model.bpk", "loss.png"] {
            assert!(
                out.join("models").join(model).join(file).is_file(),
                "{model}/{file}"
            );
        }
    }
    let r = report(&out);
    assert!(
        r["config"]["models"]["zero_shot"]
            .as_str()
            .is_some_and(|p| p.ends_with("models/zero-shot")),
        "{}",
        r["config"]["models"]
    );
    // The in-domain set grows until it holds the zero-shot model's sample count (or
    // reaches 3× its count), and its model trains on at most that many.
    let samples = &r["config"]["models"]["training_samples"];
    let zero_shot = samples["zero_shot"].as_u64().expect("zero-shot samples");
    let in_domain = samples["in_domain"]["t-intersection"]
        .as_u64()
        .expect("in-domain samples");
    let in_domain_scenes = std::fs::read_dir(out.join("scenes/t-intersection-train"))
        .expect("in-domain scenes")
        .count();
    assert!(
        in_domain == zero_shot || (in_domain < zero_shot && in_domain_scenes == 6),
        "in-domain {in_domain} samples from {in_domain_scenes} scenes, zero-shot {zero_shot}"
    );
    let predictors: std::collections::BTreeSet<&str> = r["results"]
        .as_array()
        .expect("rows")
        .iter()
        .filter_map(|row| row["predictor"].as_str())
        .collect();
    for p in ["sgn", "sgn-in-domain", "mlp3", "cv", "nearest"] {
        assert!(predictors.contains(p), "{p}: {predictors:?}");
    }
    let transfer = r["transfer"].as_array().expect("transfer");
    assert!(
        transfer
            .iter()
            .any(|t| t["family"] == "t-intersection" && t["metric"] == "accuracy"),
        "{transfer:?}"
    );
    let gap = &transfer[0]["gap"];
    // One test run: the gap has a value but no interval (a bootstrap of one run).
    assert!(gap["value"].is_number() && gap["ci"].is_null(), "{gap}");
    let md = std::fs::read_to_string(out.join("report.md")).expect("md");
    assert!(md.contains("## Transfer"), "{md}");
    let plots: Vec<String> = std::fs::read_dir(out.join("plots"))
        .expect("plots")
        .filter_map(Result::ok)
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    // Both SGN-family predictors (the zero-shot `sgn` and the in-domain model) get
    // their own attention plots.
    for prefix in [
        "probability_",
        "attention_sgn_",
        "attention_sgn-in-domain_",
        "reliability_",
        "accuracy_vs_horizon_",
    ] {
        assert!(
            plots.iter().any(|p| p.starts_with(prefix)),
            "{prefix}: {plots:?}"
        );
    }
    // The reliability diagram labels its confidence axis as well as its accuracy axis:
    // each tick value is written twice.
    let reliability = plots
        .iter()
        .find(|p| p.starts_with("reliability_"))
        .expect("a reliability diagram");
    let svg = std::fs::read_to_string(out.join("plots").join(reliability)).expect("svg");
    for tick in [">0.00<", ">0.25<", ">0.50<", ">0.75<", ">1.00<"] {
        assert_eq!(svg.matches(tick).count(), 2, "{tick} in {reliability}");
    }
    // --resume reuses the trained models and the finished scenes.
    let o = bench_suite(&suite, &out, &[&scored[..], &["--resume"]].concat());
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("tasks: 0 run, "), "{}", stderr(&o));
    assert_eq!(stable(&report(&out)), stable(&r));
}

/// A model whose training worker dies stops the run before any test scene that needs
/// it runs (exit 1, no report, no test run), although the test scenes are generated,
/// and the train scenes run as references, while the models train.
#[test]
fn a_model_that_fails_to_train_stops_the_run_before_any_test() {
    let dir = tempfile::tempdir().expect("tempdir");
    let suite = training_suite(dir.path());
    let out = dir.path().join("out");
    let bench_run = std::process::Command::new(support::diabench_bin())
        .args(["bench", "--suite"])
        .arg(&suite)
        .arg("--out")
        .arg(&out)
        .args(["--jobs", "2", "--predictors", "sgn,cv"])
        .env("DIABENCH_CACHE", "off")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawn bench");
    kill_a_worker(&out, "train", |_| true, 300);
    let o = bench_run.wait_with_output().expect("bench");
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("training failed for"), "{}", stderr(&o));
    assert!(
        !out.join("runs/t-intersection").exists(),
        "a test scene ran"
    );
    assert!(!out.join("report.json").exists(), "a report was written");
}

/// Every frame the extractor labels is scored, however long its event took to resolve: a
/// scene worker scores exactly the frames `diabench extract` writes as samples.
#[test]
fn a_scene_worker_scores_every_labelled_frame() {
    let scene = support::scenes()
        .iter()
        .find(|s| s.to_string_lossy().contains("roundabout"))
        .expect("a roundabout test scene");
    let dir = tempfile::tempdir().expect("tempdir");
    let (samples, result) = (dir.path().join("s.jsonl"), dir.path().join("run.json"));
    let s = scene.to_str().expect("utf-8");
    let extracted = diabench(&[
        "extract",
        "--scenario",
        s,
        "--out",
        samples.to_str().expect("utf-8"),
        "--end",
        "300",
    ]);
    assert!(extracted.status.success(), "{}", stderr(&extracted));
    let scored = diabench(&[
        "bench-scene",
        "--scenario",
        s,
        "--family",
        "roundabout",
        "--out",
        result.to_str().expect("utf-8"),
        "--predictors",
        "cv",
        "--end",
        "300",
    ]);
    assert!(scored.status.success(), "{}", stderr(&scored));
    let labelled = std::fs::read_to_string(&samples)
        .expect("samples")
        .lines()
        .count();
    let run: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&result).expect("result")).expect("JSON");
    assert!(
        labelled > 100,
        "too few labelled frames to test: {labelled}"
    );
    assert_eq!(
        run["frames"].as_u64(),
        Some(labelled as u64),
        "frames scored"
    );
}

#[test]
fn two_shards_merged_give_the_unsharded_report_and_mixed_parts_are_refused() {
    let dir = tempfile::tempdir().expect("tempdir");
    let part = |name: &str, extra: &[&str]| {
        let out = dir.path().join(name);
        let o = bench(&out, &[&["--jobs", "1"][..], extra].concat());
        assert!(o.status.success(), "{}", stderr(&o));
        assert!(
            !out.join("report.json").exists(),
            "a shard writes no report"
        );
        out
    };
    let (a, b) = (
        part("a", &["--shard", "1/2"]),
        part("b", &["--shard", "2/2"]),
    );
    let merged = dir.path().join("merged");
    let (a_s, b_s, m_s) = (
        a.to_string_lossy().into_owned(),
        b.to_string_lossy().into_owned(),
        merged.to_string_lossy().into_owned(),
    );
    let o = diabench(&["report", "--runs", &a_s, &b_s, "--out", &m_s]);
    assert!(o.status.success(), "{}", stderr(&o));
    let whole = dir.path().join("whole");
    assert!(bench(&whole, &["--jobs", "2"]).status.success());
    assert_eq!(stable(&report(&merged)), stable(&report(&whole)));
    assert_eq!(report(&merged)["transfer"], report(&whole)["transfer"]);
    // A part simulated for another duration is another run: refused, naming it.
    let other = part("other", &["--shard", "2/2", "--end", "60"]);
    let o_s = other.to_string_lossy().into_owned();
    let bad = dir.path().join("bad");
    let o = diabench(&[
        "report",
        "--runs",
        &a_s,
        &o_s,
        "--out",
        bad.to_str().expect("utf-8"),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("simulated seconds"), "{}", stderr(&o));
    assert!(!bad.join("report.json").exists());
    // Bad shard specs are usage errors.
    for spec in ["0/2", "3/2", "1/0", "x"] {
        let o = bench(&dir.path().join("never"), &["--shard", spec]);
        assert_eq!(o.status.code(), Some(2), "{spec}");
    }
}

#[test]
fn resume_recomputes_runs_of_another_predictor_list_and_report_refuses_runs_made_differently() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("r");
    let o = bench(&out, &["--jobs", "2", "--predictors", "cv,uniform"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let old_runs = dir.path().join("old-runs");
    copy_dir(&out.join("runs"), &old_runs);
    // The same OUT resumed with another list: the two test runs are stale (the
    // reference run, without predictors, is not) and run again.
    let o = bench(
        &out,
        &["--jobs", "2", "--resume", "--predictors", "cv,nearest"],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("--resume: 2 finished scene run(s) were made from other inputs"),
        "{err}"
    );
    assert!(err.contains("scene runs: 2 run, 0 resumed"), "{err}");
    // Without a terminal (this pipe) progress comes as log lines.
    assert!(err.contains(" tasks (0 failed) · last: "), "{err}");
    let clean = dir.path().join("clean");
    let o = bench(&clean, &["--jobs", "2", "--predictors", "cv,nearest"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(stable(&report(&out)), stable(&report(&clean)));
    // A part holding a run made by the old list is refused, naming both runs.
    let part = dir.path().join("part");
    copy_dir(&clean, &part);
    let stale = std::fs::read_dir(old_runs.join("t-intersection"))
        .expect("old runs")
        .filter_map(Result::ok)
        .map(|e| e.path())
        .next()
        .expect("an old run");
    let target = part
        .join("runs/t-intersection")
        .join(stale.file_name().expect("name"));
    std::fs::copy(&stale, &target).expect("copy");
    let merged = dir.path().join("merged");
    let o = diabench(&[
        "report",
        "--runs",
        part.to_str().expect("utf-8"),
        "--out",
        merged.to_str().expect("utf-8"),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("were made differently: their predictors differ"),
        "{err}"
    );
    assert!(err.contains("cv,uniform,prior"), "{err}");
    assert!(!merged.join("report.json").exists());
}

/// Copies a folder tree (the test's own small outputs).
fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).expect("mkdir");
    for entry in std::fs::read_dir(from)
        .expect("read_dir")
        .filter_map(Result::ok)
    {
        let target = to.join(entry.file_name());
        if entry.path().is_dir() {
            copy_dir(&entry.path(), &target);
        } else {
            std::fs::copy(entry.path(), &target).expect("copy");
        }
    }
}

#[test]
fn an_edited_or_truncated_cache_entry_is_recomputed_with_a_warning() {
    let dir = tempfile::tempdir().expect("tempdir");
    let cache = dir.path().join("cache");
    let s = suite();
    let run = |name: &str| {
        let out = dir.path().join(name);
        let out_s = out.to_string_lossy().into_owned();
        let args = ["bench", "--suite", &s, "--out", &out_s, "--jobs", "2"];
        let o = support::diabench_with_cache(&args, Some(&cache));
        assert!(o.status.success(), "{}", stderr(&o));
        (report(&out), stderr(&o))
    };
    let (clean, _) = run("clean");
    let mut entries: Vec<std::path::PathBuf> = std::fs::read_dir(cache.join("runs"))
        .expect("run entries")
        .filter_map(Result::ok)
        .map(|e| e.path().join("artefact"))
        .collect();
    entries.sort();
    assert_eq!(entries.len(), 3, "{entries:?}");
    // One still-valid JSON with its frames doubled, one cut in half.
    let text = std::fs::read_to_string(&entries[0]).expect("entry");
    let mut edited: serde_json::Value = serde_json::from_str(&text).expect("JSON");
    edited["frames"] = serde_json::json!(edited["frames"].as_u64().unwrap_or(1) * 2);
    std::fs::write(&entries[0], edited.to_string()).expect("edit");
    let bytes = std::fs::read(&entries[1]).expect("entry");
    std::fs::write(&entries[1], &bytes[..bytes.len() / 2]).expect("truncate");
    let (again, err) = run("again");
    assert_eq!(err.matches("warning: cache entry").count(), 2, "{err}");
    assert!(err.contains("does not match the digest recorded"), "{err}");
    assert_eq!(again["cache"]["runs"]["hits"], 1, "{}", again["cache"]);
    assert_eq!(stable(&again), stable(&clean));
    // Recomputed, they are stored anew and served the next time.
    let (third, err) = run("third");
    assert!(!err.contains("warning: cache entry"), "{err}");
    assert_eq!(third["cache"]["runs"]["hits"], 3, "{}", third["cache"]);
}

#[test]
fn a_second_run_with_nothing_changed_comes_from_the_cache_with_the_same_results() {
    let dir = tempfile::tempdir().expect("tempdir");
    let cache = dir.path().join("cache");
    let s = suite();
    let run = |name: &str, extra: &[&str]| {
        let out = dir.path().join(name);
        let out_s = out.to_string_lossy().into_owned();
        let mut args = vec!["bench", "--suite", &s, "--out", &out_s, "--jobs", "2"];
        args.extend_from_slice(extra);
        let o = support::diabench_with_cache(&args, Some(&cache));
        assert!(o.status.success(), "{}", stderr(&o));
        report(&out)
    };
    let first = run("first", &[]);
    let second = run("second", &[]);
    assert_eq!(stable(&first), stable(&second));
    assert_eq!(first["domain_shift"], second["domain_shift"]);
    // The first filled the cache, the second took every scene and run from it: the two
    // test scenes and the training scene, as generated scenes and as runs.
    assert_eq!(first["cache"]["runs"]["hits"], 0, "{}", first["cache"]);
    assert_eq!(second["cache"]["runs"]["hits"], 3, "{}", second["cache"]);
    assert_eq!(second["cache"]["runs"]["misses"], 0);
    assert_eq!(second["cache"]["scenes"]["hits"], 3);
    assert!(
        second["cache"]["runs"]["from_cache"]
            .as_array()
            .is_some_and(|names| names
                .iter()
                .any(|n| n.as_str().is_some_and(|n| n.starts_with("t-intersection-")))),
        "{}",
        second["cache"]
    );
    // Other predictors are another computation: those runs miss.
    let other = run("other", &["--predictors", "cv,nearest"]);
    assert_eq!(
        other["cache"]["runs"]["hits"], 1,
        "only the predictor-less reference run"
    );
    // --no-cache neither reads nor reports it.
    let bypassed = run("bypassed", &["--no-cache"]);
    assert_eq!(bypassed["cache"], serde_json::json!({}));
    assert_eq!(stable(&first), stable(&bypassed));
}
