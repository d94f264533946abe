//! The `diabench` Python package's own tests (`tests/python/test_*.py`, stdlib
//! `unittest`), run on the venv's interpreter with this tree's `python/` first on the path
//! and `diabench.api` pointed at the binary under test.

use std::process::Command;

use diabench_tests::support;

#[test]
fn python_package_unittests() {
    let root = support::repo_root();
    let output = Command::new(support::install().python())
        .env("PYTHONPATH", root.join("python"))
        // diabench.api runs the binary under test, computing everything it checks.
        .env("DIABENCH_BIN", support::diabench_bin())
        .env("DIABENCH_CACHE", "off")
        .current_dir(&root)
        .args(["-m", "unittest", "discover", "-s", "tests/python", "-v"])
        .output()
        .unwrap_or_else(|e| panic!("cannot run python: {e}"));
    let stderr = support::stderr(&output);
    assert!(
        output.status.success(),
        "python unittests failed:\n{stderr}"
    );
    // `discover` exits 0 having found nothing: make sure the tests ran.
    assert!(
        stderr.contains("Ran ") && !stderr.contains("Ran 0 tests"),
        "{stderr}"
    );
}
