//! `bench --ray` (and `search --ray`) on real Ray clusters on this machine: a head and a worker node on
//! 127.0.0.1 (started and stopped here), and a private `--ray local` one. Both give the
//! local run's report; a task whose process is killed mid-run is retried; a second driver
//! with `--resume` reuses what the first finished; an unreachable head fails fast.
//!
//! One test function: `ray stop` stops every Ray process of the machine, so two clusters
//! of parallel tests would stop each other.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use diabench_tests::support::{self, stderr};

use crate::bench::{cpu_ticks, long_scenes_suite, report, suite};

/// The environment every Ray process of the test shares: token authentication with a
/// token of the test's own (Ray 2.60's default for clusters started by `ray start`).
fn ray_env() -> Vec<(&'static str, String)> {
    let token = format!(
        "{:032x}",
        std::process::id() as u128 * 0x9e37_79b9_7f4a_7c15 + 0x5bd1_e995
    );
    vec![("RAY_AUTH_MODE", "token".into()), ("RAY_AUTH_TOKEN", token)]
}

/// A head and one worker node with one CPU each; stopped when dropped.
struct Cluster {
    ray: PathBuf,
    address: String,
}

impl Cluster {
    fn start() -> Self {
        let ray = support::install().venv().join("bin/ray");
        assert!(
            ray.is_file(),
            "{} is missing: `make test` installs Ray (requirements-ray.txt)",
            ray.display()
        );
        let port = free_port();
        let address = format!("127.0.0.1:{port}");
        let cluster = Self { ray, address };
        cluster.ray_command(&[
            "start",
            "--head",
            "--port",
            &port.to_string(),
            "--num-cpus",
            "1",
            "--include-dashboard",
            "false",
            "--disable-usage-stats",
        ]);
        cluster.ray_command(&[
            "start",
            "--address",
            &cluster.address,
            "--num-cpus",
            "1",
            "--disable-usage-stats",
        ]);
        cluster
    }

    fn ray_command(&self, args: &[&str]) {
        let o = Command::new(&self.ray)
            .args(args)
            .envs(ray_env())
            .stdin(Stdio::null())
            .output()
            .expect("run ray");
        assert!(o.status.success(), "ray {args:?}: {}", stderr(&o));
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        let _ = Command::new(&self.ray)
            .args(["stop", "--force"])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status();
    }
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

fn bench_command(suite: &str, out: &Path, extra: &[&str]) -> Command {
    let mut command = Command::new(support::diabench_bin());
    command
        .args(["bench", "--suite", suite, "--out"])
        .arg(out)
        .args(extra)
        .env("DIABENCH_CACHE", "off")
        .envs(ray_env());
    command
}

fn bench(out: &Path, extra: &[&str]) -> Output {
    bench_command(&suite(), out, extra)
        .output()
        .expect("run bench")
}

/// A report as it must not depend on where or how it ran: all of report.json but its
/// timing (wall and stage seconds of this machine).
fn comparable(out: &Path) -> serde_json::Value {
    let mut r = report(out);
    r.as_object_mut().expect("an object").remove("timing");
    r
}

/// A run result without its timing.
fn run_without_timing(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).expect("run result");
    let mut run: serde_json::Value = serde_json::from_str(&text).expect("JSON");
    run.as_object_mut().expect("an object").remove("timing");
    run
}

fn run_files(out: &Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(out.join("runs"))
        .expect("runs")
        .flat_map(|set| std::fs::read_dir(set.expect("set").path()).expect("set"))
        .map(|e| e.expect("run").path())
        .collect();
    files.sort();
    files
}

/// Asserts `out` holds the local run's report and run results (timing aside).
fn assert_same_as_local(out: &Path, local: &Path, what: &str) {
    assert_eq!(comparable(out), comparable(local), "{what}: report.json");
    assert_eq!(
        std::fs::read(out.join("results.csv")).expect("csv"),
        std::fs::read(local.join("results.csv")).expect("csv"),
        "{what}: results.csv"
    );
    let (a, b) = (run_files(out), run_files(local));
    assert_eq!(a.len(), b.len(), "{what}: run files");
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x.strip_prefix(out).ok(), y.strip_prefix(local).ok());
        assert_eq!(
            run_without_timing(x),
            run_without_timing(y),
            "{}",
            x.display()
        );
    }
}

/// A Ray task's scene worker (staged in a `diabench-ray-` folder) scoring predictors,
/// once it is under way (0.4 s of CPU: past starting Python and libsumo).
fn a_running_ray_scene_worker() -> Option<String> {
    let dir = std::fs::read_dir("/proc").ok()?;
    dir.filter_map(Result::ok).find_map(|e| {
        let pid = e.file_name().to_string_lossy().into_owned();
        let cmd = std::fs::read(e.path().join("cmdline")).ok()?;
        let cmd = String::from_utf8_lossy(&cmd).replace('\0', " ");
        let ours = cmd.contains("bench-scene")
            && cmd.contains("diabench-ray-")
            && cmd.contains("--predictors");
        (ours && cpu_ticks(&pid).is_some_and(|t| t >= 40)).then_some(pid)
    })
}

#[test]
fn ray_clusters_give_the_local_report_retry_a_killed_task_resume_stop_and_time_out() {
    let dir = tempfile::tempdir().expect("tempdir");
    let local = dir.path().join("local");
    let o = bench(&local, &["--jobs", "2"]);
    assert!(o.status.success(), "{}", stderr(&o));

    // An unreachable head fails at once, before anything is generated or run.
    let nowhere = dir.path().join("nowhere");
    let unused = format!("127.0.0.1:{}", free_port());
    let started = Instant::now();
    let o = bench(&nowhere, &["--ray", &unused]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains(&format!("cannot reach a Ray cluster at {unused}")),
        "{}",
        stderr(&o)
    );
    assert!(started.elapsed() < Duration::from_secs(60));
    assert!(!nowhere.join("report.json").exists());

    // A private one-machine cluster.
    let private = dir.path().join("private");
    let o = bench(&private, &["--ray", "local", "--jobs", "2"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_same_as_local(&private, &local, "--ray local");

    let cluster = Cluster::start();
    let on_cluster = dir.path().join("cluster");
    let o = bench(&on_cluster, &["--ray", &cluster.address]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("2 node(s), 2 CPU(s)"), "{}", stderr(&o));
    assert_same_as_local(&on_cluster, &local, "head + worker");

    // A search runs its batches of points on the cluster: the same points with the same
    // objectives as on the local pool.
    let space = dir.path().join("space.toml");
    std::fs::write(&space, crate::search::SPACE).expect("space");
    let searched_locally = crate::search::search(&space, &dir.path().join("search-local"));
    let on_ray = dir.path().join("search-ray");
    let o =
        crate::search::search_command(&space, &on_ray, &["--ray", &cluster.address, "--seed", "3"])
            .envs(ray_env())
            .output()
            .expect("search");
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(on_ray.join("search.json")).expect("search.json");
    let searched_on_ray: serde_json::Value = serde_json::from_str(&text).expect("JSON");
    assert_eq!(
        crate::search::found(&searched_on_ray),
        crate::search::found(&searched_locally),
        "search --ray"
    );

    // Kill a task's scene worker mid-run: Ray runs the task again, nothing is lost.
    let long = long_scenes_suite(dir.path());
    let long_local = dir.path().join("long-local");
    let o = bench_command(&long, &long_local, &["--jobs", "2"])
        .output()
        .expect("bench");
    assert!(o.status.success(), "{}", stderr(&o));
    let killed = dir.path().join("killed");
    let run = bench_command(&long, &killed, &["--ray", &cluster.address])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn bench");
    let started = Instant::now();
    let victim = loop {
        if let Some(pid) = a_running_ray_scene_worker() {
            break pid;
        }
        assert!(
            started.elapsed() < Duration::from_secs(120),
            "no Ray scene worker got under way within 120 s"
        );
        std::thread::sleep(Duration::from_millis(2));
    };
    let status = Command::new("kill")
        .args(["-9", &victim])
        .status()
        .expect("kill");
    assert!(status.success());
    let o = run.wait_with_output().expect("bench");
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("killed by SIGKILL") && stderr(&o).contains("retried"),
        "{}",
        stderr(&o)
    );
    assert_same_as_local(&killed, &long_local, "a killed task retried");

    // A second driver resumes what the first left: one run lost, one run redone.
    let lost = run_files(&killed).pop().expect("a run");
    let kept: Vec<(PathBuf, Vec<u8>)> = run_files(&killed)
        .into_iter()
        .filter(|p| *p != lost)
        .map(|p| {
            let bytes = std::fs::read(&p).expect("run");
            (p, bytes)
        })
        .collect();
    std::fs::remove_file(&lost).expect("lose a run");
    let o = bench_command(&long, &killed, &["--ray", &cluster.address, "--resume"])
        .output()
        .expect("bench");
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("scene runs: 1 run,"), "{}", stderr(&o));
    for (path, bytes) in kept {
        assert_eq!(
            std::fs::read(&path).expect("run"),
            bytes,
            "{}",
            path.display()
        );
    }
    assert_same_as_local(&killed, &long_local, "resumed by a second driver");

    // A stop (SIGINT to bench) cancels the running tasks: no scene worker is left on
    // the cluster, the report is partial, and --resume completes it.
    let stopped = dir.path().join("stopped");
    let run = bench_command(&long, &stopped, &["--ray", &cluster.address])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn bench");
    let started = Instant::now();
    while a_running_ray_scene_worker().is_none() {
        assert!(
            started.elapsed() < Duration::from_secs(120),
            "no Ray scene worker got under way within 120 s"
        );
        std::thread::sleep(Duration::from_millis(2));
    }
    let status = Command::new("kill")
        .args(["-INT", &run.id().to_string()])
        .status()
        .expect("kill");
    assert!(status.success());
    let o = run.wait_with_output().expect("bench");
    assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
    assert!(
        a_running_ray_scene_worker().is_none(),
        "a Ray scene worker was left"
    );
    assert_eq!(report(&stopped)["stopped"], true);
    let o = bench_command(&long, &stopped, &["--ray", &cluster.address, "--resume"])
        .output()
        .expect("bench");
    assert!(o.status.success(), "{}", stderr(&o));
    assert_same_as_local(&stopped, &long_local, "stopped, then resumed");

    // The task timeout holds on Ray too: every worker takes longer than 0.05 s.
    let slow = dir.path().join("slow");
    let o = bench(
        &slow,
        &["--ray", &cluster.address, "--task-timeout", "0.05"],
    );
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains(": over the --task-timeout of 0.05 s"),
        "{}",
        stderr(&o)
    );
}
