//! `diabench validate --scenario DIR`: the scene in the loop with the extractor and the
//! SUMO oracle side by side; prints how far the insertion events agree with SUMO's own
//! passing orders, route leaders and followers, and optionally writes it as JSON.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use extract::{ExtractConfig, InsertionEvent};
use oracle::{Oracle, Validation};
use serde::Serialize;

use crate::atomic::write_atomic;

#[derive(Debug, clap::Args)]
#[command(
    long_about = "Runs one scene with SUMO in the loop, the extractor and an independent \
oracle side by side. The oracle derives passing orders at crossings (from SUMO's own \
conflict zones, getJunctionFoes), at merges (the order vehicles enter the shared lane) and \
the neighbours at lane changes (the leader: the nearest vehicle along the lanes SUMO's \
getBestLanes gives for the ego's route; getLeader reported beside it; the follower: \
getFollower), then checks every insertion event: found by the oracle, same leader, same \
follower. Prints a table per event kind and every disagreement; stop-line events are \
counted, not compared. Exits 0 whatever the agreement."
)]
pub struct Args {
    /// Scenario folder (generated, or any folder with a .sumocfg).
    #[arg(long)]
    scenario: PathBuf,
    /// Simulated seconds (earlier if the network empties).
    #[arg(long, default_value_t = 3600.0)]
    end: f64,
    /// Also write the validation as JSON to this file.
    #[arg(long)]
    json: Option<PathBuf>,
}

/// The JSON file: the scene and the oracle's verdict.
#[derive(Serialize)]
struct Report<'a> {
    scene: &'a str,
    family: &'a str,
    regulation: &'a str,
    simulated_s: f64,
    config: &'a ExtractConfig,
    validation: &'a Validation,
}

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let scene = scene_loop::open(&args.scenario)?;
    let config = ExtractConfig::default();
    let mut oracle: Option<Oracle> = None;
    let mut events: Vec<InsertionEvent> = Vec::new();
    let (timing, _, _) = scene_loop::run_observed(
        &scene,
        args.end,
        None,
        config,
        |extractor, snapshot, session| {
            oracle
                .get_or_insert_with(|| Oracle::new(extractor.map(), config))
                .observe(snapshot, session)
                .with_context(|| format!("scene {}: the oracle's query failed", scene.id))
        },
        |_, out| {
            events.extend(out.events.iter().cloned());
            Ok(())
        },
    )?;
    let validation = oracle.map(|o| o.compare(&events)).unwrap_or_default();
    println!(
        "{} ({} / {}): {} events in {:.1} s simulated",
        scene.id,
        scene.family,
        scene.regulation,
        events.len(),
        timing.simulated_s
    );
    print!("{}", validation.to_table());
    if let Some(path) = &args.json {
        let report = Report {
            scene: &scene.id,
            family: &scene.family,
            regulation: &scene.regulation,
            simulated_s: timing.simulated_s,
            config: &config,
            validation: &validation,
        };
        write_atomic(path, serde_json::to_string_pretty(&report)?.as_bytes())?;
    }
    Ok(ExitCode::SUCCESS)
}
