//! The dependency queue (cargo's job queue is the model): tasks wait until every input
//! they read exists — made by a task that finished, or there before the campaign — and
//! the ready ones start longest critical path first. There are no phases: a test scene
//! is generated while models train, and what needs no model never waits for one.
//!
//! Dependencies are by path. Each planned output has one producer; a task that adds
//! tasks (growth) may hand its promised output on to one of them, and the output
//! exists only when the last producer finishes. A failed task fails what waits on it.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use crate::task::{Kind, Task};

/// A task's place in the queue.
pub type Id = usize;

/// Where a task stands.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum State {
    /// Some input is not made yet.
    Waiting,
    /// Every input exists: it may start.
    Ready,
    Running,
    Done,
    Failed(String),
}

#[derive(Debug)]
struct Node {
    task: Task,
    inputs: Vec<PathBuf>,
    state: State,
    /// Seconds this task is expected to take alone ([`expected_seconds`]).
    own: f64,
}

/// The tasks of a campaign and their dependencies.
#[derive(Debug, Default)]
pub struct Queue {
    nodes: Vec<Node>,
    /// Each planned output's current producer.
    producer: BTreeMap<PathBuf, Id>,
    /// Outputs whose producer finished.
    made: BTreeSet<PathBuf>,
}

impl Queue {
    pub fn new(tasks: impl IntoIterator<Item = Task>) -> Self {
        let mut q = Self::default();
        q.add(None, tasks);
        q
    }

    /// Adds tasks (by `parent` when a task adds them as it finishes); a task whose
    /// output another task already makes is the same task and is not added twice —
    /// unless that other task is `parent`, which hands its promise on. Returns the ids
    /// added.
    pub fn add(&mut self, parent: Option<Id>, tasks: impl IntoIterator<Item = Task>) -> Vec<Id> {
        let mut added = Vec::new();
        for task in tasks {
            let output = task.output().to_path_buf();
            if let Some(&other) = self.producer.get(&output)
                && Some(other) != parent
            {
                continue;
            }
            let id = self.nodes.len();
            self.producer.insert(output, id);
            self.nodes.push(Node {
                own: expected_seconds(&task),
                inputs: task.inputs(),
                task,
                state: State::Waiting,
            });
            added.push(id);
        }
        added
    }

    pub fn task(&self, id: Id) -> &Task {
        &self.nodes[id].task
    }

    pub fn state(&self, id: Id) -> &State {
        &self.nodes[id].state
    }

    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// Every task with its state, in the order added.
    pub fn tasks(&self) -> impl Iterator<Item = (Id, &Task, &State)> {
        self.nodes
            .iter()
            .enumerate()
            .map(|(i, n)| (i, &n.task, &n.state))
    }

    pub fn set_running(&mut self, id: Id) {
        self.nodes[id].state = State::Running;
    }

    /// `id` finished and made its output — unless it handed its promise to a task it
    /// added.
    pub fn finish(&mut self, id: Id) {
        self.nodes[id].state = State::Done;
        let output = self.nodes[id].task.output().to_path_buf();
        if self.producer.get(&output) == Some(&id) {
            // A scene just generated: the runs of it can now be estimated from its
            // scenario.json (added before it existed, they counted the default).
            for node in &mut self.nodes {
                if node.task.scene() == Some(output.as_path()) {
                    node.own = expected_seconds(&node.task);
                }
            }
            self.made.insert(output);
        }
    }

    /// `id` failed: so does every task waiting on what it makes, transitively (each
    /// naming the task it waited on). Returns the ids failed this way.
    pub fn fail(&mut self, id: Id, reason: String) -> Vec<Id> {
        self.nodes[id].state = State::Failed(reason);
        let mut failed = Vec::new();
        let mut lost: Vec<(PathBuf, String)> = vec![(
            self.nodes[id].task.output().to_path_buf(),
            self.nodes[id].task.label(),
        )];
        while let Some((output, label)) = lost.pop() {
            let kind = self.nodes_kind_noun(&output);
            for (i, node) in self.nodes.iter_mut().enumerate() {
                if matches!(node.state, State::Waiting | State::Ready)
                    && node.inputs.contains(&output)
                {
                    node.state = State::Failed(format!("not run: {kind} of {label} failed"));
                    lost.push((node.task.output().to_path_buf(), node.task.label()));
                    failed.push(i);
                }
            }
        }
        failed
    }

    fn nodes_kind_noun(&self, output: &Path) -> &'static str {
        self.producer
            .get(output)
            .map_or("the task", |&p| self.nodes[p].task.kind().noun())
    }

    /// Marks waiting tasks whose inputs all exist as ready; a task reading a path that
    /// no task makes and that is not on disk fails naming it. Returns the newly failed.
    pub fn update(&mut self) -> Vec<Id> {
        let mut failed = Vec::new();
        for i in 0..self.nodes.len() {
            if self.nodes[i].state != State::Waiting {
                continue;
            }
            let mut ready = true;
            let mut missing = None;
            for input in &self.nodes[i].inputs {
                match self.producer.get(input) {
                    Some(_) if self.made.contains(input) => {}
                    Some(_) => ready = false,
                    None if input.exists() => {}
                    None => missing = Some(input.clone()),
                }
            }
            if let Some(path) = missing {
                self.nodes[i].state = State::Failed(format!("{}: not found", path.display()));
                failed.push(i);
            } else if ready {
                self.nodes[i].state = State::Ready;
            }
        }
        failed
    }

    /// The ready tasks, longest critical path first (the expected seconds of the task
    /// and of the longest chain of tasks waiting on it), ties in the order added.
    pub fn ready_by_priority(&self) -> Vec<Id> {
        let priority = self.critical_paths();
        let mut ready: Vec<Id> = (0..self.nodes.len())
            .filter(|&i| self.nodes[i].state == State::Ready)
            .collect();
        ready.sort_by(|&a, &b| priority[b].total_cmp(&priority[a]).then(a.cmp(&b)));
        ready
    }

    /// Per task, its expected seconds plus the longest chain of unfinished tasks that
    /// read what it makes.
    pub fn critical_paths(&self) -> Vec<f64> {
        // Readers of each task's output.
        let mut readers: Vec<Vec<Id>> = vec![Vec::new(); self.nodes.len()];
        for (i, node) in self.nodes.iter().enumerate() {
            for input in &node.inputs {
                if let Some(&p) = self.producer.get(input)
                    && p != i
                {
                    readers[p].push(i);
                }
            }
        }
        let mut memo: Vec<Option<f64>> = vec![None; self.nodes.len()];
        (0..self.nodes.len())
            .map(|i| self.path_from(i, &readers, &mut memo))
            .collect()
    }

    fn path_from(&self, i: Id, readers: &[Vec<Id>], memo: &mut [Option<f64>]) -> f64 {
        if let Some(v) = memo[i] {
            return v;
        }
        // Dependencies form no cycle (a task reads only what others make), but a
        // malformed plan must not recurse forever: mark before descending.
        memo[i] = Some(self.nodes[i].own);
        let longest = readers[i]
            .iter()
            .map(|&r| self.path_from(r, readers, memo))
            .fold(0.0, f64::max);
        let v = self.nodes[i].own + longest;
        memo[i] = Some(v);
        v
    }

    /// The count of tasks in each state: (done, failed, running, left).
    pub fn counts(&self) -> (usize, usize, usize, usize) {
        let mut c = (0, 0, 0, 0);
        for n in &self.nodes {
            match n.state {
                State::Done => c.0 += 1,
                State::Failed(_) => c.1 += 1,
                State::Running => c.2 += 1,
                State::Waiting | State::Ready => c.3 += 1,
            }
        }
        c
    }

    /// Whether any task of `kind` has finished.
    pub fn any_done(&self, kind: Kind) -> bool {
        self.nodes
            .iter()
            .any(|n| n.state == State::Done && n.task.kind() == kind)
    }
}

/// Rough seconds a task takes on this machine kind, to start the longest chains first
/// (measured on the default suite, 2-core EPYC: training the zero-shot SGN takes minutes,
/// a scene seconds). A run's estimate grows with its scene's vehicles times conflict
/// junctions, known once the scene is generated; the order changes no result.
pub fn expected_seconds(task: &Task) -> f64 {
    match task {
        Task::Generate { .. } => 1.0,
        Task::Extract { .. } => 8.0,
        Task::Grow(g) => training_seconds(&g.training),
        Task::Train(t) => training_seconds(t),
        Task::Run { scene, .. } => scene_seconds(scene),
        Task::Reference { scene, .. } => scene_seconds(scene) / 2.0,
    }
}

fn training_seconds(t: &crate::task::Training) -> f64 {
    use crate::task::Variant;
    match t.variant {
        Variant::Sgn => 150.0,
        Variant::Mlp3 => 40.0,
        Variant::Prior => 2.0,
    }
}

/// A scene run's expected seconds from its generator's scenario.json: vehicles times
/// (conflict junctions + 1) correlates 0.58 with the runs' wall time on the default
/// suite; about 2,000 of those a second. A scene not generated yet counts 10 s; one
/// without a scenario.json (an external scene) 60 s.
pub fn scene_seconds(scene: &Path) -> f64 {
    #[derive(serde::Deserialize)]
    struct Demand {
        vehicles: u64,
    }
    #[derive(serde::Deserialize)]
    struct Scenario {
        demand: Demand,
        conflict_junctions: Vec<serde::de::IgnoredAny>,
    }
    if !scene.exists() {
        return 10.0;
    }
    std::fs::read_to_string(scene.join("scenario.json"))
        .ok()
        .and_then(|text| serde_json::from_str::<Scenario>(&text).ok())
        .map_or(60.0, |s| {
            (s.demand.vehicles as f64) * (s.conflict_junctions.len() as f64 + 1.0) / 2000.0
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn generate_with(spec_file: &Path, out: &str) -> Task {
        Task::Generate {
            set: "s".into(),
            spec_file: spec_file.to_path_buf(),
            regulation: "priority".into(),
            index: 0,
            out: out.into(),
        }
    }

    fn reference(scene: &str, out: &str) -> Task {
        Task::Reference {
            family: "s".into(),
            scene: scene.into(),
            out: out.into(),
            end: 1.0,
        }
    }

    #[test]
    fn a_task_waits_for_what_it_reads_and_a_failure_fails_its_readers() {
        let dir = tempfile::tempdir().expect("tempdir");
        let spec = dir.path().join("spec.json");
        std::fs::write(&spec, "{}").expect("write");
        let gen_a = generate_with(&spec, "/o/a");
        let gen_b = generate_with(&spec, "/o/b");
        let mut q = Queue::new([
            reference("/o/a", "/o/ra.json"),
            gen_a.clone(),
            gen_b,
            reference("/o/b", "/o/rb.json"),
            gen_a, // the same scene again: one task
        ]);
        assert_eq!(q.len(), 4);
        assert!(q.update().is_empty());
        assert_eq!(q.state(0), &State::Waiting, "its scene is not made");
        assert_eq!(q.ready_by_priority(), [1, 2]);
        q.finish(1);
        q.update();
        assert_eq!(q.state(0), &State::Ready);
        let failed = q.fail(2, "boom".into());
        assert_eq!(failed, [3]);
        assert_eq!(
            q.state(3),
            &State::Failed("not run: scene generation of b failed".into())
        );
        assert_eq!(q.counts(), (1, 2, 0, 1));
    }

    #[test]
    fn a_runs_estimate_comes_from_its_scene_once_generated() {
        let dir = tempfile::tempdir().expect("tempdir");
        let spec = dir.path().join("spec.json");
        std::fs::write(&spec, "{}").expect("write");
        let scene = dir.path().join("scene");
        let scene_s = scene.to_string_lossy().into_owned();
        let mut q = Queue::new([
            generate_with(&spec, &scene_s),
            Task::Run {
                family: "s".into(),
                scene: scene.clone(),
                out: dir.path().join("r.json"),
                end: 1.0,
                predictors: vec![],
                predict_timeout: 1.0,
            },
        ]);
        assert_eq!(
            q.critical_paths()[1],
            10.0,
            "not generated yet: the default"
        );
        std::fs::create_dir_all(&scene).expect("mkdir");
        let scenario = r#"{"demand": {"vehicles": 4000}, "conflict_junctions": [1, 2, 3]}"#;
        std::fs::write(scene.join("scenario.json"), scenario).expect("write");
        q.finish(0);
        // 4,000 vehicles × (3 junctions + 1) / 2,000 a second.
        assert_eq!(q.critical_paths()[1], 8.0);
    }

    #[test]
    fn an_input_nobody_makes_must_exist() {
        let mut q = Queue::new([reference("/nonexistent/scene", "/o/r.json")]);
        assert_eq!(q.update(), [0]);
        assert_eq!(
            q.state(0),
            &State::Failed("/nonexistent/scene: not found".into())
        );
    }

    #[test]
    fn a_task_that_adds_tasks_hands_its_promise_on_and_the_longest_chain_starts_first() {
        use crate::task::{Growth, SampleTarget, Training, Variant};
        let training = Training {
            name: "m".into(),
            variant: Variant::Sgn,
            data: vec![],
            out: "/o/models/m".into(),
            recipe: scenario_gen::TrainingPlan::default(),
            max_samples: 0,
        };
        let set: scenario_gen::SuiteSet = toml_set();
        let grow = Task::Grow(Box::new(Growth {
            set,
            files: vec![],
            target: SampleTarget::Known(10),
            limit: 4,
            training: training.clone(),
        }));
        let run_needing_model = Task::Run {
            family: "x".into(),
            scene: "/o/x".into(),
            out: "/o/rx.json".into(),
            end: 1.0,
            predictors: vec![crate::task::PredictorEntry {
                name: "sgn-in-domain".into(),
                pieces: vec![
                    crate::task::Piece::Text("sgn-in-domain=sgn:".into()),
                    crate::task::Piece::Input("/o/models/m".into()),
                ],
                also_reads: vec![],
            }],
            predict_timeout: 1.0,
        };
        let dir = tempfile::tempdir().expect("tempdir");
        let spec = dir.path().join("spec.json");
        std::fs::write(&spec, "{}").expect("write");
        let mut q = Queue::new([
            generate_with(&spec, "/o/y"),
            grow,
            generate_with(&spec, "/o/x"),
            run_needing_model,
        ]);
        assert!(q.update().is_empty());
        // The model's chain (growth, training, then the run) is the longest.
        assert_eq!(q.ready_by_priority(), [1, 2, 0]);
        q.set_running(1);
        let added = q.add(Some(1), [Task::Train(Box::new(training))]);
        assert_eq!(added, [4]);
        q.finish(1);
        q.finish(2);
        q.update();
        assert_eq!(q.state(3), &State::Waiting, "the model is not trained yet");
        assert_eq!(q.state(4), &State::Ready);
        q.finish(4);
        q.update();
        assert_eq!(q.state(3), &State::Ready);
    }

    fn toml_set() -> scenario_gen::SuiteSet {
        let suite = scenario_gen::Suite::load(Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../scenarios/suites/default.toml"
        )))
        .expect("the default suite");
        let set = suite
            .sets
            .iter()
            .find(|s| s.role == scenario_gen::Role::InDomain);
        set.expect("an in-domain set").clone()
    }
}
