//! `diabench bench-scene` (a worker; `diabench bench` starts one per scene): one scene in
//! the loop with every predictor asked about every frame each step — before the outcome
//! exists — and scored when the labels arrive. Writes one RunResult JSON atomically.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use bench::RunResult;
use extract::ExtractConfig;

use crate::atomic::write_atomic;

#[derive(Debug, clap::Args)]
pub struct Args {
    #[arg(long)]
    scenario: PathBuf,
    /// The family label in the report (the suite set).
    #[arg(long)]
    family: String,
    #[arg(long)]
    out: PathBuf,
    #[arg(long, default_value = "sgn,mlp3,cv,nearest")]
    predictors: String,
    #[arg(long, default_value_t = 3600.0)]
    end: f64,
    /// The most seconds one predictor may take on one step's batch; slower fails the
    /// scene naming the predictor and the time.
    #[arg(long, default_value_t = super::DEFAULT_PREDICT_TIMEOUT_S, value_parser = super::positive_number)]
    predict_timeout: f64,
    /// A domain-shift reference run (a train set's scene): no predictors, only the input
    /// sample; the report compares the test families' inputs with it.
    #[arg(long, conflicts_with = "predictors")]
    reference: bool,
}

/// Wall time of the plain `sumo` binary simulating the same scene for the same time
/// (the baseline of the in-the-loop speed target).
fn plain_sumo_wall(input: &sumo_bridge::SimInput, end: f64) -> anyhow::Result<f64> {
    let install = sim_api::install::SumoInstall::locate()?;
    let options = sumo_bridge::StartOptions::new(input.clone());
    let args = options.to_args();
    let started = Instant::now();
    let status = std::process::Command::new(install.sumo_binary())
        .args(&args[1..])
        .args(["--end", &format!("{end}")])
        .env("SUMO_HOME", install.sumo_home())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()?;
    anyhow::ensure!(status.success(), "the plain sumo run failed ({status})");
    Ok(started.elapsed().as_secs_f64())
}

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let scene = scene_loop::open(&args.scenario)?;
    let predictors = if args.reference { "" } else { &args.predictors };
    let provenance = roster::provenance::Digests::default().run(predictors, args.end)?;
    let mut result = score_scene(
        &scene,
        &args.family,
        predictors,
        (args.end, Some(args.predict_timeout)),
        |_| {},
    )?;
    result.reference = args.reference;
    result.provenance = Some(provenance);
    write_atomic(&args.out, serde_json::to_string(&result)?.as_bytes())?;
    Ok(ExitCode::SUCCESS)
}

/// Runs one scene with every predictor in the loop and scores it (the protocol is
/// `arena::Scorer`'s); `observe` sees each step's output too (for `diabench run
/// --predictors`, which also writes the events).
pub fn score_scene(
    scene: &scene_loop::Scene,
    family: &str,
    predictor_list: &str,
    (end, predict_limit): (f64, Option<f64>),
    mut observe: impl FnMut(&extract::StepOutput),
) -> anyhow::Result<RunResult> {
    // An empty list (a reference run) asks no predictor.
    let predictors = if predictor_list.is_empty() {
        Vec::new()
    } else {
        roster::load_list(predictor_list)?
    };
    let config = ExtractConfig::default();
    let mut scorer = arena::Scorer::new(&predictors, &scene.regulation, config.labelling_delay())
        .with_predict_limit(predict_limit);
    let mut inputs = arena::InputSampler::new();
    let mut input_sampling_s = 0.0;
    let (timing, counts, extractor) = scene_loop::run(scene, end, None, config, |ex, out| {
        observe(out);
        let sampling = Instant::now();
        inputs.on_step(ex, out);
        input_sampling_s += sampling.elapsed().as_secs_f64();
        scorer.on_step(ex, out)
    })?;
    let scored = scorer.finish();
    let plain_sumo_s = plain_sumo_wall(&scene.input, timing.simulated_s)?;
    let mut timing_map = BTreeMap::new();
    for (k, v) in [
        ("setup_s", timing.setup_s),
        ("sumo_start_s", timing.sumo_start_s),
        ("sumo_close_s", timing.sumo_close_s),
        ("sumo_step_s", timing.sumo_step_s),
        ("state_read_s", timing.state_read_s),
        ("bridge_other_s", timing.bridge_other_s),
        ("input_sampling_s", input_sampling_s),
        ("extraction_s", timing.extraction_s),
        ("prediction_and_scoring_s", timing.consumer_s),
        ("prediction_s", scored.predict_s),
        ("wall_s", timing.wall_s),
        ("simulated_s", timing.simulated_s),
        ("steps", timing.steps as f64),
        ("vehicle_steps", timing.vehicle_steps as f64),
        ("step_p50_ms", timing.step_p50_ms),
        ("step_p99_ms", timing.step_p99_ms),
        ("plain_sumo_wall_s", plain_sumo_s),
    ] {
        timing_map.insert(k.to_owned(), v);
    }
    let dropped = extractor.dropped().values().sum();
    let mut result = scored.into_run_result(
        &scene.id,
        family,
        &scene.regulation,
        dropped,
        &counts,
        timing_map,
    );
    result.layout_seed = scene.layout_seed;
    result.inputs = inputs.finish();
    Ok(result)
}
