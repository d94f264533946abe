//! 1. Pins the embedded interpreter: emits the libpython directory as link metadata
//!    (`links = "diabench-python"`), so the final binaries (cli, tests) can set their rpath
//!    to it. Without an rpath the loader may pick another libpython3.11 with another
//!    sys.prefix, and pip's packages vanish (notes: rust-stack.md, "The libpython trap").
//! 2. Compiles the native state reader (`native/state_reader.cpp`) against the libsumo
//!    headers that the pinned eclipse-sumo wheel ships in the same venv.

use std::path::PathBuf;
use std::process::Command;

fn main() {
    println!("cargo:rerun-if-env-changed=PYO3_PYTHON");
    let config = pyo3_build_config::get();
    if let Some(lib_dir) = config.lib_dir() {
        println!("cargo:lib_dir={lib_dir}");
        println!("cargo:rustc-env=DIABENCH_BUILD_LIBPYTHON_DIR={lib_dir}");
    }
    pyo3_build_config::add_libpython_rpath_link_args();
    build_state_reader(config.executable());
}

/// Without a C++ compiler the build goes on without the native reader (cfg
/// `diabench_no_native_reader`): sessions then read through Python, and `diabench
/// doctor` says why.
fn build_state_reader(python: Option<&str>) {
    println!("cargo:rerun-if-changed=native/state_reader.cpp");
    println!("cargo:rustc-check-cfg=cfg(diabench_no_native_reader)");
    let include = sumo_include_dir(python);
    println!("cargo:rerun-if-changed={}", include.display());
    let built = cc::Build::new()
        .cpp(true)
        .std("c++17")
        .file("native/state_reader.cpp")
        .include(&include)
        .warnings(true)
        .extra_warnings(true)
        .try_compile("diabench_state_reader");
    match built {
        // dlopen/dlsym: in libc since glibc 2.34, in libdl before.
        Ok(()) => println!("cargo:rustc-link-lib=dl"),
        Err(e) => {
            println!(
                "cargo:warning=the native state reader was not built ({e}); SUMO's state will be read through Python, ~4x slower (install g++ and rebuild)"
            );
            println!("cargo:rustc-cfg=diabench_no_native_reader");
        }
    }
}

/// `SITE/sumo/include` of the venv's eclipse-sumo wheel, found without importing it.
fn sumo_include_dir(python: Option<&str>) -> PathBuf {
    let python = python
        .map(str::to_string)
        .or_else(|| std::env::var("PYO3_PYTHON").ok())
        .unwrap_or_else(|| panic!("no Python interpreter for pyo3; run `make build`"));
    let probe = "import importlib.util as u; s = u.find_spec('sumo'); \
                 print(s.submodule_search_locations[0] if s else '')";
    let out = Command::new(&python)
        .args(["-c", probe])
        .output()
        .unwrap_or_else(|e| panic!("cannot run {python}: {e}"));
    let dir = String::from_utf8_lossy(&out.stdout).trim().to_string();
    let include = PathBuf::from(dir).join("include");
    if !include.join("libsumo/Vehicle.h").is_file() {
        panic!(
            "{python} has no eclipse-sumo wheel with libsumo headers ({} is missing); \
             run `make build`, which installs requirements.txt into .venv",
            include.join("libsumo/Vehicle.h").display()
        );
    }
    include
}
