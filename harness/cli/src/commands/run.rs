//! `diabench run --scenario DIR --out OUT`: one scene in the loop; writes events.jsonl and
//! timing.json.

use std::path::PathBuf;
use std::process::ExitCode;

use extract::{ExtractConfig, InsertionEvent};
use serde::Serialize;

use crate::atomic::write_atomic;
use crate::scene_loop::{self, LoopTiming, RunCounts};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Scenario folder (generated, or any folder with a .sumocfg).
    #[arg(long)]
    scenario: PathBuf,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    /// Simulated seconds (default: the whole demand, until the network empties).
    #[arg(long, default_value_t = 3600.0)]
    end: f64,
    /// SUMO's random seed (default: the scenario configuration's).
    #[arg(long)]
    seed: Option<u64>,
}

#[derive(Serialize)]
struct TimingFile<'a> {
    scene: &'a str,
    timing: &'a LoopTiming,
    counts: &'a RunCounts,
    events: usize,
    labelled_frames: u64,
    dropped_frames: &'a std::collections::BTreeMap<extract::DropReason, u64>,
    config: &'a ExtractConfig,
}

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let scene = scene_loop::open(&args.scenario)?;
    let config = ExtractConfig::default();
    let mut events: Vec<InsertionEvent> = Vec::new();
    let mut labelled = 0u64;
    let (timing, counts, extractor) =
        scene_loop::run(&scene, args.end, args.seed, config, |_, out| {
            events.extend(out.events.iter().cloned());
            labelled += out.labelled.len() as u64;
            Ok(())
        })?;
    events.sort_by(|a, b| {
        a.time
            .total_cmp(&b.time)
            .then_with(|| a.vehicle.cmp(&b.vehicle))
    });
    let mut lines = String::new();
    for event in &events {
        lines.push_str(&serde_json::to_string(event)?);
        lines.push('\n');
    }
    write_atomic(&args.out.join("events.jsonl"), lines.as_bytes())?;
    let file = TimingFile {
        scene: &scene.id,
        timing: &timing,
        counts: &counts,
        events: events.len(),
        labelled_frames: labelled,
        dropped_frames: extractor.dropped(),
        config: &config,
    };
    write_atomic(
        &args.out.join("timing.json"),
        serde_json::to_string_pretty(&file)?.as_bytes(),
    )?;
    eprintln!(
        "{}: {} events, {labelled} labelled frames, {} s simulated in {:.2} s (extraction {:.2} µs per vehicle-step)",
        scene.id,
        events.len(),
        timing.simulated_s,
        timing.wall_s,
        timing.extraction_us_per_vehicle_step
    );
    Ok(ExitCode::SUCCESS)
}
