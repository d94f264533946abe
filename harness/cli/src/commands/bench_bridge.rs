//! `diabench bench-bridge`: what the bridge costs per vehicle, next to libsumo driven from
//! plain Python on the same scene (`sumo_bridge::speed`), as a Markdown table.

use std::path::PathBuf;
use std::process::ExitCode;

use sumo_bridge::StartOptions;
use sumo_bridge::speed::{Rounds, compare};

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

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let options =
        StartOptions::new(scene_loop::sim_input(&args.scenario)?).with_optional_seed(args.seed);
    let rounds = Rounds {
        warmup: args.warmup,
        steps: args.steps,
        rounds: args.rounds,
    };
    let measured = compare(&options, rounds)?;
    let python = measured.python;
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
    let rows =
        std::iter::once(("libsumo from plain Python, all values", python)).chain(measured.bridge);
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
