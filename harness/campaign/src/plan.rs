//! A suite's work as tasks: a pure function of the suite, the scored predictors and
//! the run's settings ([`plan`]), unit-tested without SUMO. Growing an in-domain set is
//! a task that adds tasks ([`grow`]).
//!
//! Where things go under OUT: scenes/SET/ID (and SET.spec.json), train/SET/ID.diab,
//! models/NAME/, runs/SET/ID.json.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use scenario_gen::{Regulation, Role, SetSource, Suite, SuiteSet, ZeroShot};

use crate::task::{
    Growth, Piece, PredictorEntry, SampleTarget, Task, Training, Variant, file_name,
};

/// The label of the conventional (in-domain) model in reports.
pub const IN_DOMAIN: &str = "sgn-in-domain";

/// The position prior's name (`bench::report::PRIOR`).
const PRIOR: &str = "prior";

/// One scored predictor.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Predictor {
    pub entry: PredictorEntry,
    /// The zero-shot model it takes when the suite trains one (a bare `sgn`, `mlp3` or
    /// `prior`: the entry names no folder).
    pub trained: Option<Variant>,
}

/// What a plan depends on besides the suite.
#[derive(Debug, Clone)]
pub struct Settings {
    pub out: PathBuf,
    /// Simulated seconds per scene.
    pub end: f64,
    pub predict_timeout: f64,
    /// The scored predictors, in order.
    pub predictors: Vec<Predictor>,
    /// The scene folders of each external set (listed by the caller).
    pub external: BTreeMap<String, Vec<PathBuf>>,
    /// The samples the shipped zero-shot model was trained on (its card), for growing
    /// in-domain sets when the suite does not train its own.
    pub shipped_samples: Option<usize>,
    /// `K/N`: only the K-th of N deterministic parts of the scene runs.
    pub shard: Option<(usize, usize)>,
}

/// A scene run the report is built from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PlannedRun {
    pub family: String,
    pub scene: String,
    pub result: PathBuf,
    pub reference: bool,
}

/// The models the plan trains.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Models {
    pub zero_shot: Option<PathBuf>,
    pub zero_shot_mlp3: Option<PathBuf>,
    pub zero_shot_prior: Option<PathBuf>,
    /// Test set → its in-domain model.
    pub in_domain: BTreeMap<String, PathBuf>,
}

/// A campaign's tasks, the files to write before they start, and what it makes.
#[derive(Debug, Clone)]
pub struct Plan {
    pub tasks: Vec<Task>,
    /// Each generated set's spec (the count written as 1: it says how many scenes
    /// there are, never what one holds, so a grown set's first scenes keep their keys).
    pub files: Vec<(PathBuf, String)>,
    /// Test runs, then the train sets' reference runs, in the report's order.
    pub runs: Vec<PlannedRun>,
    pub models: Models,
}

/// Plans a suite: every generated scene once; the train sets' samples and the zero-shot
/// models when the suite trains them; each in-domain set grown and trained; each test
/// scene run with the predictors (and its family's in-domain model), each train scene
/// run once more without predictors (the domain shift's reference).
pub fn plan(suite: &Suite, settings: &Settings) -> anyhow::Result<Plan> {
    let out = &settings.out;
    let mut p = Plan {
        tasks: Vec::new(),
        files: Vec::new(),
        runs: Vec::new(),
        models: Models::default(),
    };
    let mut scenes: BTreeMap<String, Vec<PathBuf>> = BTreeMap::new();
    for set in &suite.sets {
        let dirs = match &set.source {
            SetSource::Generated(spec) => {
                let spec_file = spec_file(out, &set.name);
                let one = scenario_gen::Spec {
                    count: 1,
                    ..(**spec).clone()
                };
                p.files
                    .push((spec_file, serde_json::to_string_pretty(&one)?));
                let (tasks, dirs) = generation(set, out, 0..spec.count)?;
                p.tasks.extend(tasks);
                dirs
            }
            SetSource::External(dir) => {
                settings.external.get(&set.name).cloned().ok_or_else(|| {
                    anyhow::anyhow!(
                        "set {}: the scenes of {} are not listed",
                        set.name,
                        dir.display()
                    )
                })?
            }
        };
        scenes.insert(set.name.clone(), dirs);
    }
    train(suite, settings, &scenes, &mut p)?;
    runs(suite, settings, &scenes, &mut p);
    Ok(p)
}

fn spec_file(out: &Path, set: &str) -> PathBuf {
    out.join("scenes").join(format!("{set}.spec.json"))
}

/// The generation tasks of scenes `indices` of every regulation of a generated set, and
/// those scenes' folders (regulation-major, as the set lists them).
fn generation(
    set: &SuiteSet,
    out: &Path,
    indices: std::ops::Range<u32>,
) -> anyhow::Result<(Vec<Task>, Vec<PathBuf>)> {
    let spec = set
        .spec()
        .ok_or_else(|| anyhow::anyhow!("set {}: not a generated set", set.name))?;
    let scenes_dir = out.join("scenes").join(&set.name);
    let mut tasks = Vec::new();
    let mut dirs = Vec::new();
    for &regulation in &spec.regulations {
        for index in indices.clone() {
            let dir = scenes_dir.join(scene_id(spec, regulation, index));
            tasks.push(Task::Generate {
                set: set.name.clone(),
                spec_file: spec_file(out, &set.name),
                regulation: regulation.name().to_owned(),
                index,
                out: dir.clone(),
            });
            dirs.push(dir);
        }
    }
    Ok((tasks, dirs))
}

fn scene_id(spec: &scenario_gen::Spec, regulation: Regulation, index: u32) -> String {
    scenario_gen::scene_id(spec.family, regulation, spec.seed, index)
}

/// One extraction task per scene of a set; their sample files.
fn extraction(set: &str, dirs: &[PathBuf], settings: &Settings) -> (Vec<Task>, Vec<PathBuf>) {
    dirs.iter()
        .map(|scene| {
            let file = settings
                .out
                .join("train")
                .join(set)
                .join(format!("{}.diab", file_name(scene)));
            let task = Task::Extract {
                set: set.to_owned(),
                scene: scene.clone(),
                out: file.clone(),
                end: settings.end,
            };
            (task, file)
        })
        .unzip()
}

fn scored(settings: &Settings, name: &str) -> bool {
    settings.predictors.iter().any(|p| p.entry.name == name)
}

/// The models: with `zero_shot = "train"`, the SGN, MLP3 and prior scored, on every
/// train set; with `sgn` scored, one SGN per in-domain set (grown first when
/// `match_zero_shot`).
fn train(
    suite: &Suite,
    settings: &Settings,
    scenes: &BTreeMap<String, Vec<PathBuf>>,
    p: &mut Plan,
) -> anyhow::Result<()> {
    let recipe = &suite.training;
    let models_dir = settings.out.join("models");
    let mut train_files = Vec::new();
    let trains_zero_shot = recipe.zero_shot == ZeroShot::Train;
    let zero_shot_targets: Vec<(&str, Variant, &str)> = [
        ("zero-shot", Variant::Sgn, "sgn"),
        ("zero-shot-mlp3", Variant::Mlp3, "mlp3"),
        ("zero-shot-prior", Variant::Prior, PRIOR),
    ]
    .into_iter()
    .filter(|(_, _, predictor)| trains_zero_shot && scored(settings, predictor))
    .collect();
    let in_domain: Vec<&SuiteSet> = suite
        .sets
        .iter()
        .filter(|s| scored(settings, "sgn") && s.role == Role::InDomain)
        .collect();
    // The train sets' samples, for the zero-shot models (whose count an in-domain set
    // then grows to: the SGN is scored whenever in-domain models are).
    if !zero_shot_targets.is_empty() {
        for set in suite.sets.iter().filter(|s| s.role == Role::Train) {
            let (tasks, files) = extraction(&set.name, &scenes[&set.name], settings);
            p.tasks.extend(tasks);
            train_files.extend(files);
        }
    }
    for (name, variant, _) in zero_shot_targets {
        let out = models_dir.join(name);
        match variant {
            Variant::Sgn => p.models.zero_shot = Some(out.clone()),
            Variant::Mlp3 => p.models.zero_shot_mlp3 = Some(out.clone()),
            Variant::Prior => p.models.zero_shot_prior = Some(out.clone()),
        }
        p.tasks.push(Task::Train(Box::new(Training {
            name: name.to_owned(),
            variant,
            data: train_files.clone(),
            out,
            recipe: recipe.clone(),
            max_samples: recipe.max_samples,
        })));
    }
    for set in in_domain {
        let out = models_dir.join(&set.name);
        if let Some(pair) = &set.pairs_with {
            p.models.in_domain.insert(pair.clone(), out.clone());
        }
        let (tasks, files) = extraction(&set.name, &scenes[&set.name], settings);
        p.tasks.extend(tasks);
        let training = Training {
            name: set.name.clone(),
            variant: Variant::Sgn,
            data: files.clone(),
            out,
            recipe: recipe.clone(),
            max_samples: recipe.max_samples,
        };
        let count = set.spec().map_or(0, |s| s.count);
        let target = match recipe.zero_shot {
            ZeroShot::Shipped => settings.shipped_samples.map(SampleTarget::Known),
            ZeroShot::Train => Some(SampleTarget::KeptOf {
                files: train_files.clone(),
                cap: recipe.max_samples,
            }),
        };
        p.tasks.push(match target.filter(|_| recipe.match_zero_shot) {
            None if recipe.match_zero_shot => anyhow::bail!(
                "the shipped zero-shot model records no sample count for in-domain set {} to match",
                set.name
            ),
            Some(target) => Task::Grow(Box::new(Growth {
                set: set.clone(),
                files,
                target,
                limit: count.saturating_mul(recipe.max_growth.max(1)),
                training,
            })),
            None => Task::Train(Box::new(training)),
        });
    }
    Ok(())
}

/// The scene runs: each test scene with every predictor, then each train scene as a
/// reference; only the K-th of N parts with a shard.
fn runs(suite: &Suite, settings: &Settings, scenes: &BTreeMap<String, Vec<PathBuf>>, p: &mut Plan) {
    let tests = suite.sets.iter().filter(|s| s.role == Role::Test);
    let references = suite.sets.iter().filter(|s| s.role == Role::Train);
    let mut index = 0;
    for set in tests.chain(references) {
        let reference = set.role == Role::Train;
        let predictors = predictors_for(settings, &p.models, &set.name);
        for scene in &scenes[&set.name] {
            let part = settings.shard.is_none_or(|(k, n)| index % n == k - 1);
            index += 1;
            if !part {
                continue;
            }
            let result = settings
                .out
                .join("runs")
                .join(&set.name)
                .join(format!("{}.json", file_name(scene)));
            p.runs.push(PlannedRun {
                family: set.name.clone(),
                scene: file_name(scene),
                result: result.clone(),
                reference,
            });
            p.tasks.push(if reference {
                Task::Reference {
                    family: set.name.clone(),
                    scene: scene.clone(),
                    out: result,
                    end: settings.end,
                }
            } else {
                Task::Run {
                    family: set.name.clone(),
                    scene: scene.clone(),
                    out: result,
                    end: settings.end,
                    predictors: predictors.clone(),
                    predict_timeout: settings.predict_timeout,
                }
            });
        }
    }
}

/// A test set's predictor list: `sgn`, `mlp3` and `prior` take the models trained on
/// the suite's train sets when there are some, and the set's in-domain model joins as
/// `sgn-in-domain`.
pub fn predictors_for(settings: &Settings, models: &Models, family: &str) -> Vec<PredictorEntry> {
    let mut list: Vec<PredictorEntry> = settings
        .predictors
        .iter()
        .map(|p| {
            let trained = match p.trained {
                Some(Variant::Sgn) => models.zero_shot.as_ref(),
                Some(Variant::Mlp3) => models.zero_shot_mlp3.as_ref(),
                Some(Variant::Prior) => models.zero_shot_prior.as_ref(),
                None => None,
            };
            match trained {
                Some(dir) => PredictorEntry {
                    name: p.entry.name.clone(),
                    pieces: vec![
                        Piece::Text(format!("{}:", p.entry.name)),
                        Piece::Input(dir.clone()),
                    ],
                    also_reads: Vec::new(),
                },
                None => p.entry.clone(),
            }
        })
        .collect();
    if let Some(dir) = models.in_domain.get(family) {
        list.push(PredictorEntry {
            name: IN_DOMAIN.to_owned(),
            pieces: vec![
                Piece::Text(format!("{IN_DOMAIN}=sgn:")),
                Piece::Input(dir.clone()),
            ],
            also_reads: Vec::new(),
        });
    }
    list
}

/// What a growth step decides.
#[derive(Debug, Clone, PartialEq)]
pub struct Grown {
    /// The tasks it adds: the next scenes' generation and extraction and the next
    /// growth step, or the set's training.
    pub tasks: Vec<Task>,
    /// What it says of the set.
    pub message: String,
}

/// One growth step ([`Task::Grow`]): `kept` counts the samples the recipe keeps of
/// sample files. Scales the count by the shortfall (10 % margin, at least one more
/// scene, at most `limit`); at the target or the limit, trains on what there is, with
/// at most the target's samples.
pub fn grow(
    g: &Growth,
    settings: &Settings,
    kept: impl Fn(&[PathBuf]) -> anyhow::Result<usize>,
) -> anyhow::Result<Grown> {
    let target = match &g.target {
        SampleTarget::Known(n) => *n,
        SampleTarget::KeptOf { files, cap } => {
            let n = kept(files)?;
            if *cap > 0 { n.min(*cap) } else { n }
        }
    };
    let have = kept(&g.files)?;
    let count = g.set.spec().map_or(0, |s| s.count);
    if have >= target || count >= g.limit {
        let mut training = g.training.clone();
        training.data = g.files.clone();
        training.max_samples = target;
        return Ok(Grown {
            tasks: vec![Task::Train(Box::new(training))],
            message: format!(
                "in-domain set {}: {count} scenes per regulation, {have} samples (target {target})",
                g.set.name
            ),
        });
    }
    let wanted = (f64::from(count) * target as f64 * 1.1 / have.max(1) as f64).ceil();
    let next = (wanted as u32).clamp(count + 1, g.limit);
    let mut set = g.set.clone();
    if let Some(spec) = set.spec_mut() {
        spec.count = next;
    }
    // Every scene of the grown set, in the set's order (the training data's order):
    // the queue already has the first `count` and does not add them again.
    let (mut tasks, dirs) = generation(&set, &settings.out, 0..next)?;
    let (extract, files) = extraction(&set.name, &dirs, settings);
    tasks.extend(extract);
    tasks.push(Task::Grow(Box::new(Growth {
        set,
        files,
        target: g.target.clone(),
        limit: g.limit,
        training: g.training.clone(),
    })));
    Ok(Grown {
        tasks,
        message: format!(
            "in-domain set {}: {have} of {target} samples with {count} scenes per regulation; growing to {next}",
            g.set.name
        ),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::queue::{Queue, State};
    use crate::task::Kind;

    fn suite(name: &str) -> Suite {
        let path = format!(
            "{}/../../scenarios/suites/{name}.toml",
            env!("CARGO_MANIFEST_DIR")
        );
        Suite::load(Path::new(&path)).expect("the suite")
    }

    fn predictor(name: &str, trained: Option<Variant>) -> Predictor {
        Predictor {
            entry: PredictorEntry {
                name: name.into(),
                pieces: vec![Piece::Text(name.into())],
                also_reads: vec![],
            },
            trained,
        }
    }

    fn settings() -> Settings {
        Settings {
            out: "/o".into(),
            end: 3600.0,
            predict_timeout: 10.0,
            predictors: vec![
                predictor("sgn", Some(Variant::Sgn)),
                predictor("mlp3", Some(Variant::Mlp3)),
                predictor("cv", None),
                predictor("prior", Some(Variant::Prior)),
            ],
            external: BTreeMap::new(),
            shipped_samples: Some(18_104),
            shard: None,
        }
    }

    /// The queue of a suite's plan with OUT in a temporary folder (its spec files
    /// written), after its first update.
    fn queue_of(s: &Suite) -> (tempfile::TempDir, Queue) {
        let dir = tempfile::tempdir().expect("tempdir");
        let settings = Settings {
            out: dir.path().to_path_buf(),
            ..settings()
        };
        let p = plan(s, &settings).expect("plan");
        for (file, text) in &p.files {
            std::fs::create_dir_all(file.parent().expect("a folder")).expect("mkdir");
            std::fs::write(file, text).expect("write");
        }
        let mut q = Queue::new(p.tasks);
        assert_eq!(q.update(), [0usize; 0], "nothing fails");
        (dir, q)
    }

    fn kinds(p: &Plan) -> BTreeMap<Kind, usize> {
        let mut k = BTreeMap::new();
        for t in &p.tasks {
            *k.entry(t.kind()).or_default() += 1;
        }
        k
    }

    #[test]
    fn the_ci_suite_generates_each_scene_once_and_runs_tests_and_references() {
        let p = plan(&suite("ci"), &settings()).expect("plan");
        // One train scene (yield), two test scenes (yield, stop); no training (shipped).
        assert_eq!(
            kinds(&p),
            BTreeMap::from([(Kind::Generate, 3), (Kind::Run, 2), (Kind::Reference, 1)])
        );
        assert_eq!(p.files.len(), 2, "a spec file per generated set");
        assert_eq!(p.models, Models::default());
        let runs: Vec<(&str, bool)> = p
            .runs
            .iter()
            .map(|r| (r.family.as_str(), r.reference))
            .collect();
        assert_eq!(
            runs,
            [
                ("t-intersection", false),
                ("t-intersection", false),
                ("roundabout", true)
            ]
        );
        // A test run reads its scene and the shipped models, named or not.
        let Some(Task::Run {
            predictors, scene, ..
        }) = p.tasks.iter().find(|t| t.kind() == Kind::Run)
        else {
            panic!("a run")
        };
        assert!(scene.starts_with("/o/scenes/t-intersection"));
        let names: Vec<&str> = predictors.iter().map(|e| e.name.as_str()).collect();
        assert_eq!(names, ["sgn", "mlp3", "cv", "prior"]);
        // Only the scenes' generation is ready: each run waits for its own scene.
        let (_dir, q) = queue_of(&suite("ci"));
        let ready: Vec<Kind> = q
            .ready_by_priority()
            .iter()
            .map(|&i| q.task(i).kind())
            .collect();
        assert_eq!(ready, [Kind::Generate; 3]);
    }

    /// The scenes of a suite's sets of `role`: regulations × count, summed.
    fn scenes_of(s: &Suite, role: Role) -> usize {
        s.sets
            .iter()
            .filter(|set| set.role == role)
            .filter_map(|set| set.spec())
            .map(|spec| spec.regulations.len() * spec.count as usize)
            .sum()
    }

    #[test]
    fn the_default_suite_grows_each_in_domain_set_and_its_runs_wait_for_that_model_only() {
        let s = settings();
        let default = suite("default");
        let p = plan(&default, &s).expect("plan");
        let k = kinds(&p);
        // Shipped zero-shot models: nothing trained on the train set, which is only
        // generated and run as the reference; each in-domain set extracted and grown.
        let (train, test, in_domain) = (
            scenes_of(&default, Role::Train),
            scenes_of(&default, Role::Test),
            scenes_of(&default, Role::InDomain),
        );
        assert_eq!((train, test), (12, 80), "the default suite's size");
        assert_eq!(k.get(&Kind::Train), None);
        assert_eq!(k[&Kind::Grow], 4);
        assert_eq!(k[&Kind::Run], test);
        assert_eq!(k[&Kind::Reference], train);
        assert_eq!(k[&Kind::Extract], in_domain);
        assert_eq!(k[&Kind::Generate], train + test + in_domain);
        assert_eq!(p.models.in_domain.len(), 4);
        // A cross run reads the cross in-domain model, promised by that set's growth.
        let cross_model = &p.models.in_domain["cross"];
        let run = p
            .tasks
            .iter()
            .find(|t| matches!(t, Task::Run { family, .. } if family == "cross"))
            .expect("a cross run");
        assert!(run.inputs().contains(cross_model));
        let grow = p
            .tasks
            .iter()
            .find(|t| t.output() == cross_model)
            .expect("the cross growth");
        assert_eq!(grow.kind(), Kind::Grow);
        // The order: what leads to a model first (growth's training is the longest
        // chain), so in-domain scenes are generated before test scenes.
        let (_dir, q) = queue_of(&default);
        let first = q.ready_by_priority()[0];
        let Task::Generate { set, .. } = q.task(first) else {
            panic!("a generation first")
        };
        assert!(set.ends_with("-train") && set != "roundabout-3to5", "{set}");
        // A test scene's generation does not wait for any model.
        let test_gen = q
            .tasks()
            .find(|(_, t, _)| matches!(t, Task::Generate { set, .. } if set == "cross"))
            .expect("a cross scene");
        assert_eq!(test_gen.2, &State::Ready);
    }

    #[test]
    fn training_on_the_train_sets_feeds_every_zero_shot_model_and_shards_split_runs() {
        let mut s = suite("default");
        s.training.zero_shot = ZeroShot::Train;
        let mut settings = settings();
        let p = plan(&s, &settings).expect("plan");
        assert_eq!(kinds(&p)[&Kind::Train], 3, "sgn, mlp3 and prior");
        let trained: Vec<&Training> = p
            .tasks
            .iter()
            .filter_map(|t| match t {
                Task::Train(t) => Some(&**t),
                _ => None,
            })
            .collect();
        for t in &trained {
            assert_eq!(t.data.len(), 12, "{}: every train scene's samples", t.name);
        }
        // A run's `sgn` is the trained model.
        let Some(Task::Run { predictors, .. }) = p.tasks.iter().find(|t| t.kind() == Kind::Run)
        else {
            panic!("a run")
        };
        assert_eq!(
            predictors[0].pieces,
            [
                Piece::Text("sgn:".into()),
                Piece::Input("/o/models/zero-shot".into())
            ]
        );
        // Growth's target is what the recipe keeps of the train sets.
        let Some(Task::Grow(g)) = p.tasks.iter().find(|t| t.kind() == Kind::Grow) else {
            panic!("a growth")
        };
        assert!(matches!(&g.target, SampleTarget::KeptOf { files, .. } if files.len() == 12));
        // Shards: the runs dealt round-robin, together the whole.
        let mut all = Vec::new();
        for k in 1..=3 {
            settings.shard = Some((k, 3));
            all.extend(plan(&s, &settings).expect("plan").runs);
        }
        assert_eq!(all.len(), p.runs.len());
    }

    #[test]
    fn growth_adds_the_next_scenes_until_the_target_then_the_training() {
        let s = settings();
        let p = plan(&suite("default"), &s).expect("plan");
        let Some(Task::Grow(g)) = p.tasks.iter().find(|t| t.kind() == Kind::Grow) else {
            panic!("a growth")
        };
        let count = g.set.spec().expect("generated").count;
        // 100 samples a file: far short of 18,104.
        let grown = grow(g, &s, |files| Ok(files.len() * 100)).expect("grow");
        let Some(Task::Grow(next)) = grown.tasks.last() else {
            panic!("growth again")
        };
        let next_count = next.set.spec().expect("generated").count;
        assert_eq!(next_count, g.limit, "clamped to the limit");
        assert!(next_count > count);
        assert_eq!(
            next.files.len(),
            g.files.len() / count as usize * next_count as usize
        );
        assert!(grown.message.contains("growing to"), "{}", grown.message);
        // At the limit it trains, on every file, with at most the target's samples.
        let done = grow(next, &s, |files| Ok(files.len() * 100)).expect("grow");
        let [Task::Train(t)] = done.tasks.as_slice() else {
            panic!("the training: {:?}", done.tasks)
        };
        assert_eq!(t.data, next.files);
        assert_eq!(t.max_samples, 18_104);
        assert_eq!(t.out, g.training.out);
    }
}
