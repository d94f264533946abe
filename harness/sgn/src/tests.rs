//! Unit tests with known answers: the mixture NLL against closed form, finite gradients on
//! extreme inputs, permutation equivariance, padding invariance, normalised probabilities,
//! config round trips, save → load, and bit-reproducible seeded training.

use burn::prelude::*;

use crate::data::{Normalizer, batch};
use crate::loss::{insertion_probabilities, loss, mixture_log_density};
use crate::model::{SgnConfig, Variant};
use crate::predictor::Graph;
use crate::training::{Example, Recipe, RecipeExt, TrainOptions, load, save, select, train};

fn device() -> Device {
    Device::flex()
}

/// burn's state (its random generator, its thread pools) is shared by the process: every
/// test that runs burn takes this lock, so that a parallel test cannot change what a
/// training run computes (which would break the reproducibility test, not the code).
fn rng_lock() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    LOCK.lock().unwrap_or_else(|p| p.into_inner())
}

/// Runs `f` on a one-thread rayon pool: burn's CPU backend sums floats in parallel with
/// rayon's adaptive splitting, whose order (and so the last bits) depends on how busy
/// the other threads are — training is bit-reproducible on one thread.
fn single_threaded<T: Send>(f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap_or_else(|e| panic!("{e}"))
        .install(f)
}

/// Whether two vectors hold the very same floats, bit for bit (NaN and −0.0 included).
fn same_bits(a: &[f32], b: &[f32]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

fn graph(nodes: usize, seed: u32) -> Graph {
    let h = 2;
    let features = (0..nodes * h * 10)
        .map(|i| (((i as u32 + 7) * (seed + 3)) % 97) as f32 / 9.0 - 5.0)
        .collect();
    Graph {
        nodes,
        history: h,
        features_per_step: 10,
        features,
    }
}

fn identity_norm() -> Normalizer {
    Normalizer {
        feature_mean: vec![0.0; 10],
        feature_std: vec![1.0; 10],
        target_mean: [0.0; 3],
        target_std: [1.0; 3],
    }
}

/// Nine graphs of 1–7 nodes (ragged batches), three history steps.
fn ragged_graphs() -> Vec<Graph> {
    (0..9)
        .map(|i| {
            let nodes = 1 + (i * 5) % 7;
            let h = 3;
            Graph {
                nodes,
                history: h,
                features_per_step: 10,
                features: (0..nodes * h * 10)
                    .map(|k| ((k * 37 + i * 11) % 101) as f32 / 17.0 - 3.0)
                    .collect(),
            }
        })
        .collect()
}

/// A standardisation that moves and scales every feature differently.
fn skewed_norm(target_mean: [f32; 3], target_std: [f32; 3]) -> Normalizer {
    Normalizer {
        feature_mean: (0..10).map(|k| k as f32 * 0.3 - 1.0).collect(),
        feature_std: (0..10).map(|k| 0.5 + k as f32 * 0.2).collect(),
        target_mean,
        target_std,
    }
}

fn vec_of<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().try_to_vec::<f32>().unwrap_or_default()
}

#[test]
fn mixture_nll_matches_the_closed_form_on_hand_values() {
    let _rng = rng_lock();
    let d = device();
    // One component; A = [[2,0,0],[0.5,1,0],[-0.3,0.4,1.5]], so Σ = A·Aᵀ (k = 0).
    let chol = [2f32.ln(), 0.0, 1.5f32.ln(), 0.5, -0.3, 0.4];
    let mean = [1.0f32, -2.0, 0.5];
    let y = [2.0f32, -1.0, 1.0];
    let got = vec_of(mixture_log_density(
        Tensor::from_data(TensorData::new(vec![0.0f32], [1, 1]), &d),
        Tensor::from_data(TensorData::new(mean.to_vec(), [1, 1, 3]), &d),
        Tensor::from_data(TensorData::new(chol.to_vec(), [1, 1, 6]), &d),
        Tensor::from_data(TensorData::new(y.to_vec(), [1, 3]), &d),
        0.0,
    ))[0];
    // Reference in f64: Σ, its inverse by cofactors, and its determinant.
    let a = [[2.0, 0.0, 0.0], [0.5, 1.0, 0.0], [-0.3, 0.4, 1.5]];
    let mut s = [[0.0f64; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            s[i][j] = (0..3).map(|k| a[i][k] * a[j][k]).sum();
        }
    }
    let det = s[0][0] * (s[1][1] * s[2][2] - s[1][2] * s[2][1])
        - s[0][1] * (s[1][0] * s[2][2] - s[1][2] * s[2][0])
        + s[0][2] * (s[1][0] * s[2][1] - s[1][1] * s[2][0]);
    let cof = |i: usize, j: usize| {
        let r: Vec<usize> = (0..3).filter(|&x| x != i).collect();
        let c: Vec<usize> = (0..3).filter(|&x| x != j).collect();
        let m = s[r[0]][c[0]] * s[r[1]][c[1]] - s[r[0]][c[1]] * s[r[1]][c[0]];
        if (i + j).is_multiple_of(2) { m } else { -m }
    };
    let e = [1.0, 1.0, 0.5];
    let mut maha = 0.0;
    for i in 0..3 {
        for j in 0..3 {
            maha += e[i] * cof(j, i) / det * e[j];
        }
    }
    let expected = -0.5 * maha - 0.5 * det.ln() - 1.5 * (2.0 * std::f64::consts::PI).ln();
    assert!(
        (f64::from(got) - expected).abs() < 1e-4,
        "{got} vs {expected}"
    );
}

#[test]
fn a_two_component_mixture_is_the_weighted_sum() {
    let _rng = rng_lock();
    let d = device();
    // Unit Gaussians at 0 and at (2,0,0) with weights 0.25 / 0.75 (logits 0 and ln 3).
    let got = vec_of(mixture_log_density(
        Tensor::from_data(TensorData::new(vec![0.0f32, 3f32.ln()], [1, 2]), &d),
        Tensor::from_data(
            TensorData::new(vec![0.0f32, 0.0, 0.0, 2.0, 0.0, 0.0], [1, 2, 3]),
            &d,
        ),
        Tensor::from_data(TensorData::new(vec![0.0f32; 12], [1, 2, 6]), &d),
        Tensor::from_data(TensorData::new(vec![1.0f32, 0.0, 0.0], [1, 3]), &d),
        0.0,
    ))[0];
    let n = |sq: f64| (-0.5 * sq).exp() / (2.0 * std::f64::consts::PI).powf(1.5);
    let expected = (0.25 * n(1.0) + 0.75 * n(1.0)).ln();
    assert!(
        (f64::from(got) - expected).abs() < 1e-5,
        "{got} vs {expected}"
    );
}

#[test]
fn probabilities_sum_to_one_over_real_nodes_and_padding_changes_nothing() {
    let _rng = rng_lock();
    let d = device();
    let model = SgnConfig::new(Variant::Full).init(&d);
    let norm = identity_norm();
    let (small, big) = (graph(3, 1), graph(5, 2));
    let alone = batch(&[&small], &norm, &d);
    let o = model.forward(alone.x, alone.node_mask.clone());
    let p_alone = vec_of(insertion_probabilities(o.insertion_score, alone.node_mask));
    let padded = batch(&[&small, &big], &norm, &d);
    let o = model.forward(padded.x, padded.node_mask.clone());
    let p_padded = vec_of(insertion_probabilities(o.insertion_score, padded.node_mask));
    assert!((p_alone.iter().sum::<f32>() - 1.0).abs() < 1e-5);
    for j in 0..3 {
        assert!(
            (p_alone[j] - p_padded[j]).abs() < 1e-5,
            "node {j}: {} vs {}",
            p_alone[j],
            p_padded[j]
        );
    }
    assert!(
        p_padded[3].abs() < 1e-9 && p_padded[4].abs() < 1e-9,
        "padding gets no probability"
    );
    assert!((p_padded[5..].iter().sum::<f32>() - 1.0).abs() < 1e-5);
}

#[test]
fn permuting_the_other_nodes_permutes_the_outputs() {
    let _rng = rng_lock();
    let d = device();
    for variant in [Variant::Full, Variant::NoConcat, Variant::UniformAttention] {
        let model = SgnConfig::new(variant).init(&d);
        let norm = identity_norm();
        let g = graph(4, 5);
        let perm = [0usize, 3, 1, 2];
        let mut features = Vec::new();
        for &j in &perm {
            features.extend_from_slice(&g.features[j * 20..(j + 1) * 20]);
        }
        let permuted = Graph {
            features,
            ..g.clone()
        };
        let run = |g: &Graph| {
            let b = batch(&[g], &norm, &d);
            let o = model.forward(b.x, b.node_mask.clone());
            (
                vec_of(insertion_probabilities(o.insertion_score, b.node_mask)),
                vec_of(o.mean),
            )
        };
        let (p, m) = run(&g);
        let (pp, mp) = run(&permuted);
        let per_node = m.len() / 4;
        for (k, &j) in perm.iter().enumerate() {
            assert!((pp[k] - p[j]).abs() < 1e-5, "{variant:?} prob of node {j}");
            for c in 0..per_node {
                assert!(
                    (mp[k * per_node + c] - m[j * per_node + c]).abs() < 1e-4,
                    "{variant:?} mean"
                );
            }
        }
    }
}

#[test]
fn gradients_stay_finite_on_extreme_inputs() {
    let _rng = rng_lock();
    use burn::optim::{AdamConfig, GradientsParams};
    let d = device().autodiff();
    let config = SgnConfig::new(Variant::Full);
    let mut model = config.init(&d);
    let norm = identity_norm();
    let mut g = graph(4, 9);
    for (i, v) in g.features.iter_mut().enumerate() {
        *v = if i % 3 == 0 {
            1e4
        } else if i % 3 == 1 {
            -1e4
        } else {
            0.0
        };
    }
    let b = batch(&[&g, &graph(2, 3)], &norm, &d);
    let onehot = Tensor::from_data(
        TensorData::new(vec![0f32, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0], [2, 4]),
        &d,
    );
    let y = Tensor::from_data(
        TensorData::new(vec![1e3f32, -1e3, 1e3, 0.0, 0.0, 0.0], [2, 3]),
        &d,
    );
    let out = model.forward(b.x.clone(), b.node_mask.clone());
    let terms = loss(&out, &onehot, &b.node_mask, y, 1.0, config.covariance_floor);
    let total = vec_of(terms.total.clone())[0];
    assert!(total.is_finite(), "loss {total}");
    let grads = GradientsParams::from_grads(terms.total.backward(), &model);
    model = AdamConfig::new().init().step(1e-3, model, grads);
    let after = model.forward(b.x, b.node_mask);
    for t in [
        vec_of(after.insertion_score),
        vec_of(after.mean),
        vec_of(after.chol),
    ] {
        assert!(
            t.iter().all(|v| v.is_finite()),
            "non-finite after a step on extreme inputs"
        );
    }
}

#[test]
fn a_config_round_trips_through_json() {
    let config = SgnConfig::new(Variant::UniformAttention)
        .with_mixtures(5)
        .with_dropout(0.2);
    let json = serde_json::to_string(&config).unwrap_or_default();
    let back: SgnConfig = serde_json::from_str(&json).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(serde_json::to_string(&back).unwrap_or_default(), json);
    assert_eq!(back.variant, Variant::UniformAttention);
    assert_eq!(back.mixtures, 5);
}

fn examples() -> Vec<Example> {
    (0..96u32)
        .map(|i| {
            let g = graph(2 + (i as usize % 3), i);
            let class = (i as usize) % g.nodes;
            Example {
                y: [i as f32 * 0.5, (i % 7) as f32, (i % 5) as f32 * 0.3 + 0.1],
                class,
                run: i % 4,
                graph: g,
            }
        })
        .collect()
}

/// The message of the error `train` ends with on `data` (full SGN), or "" when it trains.
fn training_error(data: &[Example], options: &TrainOptions) -> String {
    train(
        data,
        &SgnConfig::new(Variant::Full),
        options,
        &device(),
        |_| {},
    )
    .err()
    .map(|e| e.to_string())
    .unwrap_or_default()
}

#[test]
fn seeded_training_is_bit_reproducible_and_save_load_is_exact() {
    let _rng = rng_lock();
    let config = SgnConfig::new(Variant::Full);
    let options = TrainOptions {
        seed: 11,
        epochs: 2,
        batch_size: 16,
        ..TrainOptions::default()
    };
    let data = examples();
    let run = || single_threaded(|| train(&data, &config, &options, &device(), |_| {}));
    let a = run().unwrap_or_else(|e| panic!("{e}"));
    let b = run().unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        serde_json::to_string(&a.card.epochs).ok(),
        serde_json::to_string(&b.card.epochs).ok()
    );
    let norm = a.card.normalizer.clone();
    let probe = batch(&[&graph(4, 99)], &norm, &device());
    let out =
        |m: &crate::model::Sgn| vec_of(m.forward(probe.x.clone(), probe.node_mask.clone()).mean);
    assert_eq!(
        out(&a.model),
        out(&b.model),
        "two seeded runs give identical weights"
    );
    let dir = std::env::temp_dir().join(format!("sgn-save-{}", std::process::id()));
    save(&a, &dir).unwrap_or_else(|e| panic!("{e}"));
    let loaded = load(&dir, &device()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        out(&a.model),
        out(&loaded.model),
        "save → load gives identical outputs"
    );
    std::fs::remove_dir_all(&dir).ok();
    assert!(
        a.card
            .train_runs
            .iter()
            .all(|r| !a.card.validation_runs.contains(r)),
        "split by run"
    );
}

#[test]
fn training_refuses_a_single_run() {
    let _rng = rng_lock();
    let mut data = examples();
    for e in &mut data {
        e.run = 0;
    }
    let err = training_error(&data, &TrainOptions::default());
    assert!(err.contains("at least 2 scenario runs"), "{err}");
}

/// A run whose loss stops being finite ends with an error that says where, instead of
/// saving a model of NaNs.
#[test]
fn a_diverging_training_run_is_an_error() {
    let _rng = rng_lock();
    let options = TrainOptions {
        learning_rate: 1e30,
        epochs: 3,
        batch_size: 16,
        ..TrainOptions::default()
    };
    let err = training_error(&examples(), &options);
    assert!(err.contains("training diverged"), "{err}");
}

/// Settings that cannot train a model (no epochs, empty batches, a learning rate that is
/// not a positive number, …) are refused before any work, naming the option.
#[test]
fn training_options_that_cannot_train_are_refused() {
    let _rng = rng_lock();
    let base = TrainOptions {
        epochs: 1,
        batch_size: 16,
        ..TrainOptions::default()
    };
    let cases = [
        (
            "epochs",
            TrainOptions {
                epochs: 0,
                ..base.clone()
            },
        ),
        (
            "batch_size",
            TrainOptions {
                batch_size: 0,
                ..base.clone()
            },
        ),
        (
            "learning_rate",
            TrainOptions {
                learning_rate: -1e-3,
                ..base.clone()
            },
        ),
        (
            "learning_rate",
            TrainOptions {
                learning_rate: f64::NAN,
                ..base.clone()
            },
        ),
        (
            "learning_rate",
            TrainOptions {
                learning_rate: f64::INFINITY,
                ..base.clone()
            },
        ),
        (
            "beta",
            TrainOptions {
                beta: f64::NAN,
                ..base.clone()
            },
        ),
        (
            "validation_fraction",
            TrainOptions {
                validation_fraction: 1.0,
                ..base.clone()
            },
        ),
    ];
    for (name, options) in cases {
        let err = training_error(&examples(), &options);
        assert!(
            err.starts_with(&format!("training option {name} = ")),
            "{name}: {err}"
        );
    }
    assert_eq!(training_error(&examples(), &base), "");
}

/// A validation loss that is not finite (here: NaN features in the validation runs only)
/// ends training with an error instead of saving that epoch's model as the best.
#[test]
fn a_non_finite_validation_loss_is_an_error() {
    let _rng = rng_lock();
    let options = TrainOptions {
        epochs: 2,
        batch_size: 16,
        ..TrainOptions::default()
    };
    let mut data = examples();
    let (_, validation) =
        crate::training::split_runs(&data, options.validation_fraction, options.seed)
            .unwrap_or_else(|e| panic!("{e}"));
    for e in data.iter_mut().filter(|e| validation.contains(&e.run)) {
        e.graph.features.iter_mut().for_each(|v| *v = f32::NAN);
    }
    let err = training_error(&data, &options);
    assert!(
        err.contains("validation loss of epoch 1 is not finite"),
        "{err}"
    );
}

#[test]
fn fast_tanh_is_within_a_few_ulp_of_the_exact_one() {
    let mut worst = 0f32;
    for i in -200_000..=200_000 {
        let x = i as f32 * 1e-4;
        worst = worst.max((crate::fast::tanh(x) - x.tanh()).abs());
    }
    assert!(worst < 1e-6, "max |fast − exact| = {worst}");
    assert_eq!(crate::fast::tanh(1e30), 1.0);
    assert_eq!(crate::fast::tanh(-1e30), -1.0);
    assert!(crate::fast::tanh(f32::NAN).is_nan());
}

/// The f32 inference path computes the burn forward's function (every variant, ragged
/// batches of 1–7 nodes, three history steps, a non-trivial standardisation).
#[test]
fn fast_path_matches_burn_forward() {
    let _rng = rng_lock();
    let d = device();
    let norm = skewed_norm([0.0; 3], [1.0; 3]);
    // Nine ragged graphs (33 nodes: register tiles), then six times as many (198
    // nodes: two chunks, the first through matrixmultiply).
    let nine = ragged_graphs();
    let many: Vec<Graph> = (0..6).flat_map(|_| ragged_graphs()).collect();
    for graphs in [nine, many] {
        fast_matches_burn(&graphs, &norm, &d);
    }
}

fn fast_matches_burn(graphs: &[Graph], norm: &Normalizer, d: &Device) {
    let (norm, d) = (norm.clone(), d.clone());
    let refs: Vec<&Graph> = graphs.iter().collect();
    for variant in [Variant::Full, Variant::NoConcat, Variant::UniformAttention] {
        let model = SgnConfig::new(variant).init(&d);
        let fast = crate::fast::FastSgn::from_model(&model).forward(&refs, &norm);
        let b = batch(&refs, &norm, &d);
        let n = b.node_mask.dims()[1];
        let o = model.forward(b.x, b.node_mask);
        let m = o.mix_logits.dims()[2];
        let score = vec_of(o.insertion_score);
        let logits = vec_of(o.mix_logits);
        let mean = vec_of(o.mean);
        let chol = vec_of(o.chol);
        let att = vec_of(o.attention);
        let mut worst = 0f32;
        let mut diff = |a: f32, b: f32| worst = worst.max((a - b).abs());
        for (bi, (g, out)) in graphs.iter().zip(&fast).enumerate() {
            for j in 0..g.nodes {
                diff(out.insertion_score[j], score[bi * n + j]);
                for c in 0..m {
                    let at = (bi * n + j) * m + c;
                    let row = &out.mixture[(j * m + c) * 10..(j * m + c + 1) * 10];
                    diff(row[0], logits[at]);
                    for k in 0..3 {
                        diff(row[1 + k], mean[at * 3 + k]);
                    }
                    for k in 0..6 {
                        diff(row[4 + k], chol[at * 6 + k]);
                    }
                }
                for k in 0..g.nodes {
                    diff(out.attention[j * g.nodes + k], att[(bi * n + j) * n + k]);
                }
            }
        }
        assert!(
            worst < 2e-5,
            "{variant:?}, {} graphs: max |fast − burn| = {worst}",
            graphs.len()
        );
    }
}

#[test]
fn avx512_path_computes_the_avx2_paths_bits() {
    let _rng = rng_lock();
    let d = device();
    let norm = skewed_norm([0.0; 3], [1.0; 3]);
    let graphs: Vec<Graph> = (0..6).flat_map(|_| ragged_graphs()).collect();
    if crate::fast::wide::Avx512::detect().is_none() {
        eprintln!("this CPU has no AVX-512: `forward` runs the AVX2 path itself");
    }
    for variant in [Variant::Full, Variant::NoConcat, Variant::UniformAttention] {
        let fast = crate::fast::FastSgn::from_model(&SgnConfig::new(variant).init(&d));
        // 1 to 54 graphs, 1 to 198 nodes: register tiles below 64 rows, matrixmultiply
        // from there.
        for n in 1..=graphs.len() {
            let refs: Vec<&Graph> = graphs[..n].iter().collect();
            assert_eq!(
                fast.forward(&refs, &norm),
                fast.forward_avx2(&refs, &norm),
                "{variant:?}, {n} graphs"
            );
        }
    }
}

/// A graph whose nodes' centres sit at the given distances from the active point
/// (d_lon_f = d + 1, d_lon_r = d − 1) at both of its two history steps.
fn graph_with_centres(centres: &[f32]) -> Graph {
    use crate::predictor::feature as f;
    let mut features = vec![0f32; centres.len() * 20];
    for (j, c) in centres.iter().enumerate() {
        for t in 0..2 {
            let at = (j * 2 + t) * 10;
            features[at + f::D_LON_F] = c + 1.0;
            features[at + f::D_LON_R] = c - 1.0;
            features[at + f::L] = 2.0 + j as f32;
        }
    }
    Graph {
        nodes: centres.len(),
        history: 2,
        features_per_step: 10,
        features,
    }
}

#[test]
fn mlp3_slots_are_the_three_nearest_centres_in_order() {
    use crate::mlp3::{slot_graph, slots};
    let g = graph_with_centres(&[12.0, -3.0, 40.0, 2.5, -3.0]);
    // |centre|: 12, 3, 40, 2.5, 3 → nodes 3, 1, 4 (tie 1 vs 4 by index).
    assert_eq!(slots(&g), vec![3, 1, 4]);
    let s = slot_graph(&g, &slots(&g));
    assert_eq!(s.nodes, 3);
    assert_eq!(s.current(0), g.current(3));
    assert_eq!(s.current(2), g.current(4));
    assert_eq!(slots(&graph_with_centres(&[5.0])), vec![0]);
}

#[test]
fn mlp3_trains_saves_and_predicts_a_distribution_over_every_dia() {
    use crate::mlp3::OUTSIDE_SLOTS_MASS;
    use crate::predictor::Predictor;
    use crate::training::{load_mlp3, save_mlp3, train_mlp3};
    let _rng = rng_lock();
    let config = SgnConfig::new(Variant::Full);
    let options = TrainOptions {
        seed: 5,
        epochs: 2,
        batch_size: 16,
        ..TrainOptions::default()
    };
    let data = examples();
    // Run-to-run reproducibility is checked across processes, through the binary
    // (tests/model.rs): in this process other tests share burn's global state.
    let (a, left_out) = single_threaded(|| train_mlp3(&data, &config, &options, &device(), |_| {}))
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(left_out < data.len());
    assert!(a.card.mlp3.is_some());
    let probe = [graph_with_centres(&[1.0, 30.0, -2.0, 9.0, 50.0])];
    let pa = a.predictor("mlp3").predict(&probe).expect("predict");
    let p = &pa[0];
    assert_eq!(p.probs.len(), 5);
    assert!((p.probs.iter().sum::<f64>() - 1.0).abs() < 1e-9);
    // Nodes 1 and 4 (centres 30 and 50) are outside the three slots: the floor each.
    for j in [1, 4] {
        assert!((p.probs[j] - OUTSIDE_SLOTS_MASS / 2.0).abs() < 1e-12);
    }
    assert!(p.mixtures.iter().all(|m| m.len() == config.mixtures));
    let dir = std::env::temp_dir().join(format!("mlp3-save-{}", std::process::id()));
    save_mlp3(&a, &dir).unwrap_or_else(|e| panic!("{e}"));
    let loaded = load_mlp3(&dir, &device()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        loaded.predictor("mlp3").predict(&probe).expect("predict"),
        pa
    );
    assert!(
        load(&dir, &device()).is_err(),
        "an mlp3 directory is not an SGN"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// The f32 MLP path computes the burn forward's function.
#[test]
fn mlp3_fast_path_matches_its_burn_forward() {
    let _rng = rng_lock();
    use crate::mlp3::{Mlp3Config, slot_graph, slots};
    use crate::predictor::Predictor;
    let d = device();
    let config = SgnConfig::new(Variant::Full);
    let model = Mlp3Config {
        hidden: 32,
        history: 2,
    }
    .init(&config, &d);
    let norm = identity_norm();
    let card = crate::training::ModelCard {
        model: config.clone(),
        normalizer: norm.clone(),
        options: TrainOptions::default(),
        history: 2,
        samples: 0,
        epochs: Vec::new(),
        best_epoch: 0,
        train_runs: Vec::new(),
        validation_runs: Vec::new(),
        provenance: serde_json::Value::Null,
        mlp3: None,
    };
    let trained = crate::training::TrainedMlp3 { model, card };
    let g = graph(4, 3);
    let s = slots(&g);
    let sg = slot_graph(&g, &s);
    let b = batch(&[&sg], &norm, &d);
    let o = trained.model.forward(b.x, b.node_mask.clone());
    let want = vec_of(insertion_probabilities(o.insertion_score, b.node_mask));
    let got = &trained.predictor("mlp3").predict(&[g]).expect("predict")[0];
    let keep = 1.0 - crate::mlp3::OUTSIDE_SLOTS_MASS;
    for (slot, &j) in s.iter().enumerate() {
        assert!(
            (got.probs[j] - f64::from(want[slot]) * keep).abs() < 1e-5,
            "slot {slot}: {} vs {}",
            got.probs[j],
            want[slot]
        );
    }
}

#[test]
fn the_fused_gru_equals_burns_gru_at_the_last_step() {
    let _rng = rng_lock();
    let d = device();
    let gru = burn::nn::GruConfig::new(7, 16, true).init(&d);
    for steps in [1, 2, 5] {
        let x: Vec<f32> = (0..3 * steps * 7)
            .map(|k| ((k * 13) % 17) as f32 / 4.0 - 2.0)
            .collect();
        let x = Tensor::<3>::from_data(TensorData::new(x, [3, steps, 7]), &d);
        let want = vec_of(
            gru.forward(x.clone(), None)
                .narrow(1, steps - 1, 1)
                .reshape([3, 16]),
        );
        let got = vec_of(crate::model::gru_last_state(&gru, x));
        let worst = want
            .iter()
            .zip(&got)
            .map(|(a, b)| (a - b).abs())
            .fold(0f32, f32::max);
        assert!(worst < 1e-6, "{steps} steps: {worst}");
    }
}

/// A parameter's gradient from burn's autodiff (zeros where none flows, as for the UA
/// ablation's unused attention weights).
struct GradsOf<'a>(&'a burn::tensor::Gradients);

impl crate::fast::ReadParam for GradsOf<'_> {
    fn read<const D: usize>(&self, p: &burn::module::Param<Tensor<D>>) -> Vec<f32> {
        let t = p.val();
        t.grad(self.0).map_or_else(
            || vec![0.0; t.shape().num_elements()],
            crate::fast::tensor_values,
        )
    }
}

/// The hand-written reverse pass (`crate::backprop`) computes burn's loss and burn's
/// gradient of every parameter: every variant, ragged batches of 1–7 nodes, three history
/// steps, a non-trivial standardisation (dropout off, so both see the same function).
#[test]
fn backprop_matches_burn_autodiff() {
    let _rng = rng_lock();
    use crate::backprop::{Batch, Params, Pass};
    let d = device().autodiff();
    let norm = skewed_norm([1.0, -2.0, 3.0], [2.0, 5.0, 1.5]);
    let graphs = ragged_graphs();
    let refs: Vec<&Graph> = graphs.iter().collect();
    let classes: Vec<usize> = graphs
        .iter()
        .enumerate()
        .map(|(i, g)| i % g.nodes)
        .collect();
    let ys: Vec<[f32; 3]> = (0..graphs.len())
        .map(|i| {
            [
                i as f32 * 1.5 - 4.0,
                (i % 4) as f32 * 3.0,
                2.0 + (i % 3) as f32,
            ]
        })
        .collect();
    for variant in [Variant::Full, Variant::NoConcat, Variant::UniformAttention] {
        let config = SgnConfig::new(variant).with_dropout(0.0);
        d.seed(5);
        let model = config.init(&d);
        let b = batch(&refs, &norm, &d);
        let n = b.node_mask.dims()[1];
        let (onehot, y) = crate::data::targets(&classes, &ys, n, &norm, &d);
        let out = model.forward(b.x.clone(), b.node_mask.clone());
        let terms = loss(&out, &onehot, &b.node_mask, y, 0.7, config.covariance_floor);
        let burn_total = f64::from(vec_of(terms.total.clone())[0]);
        let grads = terms.total.backward();
        let mut expected = Params::read(&model, &GradsOf(&grads));
        let params = Params::from_model(&model);
        let ours = Batch::new(&refs, &classes, &ys, &norm);
        let pass = Pass::new(&params, &ours, (0.7, config.covariance_floor));
        let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(0);
        let (value, mut got) = pass.loss_and_grads(&mut rng, 0.0);
        assert!(
            (value.total - burn_total).abs() < 1e-4 * burn_total.abs().max(1.0),
            "{variant:?}: loss {} vs burn {burn_total}",
            value.total
        );
        for ((name, want), (_, have)) in expected.named().into_iter().zip(got.named()) {
            let scale = want.iter().fold(0f32, |m, v| m.max(v.abs()));
            let worst = want
                .iter()
                .zip(&have)
                .fold(0f32, |m, (a, b)| m.max((a - b).abs()));
            // f32 sums in different orders; a 0.1 % error in any one gradient fails this.
            assert!(
                worst <= 5e-4 * scale + 1e-6,
                "{variant:?} {name}: max |ours − burn| = {worst} (largest |grad| {scale})"
            );
        }
    }
}

#[test]
fn attention_scores_keep_the_pairwise_sums_bits() {
    // The pairwise form `attention_scores` replaced: one pair at a time, tanh into a
    // buffer, then the products summed.
    fn pairwise(att_in: &[f32], w: &[f32], n: usize) -> Vec<f32> {
        let a = w.len();
        let mut scores = vec![0f32; n * n];
        let mut sum = vec![0f32; a];
        for j in 0..n {
            let left = &att_in[j * 2 * a..j * 2 * a + a];
            for k in 0..n {
                let right = &att_in[k * 2 * a + a..(k + 1) * 2 * a];
                for ((s, l), r) in sum.iter_mut().zip(left).zip(right) {
                    *s = crate::fast::tanh(l + r);
                }
                scores[j * n + k] = sum.iter().zip(w).map(|(s, w)| s * w).sum();
            }
        }
        scores
    }
    let a = 128;
    let w: Vec<f32> = (0..a)
        .map(|i| ((i * 29 % 53) as f32 - 26.0) / 40.0)
        .collect();
    for n in [1, 2, 3, 7, 8, 9, 16, 17, 31] {
        let att_in: Vec<f32> = (0..n * 2 * a)
            .map(|i| ((i * 37 % 101) as f32 - 50.0) / 5.0)
            .collect();
        let want = pairwise(&att_in, &w, n);
        let mut ways = vec![(
            "8 pairs a vector",
            crate::fast::attention_scores(&att_in, &w, n),
        )];
        if let Some(avx512) = crate::fast::wide::Avx512::detect() {
            use crate::fast::Kernel;
            ways.push(("AVX-512", avx512.attention_scores(&att_in, &w, n)));
        } else {
            eprintln!("this CPU has no AVX-512: its attention scores are not checked here");
        }
        for (way, got) in ways {
            assert!(
                same_bits(&want, &got),
                "{way}, {n} nodes: {want:?} against {got:?}"
            );
        }
    }
}

#[test]
fn fast_tanh_keeps_the_bits_of_its_written_out_form() {
    // The form the shipped models were trained with, step by step.
    fn written_out(x: f32) -> f32 {
        let x = x.clamp(-7.905_311, 7.905_311);
        let x2 = x * x;
        let mut p = -2.760_768_5e-16_f32;
        p = p * x2 + 2.000_188e-13;
        p = p * x2 - 8.604_672e-11;
        p = p * x2 + 5.122_297e-8;
        p = p * x2 + 1.485_722_4e-5;
        p = p * x2 + 6.372_619_3e-4;
        p = p * x2 + 4.893_524_6e-3;
        p *= x;
        let mut q = 1.198_258_4e-6_f32;
        q = q * x2 + 1.185_347e-4;
        q = q * x2 + 2.268_434_6e-3;
        q = q * x2 + 4.893_525e-3;
        p / q
    }
    for i in -1_000_000..=1_000_000 {
        let x = i as f32 * 1e-5;
        assert_eq!(
            crate::fast::tanh(x).to_bits(),
            written_out(x).to_bits(),
            "x = {x}"
        );
    }
    // The 8-lane form (the GRU's gates): every lane the scalar's bits, NaN and the clamp
    // included.
    use crate::fast::{LANES, sigmoid, sigmoid_lanes, tanh_lanes};
    let specials = [
        f32::NAN,
        f32::INFINITY,
        f32::NEG_INFINITY,
        -0.0,
        0.0,
        7.905_311,
        -7.905_311,
        1e30,
    ];
    let points: Vec<f32> = (-250_000..250_000)
        .map(|i| i as f32 * 4e-5)
        .chain(specials)
        .collect();
    for chunk in points.chunks_exact(LANES) {
        let x: [f32; LANES] = std::array::from_fn(|i| chunk[i]);
        let (t, s) = (tanh_lanes(x), sigmoid_lanes(x));
        for i in 0..LANES {
            assert_eq!(
                t[i].to_bits(),
                written_out(x[i]).to_bits(),
                "tanh, x = {}",
                x[i]
            );
            assert_eq!(
                s[i].to_bits(),
                sigmoid(x[i]).to_bits(),
                "sigmoid, x = {}",
                x[i]
            );
        }
    }
}

/// The inference GRU's cell, 8 gates a vector, against its scalar form, bit for bit, at
/// a width of whole vectors and at one with a scalar tail.
#[test]
fn gru_cell_keeps_the_scalar_forms_bits() {
    use crate::fast::{gru_cell, sigmoid, tanh};
    for g in [128, 13] {
        let value =
            |i: usize, seed: usize| (((i * 7919 + seed * 104_729) % 2003) as f32 / 150.0) - 6.7;
        let xg: Vec<f32> = (0..3 * g).map(|i| value(i, 1)).collect();
        let hg: Vec<f32> = (0..3 * g).map(|i| value(i, 2)).collect();
        let h0: Vec<f32> = (0..g).map(|i| value(i, 3) / 7.0).collect();
        let mut h = h0.clone();
        gru_cell(&xg, &hg, &mut h);
        for k in 0..g {
            let z = sigmoid(xg[k] + hg[k]);
            let r = sigmoid(xg[g + k] + hg[g + k]);
            let n = tanh(xg[2 * g + k] + r * hg[2 * g + k]);
            let expected = (1.0 - z) * n + z * h0[k];
            assert_eq!(h[k].to_bits(), expected.to_bits(), "g = {g}, k = {k}");
        }
    }
}

#[test]
fn row_dots_keep_the_serial_sums_bits() {
    // The forms `backprop::row_dots` replaced: a serial fold per row, from 0.0 (the
    // attention scores) or from −0.0 (`Iterator::sum`, the attention's dα).
    let width = 128;
    let v: Vec<f32> = (0..width)
        .map(|i| ((i * 29 % 53) as f32 - 26.0) / 7.0)
        .collect();
    for n in [1, 2, 7, 8, 9, 16, 17, 30] {
        let mut rows: Vec<f32> = (0..n * width)
            .map(|i| ((i * 37 % 101) as f32 - 50.0) / 3.0)
            .collect();
        // A row whose every product is −0.0: its sum is the start's zero, sign included.
        for (r, x) in rows.iter_mut().zip(&v) {
            *r = if x.is_sign_negative() { 0.0 } else { -0.0 };
        }
        for start in [0.0f32, -0.0] {
            let want: Vec<f32> = rows
                .chunks_exact(width)
                .map(|row| row.iter().zip(&v).fold(start, |s, (r, x)| s + r * x))
                .collect();
            let mut got = vec![f32::NAN; n];
            crate::backprop::row_dots(&rows, &v, start, &mut got);
            assert!(
                same_bits(&want, &got),
                "{n} rows from {start:?}: {want:?} against {got:?}"
            );
        }
    }
}

/// Large batches go through the forward pass in chunks of graphs, whose products keep
/// matrixmultiply's bits only while each has as many rows as it takes to stay on it: the
/// chunked pass must give the whole batch's bits, on both SIMD paths.
#[test]
fn chunked_forward_keeps_the_whole_batchs_bits() {
    let _rng = rng_lock();
    let d = device();
    let norm = skewed_norm([0.0; 3], [1.0; 3]);
    // 9 ragged graphs a set: 63 sets are 567 graphs, eight chunks and a longer last one.
    let graphs: Vec<Graph> = (0..63).flat_map(|_| ragged_graphs()).collect();
    for variant in [Variant::Full, Variant::NoConcat, Variant::UniformAttention] {
        let fast = crate::fast::FastSgn::from_model(&SgnConfig::new(variant).init(&d));
        for n in [128, 200, 567] {
            let refs: Vec<&Graph> = graphs[..n].iter().collect();
            let whole = fast.forward_in_one_piece(&refs, &norm);
            assert_eq!(fast.forward(&refs, &norm), whole, "{variant:?}, {n} graphs");
            assert_eq!(
                fast.forward_avx2(&refs, &norm),
                whole,
                "{variant:?}, {n} graphs, AVX2"
            );
        }
    }
}

/// The training step's buffers come from a per-thread pool holding what earlier steps
/// left (`crate::scratch`). Every buffer taken without clearing must be written in full
/// before it is read: with a pool full of NaN, a step computes the same bits as on a fresh
/// thread (every variant, dropout on, two batches of different sizes one after another).
#[test]
fn training_steps_keep_their_bits_with_reused_buffers() {
    let _rng = rng_lock();
    use crate::backprop::{Batch, Params, Pass};
    let d = device().autodiff();
    let norm = skewed_norm([1.0, -2.0, 3.0], [2.0, 5.0, 1.5]);
    let graphs = ragged_graphs();
    let refs: Vec<&Graph> = graphs.iter().collect();
    let classes: Vec<usize> = graphs.iter().map(|g| g.nodes / 2).collect();
    let ys: Vec<[f32; 3]> = (0..graphs.len())
        .map(|i| [i as f32 - 3.0, (i % 3) as f32, 1.0 + (i % 2) as f32])
        .collect();
    let batches = [
        Batch::new(&refs[..4], &classes[..4], &ys[..4], &norm),
        Batch::new(&refs, &classes, &ys, &norm),
    ];
    for variant in [Variant::Full, Variant::NoConcat, Variant::UniformAttention] {
        let config = SgnConfig::new(variant).with_dropout(0.3);
        d.seed(11);
        let params = Params::from_model(&config.init(&d));
        let steps = |poisoned: bool| {
            std::thread::scope(|s| {
                s.spawn(|| {
                    if poisoned {
                        crate::scratch::fill_pool_for_tests(f32::NAN, 1 << 16);
                    }
                    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(3);
                    batches
                        .iter()
                        .map(|b| {
                            let pass = Pass::new(&params, b, (0.7, config.covariance_floor));
                            let (loss, mut grads) = pass.loss_and_grads(&mut rng, 0.3);
                            let named: Vec<(String, Vec<f32>)> = grads
                                .named()
                                .into_iter()
                                .map(|(n, v)| (n.to_string(), v))
                                .collect();
                            (loss.total, named)
                        })
                        .collect::<Vec<_>>()
                })
                .join()
                .unwrap_or_else(|e| std::panic::resume_unwind(e))
            })
        };
        let (fresh, poisoned) = (steps(false), steps(true));
        for (step, ((l1, g1), (l2, g2))) in fresh.iter().zip(&poisoned).enumerate() {
            assert_eq!(l1.to_bits(), l2.to_bits(), "{variant:?} step {step}: loss");
            assert!(l1.is_finite(), "{variant:?} step {step}: loss {l1}");
            for ((name, a), (_, b)) in g1.iter().zip(g2) {
                assert!(
                    same_bits(a, b),
                    "{variant:?} step {step}: gradient of {name}"
                );
            }
        }
    }
}

/// `backprop::small_gemm` (the training step's products with a dimension ≤ 5, which
/// nalgebra would compute out of bounds on row-major views) gives, bit for bit, what
/// nalgebra's own loop gives on contiguous column-major matrices, where that loop stays
/// in bounds: every transpose and β the training step uses.
#[test]
fn small_products_compute_nalgebras_values_in_bounds() {
    use nalgebra::DMatrix;
    let value = |i: usize, salt: u32| {
        (((i as u32).wrapping_mul(2_654_435_761) ^ salt) % 1000) as f32 / 97.0 - 5.0
    };
    for (m, k, n) in [
        (4, 128, 384),
        (5, 10, 32),
        (64, 3, 31),
        (7, 9, 5),
        (1, 1, 1),
        (3, 0, 4),
    ] {
        let a_m = DMatrix::<f32>::from_fn(m, k, |i, l| value(i * k + l, 1));
        let b_m = DMatrix::<f32>::from_fn(k, n, |l, j| value(l * n + j, 2));
        let c_m = DMatrix::<f32>::from_fn(m, n, |i, j| value(i * n + j, 3));
        for beta in [0.0f32, 1.0] {
            let mut want = c_m.clone();
            want.gemm(1.0, &a_m, &b_m, beta);
            for (a_t, b_t) in [(false, false), (true, false), (false, true), (true, true)] {
                let a: Vec<f32> = if a_t {
                    a_m.iter().copied().collect() // column-major [m, k] is row-major [k, m]
                } else {
                    a_m.transpose().iter().copied().collect()
                };
                let b: Vec<f32> = if b_t {
                    b_m.iter().copied().collect()
                } else {
                    b_m.transpose().iter().copied().collect()
                };
                let mut c: Vec<f32> = c_m.transpose().iter().copied().collect();
                crate::backprop::small_gemm((m, k, n), 1.0, (&a, a_t), (&b, b_t), beta, &mut c);
                let want_rows: Vec<f32> = want.transpose().iter().copied().collect();
                assert!(
                    same_bits(&c, &want_rows),
                    "({m}, {k}, {n}), a_t {a_t}, b_t {b_t}, beta {beta}"
                );
            }
        }
    }
}

/// `n` one-node examples whose single feature is their index.
fn numbered(n: usize) -> Vec<Example> {
    (0..n)
        .map(|i| Example {
            graph: Graph {
                nodes: 1,
                history: 1,
                features_per_step: 1,
                features: vec![i as f32],
            },
            class: 0,
            y: [0.0; 3],
            run: 0,
        })
        .collect()
}

fn kept(e: &[Example]) -> Vec<f32> {
    e.iter().map(|x| x.graph.features[0]).collect()
}

#[test]
fn thinning_keeps_exactly_max_spread_evenly() {
    let thin = |n, max| select(numbered(n), false, 1, max);
    assert_eq!(kept(&thin(10, Some(4))), [0.0, 2.0, 5.0, 7.0]);
    // Just over the cap: every k-th with k = ⌈n/max⌉ would keep 5 of max 9.
    assert_eq!(thin(10, Some(9)).len(), 9);
    assert_eq!(thin(10, Some(10)).len(), 10);
    assert_eq!(thin(10, None).len(), 10);
    assert_eq!(thin(10, Some(0)).len(), 10);
    assert_eq!(thin(10_001, Some(5_000)).len(), 5_000);
}

#[test]
fn selection_takes_interactive_frames_then_every_stride_th() {
    let mut e = numbered(8);
    for (i, x) in e.iter_mut().enumerate() {
        x.graph.nodes = if i % 2 == 0 { 2 } else { 1 };
        x.graph.features = vec![i as f32; x.graph.nodes];
    }
    assert_eq!(kept(&select(e.clone(), true, 2, None)), [0.0, 4.0]);
    let recipe = Recipe {
        interactive_only: true,
        stride: 2,
        max_samples: 1,
        ..Recipe::PAPER
    };
    assert_eq!(kept(&recipe.select(e)), [0.0]);
}

#[test]
fn the_recipes_hold_the_papers_and_the_shipped_models_settings() {
    assert_eq!(Recipe::default(), Recipe::PAPER);
    assert_eq!(TrainOptions::default(), Recipe::PAPER.options());
    // Paper §VI: Adam, learning rate 1e-3, batches of 512.
    let paper = Recipe::PAPER;
    assert_eq!((paper.learning_rate, paper.batch_size), (1e-3, 512));
    assert_eq!((paper.seed, paper.epochs, paper.patience), (0, 30, 5));
    assert_eq!(
        (paper.interactive_only, paper.stride, paper.max_samples),
        (false, 1, 0)
    );
    // The shipped SGN's card records the options it was trained with.
    let card: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../models/sgn-roundabout/config.json"
        ))
        .unwrap_or_else(|e| panic!("{e}")),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let shipped: TrainOptions =
        serde_json::from_value(card["options"].clone()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(shipped, Recipe::SHIPPED.options());
    let command = card["provenance"]["command"].as_str().unwrap_or_default();
    assert!(
        command.contains("--interactive-only --stride 4"),
        "{command}"
    );
    assert_eq!(
        (Recipe::SHIPPED.interactive_only, Recipe::SHIPPED.stride),
        (true, 4)
    );
}

/// The inference forwards take their buffers from the same per-thread pool as training
/// (`crate::scratch`): with a pool full of NaN they compute the bits a fresh thread
/// computes (the SGN at both SIMD levels, every variant; the MLP3), so no buffer taken
/// without clearing is read before it is written.
#[test]
fn inference_keeps_its_bits_with_reused_buffers() {
    let _rng = rng_lock();
    use crate::mlp3::{Mlp3Config, Mlp3Predictor};
    use crate::predictor::Predictor;
    let d = device();
    let norm = skewed_norm([1.0, -2.0, 3.0], [2.0, 5.0, 1.5]);
    let graphs = ragged_graphs();
    let refs: Vec<&Graph> = graphs.iter().collect();
    let on_a_thread = |poisoned: bool, run: &(dyn Fn() -> String + Sync)| {
        std::thread::scope(|s| {
            s.spawn(|| {
                if poisoned {
                    crate::scratch::fill_pool_for_tests(f32::NAN, 1 << 16);
                }
                run()
            })
            .join()
            .expect("thread")
        })
    };
    for variant in [Variant::Full, Variant::NoConcat, Variant::UniformAttention] {
        let fast = crate::fast::FastSgn::from_model(&SgnConfig::new(variant).init(&d));
        let run = || {
            format!(
                "{:?} {:?}",
                fast.forward(&refs, &norm),
                fast.forward_avx2(&refs[..4], &norm)
            )
        };
        let fresh = on_a_thread(false, &run);
        assert!(
            !fresh.contains("NaN"),
            "{variant:?}: the fresh forward is finite"
        );
        assert_eq!(on_a_thread(true, &run), fresh, "{variant:?}");
    }
    let config = SgnConfig::new(Variant::Full);
    let model = Mlp3Config {
        hidden: 32,
        history: 2,
    }
    .init(&config, &d);
    let mlp3 = Mlp3Predictor::new("mlp3", &model, 2, &norm, &config);
    let run = || format!("{:?}", mlp3.predict(&graphs).expect("predict"));
    let fresh = on_a_thread(false, &run);
    assert!(!fresh.contains("NaN"), "the fresh MLP3 is finite");
    assert_eq!(on_a_thread(true, &run), fresh, "MLP3");
}
