//! Several sample files read as one set — the one loader `train`, `score` and `export`
//! share (`sgn::load::load_examples` makes training examples of it): every file must lay its features out as the first does, and each file's runs
//! are shifted past the previous files' runs, so runs of different files never collide
//! (the validation split is by run). A file without samples shifts nothing.

use std::path::{Path, PathBuf};

use crate::{Sample, SampleError, SampleHeader};

/// One input file of a set, read and checked; its samples' `run` is the set's number.
#[derive(Debug, Clone)]
pub struct SampleFile {
    pub path: PathBuf,
    pub header: SampleHeader,
    pub samples: Vec<Sample>,
}

/// Reads `files` in order as one set (see the module's doc): an unreadable file, or
/// one whose feature names or history differ from the first file's, is an error naming
/// it.
pub fn read_all(files: &[PathBuf]) -> Result<Vec<SampleFile>, SampleError> {
    let mut out: Vec<SampleFile> = Vec::with_capacity(files.len());
    let mut run_base: u64 = 0;
    for path in files {
        let (header, mut samples) = crate::read(path)?;
        if let Some(first) = out.first() {
            let h0 = &first.header;
            if header.feature_names != h0.feature_names || header.history != h0.history {
                return Err(format_error(
                    path,
                    format!(
                        "features {:?} with history {}, but {} has {:?} with history {}; extract all data with the same diabench",
                        header.feature_names,
                        header.history,
                        first.path.display(),
                        h0.feature_names,
                        h0.history
                    ),
                ));
            }
        }
        let mut max_run = None;
        for (i, s) in samples.iter_mut().enumerate() {
            let run = run_base + u64::from(s.run);
            max_run = max_run.max(Some(u64::from(s.run)));
            s.run = u32::try_from(run).map_err(|_| {
                format_error(path, format!("sample {i}: run {run} does not fit a u32"))
            })?;
        }
        if let Some(max_run) = max_run {
            run_base += max_run + 1;
        }
        out.push(SampleFile {
            path: path.clone(),
            header,
            samples,
        });
    }
    Ok(out)
}

/// A format error naming `path`.
pub fn format_error(path: &Path, message: String) -> SampleError {
    SampleError::Format {
        path: path.to_path_buf(),
        message,
    }
}
