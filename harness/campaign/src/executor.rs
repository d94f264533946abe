//! Where worker commands run: [`Executor`] is the seam, with the local process pool
//! ([`crate::local::Pool`]) and a Ray cluster ([`crate::ray::Cluster`]) as its two
//! implementations. The queue starts tasks on it one by one as they become ready and
//! learns of them through [`Event`]s; what a task made lands at its output path either
//! way.

use std::path::PathBuf;
use std::time::Duration;

use crate::task::Command;

/// One worker to run: `diabench` with `command`, successful when it exits 0 and
/// `marker` exists.
#[derive(Debug, Clone)]
pub struct Job {
    pub label: String,
    pub command: Command,
    pub marker: PathBuf,
}

/// What an executor reports of the jobs it runs (by the id they were started with).
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// Running, on `place` (a Ray node; empty here).
    Started { id: usize, place: String },
    /// Seconds simulated so far.
    Progress { id: usize, seconds: f64 },
    /// Something to tell people (a retried Ray task).
    Note { id: usize, text: String },
    /// Ended: `Ok` when it exited 0 and left its marker, else why not (worded for a
    /// failure list).
    Ended {
        id: usize,
        result: Result<(), String>,
    },
}

pub trait Executor {
    /// How many jobs may run at once.
    fn slots(&self) -> usize;

    /// Starts a job.
    fn start(&mut self, id: usize, job: &Job) -> anyhow::Result<()>;

    /// The next event, waiting at most `wait` (`None`: nothing happened).
    fn next_event(&mut self, wait: Duration) -> anyhow::Result<Option<Event>>;

    /// Ends every running job (a stop): each then ends with an error.
    fn end_all(&mut self);

    /// Where the jobs run, for the first line of a campaign.
    fn describe(&self) -> String;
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

/// Set for workers: the scene loop then prints [`PROGRESS_PREFIX`] lines on stderr.
pub const PROGRESS_ENV: &str = "DIABENCH_PROGRESS";
pub const PROGRESS_PREFIX: &str = "diabench-progress ";

/// How often the queue looks for a stop request and overdue jobs while jobs run.
pub const POLL: Duration = Duration::from_millis(100);

#[cfg(test)]
mod tests {
    use super::*;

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
