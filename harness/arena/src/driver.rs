//! The loop: step the simulation, extract, hand each step's output to the caller.

use std::time::Instant;

use anyhow::Context;
use extract::{Extractor, StepOutput};
use serde::Serialize;
use sim_api::{Simulation, StandstillDetector, StepSnapshot};

/// What the loop measured (timing.json). The stages — `setup_s`, `sumo_start_s`,
/// `sumo_step_s`, `state_read_s`, `bridge_other_s`, `extraction_s`, `consumer_s`,
/// `sumo_close_s` — cover the whole of `wall_s` but for the loop's own bookkeeping, so
/// that no second of a run goes unnamed (README "Speed").
#[derive(Debug, Clone, Default, Serialize)]
pub struct LoopTiming {
    pub steps: u64,
    pub simulated_s: f64,
    pub vehicle_steps: u64,
    /// Reading the net and building the map and the extractor (the caller's).
    pub setup_s: f64,
    /// Starting SUMO on the scene: loading the net and routes (the caller's).
    pub sumo_start_s: f64,
    pub sumo_step_s: f64,
    pub state_read_s: f64,
    /// The step call's time that is neither SUMO's step nor the state read (the
    /// bridge's own work around them: the snapshot's bookkeeping).
    pub bridge_other_s: f64,
    /// The extractor, including its last labels at the end of the run.
    pub extraction_s: f64,
    /// What the caller does with each step (`observe` and `consume`: predicting,
    /// scoring, writing), including the last labels.
    pub consumer_s: f64,
    /// Closing the SUMO session (the caller's).
    pub sumo_close_s: f64,
    pub wall_s: f64,
    pub step_p50_ms: f64,
    pub step_p99_ms: f64,
    pub real_time_factor: f64,
    pub extraction_us_per_vehicle_step: f64,
}

/// What the simulation reported over the run.
#[derive(Debug, Clone, Default, Serialize)]
pub struct RunCounts {
    pub departed: u64,
    pub arrived: u64,
    pub collisions: u64,
    pub teleports: u64,
    /// The run ended early because nobody advanced while vehicles remained.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub deadlock: Option<bench::metrics::Deadlock>,
}

/// Runs `sim` for `end` simulated seconds (earlier when it empties, or when it deadlocks:
/// vehicles remain and none has advanced for `standstill_limit_s`, see
/// [`sim_api::standstill`]; `RunCounts::deadlock` then says so): every step the extractor
/// reads the snapshot, `observe` sees the snapshot and the live simulation (to ask it
/// questions), then `consume` gets the step's frames, labels and events and the
/// simulation again (a closed loop acts on it: its commands take effect from the next
/// step); the extractor's last labels (`finish`) go to `consume` too. `progress` is called every 50 steps with
/// the simulated seconds.
pub fn drive<S: Simulation>(
    sim: &mut S,
    extractor: &mut Extractor,
    end: f64,
    standstill_limit_s: f64,
    mut observe: impl FnMut(&Extractor, &StepSnapshot, &S) -> anyhow::Result<()>,
    mut consume: impl FnMut(&Extractor, &StepOutput, &S) -> anyhow::Result<()>,
    mut progress: impl FnMut(f64),
) -> anyhow::Result<(LoopTiming, RunCounts)> {
    anyhow::ensure!(
        end.is_finite() && end > 0.0,
        "--end must be a positive number of seconds, got {end}"
    );
    anyhow::ensure!(
        standstill_limit_s.is_finite() && standstill_limit_s > 0.0,
        "the standstill limit must be a positive number of seconds, got {standstill_limit_s}"
    );
    let started = Instant::now();
    let mut timing = LoopTiming::default();
    let mut counts = RunCounts::default();
    let mut step_times = Vec::new();
    // Teleports are off, so a deadlock never resolves: without this the run would step
    // to `end` with every vehicle standing.
    let mut standstill = StandstillDetector::new(standstill_limit_s);
    while timing.simulated_s < end - 1e-9 {
        let t0 = Instant::now();
        sim.step().context("the simulation failed")?;
        let split = sim.last_step_timing();
        let snapshot = sim.snapshot();
        let t1 = Instant::now();
        let output = extractor.step(snapshot);
        let t2 = Instant::now();
        observe(extractor, snapshot, sim)?;
        consume(extractor, &output, sim)?;
        let t3 = Instant::now();
        timing.steps += 1;
        timing.simulated_s = snapshot.time;
        timing.vehicle_steps += snapshot.vehicles.len() as u64;
        let (sumo_step_s, read_s) = (split.sim_step_ns as f64 * 1e-9, split.read_ns as f64 * 1e-9);
        timing.sumo_step_s += sumo_step_s;
        timing.state_read_s += read_s;
        timing.bridge_other_s += ((t1 - t0).as_secs_f64() - sumo_step_s - read_s).max(0.0);
        timing.extraction_s += (t2 - t1).as_secs_f64();
        timing.consumer_s += (t3 - t2).as_secs_f64();
        step_times.push((t3 - t0).as_secs_f64());
        counts.departed += snapshot.departed.len() as u64;
        counts.arrived += snapshot.arrived.len() as u64;
        counts.collisions += u64::from(snapshot.collisions);
        counts.teleports += u64::from(snapshot.teleports);
        if timing.steps % 50 == 0 {
            progress(timing.simulated_s);
        }
        if let Some(found) = standstill.observe(snapshot) {
            counts.deadlock = Some(bench::metrics::Deadlock {
                at_s: found.at_s,
                vehicles: found.vehicles as u64,
                still_s: found.still_s,
            });
            break;
        }
        if !sim.has_pending_vehicles() {
            break;
        }
    }
    let t0 = Instant::now();
    let last = extractor.finish();
    let t1 = Instant::now();
    consume(extractor, &last, sim)?;
    timing.extraction_s += (t1 - t0).as_secs_f64();
    timing.consumer_s += t1.elapsed().as_secs_f64();
    timing.wall_s = started.elapsed().as_secs_f64();
    summarise(&mut timing, &mut step_times);
    Ok((timing, counts))
}

/// Percentiles of the per-step wall times, the real-time factor, µs per vehicle-step.
fn summarise(timing: &mut LoopTiming, step_times: &mut [f64]) {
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
}
