//! Generator errors: each names the file, the parameter or the check that failed.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum GenError {
    #[error("{path}: {message}")]
    Spec { path: PathBuf, message: String },
    #[error("parameter `{parameter}`: {message}")]
    Parameter { parameter: String, message: String },
    /// (The OS error is part of the message, not a source: printed with its chain, it
    /// would say the same twice.)
    #[error("{path}: {error}")]
    Io {
        path: PathBuf,
        error: std::io::Error,
    },
    #[error("netconvert failed for scene {scene}: {message}")]
    Netconvert { scene: String, message: String },
    #[error("scene {scene} failed validation: {check}: {message}")]
    Validation {
        scene: String,
        check: String,
        message: String,
    },
    #[error("scene {scene}: {source}")]
    Net {
        scene: String,
        source: sumo_net::NetError,
    },
    /// A scene folder that could not be staged or moved into place.
    #[error(transparent)]
    Write(#[from] sim_api::fs::WriteError),
}

impl GenError {
    pub(crate) fn parameter(parameter: &str, message: impl Into<String>) -> Self {
        Self::Parameter {
            parameter: parameter.to_owned(),
            message: message.into(),
        }
    }

    pub(crate) fn io(path: &std::path::Path, source: std::io::Error) -> Self {
        Self::Io {
            path: path.to_path_buf(),
            error: source,
        }
    }
}
