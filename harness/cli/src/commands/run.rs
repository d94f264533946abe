//! `diabench run --scenario DIR --out OUT`: one scene in the loop; writes events.jsonl and
//! timing.json.

use std::path::PathBuf;
use std::process::ExitCode;

use extract::{ExtractConfig, InsertionEvent};
use serde::Serialize;

use crate::atomic::write_atomic;
use scene_loop::{LoopTiming, RunCounts};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Scenario folder (generated, or any folder with a .sumocfg).
    #[arg(long)]
    pub(super) scenario: PathBuf,
    /// Output folder.
    #[arg(long)]
    pub(super) out: PathBuf,
    /// Simulated seconds at most: the run ends earlier when the network empties (the
    /// whole demand has then driven through).
    #[arg(long, default_value_t = 3600.0)]
    pub(super) end: f64,
    /// SUMO's random seed (default: the scenario configuration's).
    #[arg(long)]
    seed: Option<u64>,
    /// Predictors to ask every step (e.g. `sgn,cv,nearest`; `prior` joins them when not
    /// listed); their scores go to metrics.json, compared with `sgn` when listed, else
    /// with the first.
    #[arg(long, conflicts_with = "seed")]
    predictors: Option<String>,
    /// With predictors: the most seconds one may take on one step's batch (slower fails
    /// the run, naming it and the time).
    #[arg(long, default_value_t = super::DEFAULT_PREDICT_TIMEOUT_S, value_parser = super::positive_number)]
    pub(super) predict_timeout: f64,
    /// Closed loop: a seeded share of the vehicles (`--control-every`) is driven by the
    /// gap-acceptance planner on each of `--predictors` in turn (one simulation each, the
    /// same vehicles), after a reference run where SUMO drives them; writes
    /// closed_loop.json (outcomes per controlled vehicle) and prints the table.
    #[arg(long, requires = "predictors")]
    pub(super) closed_loop: bool,
    /// Closed loop: the planner's thresholds (a comma list is a sweep, one run each).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "0.5",
        requires = "closed_loop"
    )]
    pub(super) threshold: Vec<f64>,
    /// Closed loop: about one vehicle in this many is controlled.
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..), requires = "closed_loop")]
    pub(super) control_every: u32,
    /// Closed loop: only departures from these edges may be controlled (e.g. the minor
    /// approaches); default: every edge.
    #[arg(long, value_delimiter = ',', requires = "closed_loop")]
    pub(super) control_from: Vec<String>,
}

/// The loop with predictors: events.jsonl as without, plus metrics.json (the scene's
/// scored sums, as `diabench bench` stores per scene) and timing.json.
fn run_with_predictors(
    args: &Args,
    scene: &scene_loop::Scene,
    list: &str,
) -> anyhow::Result<ExitCode> {
    let specs = roster::with_prior(roster::PredictorSpec::parse_list(list)?);
    let names: Vec<String> = specs.iter().map(|p| p.name().to_owned()).collect();
    let list = specs
        .iter()
        .map(ToString::to_string)
        .collect::<Vec<_>>()
        .join(",");
    let mut events: Vec<InsertionEvent> = Vec::new();
    let result = super::bench_scene::score_scene(
        scene,
        &scene.family,
        &list,
        (args.end, Some(args.predict_timeout)),
        |out| events.extend(out.events.iter().cloned()),
    )?;
    write_events(&args.out, &mut events)?;
    let summary = bench::build_report(
        bench::ReportContext {
            suite: &scene.id,
            seed: 0,
            // One run: no interval either way.
            min_runs: 1,
            regulation_order: Default::default(),
            cache: serde_json::Value::Null,
            versions: Default::default(),
            config: serde_json::Value::Null,
            failed: Vec::new(),
            // The one rule of every command: `sgn` when scored, else the first listed.
            reference: bench::report::reference_of(None, &names),
            stopped: false,
            transfer: None,
        },
        std::slice::from_ref(&result),
        &names,
    );
    write_atomic(
        &args.out.join("metrics.json"),
        serde_json::to_string_pretty(&serde_json::json!({ "run": result, "report": summary }))?
            .as_bytes(),
    )?;
    write_atomic(
        &args.out.join("timing.json"),
        serde_json::to_string_pretty(&result.timing)?.as_bytes(),
    )?;
    eprintln!(
        "{}: {} events, {} frames scored → {}{}",
        scene.id,
        events.len(),
        result.frames,
        args.out.join("metrics.json").display(),
        ended_early(result.deadlock.as_ref())
    );
    print!("{}", summary.main_metrics());
    Ok(ExitCode::SUCCESS)
}

fn write_events(out: &std::path::Path, events: &mut [InsertionEvent]) -> anyhow::Result<()> {
    events.sort_by(|a, b| {
        a.time
            .total_cmp(&b.time)
            .then_with(|| a.vehicle.cmp(&b.vehicle))
    });
    let mut lines = String::new();
    for event in events.iter() {
        lines.push_str(&serde_json::to_string(event)?);
        lines.push('\n');
    }
    write_atomic(&out.join("events.jsonl"), lines.as_bytes())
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
    if let (true, Some(list)) = (args.closed_loop, &args.predictors) {
        return super::closed_loop::run(&scene, list, args);
    }
    if let Some(list) = &args.predictors {
        return run_with_predictors(args, &scene, list);
    }
    let config = ExtractConfig::default();
    let mut events: Vec<InsertionEvent> = Vec::new();
    let mut labelled = 0u64;
    let (timing, counts, extractor) =
        scene_loop::run(&scene, args.end, args.seed, config, |_, out| {
            events.extend(out.events.iter().cloned());
            labelled += out.labelled.len() as u64;
            Ok(())
        })?;
    write_events(&args.out, &mut events)?;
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
        "{}: {} events, {labelled} labelled frames, {} s simulated in {:.2} s (extraction {:.2} µs per vehicle-step){}",
        scene.id,
        events.len(),
        timing.simulated_s,
        timing.wall_s,
        timing.extraction_us_per_vehicle_step,
        ended_early(counts.deadlock.as_ref())
    );
    Ok(ExitCode::SUCCESS)
}

/// The summary line's note on a run that ended on a deadlock (the loop's warning above
/// it says more; recorded as `deadlock` in metrics.json's run, and in timing.json's
/// counts).
fn ended_early(deadlock: Option<&bench::metrics::Deadlock>) -> String {
    deadlock.map_or_else(String::new, |d| {
        format!("; ended early on a deadlock at {:.1} s", d.at_s)
    })
}
