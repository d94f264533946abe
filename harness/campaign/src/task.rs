//! What a campaign does, as data: each [`Task`] names what it reads and what it makes,
//! and becomes one `diabench` worker command ([`Task::command`]) or a step done in this
//! process ([`Task::Grow`]). Nothing here is guessed from argument strings: the store's
//! key and what a Ray task ships both come from [`Piece`]s the task builds itself.

use std::path::{Path, PathBuf};

use scenario_gen::{SuiteSet, TrainingPlan};

/// One piece of a worker command's argument.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Piece {
    /// Plain text.
    Text(String),
    /// A file or folder the command reads: keyed by its content, shipped to a Ray node.
    Input(PathBuf),
    /// What the command makes (the value of `--out`): neither keyed nor shipped.
    Output(PathBuf),
}

/// A worker command: `diabench ARG…`, each argument made of [`Piece`]s.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Command {
    pub args: Vec<Vec<Piece>>,
    /// Read by the command although no argument names them (the shipped models a bare
    /// `sgn` loads): keyed by content, not shipped (every node has the checkout).
    pub also_reads: Vec<PathBuf>,
}

impl Command {
    fn new(subcommand: &str) -> Self {
        Self {
            args: vec![vec![Piece::Text(subcommand.to_owned())]],
            also_reads: Vec::new(),
        }
    }

    /// `--flag` then a plain value.
    fn text(mut self, flag: &str, value: impl ToString) -> Self {
        self.args.push(vec![Piece::Text(flag.to_owned())]);
        self.args.push(vec![Piece::Text(value.to_string())]);
        self
    }

    /// `--flag` then a path it reads.
    fn input(mut self, flag: &str, path: &Path) -> Self {
        self.args.push(vec![Piece::Text(flag.to_owned())]);
        self.args.push(vec![Piece::Input(path.to_path_buf())]);
        self
    }

    /// `--out PATH`.
    fn output(mut self, path: &Path) -> Self {
        self.args.push(vec![Piece::Text("--out".to_owned())]);
        self.args.push(vec![Piece::Output(path.to_path_buf())]);
        self
    }

    fn flag(mut self, flag: &str) -> Self {
        self.args.push(vec![Piece::Text(flag.to_owned())]);
        self
    }

    /// The command line on this machine.
    pub fn argv(&self) -> Vec<std::ffi::OsString> {
        self.args
            .iter()
            .map(|arg| {
                let mut s = std::ffi::OsString::new();
                for piece in arg {
                    match piece {
                        Piece::Text(t) => s.push(t),
                        Piece::Input(p) | Piece::Output(p) => s.push(p),
                    }
                }
                s
            })
            .collect()
    }

    /// Every path the command reads: named ones in order, then [`Self::also_reads`].
    pub fn inputs(&self) -> Vec<PathBuf> {
        let named = self.args.iter().flatten().filter_map(|p| match p {
            Piece::Input(path) => Some(path.clone()),
            _ => None,
        });
        named.chain(self.also_reads.iter().cloned()).collect()
    }

    /// The value of `--out`.
    pub fn output_path(&self) -> Option<&Path> {
        self.args.iter().flatten().find_map(|p| match p {
            Piece::Output(path) => Some(path.as_path()),
            _ => None,
        })
    }
}

/// One predictor of a scene run's list, as pieces of its entry (`LABEL=sgn:DIR`), and
/// the files it reads that the entry does not name (a shipped model).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PredictorEntry {
    pub name: String,
    pub pieces: Vec<Piece>,
    pub also_reads: Vec<PathBuf>,
}

/// The kind of a task, for the store (its folder), progress and fail-fast.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Kind {
    Generate,
    Extract,
    Grow,
    Train,
    Run,
    Reference,
}

impl Kind {
    /// As people read it in progress lines and messages.
    pub fn noun(self) -> &'static str {
        match self {
            Kind::Generate => "scene generation",
            Kind::Extract => "sample extraction",
            Kind::Grow => "in-domain growth",
            Kind::Train => "training",
            Kind::Run => "scene run",
            Kind::Reference => "reference run",
        }
    }

    /// The store's folder of this kind's artefacts (runs and reference runs share one,
    /// as they share a worker; growth is decided here and stores nothing).
    pub fn store_folder(self) -> Option<&'static str> {
        match self {
            Kind::Generate => Some("scenes"),
            Kind::Extract => Some("samples"),
            Kind::Train => Some("models"),
            Kind::Run | Kind::Reference => Some("runs"),
            Kind::Grow => None,
        }
    }
}

/// A model `bench` trains.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Variant {
    /// The SGN (`train --variant full`).
    Sgn,
    Mlp3,
    Prior,
}

impl Variant {
    pub fn train_arg(self) -> &'static str {
        match self {
            Variant::Sgn => "full",
            Variant::Mlp3 => "mlp3",
            Variant::Prior => "prior",
        }
    }

    /// The file whose presence says a model folder is finished.
    pub fn marker(self) -> &'static str {
        match self {
            Variant::Prior => "prior.json",
            Variant::Sgn | Variant::Mlp3 => "config.json",
        }
    }
}

/// How many samples the zero-shot SGN saw, which an in-domain set grows to match.
#[derive(Debug, Clone, PartialEq)]
pub enum SampleTarget {
    /// The shipped model's card says so.
    Known(usize),
    /// What the recipe keeps of these sample files (the train sets), at most `cap`
    /// (0: no cap).
    KeptOf { files: Vec<PathBuf>, cap: usize },
}

/// A step of the campaign.
#[derive(Debug, Clone, PartialEq)]
pub enum Task {
    /// One scene of a generated set (`diabench generate-scene`).
    Generate {
        set: String,
        spec_file: PathBuf,
        regulation: String,
        index: u32,
        out: PathBuf,
    },
    /// A training scene's samples (`diabench extract`).
    Extract {
        set: String,
        scene: PathBuf,
        out: PathBuf,
        end: f64,
    },
    /// Decides here whether an in-domain set holds as many samples as the zero-shot
    /// model saw: if not, adds the next scenes' generation and extraction and itself
    /// again; if so, adds the set's training. It promises the model folder.
    Grow(Box<Growth>),
    /// A model (`diabench train`).
    Train(Box<Training>),
    /// A test scene with every predictor in the loop (`diabench bench-scene`).
    Run {
        family: String,
        scene: PathBuf,
        out: PathBuf,
        end: f64,
        predictors: Vec<PredictorEntry>,
        predict_timeout: f64,
    },
    /// A train set's scene in the loop without predictors, for the domain-shift
    /// reference (`diabench bench-scene --reference`).
    Reference {
        family: String,
        scene: PathBuf,
        out: PathBuf,
        end: f64,
    },
}

/// [`Task::Train`].
#[derive(Debug, Clone, PartialEq)]
pub struct Training {
    /// Its folder name under OUT/models/.
    pub name: String,
    pub variant: Variant,
    pub data: Vec<PathBuf>,
    pub out: PathBuf,
    pub recipe: TrainingPlan,
    pub max_samples: usize,
}

/// [`Task::Grow`].
#[derive(Debug, Clone, PartialEq)]
pub struct Growth {
    /// The in-domain set with its current scene count.
    pub set: SuiteSet,
    /// Its sample files so far (one per scene).
    pub files: Vec<PathBuf>,
    pub target: SampleTarget,
    /// The most scenes per regulation it may grow to.
    pub limit: u32,
    /// The training it ends in, `data` filled in when it does.
    pub training: Training,
}

impl Task {
    pub fn kind(&self) -> Kind {
        match self {
            Task::Generate { .. } => Kind::Generate,
            Task::Extract { .. } => Kind::Extract,
            Task::Grow(_) => Kind::Grow,
            Task::Train(_) => Kind::Train,
            Task::Run { .. } => Kind::Run,
            Task::Reference { .. } => Kind::Reference,
        }
    }

    /// Its name in progress lines and failure lists: the scene's folder name, or the
    /// model's.
    pub fn label(&self) -> String {
        match self {
            Task::Generate { out, .. } => file_name(out),
            Task::Extract { scene, .. }
            | Task::Run { scene, .. }
            | Task::Reference { scene, .. } => file_name(scene),
            Task::Grow(g) => format!("{} (growth)", g.set.name),
            Task::Train(t) => t.name.clone(),
        }
    }

    /// What it makes: one path (a file or a folder), or for growth the model folder it
    /// promises (made by the training it adds).
    pub fn output(&self) -> &Path {
        match self {
            Task::Generate { out, .. }
            | Task::Extract { out, .. }
            | Task::Run { out, .. }
            | Task::Reference { out, .. } => out,
            Task::Grow(g) => &g.training.out,
            Task::Train(t) => &t.out,
        }
    }

    /// The file whose presence says it succeeded (its output, or a file inside it).
    pub fn marker(&self) -> PathBuf {
        match self {
            Task::Train(t) => t.out.join(t.variant.marker()),
            other => other.output().to_path_buf(),
        }
    }

    /// What it reads that other tasks make (or that exists already).
    pub fn inputs(&self) -> Vec<PathBuf> {
        match self {
            Task::Grow(g) => {
                let target = match &g.target {
                    SampleTarget::KeptOf { files, .. } => files.as_slice(),
                    SampleTarget::Known(_) => &[],
                };
                g.files.iter().chain(target).cloned().collect()
            }
            other => other.command().map(|c| c.inputs()).unwrap_or_default(),
        }
    }

    /// The worker command it becomes; `None` for a step done in this process.
    pub fn command(&self) -> Option<Command> {
        Some(match self {
            Task::Generate {
                spec_file,
                regulation,
                index,
                out,
                ..
            } => Command::new("generate-scene")
                .input("--spec", spec_file)
                .text("--regulation", regulation)
                .text("--index", index)
                .output(out),
            Task::Extract {
                scene, out, end, ..
            } => Command::new("extract")
                .input("--scenario", scene)
                .output(out)
                .text("--end", end),
            Task::Train(t) => {
                let mut c = Command::new("train");
                c.args.push(vec![Piece::Text("--data".into())]);
                c.args
                    .extend(t.data.iter().map(|f| vec![Piece::Input(f.clone())]));
                let r = &t.recipe;
                let c = c
                    .output(&t.out)
                    .text("--variant", t.variant.train_arg())
                    .text("--epochs", r.epochs)
                    .text("--stride", r.stride)
                    .text("--patience", r.patience)
                    .text("--seed", r.seed)
                    .text("--max-samples", t.max_samples);
                if r.interactive_only {
                    c.flag("--interactive-only")
                } else {
                    c
                }
            }
            Task::Run {
                family,
                scene,
                out,
                end,
                predictors,
                predict_timeout,
            } => {
                let mut c = Command::new("bench-scene")
                    .input("--scenario", scene)
                    .text("--family", family)
                    .output(out)
                    .text("--end", end);
                c.args.push(vec![Piece::Text("--predictors".into())]);
                c.args.push(predictor_list(predictors));
                c.also_reads = predictors
                    .iter()
                    .flat_map(|p| p.also_reads.iter().cloned())
                    .collect();
                c.text("--predict-timeout", predict_timeout)
            }
            Task::Reference {
                family,
                scene,
                out,
                end,
            } => Command::new("bench-scene")
                .input("--scenario", scene)
                .text("--family", family)
                .output(out)
                .text("--end", end)
                .flag("--reference"),
            Task::Grow(_) => return None,
        })
    }

    /// The scene folder it runs, for the expected work of scene runs.
    pub fn scene(&self) -> Option<&Path> {
        match self {
            Task::Extract { scene, .. }
            | Task::Run { scene, .. }
            | Task::Reference { scene, .. } => Some(scene),
            _ => None,
        }
    }
}

/// A predictor list argument: the entries' pieces joined by `,`.
fn predictor_list(predictors: &[PredictorEntry]) -> Vec<Piece> {
    let mut arg = Vec::new();
    for (i, p) in predictors.iter().enumerate() {
        if i > 0 {
            arg.push(Piece::Text(",".into()));
        }
        arg.extend(p.pieces.iter().cloned());
    }
    arg
}

/// A path's last part (`?` when it has none).
pub fn file_name(p: &Path) -> String {
    p.file_name()
        .and_then(|n| n.to_str())
        .unwrap_or("?")
        .to_owned()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_run_names_what_it_reads_in_its_predictor_list_and_its_shipped_models_apart() {
        let task = Task::Run {
            family: "cross".into(),
            scene: "/o/scenes/cross/s1".into(),
            out: "/o/runs/cross/s1.json".into(),
            end: 60.0,
            predictors: vec![
                PredictorEntry {
                    name: "sgn".into(),
                    pieces: vec![
                        Piece::Text("sgn:".into()),
                        Piece::Input("/o/models/z".into()),
                    ],
                    also_reads: vec![],
                },
                PredictorEntry {
                    name: "mlp3".into(),
                    pieces: vec![Piece::Text("mlp3".into())],
                    also_reads: vec!["/repo/models/mlp3-roundabout".into()],
                },
            ],
            predict_timeout: 10.0,
        };
        let c = task.command().expect("a worker");
        let argv: Vec<String> = c
            .argv()
            .iter()
            .map(|a| a.to_string_lossy().into_owned())
            .collect();
        assert_eq!(
            argv.join(" "),
            "bench-scene --scenario /o/scenes/cross/s1 --family cross --out /o/runs/cross/s1.json --end 60 --predictors sgn:/o/models/z,mlp3 --predict-timeout 10"
        );
        assert_eq!(
            task.inputs(),
            [
                PathBuf::from("/o/scenes/cross/s1"),
                "/o/models/z".into(),
                "/repo/models/mlp3-roundabout".into()
            ]
        );
        assert_eq!(c.output_path(), Some(Path::new("/o/runs/cross/s1.json")));
        assert_eq!(task.label(), "s1");
    }
}
