//! Running a campaign: the queue's ready tasks are done here (growth), reused (from
//! OUT with `--resume`, or from the store), or started on the executor, longest chain
//! first, until every task has finished or failed — or a stop, a fatal failure or a
//! repeated one ends it early.
//!
//! Failures: a test scene's run that fails loses only its own result. A failure in
//! making training data or a model is fatal (a model trained on part of its data would
//! be silently weaker), and so is a scene that cannot be generated (unless resuming):
//! the campaign ends the running workers and fails naming it. When the first two runs
//! of a kind fail with the same error (a predictor that cannot answer, a bad `--end`),
//! the rest of that kind is not started, and the error is said once.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::executor::{Event, Executor, Job, POLL};
use crate::plan::{Settings, grow};
use crate::progress::Progress;
use crate::queue::{Id, Queue, State};
use crate::store::{Journal, Key, Store};
use crate::task::{Kind, Task};

/// A task that did not succeed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Failure {
    pub label: String,
    pub kind: Kind,
    pub reason: String,
}

/// How a campaign ended.
#[derive(Debug, Default)]
pub struct Outcome {
    /// What failed, by output path.
    pub failed: BTreeMap<PathBuf, Failure>,
    /// Stopped by a signal: the tasks not finished were not run.
    pub stopped: bool,
    /// Per kind: how many ran, came from the store, were resumed from OUT, failed.
    pub counts: BTreeMap<Kind, Counts>,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counts {
    pub ran: usize,
    pub cached: usize,
    pub resumed: usize,
    /// Resumable outputs made from other inputs than this invocation's (run again).
    pub stale: usize,
    pub failed: usize,
}

/// What a campaign needs besides its tasks and executor.
#[allow(missing_debug_implementations)] // closures
pub struct Campaign<'a> {
    pub settings: &'a Settings,
    pub store: &'a Store,
    pub journal: Journal,
    /// Reuse OUT's outputs whose journal entry matches.
    pub resume: bool,
    /// The samples the training recipe keeps of sample files (for growth).
    pub kept_samples: &'a dyn Fn(&[PathBuf]) -> anyhow::Result<usize>,
    /// Asked between events: whether a stop was requested.
    pub stop_requested: &'a dyn Fn() -> bool,
}

/// How many failures of a kind, all the same, stop the rest of it.
const FAIL_FAST_AFTER: usize = 2;

/// Runs `tasks` to the end. An `Err` is a fatal failure (said once, the running
/// workers ended) or a broken executor.
pub fn run(
    tasks: Vec<Task>,
    executor: &mut dyn Executor,
    c: &mut Campaign,
) -> anyhow::Result<Outcome> {
    let mut d = Driver {
        queue: Queue::new(tasks),
        progress: Progress::new(0),
        keys: BTreeMap::new(),
        running: 0,
        halt: None,
        fatal: None,
        first: BTreeMap::new(),
        blocked: BTreeMap::new(),
        outcome: Outcome::default(),
        resume: c.resume,
    };
    d.progress.set_total(d.queue.len());
    // The queue is looked at again only when a task ended or a stop came: progress
    // events are many, and the driver shares the cores with its workers.
    let mut dirty = true;
    loop {
        if (c.stop_requested)() && d.halt.is_none() {
            d.halt = Some(Halt::Stop);
            d.outcome.stopped = true;
            executor.end_all();
            dirty = true;
        }
        if dirty {
            dirty = d.settle(executor, c)?;
            d.end_if_fatal(executor);
            if dirty {
                continue;
            }
        }
        if d.running == 0 {
            break;
        }
        if let Some(event) = executor.next_event(POLL)? {
            dirty = matches!(event, Event::Ended { .. });
            d.on_event(event, c)?;
            d.end_if_fatal(executor);
        }
    }
    d.progress.finish();
    if let Some(message) = d.fatal {
        anyhow::bail!(message);
    }
    Ok(d.outcome)
}

/// Why nothing more starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Halt {
    Stop,
    Fatal,
}

struct Driver {
    queue: Queue,
    progress: Progress,
    /// The keys of ready tasks that must run (reuse was checked).
    keys: BTreeMap<Id, Key>,
    running: usize,
    halt: Option<Halt>,
    fatal: Option<String>,
    /// Per kind, the first failures' normalised reasons (`None`: a success).
    first: BTreeMap<Kind, Vec<Option<String>>>,
    /// Kinds whose remaining tasks are not started, with why.
    blocked: BTreeMap<Kind, String>,
    outcome: Outcome,
    resume: bool,
}

impl Driver {
    /// Marks what became ready, reuses or does in process what it can, and starts
    /// what fits on the executor. Whether anything finished (more may be ready).
    fn settle(&mut self, executor: &mut dyn Executor, c: &mut Campaign) -> anyhow::Result<bool> {
        let mut changed = false;
        for id in self.queue.update() {
            let reason = match self.queue.state(id) {
                State::Failed(r) => r.clone(),
                _ => continue,
            };
            self.record_failure(id, reason);
            changed = true;
        }
        if self.halt.is_some() || self.fatal.is_some() {
            return Ok(changed);
        }
        for id in self.queue.ready_by_priority() {
            if self.fatal.is_some() {
                break;
            }
            let kind = self.queue.task(id).kind();
            if let Some(why) = self.blocked.get(&kind).cloned() {
                self.record_failure(id, why);
                changed = true;
                continue;
            }
            if !self.keys.contains_key(&id) {
                match self.reuse_or_key(id, c) {
                    Ok(Reuse::Done) => {
                        self.progress.ended(id, &self.queue.task(id).label(), false);
                        changed = true;
                        continue;
                    }
                    Ok(Reuse::Run(key)) => {
                        self.keys.insert(id, key);
                    }
                    Err(e) => {
                        self.record_failure(id, format!("{e:#}"));
                        changed = true;
                        continue;
                    }
                }
            }
            if self.running < executor.slots() && self.halt.is_none() {
                self.start(id, executor)?;
            }
        }
        Ok(changed)
    }

    /// A ready task done in process, reused, or keyed to run.
    fn reuse_or_key(&mut self, id: Id, c: &mut Campaign) -> anyhow::Result<Reuse> {
        let task = self.queue.task(id).clone();
        let kind = task.kind();
        let Some(command) = task.command() else {
            let Task::Grow(g) = &task else {
                anyhow::bail!("{}: no worker command", task.label());
            };
            let grown = grow(g, c.settings, c.kept_samples)?;
            self.progress.say(&grown.message);
            self.queue.add(Some(id), grown.tasks);
            self.queue.finish(id);
            self.progress.set_total(self.queue.len());
            return Ok(Reuse::Done);
        };
        let key = c.store.key(kind, &command)?;
        let output = task.output();
        let counts = self.outcome.counts.entry(kind).or_default();
        if c.resume && output.exists() {
            if c.journal.is_done(output, &key) && task.marker().exists() {
                counts.resumed += 1;
                self.queue.finish(id);
                return Ok(Reuse::Done);
            }
            counts.stale += 1;
        }
        if c.store.fetch(kind, &key, &task.label(), output)? {
            counts.cached += 1;
            c.journal.record(output, &key)?;
            self.queue.finish(id);
            return Ok(Reuse::Done);
        }
        Ok(Reuse::Run(key))
    }

    fn start(&mut self, id: Id, executor: &mut dyn Executor) -> anyhow::Result<()> {
        let task = self.queue.task(id);
        let job = Job {
            label: task.label(),
            command: task.command().unwrap_or_default(),
            marker: task.marker(),
        };
        // A stale output (a killed run's half folder, an edited result) goes first:
        // what is there after the worker is what it made.
        remove(task.output())?;
        executor.start(id, &job)?;
        self.progress.started(id, &job.label);
        self.queue.set_running(id);
        self.running += 1;
        Ok(())
    }

    fn on_event(&mut self, event: Event, c: &mut Campaign) -> anyhow::Result<()> {
        match event {
            Event::Started { id, place } if !place.is_empty() => {
                let label = self.queue.task(id).label();
                self.progress.placed(id, &label, &place);
            }
            Event::Started { .. } => {}
            Event::Progress { id, seconds } => self.progress.advanced(id, seconds),
            Event::Note { id, text } => {
                let label = self.queue.task(id).label();
                self.progress.say(&format!("{label}: {text}"));
            }
            Event::Ended { id, result } => {
                self.running -= 1;
                match result {
                    Ok(()) => self.succeeded(id, c)?,
                    // Ended by the stop, not failed on its own: not run.
                    Err(_) if self.halt.is_some() => {
                        let _ = self.queue.fail(id, "ended: bench was stopped".into());
                        self.progress.ended(id, &self.queue.task(id).label(), true);
                    }
                    Err(reason) => self.failed_worker(id, reason),
                }
            }
        }
        Ok(())
    }

    fn succeeded(&mut self, id: Id, c: &mut Campaign) -> anyhow::Result<()> {
        let task = self.queue.task(id).clone();
        let kind = task.kind();
        if let Some(key) = self.keys.remove(&id) {
            c.store.store(kind, &key, task.output())?;
            c.journal.record(task.output(), &key)?;
        }
        self.outcome.counts.entry(kind).or_default().ran += 1;
        self.first.entry(kind).or_default().push(None);
        self.queue.finish(id);
        self.progress.ended(id, &task.label(), false);
        Ok(())
    }

    /// A worker failed on its own: said, then as any failure; the first ones of its
    /// kind may stop the rest of it.
    fn failed_worker(&mut self, id: Id, reason: String) {
        let task = self.queue.task(id).clone();
        self.progress
            .say(&format!("{} failed ({reason})", task.label()));
        let kind = task.kind();
        let first = self.first.entry(kind).or_default();
        if first.len() < FAIL_FAST_AFTER {
            first.push(Some(normalised(&reason, &task)));
        }
        if first.len() == FAIL_FAST_AFTER
            && first.iter().all(|f| f.is_some() && *f == first[0])
            && !self.blocked.contains_key(&kind)
        {
            let left = self
                .queue
                .tasks()
                .filter(|(_, t, s)| t.kind() == kind && matches!(s, State::Waiting | State::Ready))
                .count();
            if left > 0 {
                self.progress.say(&format!(
                    "error: the first {FAIL_FAST_AFTER} {}s failed with the same error, so the other {left} are not started: {reason}",
                    kind.noun()
                ));
            }
            self.blocked.insert(
                kind,
                format!(
                    "not run: the first {FAIL_FAST_AFTER} {}s failed with the same error ({reason})",
                    kind.noun()
                ),
            );
        }
        self.record_failure(id, reason);
    }

    /// After a fatal failure: nothing more starts, and the running workers are ended.
    fn end_if_fatal(&mut self, executor: &mut dyn Executor) {
        if self.fatal.is_some() && self.halt != Some(Halt::Fatal) {
            self.halt = Some(Halt::Fatal);
            executor.end_all();
        }
    }

    /// A task failed (on its own, or before it could start): what waits on it fails
    /// too, and a fatal failure is noted ([`Self::end_if_fatal`] acts on it).
    fn record_failure(&mut self, id: Id, reason: String) {
        let mut lost = vec![id];
        lost.extend(self.queue.fail(id, reason.clone()));
        let kinds: Vec<Kind> = lost.iter().map(|&i| self.queue.task(i).kind()).collect();
        if self.fatal.is_none() {
            self.fatal = fatal_message(self.queue.task(id), &kinds, self.resume);
        }
        for i in lost {
            let task = self.queue.task(i).clone();
            let why = match self.queue.state(i) {
                State::Failed(r) => r.clone(),
                _ => reason.clone(),
            };
            self.outcome.counts.entry(task.kind()).or_default().failed += 1;
            self.progress.ended(i, &task.label(), true);
            self.outcome.failed.insert(
                task.output().to_path_buf(),
                Failure {
                    label: task.label(),
                    kind: task.kind(),
                    reason: why,
                },
            );
        }
    }
}

/// Why a failure of `origin` ends the campaign, if it does (`lost`: the kinds of the
/// tasks that fail with it): the making of training data or a model, or a scene that
/// cannot be generated — unless resuming, where only a training scene's is.
fn fatal_message(origin: &Task, lost: &[Kind], resume: bool) -> Option<String> {
    let label = origin.label();
    let trains = |k: &Kind| matches!(k, Kind::Extract | Kind::Grow | Kind::Train);
    match origin {
        Task::Generate { set, .. } if !resume || lost.iter().any(trains) => Some(format!(
            "set {set}: scene generation failed for {label} (see the messages above)"
        )),
        Task::Extract { .. } => Some(format!(
            "extracting training samples failed for {label} (see the messages above); nothing was trained"
        )),
        Task::Grow(_) | Task::Train(_) => Some(format!(
            "training failed for {label} (see the messages above)"
        )),
        _ => None,
    }
}

/// A failure's reason with what names its task taken out and every number made `#`
/// (a predictor failing at t = 10.4 s in one scene fails at 12.7 s in another), to
/// compare failures of different scenes.
fn normalised(reason: &str, task: &Task) -> String {
    let mut r = reason.to_owned();
    for name in [
        task.output().display().to_string(),
        task.scene()
            .map(|s| s.display().to_string())
            .unwrap_or_default(),
        task.label(),
    ] {
        if !name.is_empty() {
            r = r.replace(&name, "…");
        }
    }
    let mut out = String::with_capacity(r.len());
    for c in r.chars() {
        if !c.is_ascii_digit() {
            out.push(c);
        } else if !out.ends_with('#') {
            out.push('#');
        }
    }
    out
}

enum Reuse {
    Done,
    Run(Key),
}

fn remove(path: &Path) -> anyhow::Result<()> {
    use anyhow::Context;
    if path.is_dir() {
        std::fs::remove_dir_all(path)
    } else if path.exists() {
        std::fs::remove_file(path)
    } else {
        return Ok(());
    }
    .with_context(|| format!("{}: cannot remove", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failures_of_two_scenes_compare_without_their_names_and_numbers() {
        let run = |scene: &str| Task::Reference {
            family: "t".into(),
            scene: format!("/o/scenes/t/{scene}").into(),
            out: format!("/o/runs/t/{scene}.json").into(),
            end: 1.0,
        };
        let (a, b) = (run("t-yield-s1-000"), run("t-yield-s1-001"));
        let why = |scene: &str, t: &str| {
            format!("exit status: 1: error: scene {scene}: predictor `x` at t = {t} s: boom")
        };
        assert_eq!(
            normalised(&why("t-yield-s1-000", "10.4"), &a),
            normalised(&why("t-yield-s1-001", "12.7"), &b)
        );
        assert_ne!(
            normalised(&why("t-yield-s1-000", "10.4"), &a),
            normalised("exit status: 1: error: another thing", &b)
        );
    }
}
