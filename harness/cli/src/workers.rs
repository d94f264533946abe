//! `bench`'s worker processes: each step of its plan (extract a scene, train a model,
//! run a test scene) is one `diabench` child command. They run here, at most `--jobs` at
//! a time ([`run_local`]), or as tasks on a Ray cluster (`--ray`, [`crate::ray`]); either
//! way finished artefacts land at the same paths, and the content-addressed cache is
//! consulted first ([`run_children`]).

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

use anyhow::Context;
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};

use crate::cache::{Cache, Kind as Artefact};
use crate::scene_loop::{PROGRESS_ENV, PROGRESS_PREFIX};

/// Where the children run.
pub enum Executor {
    /// Child processes on this machine, at most `jobs` at once; one running longer
    /// than `task_timeout` seconds is ended and fails.
    Local { jobs: usize, task_timeout: f64 },
    /// Ray tasks on a cluster (connected when `bench` starts).
    Ray(crate::ray::Cluster),
}

/// The separators inside one argument that can stand between paths (a predictor list
/// names model folders: `a=sgn:DIR,cv`).
const SEPARATORS: [char; 3] = [',', '=', ':'];

/// One piece of a worker command's argument: plain text (separators included), or a
/// path it reads (a token naming an existing file or folder), or its output (the value
/// of `--out`). The cache hashes what a command reads by content; a Ray task ships it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Piece {
    Text(String),
    Input(PathBuf),
    Output(PathBuf),
}

/// A worker command's arguments, each split into [`Piece`]s.
pub fn pieces(args: &[OsString]) -> Vec<Vec<Piece>> {
    let mut out = Vec::with_capacity(args.len());
    let mut next_is_output = false;
    for arg in args {
        let text = arg.to_string_lossy();
        if std::mem::take(&mut next_is_output) {
            out.push(vec![Piece::Output(PathBuf::from(arg))]);
            continue;
        }
        next_is_output = text == "--out";
        let mut parts = Vec::new();
        let mut rest: &str = &text;
        loop {
            let (token, sep) = match rest.find(SEPARATORS) {
                Some(i) => (&rest[..i], Some(&rest[i..i + 1])),
                None => (rest, None),
            };
            if !token.is_empty() && Path::new(token).exists() {
                parts.push(Piece::Input(PathBuf::from(token)));
            } else if !token.is_empty() {
                parts.push(Piece::Text(token.to_owned()));
            }
            let Some(sep) = sep else { break };
            parts.push(Piece::Text(sep.to_owned()));
            rest = &rest[token.len() + 1..];
        }
        out.push(parts);
    }
    out
}

/// One `diabench` child process and the file it leaves when it succeeds.
pub struct ChildJob {
    pub label: String,
    pub args: Vec<OsString>,
    /// The file whose presence says it succeeded (its `--out`, or a file inside it).
    pub output: PathBuf,
    /// The artefact the cache keeps of it (a file or a folder), and its kind.
    pub cached: Option<(Artefact, PathBuf)>,
}

/// A failed worker's own message: from its last `error:` line to the end (SUMO's
/// errors span lines, and the first names the file), else its last line.
pub fn worker_error(stderr: &str) -> String {
    let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    let from = lines
        .iter()
        .rposition(|l| l.starts_with("error:"))
        .unwrap_or(lines.len().saturating_sub(1));
    lines[from..]
        .iter()
        .map(|l| l.trim())
        .collect::<Vec<_>>()
        .join(" ")
}

/// A worker that failed, and why (its exit status and error, whole).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Failed {
    pub label: String,
    pub reason: String,
}

/// Whether `failed` lists the worker labelled `label`.
pub fn has_failed(failed: &[Failed], label: &str) -> bool {
    failed.iter().any(|f| f.label == label)
}

/// The failed workers' labels, comma-separated (for messages).
pub fn failed_labels(failed: &[Failed]) -> String {
    failed
        .iter()
        .map(|f| f.label.as_str())
        .collect::<Vec<_>>()
        .join(", ")
}

/// What a worker left when it ended: its exit status and its stderr (progress lines
/// taken out).
type Ended = std::io::Result<(std::process::ExitStatus, String)>;

/// Runs children with `executor`, after copying from the cache what it holds (and then
/// storing what they made). Returns those that failed (exit status, signal, or no
/// output file; each was reported with a message), with why, in `all` order.
pub fn run_children(
    exe: &Path,
    all: &[ChildJob],
    executor: &Executor,
    what: &str,
    cache: &Cache,
) -> anyhow::Result<Vec<Failed>> {
    // What the cache holds is copied, not run; the rest is run and then stored.
    let mut keys = Vec::new();
    let mut todo: Vec<&ChildJob> = Vec::new();
    for job in all {
        let Some((kind, artefact)) = job.cached.as_ref().filter(|_| cache.enabled()) else {
            todo.push(job);
            keys.push(None);
            continue;
        };
        let key = cache.key_of_command(*kind, &job.args)?;
        if !cache.fetch(*kind, &key, &job.label, artefact)? {
            todo.push(job);
            keys.push(Some((*kind, key, artefact.clone())));
        }
    }
    if all.len() > todo.len() {
        eprintln!(
            "{} of {} {what} from the cache",
            all.len() - todo.len(),
            all.len()
        );
    }
    let failed = match executor {
        Executor::Local { jobs, task_timeout } => {
            run_local(exe, &todo, (*jobs, *task_timeout), what)?
        }
        Executor::Ray(cluster) => cluster.run_tasks(exe, &todo, what)?,
    };
    // What finished is kept (and cached) even when the run is being stopped.
    for (job, key) in todo.iter().zip(keys) {
        if let Some((kind, key, artefact)) = key
            && !has_failed(&failed, &job.label)
            && job.output.exists()
        {
            cache.store(kind, &key, &artefact)?;
        }
    }
    if crate::stop::requested() {
        return Err(crate::stop::Stopped.into());
    }
    Ok(failed)
}

/// [`run_children`] without the cache, on this machine: at most `jobs` at a time,
/// starting the next as soon as any one ends; one progress bar over them all and a line
/// per running worker. On a stop request ([`crate::stop`]) it starts no more and kills
/// the running workers, then returns what ended (the killed ones as failed).
fn run_local(
    exe: &Path,
    todo: &[&ChildJob],
    (jobs, task_timeout): (usize, f64),
    what: &str,
) -> anyhow::Result<Vec<Failed>> {
    if todo.is_empty() {
        return Ok(Vec::new());
    }
    let (bars, total, worker_style) = progress_bars(todo.len(), what)?;
    let mut log = LogLines::new(todo.len(), what);
    let (ended_tx, ended_rx) = std::sync::mpsc::channel::<(usize, Ended)>();
    let (mut next, mut running) = (0, 0);
    let mut failed = Vec::new();
    // The running workers, to end them on a stop request.
    let mut children: std::collections::BTreeMap<usize, std::sync::Arc<std::sync::Mutex<Child>>> =
        std::collections::BTreeMap::new();
    let mut stopping = false;
    // When each running worker started, and those ended for running too long.
    let mut started: std::collections::BTreeMap<usize, std::time::Instant> =
        std::collections::BTreeMap::new();
    let mut timed_out = std::collections::BTreeSet::new();
    loop {
        while running < jobs.max(1) && next < todo.len() && !crate::stop::requested() {
            let job = &todo[next];
            if let Some(parent) = job.output.parent() {
                std::fs::create_dir_all(parent)
                    .with_context(|| format!("{}: cannot create", parent.display()))?;
            }
            let mut child = Command::new(exe)
                .args(&job.args)
                .env(PROGRESS_ENV, "1")
                .stdout(Stdio::null())
                .stderr(Stdio::piped())
                .spawn()
                .context("cannot start a worker")?;
            let stderr = child.stderr.take();
            let child = std::sync::Arc::new(std::sync::Mutex::new(child));
            children.insert(next, std::sync::Arc::clone(&child));
            started.insert(next, std::time::Instant::now());
            let line = bars.insert_before(&total, ProgressBar::new_spinner());
            line.set_style(worker_style.clone());
            line.set_message(job.label.clone());
            let ended_tx = ended_tx.clone();
            let index = next;
            std::thread::spawn(move || {
                let ended = watch_worker(stderr, &child, &line);
                line.finish_and_clear();
                let _ = ended_tx.send((index, ended));
            });
            next += 1;
            running += 1;
        }
        if running == 0 {
            break;
        }
        // Checked every round, however often workers end: a stop request, and workers
        // past the task timeout.
        if crate::stop::requested() && !stopping {
            stopping = true;
            end_all(&children);
        }
        for (index, since) in &started {
            if since.elapsed().as_secs_f64() > task_timeout
                && timed_out.insert(*index)
                && let Some(Ok(mut child)) = children.get(index).map(|c| c.lock())
            {
                let _ = child.kill();
            }
        }
        let (index, ended) = match ended_rx.recv_timeout(STOP_POLL) {
            Ok(message) => message,
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => continue,
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
                anyhow::bail!("lost a worker")
            }
        };
        children.remove(&index);
        let took = started
            .remove(&index)
            .map_or(0.0, |t| t.elapsed().as_secs_f64());
        running -= 1;
        let job = &todo[index];
        let why = match ended {
            Ok((status, _)) if status.success() && job.output.exists() => None,
            Ok(_) if timed_out.contains(&index) => Some(format!(
                "ended after {took:.1} s: over the --task-timeout of {task_timeout} s"
            )),
            // Killed by the stop, not failed on its own: said once, by `stop`.
            Ok(_) if stopping => Some("ended: bench was stopped by a signal".to_owned()),
            Ok((status, stderr)) => Some(format!("{status}: {}", worker_error(&stderr))),
            Err(e) => Some(e.to_string()),
        };
        log.finished(why.is_some(), &job.label);
        if let Some(why) = why {
            if !stopping {
                // `println` on a hidden bar prints nothing: the message must reach logs.
                bars.suspend(|| eprintln!("{} failed ({why})", job.label));
            }
            failed.push((index, why));
        }
        total.set_message(job.label.clone());
        total.inc(1);
    }
    total.finish_and_clear();
    Ok(failures(todo, failed))
}

/// The failed jobs of `todo` (by index, with why) as [`Failed`], in `todo` order.
pub fn failures(todo: &[&ChildJob], mut failed: Vec<(usize, String)>) -> Vec<Failed> {
    failed.sort_unstable();
    failed
        .into_iter()
        .map(|(i, reason)| Failed {
            label: todo[i].label.clone(),
            reason,
        })
        .collect()
}

/// Progress for logs: without a terminal (CI logs, `nohup`) the bars draw nothing, so
/// a line per finished task — done of total, failures, elapsed, ETA — at most every
/// [`LOG_EVERY`], and always for the last.
pub struct LogLines {
    on: bool,
    what: String,
    total: usize,
    done: usize,
    failed: usize,
    started: std::time::Instant,
    last: Option<std::time::Instant>,
}

/// How often a log line may be printed.
const LOG_EVERY: std::time::Duration = std::time::Duration::from_secs(5);

impl LogLines {
    pub fn new(total: usize, what: &str) -> Self {
        use std::io::IsTerminal;
        Self {
            on: !std::io::stderr().is_terminal(),
            what: what.to_owned(),
            total,
            done: 0,
            failed: 0,
            started: std::time::Instant::now(),
            last: None,
        }
    }

    /// One task ended (`failed`: it did not succeed); prints a line when one is due.
    pub fn finished(&mut self, failed: bool, label: &str) {
        if let Some(line) = self.line(failed, label, std::time::Instant::now()) {
            eprintln!("{line}");
        }
    }

    /// The line due when a task ends at `now`, if any.
    fn line(&mut self, failed: bool, label: &str, now: std::time::Instant) -> Option<String> {
        self.done += 1;
        self.failed += usize::from(failed);
        let due = self.last.is_none_or(|t| now - t >= LOG_EVERY) || self.done == self.total;
        if !self.on || !due {
            return None;
        }
        self.last = Some(now);
        let elapsed = (now - self.started).as_secs_f64();
        let left = self.total.saturating_sub(self.done);
        let eta = elapsed / self.done as f64 * left as f64;
        Some(format!(
            "{}/{} {} ({} failed) · last: {label} · {elapsed:.0} s elapsed{}",
            self.done,
            self.total,
            self.what,
            self.failed,
            if left > 0 {
                format!(", about {eta:.0} s left")
            } else {
                String::new()
            }
        ))
    }
}

/// The bars of a batch of workers: all of them, one overall bar over `n`, and the
/// style of a running worker's line (its seconds simulated).
pub fn progress_bars(
    n: usize,
    what: &str,
) -> anyhow::Result<(MultiProgress, ProgressBar, ProgressStyle)> {
    let bars = MultiProgress::new();
    let total = bars.add(ProgressBar::new(n as u64));
    total.set_style(
        ProgressStyle::with_template(&format!("{{bar:40}} {{pos}}/{{len}} {what} {{msg}}"))
            .context("progress style")?,
    );
    let worker_style = ProgressStyle::with_template("  {spinner} {msg} {pos} s simulated")
        .context("progress style")?;
    Ok((bars, total, worker_style))
}

/// Reads a worker's stderr to its end — progress lines move `line`, the rest is kept —
/// then waits for it.
/// How often the pool looks for a stop request while its workers run.
const STOP_POLL: std::time::Duration = std::time::Duration::from_millis(100);

/// Kills every running worker (their watchers then see them end, as failed).
fn end_all(children: &std::collections::BTreeMap<usize, std::sync::Arc<std::sync::Mutex<Child>>>) {
    for child in children.values() {
        if let Ok(mut child) = child.lock() {
            // Already gone is fine: it ended on its own (a terminal's Ctrl-C reaches
            // the whole process group).
            let _ = child.kill();
        }
    }
}

fn watch_worker(
    stderr: Option<std::process::ChildStderr>,
    child: &std::sync::Mutex<Child>,
    line: &ProgressBar,
) -> Ended {
    use std::io::BufRead;
    let mut kept = String::new();
    if let Some(stderr) = stderr {
        for text in std::io::BufReader::new(stderr)
            .lines()
            .map_while(Result::ok)
        {
            match text
                .strip_prefix(PROGRESS_PREFIX)
                .and_then(|v| v.trim().parse::<f64>().ok())
            {
                Some(seconds) => line.set_position(seconds as u64),
                None => {
                    kept.push_str(&text);
                    kept.push('\n');
                }
            }
        }
    }
    // Its stderr closed: it has ended (or is ending), so the wait is short, and
    // `end_all` never waits on this lock for long.
    let status = child
        .lock()
        .map_err(|_| std::io::Error::other("a worker's handle was poisoned"))?
        .wait()?;
    Ok((status, kept))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_lines_come_at_most_every_few_seconds_and_always_for_the_last_task() {
        let mut log = LogLines::new(4, "scenes");
        log.on = true;
        let t0 = log.started;
        let at = |s: u64| t0 + std::time::Duration::from_secs(s);
        let first = log.line(false, "a", at(2)).expect("the first line");
        assert_eq!(
            first,
            "1/4 scenes (0 failed) · last: a · 2 s elapsed, about 6 s left"
        );
        assert_eq!(log.line(true, "b", at(3)), None, "too soon");
        let third = log.line(false, "c", at(8)).expect("due again");
        assert!(third.starts_with("3/4 scenes (1 failed)"), "{third}");
        let last = log.line(false, "d", at(9)).expect("the last task");
        assert_eq!(last, "4/4 scenes (1 failed) · last: d · 9 s elapsed");
        // On a terminal the bars say it: no lines.
        let mut quiet = LogLines::new(1, "scenes");
        quiet.on = false;
        assert_eq!(quiet.line(false, "a", at(1)), None);
    }

    #[test]
    fn a_failed_workers_message_keeps_its_error_lines() {
        let stderr = "diabench-progress 3\nerror: s1/a.net.xml with s1/r.rou.xml: SUMO did not start the scene: The edge 'X' is not known.\n The route can not be build.\n";
        assert_eq!(
            worker_error(stderr),
            "error: s1/a.net.xml with s1/r.rou.xml: SUMO did not start the scene: The edge 'X' is not known. The route can not be build."
        );
        assert_eq!(worker_error("one\ntwo\n"), "two");
        assert_eq!(worker_error(""), "");
    }
}
