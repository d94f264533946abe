//! What the model costs (`diabench bench-model`): SGN inference graphs/s and training
//! samples/s on synthetic graphs of a given size, on the fast paths `run` and `train`
//! use and on burn's own forward and autodiff (the slow references), side by side in one
//! process.

use std::time::Instant;

use burn::optim::{AdamConfig, GradientsParams};
use burn::prelude::*;
use predict_api::FEATURES;

use crate::backprop::{Batch, Trainer};
use crate::data::{Normalizer, batch, targets};
use crate::loss::loss;
use crate::{Graph, SgnConfig, Variant};

/// What to measure on: `batch` graphs of `nodes` × `hist` steps; each figure the best of
/// `rounds` rounds of `iters` timed iterations (a shared machine: the best round is the
/// least disturbed one).
#[derive(Debug, Clone, Copy)]
pub struct Workload {
    pub batch: usize,
    pub nodes: usize,
    pub hist: usize,
    pub iters: usize,
    pub rounds: usize,
    /// Inference only (e.g. to profile it).
    pub skip_training: bool,
    /// Leave out burn's own forward and autodiff.
    pub skip_burn: bool,
}

/// Throughputs measured side by side in one process (NaN: not measured).
#[derive(Debug, Clone, Copy)]
pub struct Measured {
    /// The f32 inference path `SgnPredictor` runs (standardisation included).
    pub infer_fast: f64,
    /// The same path held to AVX2 (what a CPU without AVX-512 runs), rounds interleaved
    /// with `infer_fast`'s.
    pub infer_avx2: f64,
    /// burn's forward on the flex backend (batching included).
    pub infer_burn: f64,
    /// The hand-written reverse pass `diabench train` runs (batching included).
    pub train: f64,
    /// burn's autodiff and Adam on the flex backend (batching included).
    pub train_burn: f64,
}

/// Items per second of `f` (each call on `items` items): the best of `rounds` rounds of
/// `iters` calls, after one untimed warm-up call. The best round is the one least
/// disturbed by the rest of a shared machine.
fn throughput(rounds: usize, iters: usize, items: usize, mut f: impl FnMut()) -> f64 {
    f();
    (0..rounds.max(1))
        .map(|_| rate(iters, items, &mut f))
        .fold(0.0, f64::max)
}

fn rate(iters: usize, items: usize, f: &mut impl FnMut()) -> f64 {
    let t = Instant::now();
    for _ in 0..iters {
        f();
    }
    (iters * items) as f64 / t.elapsed().as_secs_f64()
}

/// [`throughput`] of two functions, their rounds interleaved, so that both see the same
/// machine.
fn throughputs(
    rounds: usize,
    iters: usize,
    items: usize,
    mut a: impl FnMut(),
    mut b: impl FnMut(),
) -> (f64, f64) {
    a();
    b();
    (0..rounds.max(1)).fold((0.0, 0.0), |(best_a, best_b), _| {
        let ra = rate(iters, items, &mut a);
        let rb = rate(iters, items, &mut b);
        (f64::max(best_a, ra), f64::max(best_b, rb))
    })
}

/// `batch` graphs of `nodes` × `hist` × 10 features, the same for every run (and for
/// `examples/torch-sgn/bench.py`, which builds them by the same formula).
pub fn synthetic_graphs(args: &Workload) -> Vec<Graph> {
    (0..args.batch)
        .map(|i| Graph {
            nodes: args.nodes,
            history: args.hist,
            features_per_step: FEATURES.len(),
            features: (0..args.nodes * args.hist * FEATURES.len())
                .map(|k| ((i * 31 + k * 7) % 23) as f32 / 5.0 - 2.0)
                .collect(),
        })
        .collect()
}

/// Measures every path on `args`' synthetic graphs, on the current rayon pool (burn's
/// CPU backend and the training step's products run on it).
pub fn measure(args: &Workload) -> Measured {
    let device = Device::flex();
    device.seed(0);
    let graphs = synthetic_graphs(args);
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
    let (rounds, iters, items) = (args.rounds, args.iters, args.batch);
    let infer_burn = if args.skip_burn {
        f64::NAN
    } else {
        throughput(rounds, iters, items, || {
            let b = batch(&refs, &norm, &device);
            let _ = valid.forward(b.x, b.node_mask).insertion_score.into_data();
        })
    };
    let fast = crate::fast::FastSgn::from_model(&valid);
    let (infer_fast, infer_avx2) = throughputs(
        rounds,
        iters,
        items,
        || {
            let _ = fast.forward(&refs, &norm);
        },
        || {
            let _ = fast.forward_avx2(&refs, &norm);
        },
    );
    let mut measured = Measured {
        infer_fast,
        infer_avx2,
        infer_burn,
        train: f64::NAN,
        train_burn: f64::NAN,
    };
    if args.skip_training {
        return measured;
    }
    let classes: Vec<usize> = (0..args.batch).map(|i| i % args.nodes).collect();
    let ys: Vec<[f32; 3]> = (0..args.batch)
        .map(|i| [i as f32 % 7.0, 1.0, 0.5])
        .collect();
    if !args.skip_burn {
        let mut optim = AdamConfig::new().init();
        measured.train_burn = throughput(rounds, iters, items, || {
            let b = batch(&refs, &norm, &train_device);
            let (onehot, y) = targets(&classes, &ys, args.nodes, &norm, &train_device);
            let out = model.forward(b.x, b.node_mask.clone());
            let terms = loss(&out, &onehot, &b.node_mask, y, 1.0, config.covariance_floor);
            let grads = GradientsParams::from_grads(terms.total.backward(), &model);
            model = optim.step(1e-3, model.clone(), grads);
        });
    }
    let mut trainer = Trainer::new(&valid, &config, 1e-3, 1.0, 0);
    measured.train = throughput(rounds, iters, items, || {
        let _ = trainer.step(&Batch::new(&refs, &classes, &ys, &norm));
    });
    measured
}
