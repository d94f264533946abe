//! Pins the embedded interpreter: emits the libpython directory as link metadata
//! (`links = "diabench-python"`), so the final binaries (cli, tests) can set their rpath
//! to it. Without an rpath the loader may pick another libpython3.11 with another
//! sys.prefix, and pip's packages vanish (notes: rust-stack.md, "The libpython trap").

fn main() {
    println!("cargo:rerun-if-env-changed=PYO3_PYTHON");
    let config = pyo3_build_config::get();
    if let Some(lib_dir) = config.lib_dir() {
        println!("cargo:lib_dir={lib_dir}");
        println!("cargo:rustc-env=DIABENCH_BUILD_LIBPYTHON_DIR={lib_dir}");
    }
    pyo3_build_config::add_libpython_rpath_link_args();
}
