//! What the bridge costs per vehicle (`diabench bench-bridge`), next to libsumo driven
//! from plain Python on the same scene (issue: "aim to add nothing on top of it").
//!
//! The plain-Python path runs `diabench_bridge.py`'s own read; the bridge runs it too
//! (Python reader) or the native reader, each with all values or extraction's. Rounds
//! alternate over every path and the best round of each counts, since a shared machine
//! is noisy. Errors are `anyhow`'s: a measurement's failure is a message for the person
//! running it, never matched on.

use std::process::Command;

use anyhow::Context;
use serde::{Deserialize, Serialize};
use sim_api::Simulation;
use sim_api::install::SumoInstall;

use crate::{BRIDGE_PY, StartOptions, StateFields, StateReader, SumoSession};

/// Seconds spent and vehicle-steps served by one timed window.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct Window {
    pub step_s: f64,
    pub read_s: f64,
    pub vehicle_steps: u64,
}

impl Window {
    fn us_per_vehicle(seconds: f64, vehicle_steps: u64) -> f64 {
        seconds * 1e6 / vehicle_steps.max(1) as f64
    }
    /// SUMO's own step, µs per vehicle.
    pub fn step_us(&self) -> f64 {
        Self::us_per_vehicle(self.step_s, self.vehicle_steps)
    }
    /// Reading the state, µs per vehicle.
    pub fn read_us(&self) -> f64 {
        Self::us_per_vehicle(self.read_s, self.vehicle_steps)
    }
}

/// The bridge's variants, timed in the same rounds: reader × the values read.
pub const VARIANTS: [(&str, StateReader, StateFields); 4] = [
    (
        "bridge, native reader, all values",
        StateReader::Native,
        StateFields::ALL,
    ),
    (
        "bridge, native reader, extraction's values",
        StateReader::Native,
        StateFields::EXTRACTION,
    ),
    (
        "bridge, Python reader (pyo3), all values",
        StateReader::Python,
        StateFields::ALL,
    ),
    (
        "bridge, Python reader (pyo3), extraction's values",
        StateReader::Python,
        StateFields::EXTRACTION,
    ),
];

/// How much to time: untimed steps first (the network fills up), timed steps per round,
/// rounds per path.
#[derive(Debug, Clone, Copy)]
pub struct Rounds {
    pub warmup: u64,
    pub steps: u64,
    pub rounds: u32,
}

/// The best window of each path: plain Python, then [`VARIANTS`] in order.
#[derive(Debug, Clone)]
pub struct Comparison {
    pub python: Window,
    pub bridge: Vec<(&'static str, Window)>,
}

/// Times every path on the scene `options` start, in alternating rounds (at least one).
pub fn compare(options: &StartOptions, rounds: Rounds) -> anyhow::Result<Comparison> {
    let mut rust: [Option<Window>; VARIANTS.len()] = [None; VARIANTS.len()];
    let mut python: Option<Window> = None;
    for _ in 0..rounds.rounds.max(1) {
        python = best(python, python_window(options, rounds)?);
        for (slot, (_, reader, fields)) in rust.iter_mut().zip(VARIANTS) {
            let options = options.clone().with_reader(reader).with_fields(fields);
            *slot = best(*slot, rust_window(&options, rounds)?);
        }
    }
    let python = python.context("no Python round ran")?;
    let bridge = VARIANTS
        .iter()
        .zip(rust)
        .map(|((name, _, _), w)| Ok((*name, w.context("no Rust round ran")?)))
        .collect::<anyhow::Result<_>>()?;
    Ok(Comparison { python, bridge })
}

fn best(current: Option<Window>, new: Window) -> Option<Window> {
    let total = |w: &Window| w.step_s + w.read_s;
    match current {
        Some(c) if total(&c) <= total(&new) => Some(c),
        _ => Some(new),
    }
}

fn rust_window(options: &StartOptions, rounds: Rounds) -> anyhow::Result<Window> {
    let mut session = SumoSession::start(options)?;
    if let (_, Some(why)) = session.state_reader() {
        anyhow::bail!("the native state reader is not available: {why}");
    }
    for _ in 0..rounds.warmup {
        session.step()?;
    }
    let mut window = Window {
        step_s: 0.0,
        read_s: 0.0,
        vehicle_steps: 0,
    };
    for _ in 0..rounds.steps {
        let vehicles = session.step()?.vehicles.len() as u64;
        let timing = session.last_timing();
        window.step_s += timing.sim_step_ns as f64 * 1e-9;
        window.read_s += timing.read_ns as f64 * 1e-9;
        window.vehicle_steps += vehicles;
    }
    session.close()?;
    Ok(window)
}

/// The same scene through `diabench_bridge.py` run as a plain Python script, which
/// prints its window as its last line.
fn python_window(options: &StartOptions, rounds: Rounds) -> anyhow::Result<Window> {
    let install = SumoInstall::locate()?;
    let dir = std::env::temp_dir().join(format!("diabench-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).with_context(|| format!("{}: cannot create", dir.display()))?;
    let script = dir.join("diabench_bridge.py");
    std::fs::write(&script, BRIDGE_PY)
        .with_context(|| format!("{}: cannot write", script.display()))?;
    let output = Command::new(install.python())
        .arg(&script)
        .arg(rounds.warmup.to_string())
        .arg(rounds.steps.to_string())
        .args(options.to_args())
        .output()
        .with_context(|| format!("cannot run {}", install.python().display()))?;
    std::fs::remove_dir_all(&dir).ok();
    anyhow::ensure!(
        output.status.success(),
        "the plain-Python baseline failed: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    let stdout = String::from_utf8_lossy(&output.stdout);
    let last = stdout.lines().last().unwrap_or("");
    serde_json::from_str(last).with_context(|| format!("the Python baseline printed `{last}`"))
}
