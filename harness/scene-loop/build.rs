//! Sets this binary's rpath to the libpython that sumo-bridge was built against
//! (see harness/sumo-bridge/build.rs).

fn main() {
    if let Ok(lib_dir) = std::env::var("DEP_DIABENCH_PYTHON_LIB_DIR") {
        println!("cargo:rustc-link-arg=-Wl,-rpath,{lib_dir}");
    }
}
