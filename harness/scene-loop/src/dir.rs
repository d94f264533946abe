//! A scenario folder: a `.sumocfg`, or a `.net.xml` with `.rou.xml` files; and an
//! external set's folder of them.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use sumo_bridge::SimInput;

/// Finds what to simulate in `dir`: `scene.sumocfg`, else the only `*.sumocfg`, else one
/// `*.net.xml` with every `*.rou.xml` beside it (external scenes, DESIGN.md).
pub fn sim_input(dir: &Path) -> anyhow::Result<SimInput> {
    if !dir.is_dir() {
        bail!(
            "{}: not a scenario folder (it does not exist or is not a folder)",
            dir.display()
        );
    }
    let preferred = dir.join("scene.sumocfg");
    if preferred.is_file() {
        return Ok(SimInput::Config(preferred));
    }
    let files = list(dir)?;
    let with = |suffix: &str| -> Vec<PathBuf> {
        files
            .iter()
            .filter(|p| p.to_string_lossy().ends_with(suffix))
            .cloned()
            .collect()
    };
    let configs = with(".sumocfg");
    match configs.as_slice() {
        [one] => return Ok(SimInput::Config(one.clone())),
        [] => {}
        many => bail!(
            "{}: {} .sumocfg files and no scene.sumocfg; say which with a folder holding one",
            dir.display(),
            many.len()
        ),
    }
    let mut nets = with(".net.xml");
    nets.extend(with(".net.xml.gz"));
    let routes = with(".rou.xml");
    match nets.as_slice() {
        [net] => Ok(SimInput::NetRoutes {
            net: net.clone(),
            routes,
        }),
        [] => bail!(
            "{}: no .sumocfg and no .net.xml: not a scenario folder",
            dir.display()
        ),
        _ => bail!("{}: several .net.xml files and no .sumocfg", dir.display()),
    }
}

/// The scene folders of an external set, sorted: the subfolders that hold SUMO inputs
/// (a `.sumocfg`, `.net.xml(.gz)` or `.rou.xml`; others, e.g. the plain XML a net was
/// built from, are not scenes). Each must be runnable — the error names the first that
/// is not — and there must be at least one.
pub fn external_scenes(set: &str, dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let holds_sumo_inputs = |folder: &Path| {
        std::fs::read_dir(folder)
            .into_iter()
            .flatten()
            .flatten()
            .any(|e| {
                let name = e.file_name().to_string_lossy().into_owned();
                [".sumocfg", ".net.xml", ".net.xml.gz", ".rou.xml"]
                    .iter()
                    .any(|suffix| name.ends_with(suffix))
            })
    };
    let mut scenes: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("set {set}: cannot list {}", dir.display()))?
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.is_dir() && holds_sumo_inputs(p))
        .collect();
    scenes.sort();
    anyhow::ensure!(
        !scenes.is_empty(),
        "set {set}: {} holds no scene (each scene is a subfolder with a .sumocfg, or a .net.xml with .rou.xml files)",
        dir.display()
    );
    for scene in &scenes {
        sim_input(scene).with_context(|| format!("set {set}"))?;
    }
    Ok(scenes)
}

fn list(dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("{}: cannot list", dir.display()))?
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.is_file())
        .collect();
    files.sort();
    Ok(files)
}
