//! scene-loop: one scene in the loop. A scenario folder is opened ([`open`]: a
//! generated scene with its scenario.json, or an external one), SUMO is started from it,
//! and [`run`] drives `arena::drive`: SUMO steps, the extractor reads each snapshot, and
//! a caller consumes the frames, labels and events each step produces. Shared by
//! `diabench run`, `extract`, `render`, `validate`, `bench-scene` and `bench-extract`
//! ([`speed`]). The one place that joins sumo-bridge's session with arena's loop, so that
//! arena stays generic over `sim_api::Simulation`.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use anyhow::Context;
use extract::{ExtractConfig, Extractor, StepOutput};
use sim_api::StepSnapshot;
use sumo_bridge::{SimInput, StartOptions, StateFields, SumoSession};

pub mod closed;
pub mod dir;
pub mod speed;

pub use dir::sim_input;

/// A scenario folder, opened.
#[derive(Debug, Clone)]
pub struct Scene {
    pub id: String,
    pub family: String,
    pub regulation: String,
    pub input: SimInput,
    pub net: PathBuf,
    /// The seed of a generated scene's layout and demand (scenario.json).
    pub layout_seed: Option<u64>,
    /// The network, where opening the scene already parsed it (an external scene reads
    /// its regulation from it): [`run`] builds the map from it instead of parsing again.
    parsed_net: Option<Arc<sumo_net::Net>>,
    /// The values each step reads: extraction's by default (no position, angle or next
    /// signal, which it does not use: two to three libsumo calls fewer per vehicle).
    pub fields: StateFields,
}

/// Opens a generated scene (with scenario.json) or an external one (family `external`).
pub fn open(dir: &Path) -> anyhow::Result<Scene> {
    let input = sim_input(dir)?;
    let net = input.net_file()?;
    let record = dir.join("scenario.json");
    let mut layout_seed = None;
    let mut parsed_net = None;
    let (id, family, regulation) = if record.is_file() {
        let scene = scenario_gen::SceneIdentity::read(&record)?;
        layout_seed = scene.scene_seed;
        (
            scene.id,
            scene.family.name().to_owned(),
            scene.regulation.name().to_owned(),
        )
    } else {
        let name = dir
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or("external")
            .to_owned();
        // Regulated as its junction types say (e.g. `priority+traffic-light`).
        let parsed = Arc::new(sumo_net::Net::from_file(&net)?);
        let regulation = parsed.regulation_label();
        parsed_net = Some(parsed);
        (name, "external".to_owned(), regulation)
    };
    Ok(Scene {
        id,
        family,
        regulation,
        input,
        net,
        layout_seed,
        parsed_net,
        fields: StateFields::EXTRACTION,
    })
}

/// The file SUMO is started from, for messages.
fn input_file(input: &SimInput) -> String {
    match input {
        SimInput::Config(cfg) => cfg.display().to_string(),
        SimInput::NetRoutes { net, routes } => {
            let routes: Vec<String> = routes.iter().map(|r| r.display().to_string()).collect();
            format!("{} with {}", net.display(), routes.join(", "))
        }
    }
}

pub use arena::{LoopTiming, RunCounts};

/// Set by `bench` for its workers: the loop then prints [`PROGRESS_PREFIX`] lines on
/// stderr (simulated seconds so far), which `bench` shows as a line per worker.
pub use campaign::executor::{PROGRESS_ENV, PROGRESS_PREFIX};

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
    observe: impl FnMut(&Extractor, &StepSnapshot, &SumoSession) -> anyhow::Result<()>,
    mut consume: impl FnMut(&Extractor, &StepOutput) -> anyhow::Result<()>,
) -> anyhow::Result<(LoopTiming, RunCounts, Extractor)> {
    run_inner(scene, end, seed, config, observe, |ex, out, _| {
        consume(ex, out)
    })
}

/// [`run`], with `act` given the live session too after each step's frames: a closed
/// loop sets controlled vehicles' speeds through it (effective from the next step).
pub fn run_acting(
    scene: &Scene,
    end: f64,
    config: ExtractConfig,
    act: impl FnMut(&Extractor, &StepOutput, &SumoSession) -> anyhow::Result<()>,
) -> anyhow::Result<(LoopTiming, RunCounts, Extractor)> {
    run_inner(scene, end, None, config, |_, _, _| Ok(()), act)
}

fn run_inner(
    scene: &Scene,
    end: f64,
    seed: Option<u64>,
    config: ExtractConfig,
    mut observe: impl FnMut(&Extractor, &StepSnapshot, &SumoSession) -> anyhow::Result<()>,
    mut consume: impl FnMut(&Extractor, &StepOutput, &SumoSession) -> anyhow::Result<()>,
) -> anyhow::Result<(LoopTiming, RunCounts, Extractor)> {
    anyhow::ensure!(
        end.is_finite() && end > 0.0,
        "--end must be a positive number of seconds, got {end}"
    );
    let started = Instant::now();
    let net = match &scene.parsed_net {
        Some(net) => Arc::clone(net),
        None => Arc::new(sumo_net::Net::from_file(&scene.net)?),
    };
    let map = scene::Map::build(
        &net,
        scene::MapConfig {
            observation_range: config.observation_range,
            d_tr: config.d_tr,
        },
    );
    // Long enough that everyone waiting out the longest red is no deadlock.
    let standstill_limit_s = sim_api::standstill::standstill_limit_s(net.longest_signal_cycle_s());
    let mut extractor = Extractor::new(map, config);
    let setup_s = started.elapsed().as_secs_f64();
    let mut session = SumoSession::start(
        &StartOptions::new(scene.input.clone())
            .with_optional_seed(seed)
            .with_fields(scene.fields),
    )
    .with_context(|| format!("{}: SUMO did not start the scene", input_file(&scene.input)))?;
    let sumo_start_s = started.elapsed().as_secs_f64() - setup_s;
    if let (_, Some(why)) = session.state_reader() {
        eprintln!("warning: the native state reader is not in use ({why}); reading through Python");
    }
    // Under `bench`, tell the parent how far the simulation is (its per-worker line).
    let report_progress = std::env::var_os(PROGRESS_ENV).is_some();
    let (mut timing, counts) = arena::drive(
        &mut session,
        &mut extractor,
        end,
        standstill_limit_s,
        |ex, snapshot, sim| observe(ex, snapshot, sim),
        |ex, out, sim| consume(ex, out, sim),
        |simulated| {
            if report_progress {
                eprintln!("{PROGRESS_PREFIX}{simulated:.1}");
            }
        },
    )
    .with_context(|| format!("scene {}", scene.id))?;
    let closing = Instant::now();
    session.close()?;
    (timing.setup_s, timing.sumo_start_s) = (setup_s, sumo_start_s);
    timing.sumo_close_s = closing.elapsed().as_secs_f64();
    if let Some(deadlock) = &counts.deadlock {
        eprintln!(
            "warning: scene {}: {}",
            scene.id,
            describe_deadlock(deadlock)
        );
    }
    // The wall time includes reading the net and building the map, as before.
    timing.wall_s = started.elapsed().as_secs_f64();
    timing.real_time_factor = if timing.wall_s > 0.0 {
        timing.simulated_s / timing.wall_s
    } else {
        0.0
    };
    Ok((timing, counts, extractor))
}

/// One line for a deadlocked run, as commands print it.
pub fn describe_deadlock(deadlock: &bench::metrics::Deadlock) -> String {
    format!(
        "deadlock: {} vehicles stood still from {:.1} s for {:.0} s; the run ended at {:.1} s",
        deadlock.vehicles,
        deadlock.at_s - deadlock.still_s,
        deadlock.still_s,
        deadlock.at_s
    )
}
