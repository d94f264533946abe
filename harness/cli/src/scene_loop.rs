//! One scene in the loop: SUMO steps, the extractor reads each snapshot, and a caller
//! consumes the frames, labels and events each step produces.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use extract::{ExtractConfig, Extractor, StepOutput};
use serde::Serialize;
use sim_api::{Simulation, StepSnapshot};
use sumo_bridge::{SimInput, StartOptions, SumoSession};

use crate::scene_dir;

/// A scenario folder, opened.
#[derive(Debug, Clone)]
pub struct Scene {
    pub id: String,
    pub family: String,
    pub regulation: String,
    pub input: SimInput,
    pub net: PathBuf,
}

/// Opens a generated scene (with scenario.json) or an external one (family `external`).
pub fn open(dir: &Path) -> anyhow::Result<Scene> {
    let input = scene_dir::sim_input(dir)?;
    let net = input.net_file()?;
    let record = dir.join("scenario.json");
    let (id, family, regulation) = if record.is_file() {
        let text = std::fs::read_to_string(&record)
            .with_context(|| format!("{}: cannot read", record.display()))?;
        let json: serde_json::Value = serde_json::from_str(&text)
            .with_context(|| format!("{}: not JSON", record.display()))?;
        let field = |k: &str| {
            json[k]
                .as_str()
                .map(str::to_owned)
                .with_context(|| format!("{}: no `{k}`", record.display()))
        };
        (field("id")?, field("family")?, field("regulation")?)
    } else {
        let name = dir
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or("external")
            .to_owned();
        (name, "external".to_owned(), "external".to_owned())
    };
    Ok(Scene {
        id,
        family,
        regulation,
        input,
        net,
    })
}

/// The file SUMO is started from, for messages.
fn input_file(input: &SimInput) -> String {
    match input {
        SimInput::Config(cfg) => cfg.display().to_string(),
        SimInput::NetRoutes { net, .. } => net.display().to_string(),
    }
}

/// What the loop measured (timing.json).
#[derive(Debug, Clone, Default, Serialize)]
pub struct LoopTiming {
    pub steps: u64,
    pub simulated_s: f64,
    pub vehicle_steps: u64,
    pub sumo_step_s: f64,
    pub state_read_s: f64,
    pub extraction_s: f64,
    pub consumer_s: f64,
    pub wall_s: f64,
    pub step_p50_ms: f64,
    pub step_p99_ms: f64,
    pub real_time_factor: f64,
    pub extraction_us_per_vehicle_step: f64,
}

/// What SUMO reported over the run.
#[derive(Debug, Clone, Default, Serialize)]
pub struct RunCounts {
    pub departed: u64,
    pub arrived: u64,
    pub collisions: u64,
    pub teleports: u64,
}

/// Set by `bench` for its workers: the loop then prints [`PROGRESS_PREFIX`] lines on
/// stderr (simulated seconds so far), which `bench` shows as a line per worker.
pub const PROGRESS_ENV: &str = "DIABENCH_PROGRESS";
pub const PROGRESS_PREFIX: &str = "diabench-progress ";

/// Runs the scene for `end` simulated seconds (earlier if it empties).
pub fn run(
    scene: &Scene,
    end: f64,
    seed: Option<u64>,
    config: ExtractConfig,
    consume: impl FnMut(&Extractor, &StepOutput) -> anyhow::Result<()>,
) -> anyhow::Result<(LoopTiming, RunCounts, Extractor)> {
    run_observed(scene, end, seed, config, |_, _, _| Ok(()), consume)
}

/// [`run`], with `observe` called after every step, before `consume`, with the step's
/// snapshot and the live session to ask (`validate`'s oracle); its time counts as the
/// consumer's.
pub fn run_observed(
    scene: &Scene,
    end: f64,
    seed: Option<u64>,
    config: ExtractConfig,
    mut observe: impl FnMut(&Extractor, &StepSnapshot, &SumoSession) -> anyhow::Result<()>,
    mut consume: impl FnMut(&Extractor, &StepOutput) -> anyhow::Result<()>,
) -> anyhow::Result<(LoopTiming, RunCounts, Extractor)> {
    anyhow::ensure!(
        end.is_finite() && end > 0.0,
        "--end must be a positive number of seconds, got {end}"
    );
    let started = Instant::now();
    let net = sumo_net::Net::from_file(&scene.net)?;
    let map = scene::Map::build(
        &net,
        scene::MapConfig {
            observation_range: config.observation_range,
            d_tr: config.d_tr,
        },
    );
    let mut extractor = Extractor::new(map, config);
    let mut session =
        SumoSession::start(&StartOptions::new(scene.input.clone()).with_optional_seed(seed))
            .with_context(|| {
                format!("{}: SUMO did not start the scene", input_file(&scene.input))
            })?;
    let mut timing = LoopTiming::default();
    let mut counts = RunCounts::default();
    let mut step_times = Vec::new();
    // Under `bench`, tell the parent how far the simulation is (its per-worker line).
    let report_progress = std::env::var_os(PROGRESS_ENV).is_some();
    while timing.simulated_s < end - 1e-9 {
        let t0 = Instant::now();
        session
            .step()
            .with_context(|| format!("scene {}: SUMO failed", scene.id))?;
        let split = session.last_timing();
        let snapshot = session.snapshot();
        let t1 = Instant::now();
        let output = extractor.step(snapshot);
        let t2 = Instant::now();
        observe(&extractor, snapshot, &session)?;
        consume(&extractor, &output)?;
        let t3 = Instant::now();
        timing.steps += 1;
        timing.simulated_s = snapshot.time;
        timing.vehicle_steps += snapshot.vehicles.len() as u64;
        timing.sumo_step_s += split.sumo_step_ns as f64 * 1e-9;
        timing.state_read_s += split.read_ns as f64 * 1e-9;
        timing.extraction_s += (t2 - t1).as_secs_f64();
        timing.consumer_s += (t3 - t2).as_secs_f64();
        step_times.push((t3 - t0).as_secs_f64());
        counts.departed += snapshot.departed.len() as u64;
        counts.arrived += snapshot.arrived.len() as u64;
        counts.collisions += u64::from(snapshot.collisions);
        counts.teleports += u64::from(snapshot.teleports);
        if report_progress && timing.steps % 50 == 0 {
            eprintln!("{}{:.1}", PROGRESS_PREFIX, timing.simulated_s);
        }
        if !session.has_pending_vehicles() {
            break;
        }
    }
    session.close()?;
    let last = extractor.finish();
    consume(&extractor, &last)?;
    timing.wall_s = started.elapsed().as_secs_f64();
    step_times.sort_by(f64::total_cmp);
    let pct = |q: f64| {
        step_times
            .get(((step_times.len() as f64 - 1.0) * q).round() as usize)
            .copied()
            .unwrap_or(0.0)
            * 1e3
    };
    timing.step_p50_ms = pct(0.5);
    timing.step_p99_ms = pct(0.99);
    timing.real_time_factor = if timing.wall_s > 0.0 {
        timing.simulated_s / timing.wall_s
    } else {
        0.0
    };
    timing.extraction_us_per_vehicle_step =
        timing.extraction_s * 1e6 / timing.vehicle_steps.max(1) as f64;
    Ok((timing, counts, extractor))
}
