//! The subcommands. Each module has one `run` taking its parsed arguments.

use std::process::ExitCode;

use clap::Subcommand;

mod bench;
mod bench_bridge;
mod bench_extract;
mod bench_generate;
mod bench_map;
mod bench_model;
mod bench_scene;
mod check;
mod closed_loop;
mod compare;
mod doctor;
mod export;
mod export_model;
mod extract;
mod generate;
mod generate_scene;
mod map;
mod net;
mod render;
mod report;
mod run;
mod score;
mod search;
mod simulate;
mod speed;
mod train;
mod validate;

/// clap's parser for a count that must be at least 1 (`--epochs`, `--batch`, `--jobs`,
/// …): 0 would do nothing, or be quietly taken as 1.
pub(crate) fn at_least_one(text: &str) -> Result<usize, String> {
    match text.trim().parse::<usize>() {
        Ok(0) => Err("must be at least 1".into()),
        Ok(n) => Ok(n),
        Err(_) => Err(format!("`{text}` is not a whole number")),
    }
}

/// clap's parser for a finite number above 0 (`--lr`).
/// `--predict-timeout`'s default, s: the most one predictor may take on one step's
/// batch. The loop's batches hold at most a few dozen frames, which the SGN answers in
/// milliseconds; 10 s leaves a slow Python model three orders of magnitude and still
/// stops one that hangs.
pub const DEFAULT_PREDICT_TIMEOUT_S: f64 = 10.0;

pub(crate) fn positive_number(text: &str) -> Result<f64, String> {
    match text.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        Ok(_) => Err(format!("`{text}` is not a positive number")),
        Err(_) => Err(format!("`{text}` is not a number")),
    }
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Check Python, libsumo, SUMO, netconvert and the model backend; exit 1 naming the fix.
    Doctor(doctor::Args),
    /// Parse a .net.xml or .net.xml.gz and print its summary as JSON.
    Net(net::Args),
    /// Build the static map (reference paths and points) of a network and write it as JSON.
    Map(map::Args),
    /// Draw a network's map (lanes, reference paths, reference points) as SVG.
    Render(render::Args),
    /// Run one scene in the loop: DIAs every step, insertion events to events.jsonl.
    Run(run::Args),
    /// Check a scene's insertion events against SUMO itself: passing orders, leaders, followers.
    Validate(validate::Args),
    /// Extract labelled samples (graph sequences and labels) for training.
    Extract(extract::Args),
    /// Export labelled samples as one numpy .npz (ragged arrays) for training elsewhere.
    Export(export::Args),
    /// Export a trained SGN's weights as one .safetensors file (PyTorch names and layout).
    ExportModel(export_model::Args),
    /// Simulate one scenario folder and print a summary (counts, fingerprint, speed) as JSON.
    Simulate(simulate::Args),
    /// Generate validated scenes from a family's defaults or a spec file.
    Generate(generate::Args),
    /// One scene of a spec (a worker process of `bench`).
    #[command(hide = true)]
    GenerateScene(generate_scene::Args),
    /// Benchmark scene generation: seconds per scene by family and regulation.
    BenchGenerate(bench_generate::Args),
    /// Benchmark the map: Frenet projection ns per call, map build time on the largest shipped net.
    BenchMap(bench_map::Args),
    /// Benchmark extraction: µs per vehicle-step on a dense scene, beside SUMO's own cost.
    BenchExtract(bench_extract::Args),
    /// Score predictors offline on labelled samples (accuracy, NLL, Brier, mixture NLL).
    Score(score::Args),
    /// The main job: a whole suite with SUMO in the loop → report.json, report.md, results.csv.
    Bench(bench::Args),
    /// Stress search: where in a space of scenario parameters a predictor fails.
    ///
    /// A sampler (random, halton, cross-entropy, gp) proposes points of the space (a
    /// family spec whose ranges are the dimensions); each point's scenes run in the loop
    /// with the predictors, and its objective (error-rate, nll, skill-over-prior,
    /// gap-to-reference: larger is worse for --target) is fed back. Writes search.json
    /// and search.md: every point, the failures worst first with the commands that
    /// replay them, and failure rates per dimension.
    Search(search::Args),
    /// One scene of a benchmark (a worker process of `bench`).
    #[command(hide = true)]
    BenchScene(bench_scene::Args),
    /// One report from the finished runs of several `bench` outputs (shards of a suite).
    Report(report::Args),
    /// The CI gate: compare a report with a baseline; exit 1 listing what regressed.
    Check(check::Args),
    /// Reports side by side: what differs in how they were made, then B − A per metric and cell.
    ///
    /// First checks the reports are comparable (suite, seed, extraction settings, --end)
    /// and names what differs; other predictor lists, models or binaries are named but
    /// still compared. Two reports: every metric of every row (predictor × family ×
    /// regulation × horizon) as B − A, with a paired run-bootstrap 95 % interval where
    /// the cell's runs pair (the same scenes in both folders' runs/), and a summary of
    /// what got better and what got worse beyond the intervals. Three or more:
    /// leaderboards of predictors by skill over the prior, one column per report.
    /// Prints Markdown; --out also writes compare.md, compare.json and compare.html.
    Compare(compare::Args),
    /// The speed table of a report: stages per vehicle-step and against plain SUMO.
    Speed(speed::Args),
    /// Train SGN (or an ablation) on labelled samples.
    Train(train::Args),
    /// Benchmark the model: inference graphs/s and training samples/s.
    BenchModel(bench_model::Args),
    /// Benchmark the bridge: SUMO step and state read per vehicle, against plain Python.
    BenchBridge(bench_bridge::Args),
}

pub fn run(command: Command) -> anyhow::Result<ExitCode> {
    match command {
        Command::Doctor(args) => doctor::run(&args),
        Command::Net(args) => net::run(&args),
        Command::Simulate(args) => simulate::run(&args),
        Command::Run(args) => run::run(&args),
        Command::Validate(args) => validate::run(&args),
        Command::Extract(args) => extract::run(&args),
        Command::Export(args) => export::run(&args),
        Command::ExportModel(args) => export_model::run(&args),
        Command::Map(args) => map::run(&args),
        Command::Render(args) => render::run(&args),
        Command::BenchBridge(args) => bench_bridge::run(&args),
        Command::Train(args) => train::run(&args),
        Command::Score(args) => score::run(&args),
        Command::Bench(args) => bench::run(&args),
        Command::Search(args) => search::run(&args),
        Command::Check(args) => check::run(&args),
        Command::Compare(args) => compare::run(&args),
        Command::Speed(args) => speed::run(&args),
        Command::Report(args) => report::run(&args),
        Command::BenchScene(args) => bench_scene::run(&args),
        Command::BenchModel(args) => bench_model::run(&args),
        Command::BenchExtract(args) => bench_extract::run(&args),
        Command::Generate(args) => generate::run(&args),
        Command::GenerateScene(args) => generate_scene::run(&args),
        Command::BenchGenerate(args) => bench_generate::run(&args),
        Command::BenchMap(args) => bench_map::run(&args),
    }
}
