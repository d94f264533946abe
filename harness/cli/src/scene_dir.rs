//! A scenario folder: a `.sumocfg`, or a `.net.xml` with `.rou.xml` files.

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
