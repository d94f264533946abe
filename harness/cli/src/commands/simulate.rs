//! `diabench simulate --scenario DIR`: run a scene in libsumo and summarise what happened.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use serde::Serialize;
use sim_api::{Fingerprint, Simulation};
use sumo_bridge::{StartOptions, SumoSession};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Scenario folder (scene.sumocfg, any .sumocfg, or a .net.xml with .rou.xml files).
    #[arg(long)]
    scenario: PathBuf,
    /// Simulated seconds to run (stops earlier when no vehicle is left).
    #[arg(long, default_value_t = 300.0)]
    end: f64,
    /// SUMO's random seed (default: the scenario configuration's).
    #[arg(long)]
    seed: Option<u64>,
}

/// What one run did: every count comes from SUMO's own per-step reports.
#[derive(Debug, Serialize)]
pub struct RunSummary {
    pub scenario: String,
    pub seed: Option<u64>,
    pub simulated_s: f64,
    pub steps: u64,
    pub departed: usize,
    pub arrived: usize,
    pub max_vehicles: usize,
    pub vehicle_steps: u64,
    pub collisions: u64,
    pub teleports: u64,
    pub fingerprint: String,
    pub wall_s: f64,
    pub real_time_factor: f64,
}

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let summary = simulate(args)?;
    println!("{}", serde_json::to_string_pretty(&summary)?);
    Ok(ExitCode::SUCCESS)
}

fn simulate(args: &Args) -> anyhow::Result<RunSummary> {
    anyhow::ensure!(
        args.end.is_finite() && args.end > 0.0,
        "--end must be a positive number of seconds, got {}",
        args.end
    );
    let input = scene_loop::sim_input(&args.scenario)?;
    let options = StartOptions::new(input).with_optional_seed(args.seed);
    let started = Instant::now();
    let mut session = SumoSession::start(&options)?;
    let mut fingerprint = Fingerprint::default();
    let (mut steps, mut departed, mut arrived, mut max_vehicles) = (0u64, 0, 0, 0);
    let (mut vehicle_steps, mut collisions, mut teleports) = (0u64, 0u64, 0u64);
    let mut time = 0.0;
    while time < args.end - 1e-9 {
        let snapshot = session.step()?;
        steps += 1;
        time = snapshot.time;
        fingerprint.mix(snapshot);
        departed += snapshot.departed.len();
        arrived += snapshot.arrived.len();
        max_vehicles = max_vehicles.max(snapshot.vehicles.len());
        vehicle_steps += snapshot.vehicles.len() as u64;
        collisions += u64::from(snapshot.collisions);
        teleports += u64::from(snapshot.teleports);
        if !session.has_pending_vehicles() {
            break;
        }
    }
    session.close()?;
    let wall_s = started.elapsed().as_secs_f64();
    Ok(RunSummary {
        scenario: args.scenario.display().to_string(),
        seed: args.seed,
        simulated_s: time,
        steps,
        departed,
        arrived,
        max_vehicles,
        vehicle_steps,
        collisions,
        teleports,
        fingerprint: fingerprint.to_string(),
        wall_s,
        real_time_factor: if wall_s > 0.0 { time / wall_s } else { 0.0 },
    })
}
