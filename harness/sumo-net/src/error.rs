//! Parse errors that name the file and the position in it.

use std::path::PathBuf;

/// Why a network file could not be read. Every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum NetError {
    #[error("{path}: cannot read: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}:{line}:{column}: malformed XML: {message}")]
    Xml {
        path: PathBuf,
        line: usize,
        column: usize,
        message: String,
    },
    #[error("{path}:{line}:{column}: <{element}>: {message}")]
    Invalid {
        path: PathBuf,
        line: usize,
        column: usize,
        element: String,
        message: String,
    },
    #[error("{path}: {message}")]
    Structure { path: PathBuf, message: String },
}
