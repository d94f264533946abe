//! A recorded run that replays as a [`Simulation`]: tests and offline tools use it in
//! place of SUMO.

use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};

use crate::{Simulation, StepSnapshot};

/// Why a trace could not be read or written, with the file and line.
#[derive(Debug, thiserror::Error)]
pub enum TraceError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}:{line}: not a snapshot: {source}")]
    Parse {
        path: PathBuf,
        line: usize,
        source: serde_json::Error,
    },
    #[error("the trace has no more steps")]
    Exhausted,
}

/// Snapshots in step order, replayed one per [`Simulation::step`].
#[derive(Debug, Clone, Default)]
pub struct RecordedTrace {
    steps: Vec<StepSnapshot>,
    next: usize,
}

impl RecordedTrace {
    pub fn new(steps: Vec<StepSnapshot>) -> Self {
        Self { steps, next: 0 }
    }

    pub fn steps(&self) -> &[StepSnapshot] {
        &self.steps
    }

    /// Reads a JSON-lines trace: one snapshot a line.
    pub fn load(path: &Path) -> Result<Self, TraceError> {
        let io = |source| TraceError::Io {
            path: path.to_path_buf(),
            source,
        };
        let file = std::fs::File::open(path).map_err(io)?;
        let mut steps = Vec::new();
        for (i, line) in std::io::BufReader::new(file).lines().enumerate() {
            let line = line.map_err(io)?;
            if line.trim().is_empty() {
                continue;
            }
            let snapshot = serde_json::from_str(&line).map_err(|source| TraceError::Parse {
                path: path.to_path_buf(),
                line: i + 1,
                source,
            })?;
            steps.push(snapshot);
        }
        Ok(Self::new(steps))
    }

    /// Writes the trace as JSON lines.
    pub fn save(&self, path: &Path) -> Result<(), TraceError> {
        let io = |source| TraceError::Io {
            path: path.to_path_buf(),
            source,
        };
        let mut out = std::io::BufWriter::new(std::fs::File::create(path).map_err(io)?);
        for step in &self.steps {
            let line = serde_json::to_string(step).map_err(|e| io(std::io::Error::other(e)))?;
            writeln!(out, "{line}").map_err(io)?;
        }
        out.flush().map_err(io)
    }
}

impl Simulation for RecordedTrace {
    type Error = TraceError;

    fn step(&mut self) -> Result<&StepSnapshot, TraceError> {
        let snapshot = self.steps.get(self.next).ok_or(TraceError::Exhausted)?;
        self.next += 1;
        Ok(snapshot)
    }

    fn has_pending_vehicles(&self) -> bool {
        self.next < self.steps.len()
    }

    fn snapshot(&self) -> &StepSnapshot {
        static EMPTY: std::sync::OnceLock<StepSnapshot> = std::sync::OnceLock::new();
        self.next
            .checked_sub(1)
            .and_then(|k| self.steps.get(k))
            .unwrap_or_else(|| EMPTY.get_or_init(StepSnapshot::default))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn replays_in_order_then_reports_exhaustion() {
        let steps = (1..=3)
            .map(|i| StepSnapshot {
                time: f64::from(i) * 0.1,
                ..StepSnapshot::default()
            })
            .collect();
        let mut trace = RecordedTrace::new(steps);
        let mut times = Vec::new();
        while trace.has_pending_vehicles() {
            times.push(trace.step().map(|s| s.time).unwrap_or(f64::NAN));
        }
        assert_eq!(times, vec![0.1, 0.2, 0.30000000000000004]);
        assert!(matches!(trace.step(), Err(TraceError::Exhausted)));
    }

    #[test]
    fn malformed_line_names_file_and_line() {
        let dir = std::env::temp_dir().join(format!("sim-api-trace-{}", std::process::id()));
        std::fs::create_dir_all(&dir).ok();
        let path = dir.join("bad.jsonl");
        std::fs::write(&path, "{\"time\":0.1}\nnot json\n").ok();
        let err = RecordedTrace::load(&path).err().map(|e| e.to_string());
        let err = err.unwrap_or_default();
        assert!(err.contains("bad.jsonl:2"), "{err}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
