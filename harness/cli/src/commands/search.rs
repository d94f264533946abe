//! `diabench search`: stress search (issue 30) — where in a space of scenario parameters
//! a predictor fails. A sampler (`search` crate) proposes batches of points; each point
//! is a spec (`scenario_gen::search_space`) whose scenes the campaign generates and runs
//! with the predictors in the loop, in parallel, through the store (a repeated point is
//! free); the objective (`bench::stress`) is computed from the loop's scores and fed back.
//! Writes OUT/search.json and OUT/search.md (`bench::stress_report`).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use ::search::{Point, SamplerKind, SearchPlan};
use anyhow::Context;
use bench::stress::Objective;
use bench::stress_report::{self as record, PointRecord, SearchRecord};
use roster::PredictorSpec;
use scenario_gen::search_space::SearchSpace;
use scenario_gen::{Role, SetSource, Suite, SuiteSet};

use super::bench::{Execution, execute};

mod samplers;
use crate::atomic::write_atomic;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The space (TOML): a family spec whose `[lo, hi]` ranges and regulations are the
    /// dimensions, and a `[search]` table of defaults (scenarios/search/ has one per family).
    #[arg(long, required_unless_present = "replay")]
    space: Option<PathBuf>,
    /// Predictors scored in the loop (the prior is added); `--target` is one of them.
    #[arg(long, default_value = "sgn")]
    predictors: String,
    /// The predictor searched against. Default: the space's `[search] target`, else the
    /// first of `--predictors`.
    #[arg(long)]
    target: Option<String>,
    /// error-rate, nll, skill-over-prior or gap-to-reference (larger = worse for the target).
    #[arg(long)]
    objective: Option<String>,
    /// The predictor of `gap-to-reference`.
    #[arg(long)]
    reference: Option<String>,
    /// An objective at or above this is a failure.
    #[arg(long)]
    threshold: Option<f64>,
    /// random, halton, cross-entropy or gp.
    #[arg(long)]
    sampler: Option<String>,
    /// Points to evaluate in all.
    #[arg(long, value_parser = super::at_least_one)]
    budget: Option<usize>,
    /// Points evaluated in parallel before the sampler sees their objectives.
    #[arg(long, value_parser = super::at_least_one)]
    batch: Option<usize>,
    /// Scenes (seeds) per point; two or more give each point an interval.
    #[arg(long, value_parser = parse_seeds)]
    seeds_per_point: Option<u32>,
    /// The search's seed: the sampler's and, with the point's index, each point's scenes.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// The output folder: search.json, search.md, points/ (each point's spec), batches/.
    #[arg(long, required_unless_present = "replay")]
    out: Option<PathBuf>,
    /// Re-run one point of a finished search (its search.json) and print its objective
    /// beside the recorded one; exit 1 if they differ.
    #[arg(long, value_name = "SEARCH_JSON", requires = "point")]
    replay: Option<PathBuf>,
    /// The point to replay (its index in search.json).
    #[arg(long)]
    point: Option<usize>,
    /// Benchmark the samplers instead: every sampler searches the space with the same
    /// budget from `--search-seeds` seeds (OUT/samplers/SAMPLER-sSEED); OUT/samplers.md
    /// and samplers.json compare failures found and evaluations to the first failure.
    #[arg(long, conflicts_with = "sampler")]
    compare_samplers: bool,
    /// Searches per sampler with --compare-samplers (seeds --seed, --seed + 1, …).
    #[arg(long, default_value_t = 3, value_parser = super::at_least_one)]
    search_seeds: usize,
    #[command(flatten)]
    exec: Execution,
}

fn parse_seeds(text: &str) -> Result<u32, String> {
    let n = super::at_least_one(text)?;
    u32::try_from(n).map_err(|_| format!("`{text}` is too many seeds"))
}

/// The settings of one search: the flags over the space's `[search]` table.
struct Settings {
    objective: Objective,
    target: String,
    reference: Option<String>,
    sampler: SamplerKind,
    plan: SearchPlan,
    seeds_per_point: u32,
}

const DEFAULT_BATCH: usize = 4;

fn settings(args: &Args, space: &SearchSpace, names: &[&str]) -> anyhow::Result<Settings> {
    let file = &space.settings;
    let named = space.path.display();
    let objective: Objective = args
        .objective
        .clone()
        .or_else(|| file.objective.clone())
        .unwrap_or_else(|| "error-rate".into())
        .parse()
        .map_err(|e| anyhow::anyhow!("{named}: {e}"))?;
    let target = args
        .target
        .clone()
        .or_else(|| file.target.clone())
        .or_else(|| names.first().map(|n| (*n).to_owned()))
        .context("no predictor to search against")?;
    let reference = args.reference.clone().or_else(|| file.reference.clone());
    for (what, label) in [("target", Some(&target)), ("reference", reference.as_ref())] {
        if let Some(label) = label {
            anyhow::ensure!(
                names.contains(&label.as_str()),
                "the {what} `{label}` is not a scored predictor ({})",
                names.join(", ")
            );
        }
    }
    anyhow::ensure!(
        objective != Objective::GapToReference || reference.is_some(),
        "{named}: the objective gap-to-reference needs --reference (or [search] reference)"
    );
    let sampler: SamplerKind = args
        .sampler
        .clone()
        .or_else(|| file.sampler.clone())
        .unwrap_or_else(|| "gp".into())
        .parse()
        .map_err(|e| anyhow::anyhow!("{named}: {e}"))?;
    let threshold = args.threshold.or(file.threshold).with_context(|| {
        format!("{named}: no failure threshold: give --threshold or [search] threshold")
    })?;
    anyhow::ensure!(
        threshold.is_finite(),
        "{named}: the threshold {threshold} is not a number"
    );
    let budget = args
        .budget
        .or(file.budget)
        .with_context(|| format!("{named}: no budget: give --budget or [search] budget"))?;
    let plan = SearchPlan {
        budget,
        batch: args.batch.or(file.batch).unwrap_or(DEFAULT_BATCH),
        threshold,
    };
    plan.check().map_err(|e| anyhow::anyhow!("{named}: {e}"))?;
    Ok(Settings {
        objective,
        target,
        reference,
        sampler,
        plan,
        seeds_per_point: args.seeds_per_point.or(file.seeds_per_point).unwrap_or(1),
    })
}

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    if let (Some(json), Some(point)) = (&args.replay, args.point) {
        return replay(args, json, point);
    }
    let (Some(space_path), Some(out)) = (&args.space, &args.out) else {
        anyhow::bail!("give --space and --out (or --replay SEARCH_JSON --point N)");
    };
    campaign::stop::install()?;
    let space = SearchSpace::load(space_path)?;
    let specs = scored(&args.predictors)?;
    let names: Vec<&str> = specs.iter().map(PredictorSpec::name).collect();
    let settings = settings(args, &space, &names)?;
    let one = Search {
        args,
        space_path,
        space: &space,
        specs: &specs,
        names: &names,
        settings: &settings,
    };
    if args.compare_samplers {
        samplers::compare(&one, out)?;
    } else {
        let (rec, _) = one.run(settings.sampler, args.seed, out)?;
        eprintln!(
            "{} points, {} failure(s) of {} ≥ {} → {}",
            rec.evaluations.len(),
            rec.failures.len(),
            rec.objective,
            rec.threshold,
            out.join("search.md").display()
        );
    }
    Ok(if campaign::stop::requested() {
        ExitCode::from(campaign::stop::EXIT_STATUS)
    } else {
        ExitCode::SUCCESS
    })
}

/// One search's fixed inputs: everything but the sampler, its seed and the folder.
pub(super) struct Search<'a> {
    args: &'a Args,
    space_path: &'a Path,
    space: &'a SearchSpace,
    specs: &'a [PredictorSpec],
    names: &'a [&'a str],
    settings: &'a Settings,
}

impl Search<'_> {
    /// Searches with `kind` from `seed` into `out`: search.json, search.md, search.svg.
    pub(super) fn run(
        &self,
        kind: SamplerKind,
        seed: u64,
        out: &Path,
    ) -> anyhow::Result<(SearchRecord, ::search::Trace)> {
        let mut rec = new_record(
            self.args,
            self.space_path,
            self.space,
            self.settings,
            self.names,
        );
        rec.sampler = kind.to_string();
        rec.seed = seed;
        let mut sampler = kind.make(self.space.space(), seed);
        let mut failed: Option<anyhow::Error> = None;
        let mut batch = 0;
        let trace = ::search::drive(
            self.space.space(),
            sampler.as_mut(),
            self.settings.plan,
            |points| {
                if failed.is_some() || campaign::stop::requested() {
                    return vec![f64::NAN; points.len()];
                }
                let first = rec.evaluations.len();
                match evaluate(self, seed, out, batch, first, points) {
                    Ok(evaluated) => {
                        let values = evaluated
                            .iter()
                            .map(|p| p.objective.unwrap_or(f64::NAN))
                            .collect();
                        rec.evaluations.extend(evaluated);
                        say_batch(&rec, batch, self.settings.plan.threshold);
                        batch += 1;
                        values
                    }
                    Err(e) => {
                        failed = Some(e);
                        vec![f64::NAN; points.len()]
                    }
                }
            },
        )?;
        if let Some(e) = failed {
            return Err(e);
        }
        record::finish(&mut rec);
        draw_worst(&mut rec, out)?;
        write_atomic(
            &out.join("search.json"),
            serde_json::to_string_pretty(&rec)?.as_bytes(),
        )?;
        write_atomic(&out.join("search.md"), record::markdown(&rec).as_bytes())?;
        let curve = [(rec.sampler.clone(), record::best_curve(&rec))];
        let svg = record::best_so_far_svg(&curve, rec.threshold, &rec.objective);
        write_atomic(&out.join("search.svg"), svg.as_bytes())?;
        Ok((rec, trace))
    }
}

/// The predictors, the prior added, each loaded now (a bad name fails before any scene).
fn scored(list: &str) -> anyhow::Result<Vec<PredictorSpec>> {
    let specs = roster::with_prior(PredictorSpec::parse_list(list)?);
    roster::load_all(&specs)?;
    Ok(specs)
}

fn new_record(
    args: &Args,
    space_path: &Path,
    space: &SearchSpace,
    settings: &Settings,
    names: &[&str],
) -> SearchRecord {
    SearchRecord {
        space: space_path.display().to_string(),
        family: space.family().to_owned(),
        objective: settings.objective.name().into(),
        objective_means: settings.objective.describe().into(),
        target: settings.target.clone(),
        reference: settings
            .objective
            .baseline(settings.reference.as_deref())
            .map(str::to_owned),
        predictors: names.iter().map(|n| (*n).to_owned()).collect(),
        predictor_list: args.predictors.clone(),
        threshold: settings.plan.threshold,
        sampler: settings.sampler.to_string(),
        seed: args.seed,
        budget: settings.plan.budget,
        batch: settings.plan.batch,
        seeds_per_point: settings.seeds_per_point,
        end_s: args.exec.end,
        dimensions: record::DimensionRecord::of_space(space.space()),
        evaluations: vec![],
        failures: vec![],
        first_failure: None,
        best_so_far: vec![],
        breakdown: vec![],
    }
}

/// A point's set name in its batch's suite, and its spec file's name.
fn point_name(index: usize) -> String {
    format!("p{index:04}")
}

/// The seed of point `index`'s scenes: the search seed and the index, never the sampler's
/// state, so that a point replays alone.
fn point_seed(search_seed: u64, index: usize) -> u64 {
    scenario_gen::sample::scene_seed(search_seed, "search-point", &index.to_string(), 0)
}

/// Runs one batch: each point a spec in OUT/points, all of them one suite of test sets
/// run by the campaign into OUT/batches/bNNN; each point's objective from its scenes.
fn evaluate(
    search: &Search<'_>,
    seed: u64,
    out: &Path,
    batch: usize,
    first: usize,
    points: &[Point],
) -> anyhow::Result<Vec<PointRecord>> {
    let (args, space, settings, specs) = (search.args, search.space, search.settings, search.specs);
    let mut sets = Vec::new();
    let mut records = Vec::new();
    for (k, point) in points.iter().enumerate() {
        let index = first + k;
        let values = space.space().decode(point);
        let (spec, text) = space.point_spec(
            &values,
            point_seed(args.seed, index),
            settings.seeds_per_point,
        )?;
        let spec_file = PathBuf::from("points").join(format!("{}.toml", point_name(index)));
        write_atomic(&out.join(&spec_file), text.as_bytes())?;
        records.push(PointRecord {
            index,
            batch,
            values: space
                .space()
                .dimensions()
                .iter()
                .zip(&values)
                .map(|(d, v)| (d.name.clone(), record::value_json(v)))
                .collect(),
            spec_seed: spec.seed,
            spec_file: spec_file.display().to_string(),
            scenes: vec![],
            per_scene: vec![],
            objective: None,
            interval: None,
            failure: false,
            errors: vec![],
            replay: replay_commands(args, out, index, &spec_file),
            mispredicted: None,
        });
        sets.push(point_set(index, spec));
    }
    let suite = points_suite(seed, sets);
    let folder = out.join("batches").join(format!("b{batch:03}"));
    match execute(&args.exec, &suite, specs, &folder, false, None) {
        Ok(ran) => score_points(&ran, &mut records, settings),
        Err(e) if campaign::stop::requested() => return Err(e),
        // A point whose scenes cannot be made (a draw that never validates: too few
        // interactions at those parameters) fails its batch's campaign; run the points
        // one by one (what finished comes from the store) so that only it goes unscored.
        Err(_) => one_by_one(search, &suite, &folder, &mut records)?,
    }
    Ok(records)
}

/// [`evaluate`]'s batch point by point: a point whose campaign fails is recorded with
/// its error and no objective. Every point failing is an error of the search itself.
fn one_by_one(
    search: &Search<'_>,
    suite: &Suite,
    folder: &Path,
    records: &mut [PointRecord],
) -> anyhow::Result<()> {
    let mut first_error = None;
    for (set, rec) in suite.sets.iter().zip(records.iter_mut()) {
        let alone = Suite {
            sets: vec![set.clone()],
            ..suite.clone()
        };
        let point_folder = folder.join(&set.name);
        match execute(
            &search.args.exec,
            &alone,
            search.specs,
            &point_folder,
            false,
            None,
        ) {
            Ok(ran) => score_points(&ran, std::slice::from_mut(rec), search.settings),
            Err(e) => {
                if campaign::stop::requested() {
                    return Err(e);
                }
                eprintln!("point {}: no objective: {e:#}", rec.index);
                rec.errors.push(format!("{e:#}"));
                first_error.get_or_insert(e);
            }
        }
    }
    match first_error {
        Some(e) if records.iter().all(|r| !r.errors.is_empty()) => {
            Err(e.context("no point of the batch could be evaluated"))
        }
        _ => Ok(()),
    }
}

/// A point's test set: its spec's scenes, named by its index.
fn point_set(index: usize, spec: scenario_gen::Spec) -> SuiteSet {
    SuiteSet {
        role: Role::Test,
        name: point_name(index),
        pairs_with: None,
        source: SetSource::Generated(Box::new(spec)),
    }
}

/// The suite a batch of points runs as: one test set per point, nothing trained.
fn points_suite(seed: u64, sets: Vec<SuiteSet>) -> Suite {
    Suite {
        name: "search".into(),
        seed,
        training: Default::default(),
        report: Default::default(),
        sets,
        predictors: vec![],
    }
}

/// Scores each point of `records` from the campaign that ran them.
fn score_points(ran: &super::bench::Executed, records: &mut [PointRecord], settings: &Settings) {
    let (runs, failed) = campaign::report::collect_runs(&ran.plan.runs, &ran.outcome);
    for rec in records {
        score_point(rec, &ran.plan.runs, &runs, &failed, settings);
    }
}

/// A point's scenes, their objectives alone and pooled, its interval and failure.
fn score_point(
    rec: &mut PointRecord,
    planned: &[campaign::plan::PlannedRun],
    runs: &[bench::RunResult],
    failed: &[bench::report::FailedRun],
    settings: &Settings,
) {
    let name = point_name(rec.index);
    let objective = |rs: &[&bench::RunResult]| {
        let v = settings
            .objective
            .of(rs, &settings.target, settings.reference.as_deref());
        v.is_finite().then_some(v)
    };
    rec.scenes = planned
        .iter()
        .filter(|p| p.family == name)
        .map(|p| p.scene.clone())
        .collect();
    let mine: Vec<&bench::RunResult> = runs.iter().filter(|r| r.family == name).collect();
    rec.per_scene = mine
        .iter()
        .map(|r| objective(std::slice::from_ref(r)))
        .collect();
    rec.errors = failed
        .iter()
        .filter(|f| rec.scenes.contains(&f.scene))
        .map(|f| format!("{}: {}", f.scene, f.reason))
        .collect();
    rec.objective = if mine.is_empty() {
        None
    } else {
        objective(&mine)
    };
    let alone: Vec<f64> = rec.per_scene.iter().flatten().copied().collect();
    if alone.len() >= 2 {
        let i = ::search::mean_interval(&alone);
        rec.interval = Some((i.lo, i.hi));
    }
    rec.failure = rec.objective.is_some_and(|v| v >= settings.plan.threshold);
    rec.mispredicted = bench::stress::mispredicted(&mine, &settings.target);
}

/// Failures drawn in search.md (a frame each, the worst first).
const PICTURES: usize = 3;

/// Draws a wrong frame of each of the worst failures that has one: `diabench render` on
/// the point's scene, run as a worker (SUMO runs in its own process), into
/// OUT/pictures/pNNNN.svg. A frame that cannot be drawn is said and left out.
fn draw_worst(rec: &mut SearchRecord, out: &Path) -> anyhow::Result<()> {
    let this = campaign::this::get()?;
    let worst: Vec<usize> = rec.failures.iter().copied().take(PICTURES).collect();
    for index in worst {
        let point = &mut rec.evaluations[index];
        let Some(m) = point.mispredicted.as_mut() else {
            continue;
        };
        let scene = out
            .join("batches")
            .join(format!("b{:03}", point.batch))
            .join("scenes")
            .join(point_name(index))
            .join(&m.scene);
        let picture = PathBuf::from("pictures").join(format!("{}.svg", point_name(index)));
        let done = std::process::Command::new(&this.program)
            .args(&this.leading_args)
            .arg("render")
            .arg("--scenario")
            .arg(&scene)
            .args(["--time", &m.time.to_string(), "--vehicle", &m.vehicle])
            .args(["--truth", &m.truth, "--predicted", &m.predicted])
            .arg("--out")
            .arg(out.join(&picture))
            .output()
            .context("cannot start diabench render")?;
        if done.status.success() {
            m.picture = Some(picture.display().to_string());
        } else {
            eprintln!(
                "warning: point {index}: the wrong frame could not be drawn: {}",
                String::from_utf8_lossy(&done.stderr).trim()
            );
        }
    }
    Ok(())
}

/// `diabench search --replay` (the exact objective), then the scene to look at.
fn replay_commands(args: &Args, out: &Path, index: usize, spec_file: &Path) -> Vec<String> {
    let scenes = out.join("replay").join(point_name(index));
    vec![
        format!(
            "diabench search --replay {} --point {index}",
            out.join("search.json").display()
        ),
        format!(
            "diabench generate --spec {} --out {} && diabench run --scenario {}/SCENE --predictors {} --end {} --out {}/run",
            out.join(spec_file).display(),
            scenes.display(),
            scenes.display(),
            args.predictors,
            args.exec.end,
            scenes.display()
        ),
    ]
}

fn say_batch(rec: &SearchRecord, batch: usize, threshold: f64) {
    let this: Vec<&PointRecord> = rec
        .evaluations
        .iter()
        .filter(|p| p.batch == batch)
        .collect();
    let best = rec
        .evaluations
        .iter()
        .filter_map(|p| p.objective)
        .fold(f64::NEG_INFINITY, f64::max);
    eprintln!(
        "batch {batch}: {} point(s), {} failure(s); {} evaluated, {} failures so far, best {best:.3} (threshold {threshold})",
        this.len(),
        this.iter().filter(|p| p.failure).count(),
        rec.evaluations.len(),
        rec.evaluations.iter().filter(|p| p.failure).count(),
    );
}

/// The `--predictors` list a replay loads: the one the search was given (a Python
/// predictor's `py:` entry names its file and class, which its label alone does not).
fn replayed_predictors(rec: &SearchRecord) -> String {
    if !rec.predictor_list.is_empty() {
        return rec.predictor_list.clone();
    }
    let names: Vec<&str> = rec
        .predictors
        .iter()
        .map(String::as_str)
        .filter(|p| *p != bench::report::PRIOR)
        .collect();
    names.join(",")
}

/// Re-runs point `index` of a finished search from its spec file with the recorded
/// predictors and settings, through the same path (no cache), and compares objectives.
fn replay(args: &Args, json: &Path, index: usize) -> anyhow::Result<ExitCode> {
    let text = std::fs::read_to_string(json)
        .with_context(|| format!("{}: cannot read", json.display()))?;
    let rec: SearchRecord = serde_json::from_str(&text)
        .with_context(|| format!("{}: not a search.json", json.display()))?;
    let point = rec.evaluations.get(index).with_context(|| {
        format!(
            "{}: no point {index} ({} evaluated)",
            json.display(),
            rec.evaluations.len()
        )
    })?;
    let out = json.parent().unwrap_or(Path::new("."));
    let spec = scenario_gen::Spec::load(&out.join(&point.spec_file))?;
    let objective: Objective = rec.objective.parse().map_err(anyhow::Error::msg)?;
    let specs = scored(&replayed_predictors(&rec))?;
    let suite = points_suite(rec.seed, vec![point_set(index, spec)]);
    let mut exec = args.exec.clone();
    exec.end = rec.end_s;
    exec.no_cache = true;
    let folder = out.join("replay").join(point_name(index));
    let ran = execute(&exec, &suite, &specs, &folder, false, None)?;
    let (runs, _) = campaign::report::collect_runs(&ran.plan.runs, &ran.outcome);
    let refs: Vec<&bench::RunResult> = runs.iter().collect();
    let baseline = rec
        .reference
        .as_deref()
        .filter(|r| *r != bench::report::PRIOR);
    let value = objective.of(&refs, &rec.target, baseline);
    let recorded = point.objective;
    let same = match recorded {
        Some(r) => r.to_bits() == value.to_bits(),
        None => !value.is_finite(),
    };
    println!(
        "point {index}: {} = {value} (recorded {}){}",
        rec.objective,
        recorded.map_or("none".into(), |r| r.to_string()),
        if same { ", the same" } else { ", DIFFERENT" }
    );
    Ok(if same {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
