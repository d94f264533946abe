//! `bench --ray ADDRESS`: the plan's worker commands as Ray tasks.
//!
//! Ray's API is Python, so one Python driver process (`python -m diabench.ray_runner`,
//! python/diabench/ray_runner.py, from the project's venv) holds the connection for the
//! whole `bench` run: this side sends it each batch of [`ChildJob`]s as one JSON line —
//! every argument split into [`Piece`]s, so the runner knows which files and folders a
//! command reads (shipped to the task's node) and which it makes (shipped back) — and
//! reads its events back, one JSON line each, to drive the same progress bars as local
//! runs. The runner writes each finished output at its path; everything after that
//! (the cache, the report) is the same code as for local workers.

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader, Lines, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};
use std::sync::Mutex;

use anyhow::Context;
use indicatif::ProgressBar;
use serde::Deserialize;
use serde_json::json;

use crate::workers::{
    ChildJob, Failed, LogLines, Piece, failures, pieces, progress_bars, worker_error,
};

/// A connection to a Ray cluster, opened on first use and closed when dropped.
pub struct Cluster {
    address: String,
    /// CPUs of a `local` cluster.
    jobs: usize,
    session: Mutex<Option<Session>>,
}

/// The running Python driver.
struct Session {
    child: Child,
    stdin: Option<ChildStdin>,
    events: Lines<BufReader<ChildStdout>>,
    /// Collects its stderr (Ray's own log lines and its error messages) for errors.
    stderr: Option<std::thread::JoinHandle<String>>,
    cpus: usize,
    /// Tries a task whose process dies gets (the runner says).
    tries: usize,
}

/// One line the runner prints.
#[derive(Debug, Deserialize)]
#[serde(tag = "event", rename_all = "snake_case")]
enum Event {
    Ready {
        cpus: usize,
        nodes: usize,
        tries: usize,
    },
    Started {
        task: usize,
        node: String,
        #[serde(rename = "try")]
        attempt: usize,
        busy: usize,
    },
    Progress {
        task: usize,
        seconds: f64,
        busy: usize,
    },
    Retry {
        task: usize,
        why: String,
        busy: usize,
    },
    /// A failed task has `error` (the runner's own words) or the child's exit `status`
    /// and `stderr`.
    Ended {
        task: usize,
        ok: bool,
        error: Option<String>,
        status: Option<i32>,
        stderr: Option<String>,
        busy: usize,
    },
    Done,
}

impl Cluster {
    /// Connects now, so that a missing Ray or an unreachable cluster stops `bench`
    /// before it trains or runs anything.
    pub fn connect(address: &str, jobs: usize) -> anyhow::Result<Self> {
        let cluster = Self {
            address: address.to_owned(),
            jobs,
            session: Mutex::new(None),
        };
        cluster.with_session(|_| Ok(()))?;
        Ok(cluster)
    }

    fn with_session<T>(
        &self,
        f: impl FnOnce(&mut Session) -> anyhow::Result<T>,
    ) -> anyhow::Result<T> {
        let mut guard = self
            .session
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner());
        if guard.is_none() {
            *guard = Some(Session::start(&self.address, self.jobs)?);
        }
        let session = guard.as_mut().context("no Ray session")?;
        f(session)
    }

    /// Runs `todo` as Ray tasks; the labels of those that failed, in `todo` order (each
    /// reported with its message as it ended).
    pub fn run_tasks(
        &self,
        exe: &Path,
        todo: &[&ChildJob],
        what: &str,
    ) -> anyhow::Result<Vec<Failed>> {
        if todo.is_empty() {
            return Ok(Vec::new());
        }
        self.with_session(|session| session.run_batch(exe, todo, what))
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        let session = self
            .session
            .get_mut()
            .unwrap_or_else(|poisoned| poisoned.into_inner());
        if let Some(mut session) = session.take() {
            // End of input: the runner shuts Ray down (a `local` cluster stops).
            drop(session.stdin.take());
            let _ = session.child.wait();
        }
    }
}

impl Session {
    fn start(address: &str, jobs: usize) -> anyhow::Result<Self> {
        let install = sim_api::install::SumoInstall::locate()?;
        let python = install.python();
        let mut child = Command::new(&python)
            .args(["-m", "diabench.ray_runner", "--address", address, "--cpus"])
            .arg(jobs.max(1).to_string())
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .with_context(|| format!("cannot start {} for the Ray driver", python.display()))?;
        let stderr = child.stderr.take().map(|pipe| {
            std::thread::spawn(move || {
                let mut text = String::new();
                for line in BufReader::new(pipe).lines().map_while(Result::ok) {
                    text.push_str(&line);
                    text.push('\n');
                }
                text
            })
        });
        let stdout = child
            .stdout
            .take()
            .context("the Ray driver has no stdout")?;
        let mut session = Self {
            stdin: child.stdin.take(),
            child,
            events: BufReader::new(stdout).lines(),
            stderr,
            cpus: 0,
            tries: 0,
        };
        match session.next_event()? {
            Event::Ready { cpus, nodes, tries } => {
                eprintln!("Ray cluster at {address}: {nodes} node(s), {cpus} CPU(s)");
                session.cpus = cpus;
                session.tries = tries;
                Ok(session)
            }
            other => anyhow::bail!("the Ray driver began with {other:?}, not `ready`"),
        }
    }

    /// The next event; an error with the runner's own message when it ended instead.
    fn next_event(&mut self) -> anyhow::Result<Event> {
        match self.events.next() {
            Some(Ok(line)) => serde_json::from_str(&line)
                .with_context(|| format!("the Ray driver printed {line:?}, not an event")),
            Some(Err(e)) => Err(e).context("cannot read the Ray driver's output"),
            None => {
                let status = self.child.wait().ok();
                // Its stderr ends with it.
                let stderr = self
                    .stderr
                    .take()
                    .and_then(|collector| collector.join().ok())
                    .unwrap_or_default();
                anyhow::bail!(
                    "the Ray driver ended ({}): {}",
                    status.map_or("?".into(), |s| s.to_string()),
                    driver_error(&stderr)
                )
            }
        }
    }

    fn run_batch(
        &mut self,
        exe: &Path,
        todo: &[&ChildJob],
        what: &str,
    ) -> anyhow::Result<Vec<Failed>> {
        let batch = batch(exe, todo, what)?;
        let stdin = self
            .stdin
            .as_mut()
            .context("the Ray driver's input is closed")?;
        writeln!(stdin, "{batch}").context("cannot send the tasks to the Ray driver")?;
        stdin
            .flush()
            .context("cannot send the tasks to the Ray driver")?;
        let (bars, total, worker_style) = progress_bars(todo.len(), what)?;
        let mut log = LogLines::new(todo.len(), what);
        let cpus = self.cpus;
        let busy_message = |busy: usize| format!("· {busy}/{cpus} Ray workers busy");
        let mut lines: BTreeMap<usize, ProgressBar> = BTreeMap::new();
        let mut ended = vec![false; todo.len()];
        let mut failed = Vec::new();
        loop {
            match self.next_event()? {
                Event::Ready { .. } => {}
                Event::Started {
                    task,
                    node,
                    attempt,
                    busy,
                } => {
                    total.set_message(busy_message(busy));
                    if task >= todo.len() || ended[task] {
                        continue;
                    }
                    let line = lines.remove(&task).unwrap_or_else(|| {
                        let line = bars.insert_before(&total, ProgressBar::new_spinner());
                        line.set_style(worker_style.clone());
                        line
                    });
                    let tries = if attempt > 1 {
                        format!(", try {attempt} of {}", self.tries)
                    } else {
                        String::new()
                    };
                    line.set_message(format!("{} ({node}{tries})", todo[task].label));
                    lines.insert(task, line);
                }
                Event::Progress {
                    task,
                    seconds,
                    busy,
                } => {
                    total.set_message(busy_message(busy));
                    if let Some(line) = lines.get(&task) {
                        line.set_position(seconds as u64);
                    }
                }
                Event::Retry { task, why, busy } => {
                    total.set_message(busy_message(busy));
                    if let Some(job) = todo.get(task) {
                        bars.suspend(|| {
                            eprintln!(
                                "{}: {why}; retried (at most {} tries)",
                                job.label, self.tries
                            )
                        });
                    }
                }
                Event::Ended {
                    task,
                    ok,
                    error,
                    status,
                    stderr,
                    busy,
                } => {
                    total.set_message(busy_message(busy));
                    let Some(job) = todo.get(task) else { continue };
                    ended[task] = true;
                    if let Some(line) = lines.remove(&task) {
                        line.finish_and_clear();
                    }
                    let why = match (ok, error) {
                        (true, _) if job.output.exists() => None,
                        (true, _) => Some(format!("no {} after the task", job.output.display())),
                        // Worded as a local worker's failure is.
                        (false, _) if status.is_some() => Some(format!(
                            "exit status: {}: {}",
                            status.unwrap_or_default(),
                            worker_error(stderr.as_deref().unwrap_or_default())
                        )),
                        (false, e) => Some(e.unwrap_or_else(|| "failed".into())),
                    };
                    log.finished(why.is_some(), &job.label);
                    if let Some(why) = why {
                        bars.suspend(|| eprintln!("{} failed ({why})", job.label));
                        failed.push((task, why));
                    }
                    total.inc(1);
                }
                Event::Done => break,
            }
        }
        total.finish_and_clear();
        anyhow::ensure!(
            ended.iter().all(|&e| e),
            "the Ray driver finished a batch with tasks outstanding"
        );
        Ok(failures(todo, failed))
    }
}

/// The batch line ray_runner.py reads: the binary, every input path once, and each
/// task's arguments as pieces.
fn batch(exe: &Path, todo: &[&ChildJob], what: &str) -> anyhow::Result<serde_json::Value> {
    let mut inputs: Vec<PathBuf> = Vec::new();
    let mut index_of: BTreeMap<PathBuf, usize> = BTreeMap::new();
    let mut tasks = Vec::with_capacity(todo.len());
    for job in todo {
        let mut output = None;
        let args: Vec<Vec<serde_json::Value>> = pieces(&job.args)
            .into_iter()
            .map(|arg| {
                arg.into_iter()
                    .map(|piece| match piece {
                        Piece::Text(text) => json!({ "text": text }),
                        Piece::Input(path) => {
                            let k = *index_of.entry(path.clone()).or_insert_with(|| {
                                inputs.push(path);
                                inputs.len() - 1
                            });
                            json!({ "input": k })
                        }
                        Piece::Output(path) => {
                            output = Some(path.clone());
                            json!({ "output": path })
                        }
                    })
                    .collect()
            })
            .collect();
        let output =
            output.with_context(|| format!("{}: a worker command without --out", job.label))?;
        let marker = job.output.strip_prefix(&output).with_context(|| {
            format!(
                "{}: {} is not inside its --out {}",
                job.label,
                job.output.display(),
                output.display()
            )
        })?;
        tasks.push(json!({
            "label": job.label,
            "args": args,
            "output": output,
            "marker": marker,
        }));
    }
    Ok(json!({ "what": what, "binary": exe, "inputs": inputs, "tasks": tasks }))
}

/// The Ray driver's message: its `error:` lines, else its last line.
fn driver_error(stderr: &str) -> String {
    let errors: Vec<&str> = stderr
        .lines()
        .filter_map(|l| l.strip_prefix("error: "))
        .collect();
    if errors.is_empty() {
        stderr
            .lines()
            .rfind(|l| !l.trim().is_empty())
            .unwrap_or("no message")
            .to_owned()
    } else {
        errors.join("; ")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::ffi::OsString;

    #[test]
    fn a_batch_names_each_input_once_and_marks_the_output() {
        let dir = std::env::temp_dir().join(format!("diabench-ray-batch-{}", std::process::id()));
        let (scene, model) = (dir.join("scene"), dir.join("model"));
        std::fs::create_dir_all(&scene).expect("scene");
        std::fs::create_dir_all(&model).expect("model");
        let job = |name: &str| ChildJob {
            label: name.into(),
            args: vec![
                "bench-scene".into(),
                "--scenario".into(),
                scene.clone().into_os_string(),
                "--predictors".into(),
                OsString::from(format!("cv,x=sgn:{}", model.display())),
                "--out".into(),
                dir.join(name).into_os_string(),
            ],
            output: dir.join(name).join("config.json"),
            cached: None,
        };
        let (a, b) = (job("a"), job("b"));
        let line = batch(Path::new("/bin/diabench"), &[&a, &b], "scenes").expect("batch");
        std::fs::remove_dir_all(&dir).expect("clean");
        assert_eq!(line["inputs"], json!([scene, model]));
        let task = &line["tasks"][1];
        assert_eq!(task["marker"], "config.json");
        assert_eq!(task["args"][2], json!([{ "input": 0 }]));
        assert_eq!(
            task["args"][4],
            json!([{"text": "cv"}, {"text": ","}, {"text": "x"}, {"text": "="}, {"text": "sgn"}, {"text": ":"}, {"input": 1}])
        );
        assert_eq!(task["args"][6], json!([{ "output": dir.join("b") }]));
    }

    #[test]
    fn the_drivers_message_is_its_error_lines() {
        assert_eq!(
            driver_error("INFO x\nerror: cannot reach a Ray cluster at h:1: refused\n"),
            "cannot reach a Ray cluster at h:1: refused"
        );
        assert_eq!(driver_error("a\nTraceback\nKeyError: 1\n"), "KeyError: 1");
    }
}
