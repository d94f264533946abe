//! `diabench bench-model`: SGN inference graphs/s and training samples/s on synthetic
//! graphs of a given size (`sgn::speed`), on a rayon pool of the given thread count.

use serde_json::json;
use sgn::speed::{Workload, measure};
use std::process::ExitCode;

#[derive(Debug, clap::Args)]
pub struct Args {
    #[arg(long, default_value_t = 512, value_parser = super::at_least_one)]
    batch: usize,
    #[arg(long, default_value_t = 4, value_parser = super::at_least_one)]
    nodes: usize,
    #[arg(long, default_value_t = 2, value_parser = super::at_least_one)]
    hist: usize,
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// Timed iterations of each, per round.
    #[arg(long, default_value_t = 20, value_parser = super::at_least_one)]
    iters: usize,
    /// Rounds of `iters` iterations; each figure is its best round's (this machine is
    /// shared: the best round is the least disturbed one).
    #[arg(long, default_value_t = 5, value_parser = super::at_least_one)]
    rounds: usize,
    /// Measure inference only (e.g. to profile it).
    #[arg(long)]
    skip_training: bool,
    /// Leave out burn's own forward and autodiff (the slow references), e.g. to profile
    /// the paths `run` and `train` use.
    #[arg(long)]
    skip_burn: bool,
}

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads.max(1))
        .build()?;
    let workload = Workload {
        batch: args.batch,
        nodes: args.nodes,
        hist: args.hist,
        iters: args.iters,
        rounds: args.rounds,
        skip_training: args.skip_training,
        skip_burn: args.skip_burn,
    };
    let m = pool.install(|| measure(&workload));
    let finite = |v: f64| (!v.is_nan()).then_some(v);
    println!(
        "{}",
        serde_json::to_string_pretty(&json!({
            "batch": args.batch, "nodes": args.nodes, "hist": args.hist, "threads": args.threads,
            "infer_graphs_per_s": m.infer_fast,
            "infer_avx2_graphs_per_s": m.infer_avx2,
            "infer_burn_graphs_per_s": finite(m.infer_burn),
            "train_samples_per_s": finite(m.train),
            "train_burn_samples_per_s": finite(m.train_burn),
        }))?
    );
    Ok(ExitCode::SUCCESS)
}
