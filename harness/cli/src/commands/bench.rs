//! `diabench bench --suite FILE --out OUT [--jobs N] [--resume]`: the main job.
//!
//! 1. Trains what the suite asks for: one conventional (in-domain) SGN per in-domain set,
//!    and the zero-shot SGN when `training.zero_shot = "train"` (otherwise the shipped
//!    model). Scenes are generated, extracted in `diabench extract` workers (libsumo holds
//!    one simulation per process) and trained in `diabench train` workers.
//! 2. Generates the test scenes and runs each in its own `diabench bench-scene` worker
//!    with every predictor in the loop (the in-domain model of the scene's family as
//!    `sgn-in-domain`).
//! 3. Writes report.json, report.md, results.csv and plots/.
//!
//! A worker that fails loses only its own output: a test scene is listed as failed (exit
//! 3); a training scene or model stops the run before any test (exit 1). `--resume`
//! keeps every finished output — scene results, sample files, models — and redoes the
//! rest.

use std::collections::BTreeMap;
use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use bench::{RunResult, build_report};
use scenario_gen::{Regulation, Role, SetSource, Suite, SuiteSet, TrainingPlan, ZeroShot};

use crate::cache::{Cache, Kind as Artefact};
use crate::workers::{ChildJob, Executor, run_children};

use crate::atomic::write_atomic;
use crate::predictors::{Kind, PredictorSpec};

#[derive(Debug, clap::Args)]
pub struct Args {
    #[arg(long)]
    suite: PathBuf,
    #[arg(long)]
    out: PathBuf,
    /// Worker processes (each runs one scene with its own SUMO).
    #[arg(long, default_value_t = 1)]
    jobs: usize,
    /// Run the plan's workers as tasks on a Ray cluster: `auto` (the cluster this
    /// machine is part of), HOST:PORT of its head, or `local` (a private one-machine
    /// cluster with `--jobs` CPUs). Needs `make ray`; see README "Running on a Ray cluster".
    #[arg(long, value_name = "ADDRESS")]
    ray: Option<String>,
    /// Keep the per-scene results already in OUT and run only the missing scenes.
    #[arg(long)]
    resume: bool,
    /// Neither read nor fill the content-addressed cache of scenes, samples, models and
    /// runs (`$DIABENCH_CACHE`, else ~/.cache/diabench; `DIABENCH_CACHE=off` also
    /// disables it).
    #[arg(long)]
    no_cache: bool,
    /// Predictors (see `diabench score --help`); the first is compared with the others.
    #[arg(long, default_value = "sgn,mlp3,cv,nearest")]
    predictors: String,
    /// Simulated seconds per scene (default: until the network empties).
    #[arg(long, default_value_t = 3600.0)]
    end: f64,
    /// Run only the K-th of N deterministic parts of the test scenes (`K/N`, 1 ≤ K ≤ N):
    /// results go to OUT/runs as usual, with OUT/report-inputs.json instead of a report;
    /// `diabench report --runs OUT… --out DIR` merges the parts.
    #[arg(long, value_parser = parse_shard)]
    shard: Option<(usize, usize)>,
}

impl Args {
    /// Where the workers run; a Ray cluster is connected now, so that a missing Ray or
    /// an unreachable address stops the run before anything is trained.
    fn executor(&self) -> anyhow::Result<Executor> {
        Ok(match &self.ray {
            Some(address) => Executor::Ray(crate::ray::Cluster::connect(address, self.jobs)?),
            None => Executor::Local { jobs: self.jobs },
        })
    }
}

/// `K/N` with 1 ≤ K ≤ N.
fn parse_shard(text: &str) -> Result<(usize, usize), String> {
    let (k, n) = text
        .split_once('/')
        .ok_or_else(|| format!("`{text}`: a shard is K/N, e.g. 2/8"))?;
    let (k, n): (usize, usize) = (
        k.trim()
            .parse()
            .map_err(|_| format!("`{text}`: K is not a number"))?,
        n.trim()
            .parse()
            .map_err(|_| format!("`{text}`: N is not a number"))?,
    );
    if n == 0 || k == 0 || k > n {
        return Err(format!("`{text}`: a shard needs 1 ≤ K ≤ N"));
    }
    Ok((k, n))
}

/// What a report is built from besides the run results: written by every `bench` run
/// (OUT/report-inputs.json), read back by `diabench report` to merge shards.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ReportInputs {
    pub suite: String,
    pub seed: u64,
    pub versions: BTreeMap<String, String>,
    pub config: serde_json::Value,
    pub predictors: Vec<String>,
    /// The transfer table compares `sgn` with the in-domain models.
    pub transfer: bool,
    /// Scenes of this run's part whose result is missing.
    pub failed: Vec<String>,
    /// `K/N` for a shard, absent for a whole run.
    #[serde(default)]
    pub shard: Option<(usize, usize)>,
    /// The suite's `[report] min_runs`.
    pub min_runs: usize,
    /// Per test set, its regulations in the suite's order (the regulation effect's
    /// reference is the first).
    #[serde(default)]
    pub regulation_order: BTreeMap<String, Vec<String>>,
    /// What came from the content-addressed cache, by kind (a fact of this run, like
    /// timing).
    #[serde(default)]
    pub cache: BTreeMap<String, crate::cache::KindStats>,
}

/// The file `bench` leaves beside runs/ for `diabench report`.
pub const REPORT_INPUTS: &str = "report-inputs.json";

/// Builds and writes report.json, report.md, results.csv and plots/ into `out`.
pub fn write_report(
    out: &Path,
    inputs: &ReportInputs,
    runs: &[RunResult],
) -> anyhow::Result<bench::Report> {
    let report = build_report(
        bench::ReportContext {
            suite: &inputs.suite,
            seed: inputs.seed,
            min_runs: inputs.min_runs,
            regulation_order: inputs.regulation_order.clone(),
            cache: serde_json::to_value(&inputs.cache)?,
            versions: inputs.versions.clone(),
            config: inputs.config.clone(),
            failed: inputs.failed.clone(),
            transfer: inputs.transfer.then_some(bench::TransferPair {
                zero_shot: "sgn",
                in_domain: IN_DOMAIN,
            }),
        },
        runs,
        &inputs.predictors,
    );
    write_atomic(
        &out.join("report.json"),
        serde_json::to_string_pretty(&report)?.as_bytes(),
    )?;
    write_atomic(&out.join("report.md"), report.markdown().as_bytes())?;
    write_atomic(&out.join("results.csv"), &report.to_csv()?)?;
    for (name, svg) in bench::plots::plots(&report)
        .into_iter()
        .chain(bench::plots::example_plots(runs))
    {
        write_atomic(&out.join("plots").join(name), svg.as_bytes())?;
    }
    Ok(report)
}

/// The label of the conventional model in reports.
pub const IN_DOMAIN: &str = "sgn-in-domain";

struct Job {
    family: String,
    scene: PathBuf,
    result: PathBuf,
    /// The predictor list this scene's worker gets.
    predictors: String,
    /// A train set's scene run for the domain-shift reference (no predictors).
    reference: bool,
}

/// The models `bench` trained (or found finished with `--resume`).
#[derive(Debug, Default)]
struct Models {
    zero_shot: Option<PathBuf>,
    zero_shot_mlp3: Option<PathBuf>,
    /// Test set name → its in-domain model.
    in_domain: BTreeMap<String, PathBuf>,
}

impl Models {
    /// The worker's predictor list: `sgn` and `mlp3` point at the models trained on the
    /// suite's train sets when there are some, and the family's in-domain model joins
    /// as `sgn-in-domain`.
    fn predictors_for(&self, base: &[PredictorSpec], family: &str) -> String {
        let mut list: Vec<String> = base
            .iter()
            .map(|p| {
                let trained = match (&p.kind, p.label.is_none()) {
                    (Kind::Sgn { variant: "sgn", .. }, true) => self.zero_shot.as_ref(),
                    (Kind::Mlp3 { .. }, true) => self.zero_shot_mlp3.as_ref(),
                    _ => None,
                };
                trained
                    .map_or_else(|| p.clone(), |dir| p.clone().with_default_dir(dir))
                    .to_string()
            })
            .collect();
        if let Some(dir) = self.in_domain.get(family) {
            list.push(format!("{IN_DOMAIN}=sgn:{}", dir.display()));
        }
        list.join(",")
    }
}

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let suite = Suite::load(&args.suite)?;
    // Fail early on unknown predictors or a missing model, before any scene runs (a
    // suite that trains its zero-shot models still needs the names to be valid).
    let specs = PredictorSpec::parse_list(&predictor_list(args, &suite)?)?;
    crate::predictors::load_all(&specs)?;
    let mut predictor_names: Vec<String> = specs.iter().map(|p| p.name().to_owned()).collect();
    anyhow::ensure!(
        !predictor_names.iter().any(|n| n == IN_DOMAIN),
        "the label `{IN_DOMAIN}` is reserved for the suite's in-domain models"
    );
    let cache = Cache::open(args.no_cache)?;
    let executor = args.executor()?;
    let models = train_models(&suite, &specs, args, &executor, &cache)?;
    if !models.in_domain.is_empty() {
        predictor_names.push(IN_DOMAIN.to_owned());
    }
    let mut jobs = plan(
        &suite,
        (&args.out, args.resume),
        &models,
        &specs,
        (&executor, &cache),
    )?;
    if let Some((k, n)) = args.shard {
        // Deterministic parts: the plan's order (set, then scene) dealt round-robin.
        jobs = jobs
            .into_iter()
            .enumerate()
            .filter(|(i, _)| i % n == k - 1)
            .map(|(_, j)| j)
            .collect();
    }
    let mut todo: Vec<&Job> = jobs
        .iter()
        .filter(|j| !(args.resume && j.result.is_file()))
        .collect();
    // Longest first: a long run started last would leave the other workers idle. The
    // order of running changes no result (each run is its own process and file).
    todo.sort_by_cached_key(|j| std::cmp::Reverse(expected_work(&j.scene)));
    let references = jobs.iter().filter(|j| j.reference).count();
    let workers = match &args.ray {
        Some(address) => format!("as Ray tasks ({address})"),
        None => format!("{} worker(s)", args.jobs.max(1)),
    };
    eprintln!(
        "{} test scenes and {references} training-family reference scenes, {} to run, {workers}",
        jobs.len() - references,
        todo.len(),
    );
    let exe = std::env::current_exe().context("cannot find the diabench binary")?;
    let children: Vec<ChildJob> = todo
        .iter()
        .map(|job| {
            let mut worker: Vec<OsString> = [
                "bench-scene".into(),
                "--scenario".into(),
                job.scene.clone().into_os_string(),
                "--family".into(),
                job.family.clone().into(),
                "--out".into(),
                job.result.clone().into_os_string(),
                "--end".into(),
                args.end.to_string().into(),
            ]
            .to_vec();
            if job.reference {
                worker.push("--reference".into());
            } else {
                worker.extend(["--predictors".into(), job.predictors.clone().into()]);
            }
            ChildJob {
                label: scene_name(&job.scene),
                args: worker,
                output: job.result.clone(),
                cached: Some((Artefact::Run, job.result.clone())),
            }
        })
        .collect();
    let failed = run_children(&exe, &children, &executor, "scenes", &cache)?;
    let mut runs = Vec::new();
    let mut failed_runs: Vec<String> = failed;
    for job in &jobs {
        match std::fs::read_to_string(&job.result)
            .ok()
            .and_then(|t| serde_json::from_str::<RunResult>(&t).ok())
        {
            Some(r) => runs.push(r),
            None if !failed_runs.iter().any(|f| job.scene.ends_with(f)) => {
                failed_runs.push(scene_name(&job.scene))
            }
            None => {}
        }
    }
    failed_runs.sort();
    failed_runs.dedup();
    runs.sort_by(|a, b| {
        (a.family.as_str(), a.scene.as_str()).cmp(&(b.family.as_str(), b.scene.as_str()))
    });
    let mut versions = BTreeMap::new();
    versions.insert("diabench".to_owned(), env!("CARGO_PKG_VERSION").to_owned());
    versions.insert("sumo".to_owned(), super::doctor::PINNED_SUMO.to_owned());
    versions.insert(
        "generator".to_owned(),
        scenario_gen::GENERATOR_VERSION.to_owned(),
    );
    let zero_shot_dir = models
        .zero_shot
        .clone()
        .unwrap_or_else(|| PathBuf::from(crate::predictors::SHIPPED_MODEL));
    let config = serde_json::json!({
        "extraction": extract::ExtractConfig::default(),
        "predictors": predictor_names,
        "suite_file": args.suite,
        "end_s": args.end,
        "training": suite.training,
        "models": {
            // The shipped model by its repository path: the report must not depend on
            // where the checkout lives.
            "zero_shot": models.zero_shot.as_ref().map_or_else(
                || "models/sgn-roundabout (shipped)".to_owned(),
                |p| inside_out(p, &args.out),
            ),
            "in_domain": models.in_domain.iter().map(|(k, v)| (k.clone(), inside_out(v, &args.out))).collect::<BTreeMap<_, _>>(),
            "training_samples": {
                "zero_shot": samples_of(&zero_shot_dir),
                "in_domain": models.in_domain.iter().map(|(k, v)| (k.clone(), samples_of(v))).collect::<BTreeMap<_, _>>(),
            },
        },
    });
    let inputs = ReportInputs {
        suite: suite.name.clone(),
        seed: suite.seed,
        versions,
        config,
        predictors: predictor_names,
        transfer: !models.in_domain.is_empty(),
        failed: failed_runs,
        shard: args.shard,
        min_runs: suite.report.min_runs,
        cache: cache.stats(),
        regulation_order: suite
            .sets
            .iter()
            .filter(|s| s.role == Role::Test)
            .filter_map(|s| {
                let names = s.spec()?.regulations.iter().map(|r| r.name().to_owned());
                Some((s.name.clone(), names.collect()))
            })
            .collect(),
    };
    write_atomic(
        &args.out.join(REPORT_INPUTS),
        serde_json::to_string_pretty(&inputs)?.as_bytes(),
    )?;
    if let Some((k, n)) = args.shard {
        eprintln!(
            "shard {k}/{n}: {} runs ({} failed) in {}; merge the shards with `diabench report --runs DIR… --out DIR`",
            runs.len(),
            inputs.failed.len(),
            args.out.join("runs").display()
        );
        return Ok(exit_for(&inputs.failed));
    }
    let report = write_report(&args.out, &inputs, &runs)?;
    eprintln!(
        "{} runs scored ({} failed) → {}",
        runs.iter().filter(|r| !r.reference).count(),
        report.failed_runs.len(),
        args.out.join("report.md").display()
    );
    Ok(exit_for(&report.failed_runs))
}

/// A path inside OUT as it is inside it (`models/cross-train`): the report must not
/// depend on where OUT lives, so that runs in two places give the same report.
fn inside_out(path: &Path, out: &Path) -> String {
    path.strip_prefix(out).unwrap_or(path).display().to_string()
}

/// Exit 3 when some scene run failed (the report lists it), else success.
pub fn exit_for(failed: &[String]) -> ExitCode {
    if failed.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(3)
    }
}

/// `--predictors` with the suite's `[[predictor]]` tables appended, each as
/// `LABEL=py:FILE:CLASS`; a table's keyword arguments go to
/// OUT/predictors/LABEL.kwargs.json, named by the entry, so the workers get the same
/// spec string (`:KWARGS.json`).
fn predictor_list(args: &Args, suite: &Suite) -> anyhow::Result<String> {
    let mut list = vec![args.predictors.clone()];
    for p in &suite.predictors {
        let file = std::path::absolute(&p.file).unwrap_or_else(|_| p.file.clone());
        let mut entry = format!("{}=py:{}:{}", p.label, file.display(), p.class);
        let kwargs_file = args
            .out
            .join("predictors")
            .join(format!("{}.kwargs.json", p.label));
        if !p.kwargs.is_empty() {
            entry = format!("{entry}:{}", kwargs_file.display());
        }
        // Checks the label before it names a file.
        PredictorSpec::parse(&entry)
            .with_context(|| format!("{}: [[predictor]] `{}`", args.suite.display(), p.label))?;
        if !p.kwargs.is_empty() {
            write_atomic(&kwargs_file, serde_json::to_string(&p.kwargs)?.as_bytes())?;
        }
        list.push(entry);
    }
    Ok(list.join(","))
}

/// The number of samples a model directory's card says it was trained on (None if
/// unreadable or not recorded).
fn samples_of(dir: &Path) -> Option<usize> {
    sgn::training::read_card(dir)
        .ok()
        .map(|(card, _)| card.samples)
        .filter(|&n| n > 0)
}

fn scene_name(p: &Path) -> String {
    p.file_name()
        .and_then(|n| n.to_str())
        .unwrap_or("?")
        .to_owned()
}

/// Generates (deterministically) a set's scenes under OUT/scenes/SET, one
/// `generate-scene` worker each (the spec goes to OUT/scenes/SET.spec.json); their
/// folders. With `resume`, scenes that failed are left out instead of stopping the run.
/// An external set's scenes are its folder's subfolders, run in place.
fn generate_set(
    set: &SuiteSet,
    out: &Path,
    resume: bool,
    executor: &Executor,
    cache: &Cache,
) -> anyhow::Result<Vec<PathBuf>> {
    let spec = match &set.source {
        SetSource::Generated(spec) => spec,
        SetSource::External(dir) => return external_scenes(&set.name, dir),
    };
    let scenes_dir = out.join("scenes").join(&set.name);
    // The count only says how many scenes there are, never what one holds: written as 1,
    // a grown set's first scenes keep their cache keys.
    let spec_file = out.join("scenes").join(format!("{}.spec.json", set.name));
    let one = scenario_gen::Spec {
        count: 1,
        ..(**spec).clone()
    };
    write_atomic(&spec_file, serde_json::to_string_pretty(&one)?.as_bytes())?;
    let scenes: Vec<(Regulation, u32, PathBuf)> = spec
        .regulations
        .iter()
        .flat_map(|&r| (0..spec.count).map(move |i| (r, i)))
        .map(|(r, i)| {
            let id = scenario_gen::scene_id(spec.family, r, spec.seed, i);
            (r, i, scenes_dir.join(id))
        })
        .collect();
    let mut done = generated_this_run();
    let jobs: Vec<ChildJob> = scenes
        .iter()
        .filter(|(_, _, dir)| !done.contains(dir))
        .map(|(regulation, index, dir)| ChildJob {
            label: scene_name(dir),
            args: vec![
                "generate-scene".into(),
                "--spec".into(),
                spec_file.clone().into_os_string(),
                "--regulation".into(),
                regulation.name().into(),
                "--index".into(),
                index.to_string().into(),
                "--out".into(),
                dir.clone().into_os_string(),
            ],
            output: dir.clone(),
            cached: Some((Artefact::Scene, dir.clone())),
        })
        .collect();
    let exe = std::env::current_exe().context("cannot find the diabench binary")?;
    let what = format!("{} scenes generated", set.name);
    let failed = run_children(&exe, &jobs, executor, &what, cache)?;
    anyhow::ensure!(
        failed.is_empty() || resume,
        "set {}: scene generation failed for {} (see the messages above)",
        set.name,
        failed.join(", ")
    );
    done.extend(
        jobs.into_iter()
            .filter(|j| !failed.contains(&j.label))
            .map(|j| j.output),
    );
    Ok(scenes
        .into_iter()
        .map(|(_, _, dir)| dir)
        .filter(|dir| done.contains(dir))
        .collect())
}

/// The scene folders this `bench` run has generated: an in-domain set grown to more
/// scenes, or a train set run again for the domain-shift reference, generates only the
/// scenes it does not have yet (a scene depends on its spec's seed and its index only).
fn generated_this_run() -> std::sync::MutexGuard<'static, std::collections::BTreeSet<PathBuf>> {
    static GENERATED: std::sync::Mutex<std::collections::BTreeSet<PathBuf>> =
        std::sync::Mutex::new(std::collections::BTreeSet::new());
    GENERATED
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// The scene folders of an external set, sorted: the subfolders that hold SUMO inputs
/// (a `.sumocfg`, `.net.xml(.gz)` or `.rou.xml`; others, e.g. the plain XML a net was
/// built from, are not scenes). Each must be runnable — the error names the first that
/// is not — and there must be at least one.
fn external_scenes(set: &str, dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let holds_sumo_inputs = |folder: &Path| {
        std::fs::read_dir(folder)
            .into_iter()
            .flatten()
            .flatten()
            .any(|e| {
                let name = e.file_name().to_string_lossy().into_owned();
                [".sumocfg", ".net.xml", ".net.xml.gz", ".rou.xml"]
                    .iter()
                    .any(|suffix| name.ends_with(suffix))
            })
    };
    let mut scenes: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("set {set}: cannot list {}", dir.display()))?
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.is_dir() && holds_sumo_inputs(p))
        .collect();
    scenes.sort();
    anyhow::ensure!(
        !scenes.is_empty(),
        "set {set}: {} holds no scene (each scene is a subfolder with a .sumocfg, or a .net.xml with .rou.xml files)",
        dir.display()
    );
    for scene in &scenes {
        crate::scene_dir::sim_input(scene).with_context(|| format!("set {set}"))?;
    }
    Ok(scenes)
}

/// Every test set's scenes, one job each.
fn plan(
    suite: &Suite,
    (out, resume): (&Path, bool),
    models: &Models,
    predictors: &[PredictorSpec],
    (executor, cache): (&Executor, &Cache),
) -> anyhow::Result<Vec<Job>> {
    let mut jobs = Vec::new();
    // Test sets first; then the training family's inputs, for the report's domain shift:
    // each train scene once more in the loop, without predictors.
    let sets = suite.sets.iter().filter(|s| s.role == Role::Test);
    let references = suite.sets.iter().filter(|s| s.role == Role::Train);
    for set in sets.chain(references) {
        let reference = set.role == Role::Train;
        let results_dir = out.join("runs").join(&set.name);
        for dir in generate_set(set, out, resume, executor, cache)? {
            let result = results_dir.join(format!("{}.json", scene_name(&dir)));
            jobs.push(Job {
                family: set.name.clone(),
                scene: dir,
                result,
                predictors: if reference {
                    String::new()
                } else {
                    models.predictors_for(predictors, &set.name)
                },
                reference,
            });
        }
    }
    Ok(jobs)
}

/// Roughly how long a scene's run takes, to start the longest first: its vehicles times
/// its conflict junctions (+1), from the generator's scenario.json (on the default
/// suite this correlates 0.58 with the runs' wall time, against 0.34 for vehicles
/// alone); a scene without one (an external scene) counts as the longest.
fn expected_work(scene: &Path) -> u64 {
    #[derive(serde::Deserialize)]
    struct Demand {
        vehicles: u64,
    }
    #[derive(serde::Deserialize)]
    struct Scenario {
        demand: Demand,
        conflict_junctions: Vec<serde::de::IgnoredAny>,
    }
    std::fs::read_to_string(scene.join("scenario.json"))
        .ok()
        .and_then(|text| serde_json::from_str::<Scenario>(&text).ok())
        .map_or(u64::MAX, |s| {
            s.demand
                .vehicles
                .saturating_mul(s.conflict_junctions.len() as u64 + 1)
        })
}

/// A model `bench` trains.
struct Target<'a> {
    /// Its folder under OUT/models/.
    name: String,
    /// `full` (SGN) or `mlp3`.
    variant: &'static str,
    /// For an in-domain model: the test set it is the conventional counterpart of.
    pairs_with: Option<String>,
    sets: Vec<&'a SuiteSet>,
}

/// What the suite asks to train, for the predictors being scored: with `zero_shot =
/// "train"`, the SGN (`sgn`) and the MLP3 baseline (`mlp3`) on all train sets; one SGN
/// per in-domain set (with `sgn`).
fn targets<'a>(suite: &'a Suite, predictors: &[PredictorSpec]) -> Vec<Target<'a>> {
    // By name in the report: `sgn:MODEL_DIR` is the zero-shot `sgn` as much as `sgn` is.
    let scored = |name: &str| predictors.iter().any(|p| p.name() == name);
    let mut targets = Vec::new();
    if suite.training.zero_shot == ZeroShot::Train {
        let train_sets: Vec<&SuiteSet> = suite
            .sets
            .iter()
            .filter(|s| s.role == Role::Train)
            .collect();
        for (name, variant, predictor) in [
            ("zero-shot", "full", "sgn"),
            ("zero-shot-mlp3", "mlp3", "mlp3"),
        ] {
            if scored(predictor) {
                targets.push(Target {
                    name: name.into(),
                    variant,
                    pairs_with: None,
                    sets: train_sets.clone(),
                });
            }
        }
    }
    // The conventional models exist for the transfer table, which needs the zero-shot `sgn`.
    for set in suite
        .sets
        .iter()
        .filter(|s| scored("sgn") && s.role == Role::InDomain)
    {
        targets.push(Target {
            name: set.name.clone(),
            variant: "full",
            pairs_with: set.pairs_with.clone(),
            sets: vec![set],
        });
    }
    targets
}

/// Trains what [`targets`] lists: extraction workers per scene into OUT/train/SET/, then
/// one training worker per model into OUT/models/NAME/. With `match_zero_shot`, each
/// in-domain set is first grown (more scenes of its spec) until it holds as many training
/// samples as the zero-shot model saw, so the transfer gap compares like with like. Any
/// failure stops the run: a model trained on part of its data would be silently weaker.
fn train_models(
    suite: &Suite,
    predictors: &[PredictorSpec],
    args: &Args,
    executor: &Executor,
    cache: &Cache,
) -> anyhow::Result<Models> {
    let plan = &suite.training;
    // (Declared before `targets`, which may borrow the grown sets.)
    let mut grown: BTreeMap<String, SuiteSet> = BTreeMap::new();
    let mut in_domain_max: Option<usize> = None;
    let mut targets = targets(suite, predictors);
    if targets.is_empty() {
        return Ok(Models::default());
    }
    let exe = std::env::current_exe().context("cannot find the diabench binary")?;
    // 1. Samples, one file per scene (sets shared by several models are extracted once).
    let mut data: BTreeMap<String, Vec<PathBuf>> = BTreeMap::new();
    let sets: Vec<SuiteSet> = targets
        .iter()
        .flat_map(|t| t.sets.iter().map(|s| (*s).clone()))
        .collect();
    extract_sets(&sets, args, executor, &exe, &mut data, cache)?;
    if plan.match_zero_shot {
        let target_samples = zero_shot_samples(suite, &data)?;
        in_domain_max = Some(target_samples);
        for set in sets.iter().filter(|s| s.role == Role::InDomain) {
            let set = grow_in_domain(
                set,
                target_samples,
                plan,
                (args, executor),
                &exe,
                &mut data,
                cache,
            )?;
            grown.insert(set.name.clone(), set);
        }
    }
    for target in &mut targets {
        for set in &mut target.sets {
            if let Some(g) = grown.get(&set.name) {
                *set = g;
            }
        }
    }
    // 2. One model per target.
    let mut models = Models::default();
    let mut training = Vec::new();
    for target in &targets {
        let dir = args.out.join("models").join(&target.name);
        match (&target.pairs_with, target.variant) {
            (Some(pair), _) => {
                models.in_domain.insert(pair.clone(), dir.clone());
            }
            (None, "mlp3") => models.zero_shot_mlp3 = Some(dir.clone()),
            (None, _) => models.zero_shot = Some(dir.clone()),
        }
        if args.resume && sgn::training::read_card(&dir).is_ok() {
            continue;
        }
        let mut a: Vec<OsString> = vec!["train".into(), "--data".into()];
        for set in &target.sets {
            a.extend(
                data.get(&set.name)
                    .into_iter()
                    .flatten()
                    .map(|f| f.clone().into_os_string()),
            );
        }
        a.extend(
            [
                "--out".into(),
                dir.clone().into_os_string(),
                "--variant".into(),
                target.variant.into(),
                "--epochs".into(),
                plan.epochs.to_string().into(),
                "--stride".into(),
                plan.stride.to_string().into(),
                "--patience".into(),
                plan.patience.to_string().into(),
                "--seed".into(),
                plan.seed.to_string().into(),
                "--max-samples".into(),
                match (&target.pairs_with, in_domain_max) {
                    (Some(_), Some(n)) => n.to_string().into(),
                    _ => plan.max_samples.to_string().into(),
                },
            ]
            .into_iter()
            .chain(plan.interactive_only.then(|| "--interactive-only".into())),
        );
        training.push(ChildJob {
            label: target.name.clone(),
            args: a,
            output: dir.join("config.json"),
            cached: Some((Artefact::Model, dir.clone())),
        });
    }
    let failed = run_children(&exe, &training, executor, "models trained", cache)?;
    anyhow::ensure!(
        failed.is_empty(),
        "training failed for {} (see the messages above)",
        failed.join(", ")
    );
    Ok(models)
}

/// Extracts every scene of `sets` not yet in `data` (or, with `--resume`, not yet on
/// disk) with worker processes, and records each set's sample files.
fn extract_sets(
    sets: &[SuiteSet],
    args: &Args,
    executor: &Executor,
    exe: &Path,
    data: &mut BTreeMap<String, Vec<PathBuf>>,
    cache: &Cache,
) -> anyhow::Result<()> {
    let mut extraction: Vec<ChildJob> = Vec::new();
    let mut seen = std::collections::BTreeSet::new();
    for set in sets {
        if !seen.insert(set.name.clone()) {
            continue;
        }
        let mut files = Vec::new();
        for scene in generate_set(set, &args.out, false, executor, cache)? {
            let file = args
                .out
                .join("train")
                .join(&set.name)
                .join(format!("{}.diab", scene_name(&scene)));
            files.push(file.clone());
            let known = data.get(&set.name).is_some_and(|f| f.contains(&file));
            if known || (args.resume && file.is_file()) {
                continue;
            }
            extraction.push(ChildJob {
                label: scene_name(&scene),
                args: vec![
                    "extract".into(),
                    "--scenario".into(),
                    scene.into_os_string(),
                    "--out".into(),
                    file.clone().into_os_string(),
                    "--end".into(),
                    args.end.to_string().into(),
                ],
                output: file.clone(),
                cached: Some((Artefact::Samples, file)),
            });
        }
        data.insert(set.name.clone(), files);
    }
    let failed = run_children(
        exe,
        &extraction,
        executor,
        "training scenes extracted",
        cache,
    )?;
    anyhow::ensure!(
        failed.is_empty(),
        "extracting training samples failed for {} (see the messages above); nothing was trained",
        failed.join(", ")
    );
    Ok(())
}

/// How many samples the recipe keeps from these files before any cap (interactive only,
/// every `stride`-th): what a model could train on.
fn kept_samples(files: &[PathBuf], plan: &TrainingPlan) -> anyhow::Result<usize> {
    let (all, _) = super::train::load_examples(files)?;
    Ok(super::train::select(all, plan.interactive_only, plan.stride, None).len())
}

/// The number of samples the zero-shot SGN saw: the shipped model's card, or what the
/// recipe keeps of the suite's train sets.
fn zero_shot_samples(
    suite: &Suite,
    data: &BTreeMap<String, Vec<PathBuf>>,
) -> anyhow::Result<usize> {
    match suite.training.zero_shot {
        ZeroShot::Shipped => {
            samples_of(Path::new(crate::predictors::SHIPPED_MODEL)).with_context(|| {
                format!(
                    "{}/config.json records no sample count",
                    crate::predictors::SHIPPED_MODEL
                )
            })
        }
        ZeroShot::Train => {
            let files: Vec<PathBuf> = suite
                .sets
                .iter()
                .filter(|s| s.role == Role::Train)
                .flat_map(|s| data.get(&s.name).into_iter().flatten().cloned())
                .collect();
            let kept = kept_samples(&files, &suite.training)?;
            let cap = suite.training.max_samples;
            Ok(if cap > 0 { kept.min(cap) } else { kept })
        }
    }
}

/// Grows an in-domain set (more scenes per regulation, the same spec and seeds, so the
/// first scenes stay the same) until the recipe keeps at least `target` samples from it,
/// or its count reaches `max_growth` times the suite's. Returns the set as grown.
fn grow_in_domain(
    set: &SuiteSet,
    target: usize,
    plan: &TrainingPlan,
    (args, executor): (&Args, &Executor),
    exe: &Path,
    data: &mut BTreeMap<String, Vec<PathBuf>>,
    cache: &Cache,
) -> anyhow::Result<SuiteSet> {
    let mut set = set.clone();
    let count = |set: &SuiteSet| set.spec().map_or(0, |s| s.count);
    let limit = count(&set).saturating_mul(plan.max_growth.max(1));
    loop {
        let files = data.get(&set.name).cloned().unwrap_or_default();
        let kept = kept_samples(&files, plan)?;
        let name = set.name.clone();
        let Some(spec) = set.spec_mut().filter(|s| kept < target && s.count < limit) else {
            eprintln!(
                "in-domain set {}: {} scenes per regulation, {kept} samples (target {target})",
                set.name,
                count(&set)
            );
            return Ok(set);
        };
        // Scale the count by the shortfall (10 % margin), at least one more scene.
        let wanted = (f64::from(spec.count) * target as f64 * 1.1 / kept.max(1) as f64).ceil();
        let next = (wanted as u32).clamp(spec.count + 1, limit);
        eprintln!(
            "in-domain set {name}: {kept} of {target} samples with {} scenes per regulation; growing to {next}",
            spec.count
        );
        spec.count = next;
        extract_sets(std::slice::from_ref(&set), args, executor, exe, data, cache)?;
    }
}
