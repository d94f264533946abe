//! `diabench bench-extract`: extraction cost per vehicle-step on a dense scene, next to
//! SUMO's own step and the state read, with 1 and 2 rayon threads; then the extractor
//! alone, replayed over the recorded snapshots (best of `--replays`: the in-loop figure
//! moves with whatever else the machine runs), with a digest of everything it produced,
//! so two builds can be checked to extract the same.

use std::path::PathBuf;
use std::process::ExitCode;

use std::time::Instant;

use anyhow::Context;
use extract::{ExtractConfig, Extractor};
use scenario_gen::Spec;
use scene::Map;
use sim_api::{Fnv1a, StepSnapshot};

use crate::scene_loop;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Scenario folder (default: generate scenarios/bench/dense-merge.toml).
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Simulated seconds.
    #[arg(long, default_value_t = 600.0)]
    end: f64,
    /// Replays of the recorded snapshots through a fresh extractor (1 thread).
    #[arg(long, default_value_t = 5)]
    replays: u32,
}

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let tmp = std::env::temp_dir().join(format!("diabench-bench-extract-{}", std::process::id()));
    let scene_dir = match &args.scenario {
        Some(dir) => dir.clone(),
        None => {
            let spec_path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
                .join("../../scenarios/bench/dense-merge.toml");
            let spec = Spec::load(&spec_path)?;
            let mut dirs = Vec::new();
            let failures =
                super::generate::generate_all(&spec, &tmp, |dir, _| dirs.push(dir.to_path_buf()))?;
            anyhow::ensure!(
                failures.is_empty(),
                "the benchmark scene failed: {failures:?}"
            );
            dirs.pop().context("no scene generated")?
        }
    };
    let scene = scene_loop::open(&scene_dir)?;
    println!("scene {} · {} s simulated", scene.id, args.end);
    println!(
        "| threads | mean vehicles | SUMO step µs/veh | state read µs/veh | extraction µs/veh-step | step p50 ms | step p99 ms |"
    );
    println!("|---|---|---|---|---|---|---|");
    // The 1-thread run also records its snapshots for the replay (outside the extraction
    // time: the recording runs in the observer).
    let mut recorded: Option<(Vec<StepSnapshot>, Map)> = None;
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()?;
        let record = recorded.is_none();
        let mut snapshots: Vec<StepSnapshot> = Vec::new();
        let (timing, _, extractor) = pool.install(|| {
            scene_loop::run_observed(
                &scene,
                args.end,
                None,
                ExtractConfig::default(),
                |_, snapshot, _| {
                    if record {
                        snapshots.push(snapshot.clone());
                    }
                    Ok(())
                },
                |_, _| Ok(()),
            )
        })?;
        if record {
            recorded = Some((snapshots, extractor.map().clone()));
        }
        let per = |s: f64| s * 1e6 / timing.vehicle_steps.max(1) as f64;
        println!(
            "| {threads} | {:.1} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} |",
            timing.vehicle_steps as f64 / timing.steps.max(1) as f64,
            per(timing.sumo_step_s),
            per(timing.state_read_s),
            timing.extraction_us_per_vehicle_step,
            timing.step_p50_ms,
            timing.step_p99_ms
        );
    }
    let (snapshots, map) = recorded.context("no run recorded its snapshots")?;
    replay(&snapshots, &map, args)?;
    std::fs::remove_dir_all(&tmp).ok();
    Ok(ExitCode::SUCCESS)
}

/// Times the extractor alone over the recorded snapshots.
fn replay(snapshots: &[StepSnapshot], map: &Map, args: &Args) -> anyhow::Result<()> {
    let vehicle_steps: usize = snapshots.iter().map(|s| s.vehicles.len()).sum();
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    let mut best = f64::INFINITY;
    let mut digest = None;
    for _ in 0..args.replays.max(1) {
        let mut extractor = Extractor::new(map.clone(), ExtractConfig::default());
        let mut outputs = Vec::with_capacity(snapshots.len() + 1);
        let started = Instant::now();
        pool.install(|| {
            for snapshot in snapshots {
                outputs.push(extractor.step(snapshot));
            }
            outputs.push(extractor.finish());
        });
        best = best.min(started.elapsed().as_secs_f64());
        let mut hash = Fnv1a::default();
        for out in &outputs {
            hash.write(format!("{out:?}").as_bytes());
        }
        anyhow::ensure!(
            digest.is_none_or(|d| d == hash.finish()),
            "two replays of the same snapshots extracted differently"
        );
        digest = Some(hash.finish());
    }
    println!(
        "extractor alone, replayed (1 thread, best of {}): {:.3} µs/veh-step over {vehicle_steps} vehicle-steps · output digest {:016x}",
        args.replays.max(1),
        best * 1e6 / vehicle_steps.max(1) as f64,
        digest.unwrap_or_default()
    );
    Ok(())
}
