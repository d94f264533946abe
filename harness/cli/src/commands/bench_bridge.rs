//! `diabench bench-bridge`: what the bridge costs per vehicle, next to libsumo driven from
//! plain Python on the same scene (issue: "aim to add nothing on top of it").
//!
//! The plain-Python path runs `diabench_bridge.py`'s own read; the bridge runs it too
//! (Python reader) or the native reader, each with all values or extraction's. Rounds
//! alternate over every path and the best round of each counts, since this machine is
//! shared and noisy.

use std::path::PathBuf;
use std::process::{Command, ExitCode};

use anyhow::Context;
use serde::{Deserialize, Serialize};
use sim_api::Simulation;
use sim_api::install::SumoInstall;
use sumo_bridge::{BRIDGE_PY, StartOptions, StateFields, StateReader, SumoSession};

use crate::scene_dir;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Scenario folder to simulate.
    #[arg(long)]
    scenario: PathBuf,
    /// Untimed steps first, so the network fills up.
    #[arg(long, default_value_t = 1500)]
    warmup: u64,
    /// Timed steps per round.
    #[arg(long, default_value_t = 3000)]
    steps: u64,
    /// Rounds per path (alternating).
    #[arg(long, default_value_t = 2)]
    rounds: u32,
    /// SUMO's random seed (default: the scenario configuration's).
    #[arg(long)]
    seed: Option<u64>,
}

/// Seconds spent and vehicle-steps served by one timed window.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
struct Window {
    step_s: f64,
    read_s: f64,
    vehicle_steps: u64,
}

impl Window {
    fn us_per_vehicle(seconds: f64, vehicle_steps: u64) -> f64 {
        seconds * 1e6 / vehicle_steps.max(1) as f64
    }
    fn step_us(&self) -> f64 {
        Self::us_per_vehicle(self.step_s, self.vehicle_steps)
    }
    fn read_us(&self) -> f64 {
        Self::us_per_vehicle(self.read_s, self.vehicle_steps)
    }
}

/// The bridge's variants, timed in the same rounds: reader × the values read.
const VARIANTS: [(&str, StateReader, StateFields); 4] = [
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

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let options =
        StartOptions::new(scene_dir::sim_input(&args.scenario)?).with_optional_seed(args.seed);
    let mut rust: [Option<Window>; VARIANTS.len()] = [None; VARIANTS.len()];
    let mut python: Option<Window> = None;
    for _ in 0..args.rounds.max(1) {
        python = best(python, python_window(&options, args)?);
        for (slot, (_, reader, fields)) in rust.iter_mut().zip(VARIANTS) {
            let options = options.clone().with_reader(reader).with_fields(fields);
            *slot = best(*slot, rust_window(&options, args)?);
        }
    }
    let python = python.context("no Python round ran")?;
    let vehicles = python.vehicle_steps as f64 / args.steps.max(1) as f64;
    println!(
        "scene {} · {} timed steps after {} warm-up · mean {vehicles:.1} vehicles · best of {} rounds",
        args.scenario.display(),
        args.steps,
        args.warmup,
        args.rounds
    );
    println!(
        "| path | SUMO step µs/veh | state read µs/veh | total µs/veh | read × plain Python |"
    );
    println!("|---|---|---|---|---|");
    let mut rows = vec![("libsumo from plain Python, all values", python)];
    for ((name, _, _), w) in VARIANTS.iter().zip(rust) {
        rows.push((name, w.context("no Rust round ran")?));
    }
    for (name, w) in rows {
        println!(
            "| {name} | {:.3} | {:.3} | {:.3} | {:.2} |",
            w.step_us(),
            w.read_us(),
            w.step_us() + w.read_us(),
            w.read_us() / python.read_us()
        );
    }
    Ok(ExitCode::SUCCESS)
}

fn best(current: Option<Window>, new: Window) -> Option<Window> {
    let total = |w: &Window| w.step_s + w.read_s;
    match current {
        Some(c) if total(&c) <= total(&new) => Some(c),
        _ => Some(new),
    }
}

fn rust_window(options: &StartOptions, args: &Args) -> anyhow::Result<Window> {
    let mut session = SumoSession::start(options)?;
    if let (_, Some(why)) = session.state_reader() {
        anyhow::bail!("the native state reader is not available: {why}");
    }
    for _ in 0..args.warmup {
        session.step()?;
    }
    let mut window = Window {
        step_s: 0.0,
        read_s: 0.0,
        vehicle_steps: 0,
    };
    for _ in 0..args.steps {
        let vehicles = session.step()?.vehicles.len() as u64;
        let timing = session.last_timing();
        window.step_s += timing.sim_step_ns as f64 * 1e-9;
        window.read_s += timing.read_ns as f64 * 1e-9;
        window.vehicle_steps += vehicles;
    }
    session.close()?;
    Ok(window)
}

fn python_window(options: &StartOptions, args: &Args) -> anyhow::Result<Window> {
    let install = SumoInstall::locate()?;
    let dir = std::env::temp_dir().join(format!("diabench-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).with_context(|| format!("{}: cannot create", dir.display()))?;
    let script = dir.join("diabench_bridge.py");
    std::fs::write(&script, BRIDGE_PY)
        .with_context(|| format!("{}: cannot write", script.display()))?;
    let output = Command::new(install.python())
        .arg(&script)
        .arg(args.warmup.to_string())
        .arg(args.steps.to_string())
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
