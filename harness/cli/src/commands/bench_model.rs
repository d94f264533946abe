//! `diabench bench-model`: SGN inference graphs/s and training samples/s on synthetic
//! graphs of a given size, on a rayon pool of the given thread count.

use std::process::ExitCode;
use std::time::Instant;

use burn::optim::{AdamConfig, GradientsParams};
use burn::prelude::*;
use predict_api::FEATURES;
use serde_json::json;
use sgn::backprop::{Batch, Trainer};
use sgn::data::{Normalizer, batch, targets};
use sgn::loss::loss;
use sgn::{Graph, SgnConfig, Variant};

#[derive(Debug, clap::Args)]
pub struct Args {
    #[arg(long, default_value_t = 512)]
    batch: usize,
    #[arg(long, default_value_t = 4)]
    nodes: usize,
    #[arg(long, default_value_t = 2)]
    hist: usize,
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// Timed iterations of each.
    #[arg(long, default_value_t = 20)]
    iters: usize,
    /// Measure inference only (e.g. to profile it).
    #[arg(long)]
    skip_training: bool,
}

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads.max(1))
        .build()?;
    let m = pool.install(|| measure(args));
    println!(
        "{}",
        serde_json::to_string_pretty(&json!({
            "batch": args.batch, "nodes": args.nodes, "hist": args.hist, "threads": args.threads,
            "infer_graphs_per_s": m.infer_fast,
            "infer_burn_graphs_per_s": m.infer_burn,
            "train_samples_per_s": (!m.train.is_nan()).then_some(m.train),
            "train_burn_samples_per_s": (!m.train_burn.is_nan()).then_some(m.train_burn),
        }))?
    );
    Ok(ExitCode::SUCCESS)
}

/// Throughputs measured side by side in one process.
struct Measured {
    /// The f32 inference path `SgnPredictor` runs (standardisation included).
    infer_fast: f64,
    /// burn's forward on the flex backend (batching included).
    infer_burn: f64,
    /// The hand-written reverse pass `diabench train` runs (batching included).
    train: f64,
    /// burn's autodiff and Adam on the flex backend (batching included).
    train_burn: f64,
}

fn measure(args: &Args) -> Measured {
    let device = Device::flex();
    device.seed(0);
    let graphs: Vec<Graph> = (0..args.batch)
        .map(|i| Graph {
            nodes: args.nodes,
            history: args.hist,
            features_per_step: FEATURES.len(),
            features: (0..args.nodes * args.hist * FEATURES.len())
                .map(|k| ((i * 31 + k * 7) % 23) as f32 / 5.0 - 2.0)
                .collect(),
        })
        .collect();
    let refs: Vec<&Graph> = graphs.iter().collect();
    let norm = Normalizer {
        feature_mean: vec![0.0; FEATURES.len()],
        feature_std: vec![1.0; FEATURES.len()],
        target_mean: [0.0; 3],
        target_std: [1.0; 3],
    };
    let config = SgnConfig::new(Variant::Full);
    let train_device = device.clone().autodiff();
    let mut model = config.init(&train_device);
    let valid = model.valid();
    let b = batch(&refs, &norm, &device);
    let _ = valid
        .forward(b.x.clone(), b.node_mask.clone())
        .insertion_score
        .into_data();
    let t = Instant::now();
    for _ in 0..args.iters {
        let b = batch(&refs, &norm, &device);
        let _ = valid.forward(b.x, b.node_mask).insertion_score.into_data();
    }
    let infer_burn = (args.iters * args.batch) as f64 / t.elapsed().as_secs_f64();
    let fast = sgn::fast::FastSgn::from_model(&valid);
    let _ = fast.forward(&refs, &norm);
    let t = Instant::now();
    for _ in 0..args.iters {
        let _ = fast.forward(&refs, &norm);
    }
    let infer_fast = (args.iters * args.batch) as f64 / t.elapsed().as_secs_f64();
    if args.skip_training {
        return Measured {
            infer_fast,
            infer_burn,
            train: f64::NAN,
            train_burn: f64::NAN,
        };
    }
    let classes: Vec<usize> = (0..args.batch).map(|i| i % args.nodes).collect();
    let ys: Vec<[f32; 3]> = (0..args.batch)
        .map(|i| [i as f32 % 7.0, 1.0, 0.5])
        .collect();
    let mut optim = AdamConfig::new().init();
    let t = Instant::now();
    for _ in 0..args.iters {
        let b = batch(&refs, &norm, &train_device);
        let (onehot, y) = targets(&classes, &ys, args.nodes, &norm, &train_device);
        let out = model.forward(b.x, b.node_mask.clone());
        let terms = loss(&out, &onehot, &b.node_mask, y, 1.0, config.covariance_floor);
        let grads = GradientsParams::from_grads(terms.total.backward(), &model);
        model = optim.step(1e-3, model, grads);
    }
    let train_burn = (args.iters * args.batch) as f64 / t.elapsed().as_secs_f64();
    let mut trainer = Trainer::new(&valid, &config, 1e-3, 1.0, 0);
    let _ = trainer.step(&Batch::new(&refs, &classes, &ys, &norm));
    let t = Instant::now();
    for _ in 0..args.iters {
        let _ = trainer.step(&Batch::new(&refs, &classes, &ys, &norm));
    }
    let train = (args.iters * args.batch) as f64 / t.elapsed().as_secs_f64();
    Measured {
        infer_fast,
        infer_burn,
        train,
        train_burn,
    }
}
