//! Paths, the built binary, the one-SUMO-per-process lock, and shipped networks.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::{Mutex, MutexGuard};

use sim_api::install::SumoInstall;

/// The repository root.
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default()
}

/// A checked-in fixture under `sumo_nets/`.
pub fn fixture(name: &str) -> PathBuf {
    repo_root().join("sumo_nets").join(name)
}

/// The `diabench` binary `make build` made (override with `DIABENCH_BIN`).
pub fn diabench_bin() -> PathBuf {
    let bin = std::env::var_os("DIABENCH_BIN")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo_root().join("target/release/diabench"));
    assert!(
        bin.is_file(),
        "{} is missing: run the tests with `make test` (it builds the binary first)",
        bin.display()
    );
    bin
}

/// Runs `diabench ARGS…` and returns its output. The content-addressed cache is off
/// (`DIABENCH_CACHE=off`): every test computes what it checks; the cache's own test
/// points it at a folder of its own with [`diabench_with_cache`].
pub fn diabench(args: &[&str]) -> Output {
    diabench_with_cache(args, None)
}

/// [`diabench`] with the cache in `cache` (or off).
pub fn diabench_with_cache(args: &[&str], cache: Option<&Path>) -> Output {
    Command::new(diabench_bin())
        .args(args)
        .env(
            "DIABENCH_CACHE",
            cache.map_or_else(|| "off".into(), |c| c.as_os_str().to_owned()),
        )
        .output()
        .unwrap_or_else(|e| panic!("cannot run diabench: {e}"))
}

pub fn stdout(output: &Output) -> String {
    String::from_utf8_lossy(&output.stdout).into_owned()
}

pub fn stderr(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

/// libsumo holds one simulation per process and is not thread-safe, so every in-process
/// SUMO test takes this lock (tests in one binary run on parallel threads).
pub fn sumo_lock() -> MutexGuard<'static, ()> {
    static LOCK: Mutex<()> = Mutex::new(());
    LOCK.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// The pinned SUMO install (the venv `make build` made).
pub fn install() -> SumoInstall {
    SumoInstall::locate().unwrap_or_else(|e| panic!("{e}"))
}

/// Every `.net.xml` and `.net.xml.gz` that the pinned SUMO wheels install (eclipse-sumo,
/// sumolib, sumo-data), sorted.
pub fn shipped_nets() -> Vec<PathBuf> {
    let mut found = Vec::new();
    walk(install().site_packages(), &mut found);
    found.sort();
    found
}

fn walk(dir: &Path, found: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.filter_map(Result::ok) {
        let path = entry.path();
        if path.is_dir() {
            walk(&path, found);
        } else {
            let name = path.to_string_lossy();
            if name.ends_with(".net.xml") || name.ends_with(".net.xml.gz") {
                found.push(path);
            }
        }
    }
}

/// One scene of every family × regulation, generated once per test run with the CLI
/// (seed 21) under `target/test-scenes/`.
pub fn scenes() -> &'static [PathBuf] {
    static SCENES: std::sync::OnceLock<Vec<PathBuf>> = std::sync::OnceLock::new();
    SCENES.get_or_init(|| {
        let out = repo_root().join("target/test-scenes");
        let _ = std::fs::remove_dir_all(&out);
        let mut scenes = Vec::new();
        for family in ["roundabout", "t-intersection", "cross", "merge"] {
            let output = diabench(&[
                "generate",
                "--family",
                family,
                "--seed",
                "21",
                "--out",
                out.to_str().unwrap_or("."),
            ]);
            assert!(
                output.status.success(),
                "generate {family}: {}",
                stderr(&output)
            );
            scenes.extend(stdout(&output).lines().map(PathBuf::from));
        }
        scenes
    })
}
