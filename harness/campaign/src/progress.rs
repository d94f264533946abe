//! Progress for people and for logs: on a terminal, one bar over every task (done of
//! total, elapsed, ETA) and a line per running worker (seconds simulated); without one
//! (CI logs, `nohup`) the bars draw nothing, so a line per finished task — done of
//! total, failures, elapsed, ETA — at most every [`LOG_EVERY`], and always for the
//! last.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use indicatif::{MultiProgress, ProgressBar, ProgressStyle};

/// How often a log line may be printed.
pub const LOG_EVERY: Duration = Duration::from_secs(5);

#[allow(missing_debug_implementations)] // indicatif's styles are not Debug
pub struct Progress {
    bars: MultiProgress,
    total: ProgressBar,
    worker: ProgressStyle,
    lines: BTreeMap<usize, ProgressBar>,
    log: LogLines,
}

impl Progress {
    pub fn new(tasks: usize) -> Self {
        let bars = MultiProgress::new();
        let total = bars.add(ProgressBar::new(tasks as u64));
        // Literal templates: they parse.
        if let Ok(style) = ProgressStyle::with_template(
            "{bar:40} {pos}/{len} tasks · {elapsed} elapsed, about {eta} left · {msg}",
        ) {
            total.set_style(style);
        }
        let worker = ProgressStyle::with_template("  {spinner} {msg} {pos} s simulated")
            .unwrap_or_else(|_| ProgressStyle::default_spinner());
        Self {
            bars,
            total,
            worker,
            lines: BTreeMap::new(),
            log: LogLines::new(tasks, "tasks"),
        }
    }

    /// The campaign has `tasks` in all now (growth adds some).
    pub fn set_total(&mut self, tasks: usize) {
        self.total.set_length(tasks as u64);
        self.log.total = tasks;
    }

    pub fn started(&mut self, id: usize, label: &str) {
        let line = self
            .bars
            .insert_before(&self.total, ProgressBar::new_spinner());
        line.set_style(self.worker.clone());
        line.set_message(label.to_owned());
        self.lines.insert(id, line);
    }

    /// Where a started task runs (a Ray node).
    pub fn placed(&mut self, id: usize, label: &str, place: &str) {
        if let Some(line) = self.lines.get(&id) {
            line.set_message(format!("{label} ({place})"));
        }
    }

    pub fn advanced(&mut self, id: usize, seconds: f64) {
        if let Some(line) = self.lines.get(&id) {
            line.set_position(seconds as u64);
        }
    }

    /// A task ended (run, from the store, or resumed).
    pub fn ended(&mut self, id: usize, label: &str, failed: bool) {
        if let Some(line) = self.lines.remove(&id) {
            line.finish_and_clear();
        }
        self.total.set_message(label.to_owned());
        self.total.inc(1);
        if let Some(line) = self.log.line(failed, label, Instant::now()) {
            self.say(&line);
        }
    }

    /// A line for people, above the bars (`println` on a hidden bar prints nothing: the
    /// message must reach logs).
    pub fn say(&self, text: &str) {
        self.bars.suspend(|| eprintln!("{text}"));
    }

    pub fn finish(&self) {
        for line in self.lines.values() {
            line.finish_and_clear();
        }
        self.total.finish_and_clear();
    }
}

/// The log lines of [`Progress`].
#[derive(Debug)]
pub struct LogLines {
    on: bool,
    what: String,
    total: usize,
    done: usize,
    failed: usize,
    started: Instant,
    last: Option<Instant>,
}

impl LogLines {
    pub fn new(total: usize, what: &str) -> Self {
        use std::io::IsTerminal;
        Self {
            on: !std::io::stderr().is_terminal(),
            what: what.to_owned(),
            total,
            done: 0,
            failed: 0,
            started: Instant::now(),
            last: None,
        }
    }

    /// The line due when a task ends at `now`, if any.
    fn line(&mut self, failed: bool, label: &str, now: Instant) -> Option<String> {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_lines_come_at_most_every_few_seconds_and_always_for_the_last_task() {
        let mut log = LogLines::new(4, "tasks");
        log.on = true;
        let t0 = log.started;
        let at = |s: u64| t0 + Duration::from_secs(s);
        let first = log.line(false, "a", at(2)).expect("the first line");
        assert_eq!(
            first,
            "1/4 tasks (0 failed) · last: a · 2 s elapsed, about 6 s left"
        );
        assert_eq!(log.line(true, "b", at(3)), None, "too soon");
        let third = log.line(false, "c", at(8)).expect("due again");
        assert!(third.starts_with("3/4 tasks (1 failed)"), "{third}");
        let last = log.line(false, "d", at(9)).expect("the last task");
        assert_eq!(last, "4/4 tasks (1 failed) · last: d · 9 s elapsed");
        // On a terminal the bars say it: no lines.
        let mut quiet = LogLines::new(1, "tasks");
        quiet.on = false;
        assert_eq!(quiet.line(false, "a", at(1)), None);
    }
}
