//! What extraction costs (`diabench bench-extract`): a scene in the loop with a given
//! number of rayon threads, next to SUMO's own step and the state read; then the
//! extractor alone, replayed over the recorded snapshots, with a digest of everything it
//! produced, so two builds can be checked to extract the same.

use std::time::Instant;

use anyhow::Context;
use extract::{ExtractConfig, Extractor};
use scene::Map;
use sim_api::{Fnv1a, StepSnapshot};

use crate::{LoopTiming, Scene};

/// A run's snapshots and the map it built: what [`replay`] replays.
#[derive(Debug, Clone)]
pub struct Recording {
    pub snapshots: Vec<StepSnapshot>,
    pub map: Map,
}

/// The scene in the loop for `end` simulated seconds on `threads` rayon threads; with
/// `record`, its snapshots too (copied in the observer, outside the extraction time).
pub fn in_loop(
    scene: &Scene,
    end: f64,
    threads: usize,
    record: bool,
) -> anyhow::Result<(LoopTiming, Option<Recording>)> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    let mut snapshots: Vec<StepSnapshot> = Vec::new();
    let (timing, _, extractor) = pool.install(|| {
        crate::run_observed(
            scene,
            end,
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
    let recording = record.then(|| Recording {
        snapshots,
        map: extractor.map().clone(),
    });
    Ok((timing, recording))
}

/// The extractor alone over a recording: the best of `replays` replays (the in-loop
/// figure moves with whatever else the machine runs).
#[derive(Debug, Clone, Copy)]
pub struct Replay {
    pub replays: u32,
    pub best_s: f64,
    pub vehicle_steps: usize,
    /// FNV-1a of every step's output, the same for every replay (checked).
    pub digest: u64,
}

impl Replay {
    pub fn us_per_vehicle_step(&self) -> f64 {
        self.best_s * 1e6 / self.vehicle_steps.max(1) as f64
    }
}

/// Replays `recording` through a fresh extractor `replays` times (at least once) on one
/// thread; two replays that extract differently are an error.
pub fn replay(recording: &Recording, replays: u32) -> anyhow::Result<Replay> {
    let snapshots = &recording.snapshots;
    let vehicle_steps: usize = snapshots.iter().map(|s| s.vehicles.len()).sum();
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    let mut best = f64::INFINITY;
    let mut digest = None;
    for _ in 0..replays.max(1) {
        let mut extractor = Extractor::new(recording.map.clone(), ExtractConfig::default());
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
    Ok(Replay {
        replays: replays.max(1),
        best_s: best,
        vehicle_steps,
        digest: digest.context("no replay ran")?,
    })
}
