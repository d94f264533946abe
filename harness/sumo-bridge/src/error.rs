//! Typed bridge errors: libsumo exceptions carry SUMO's own message.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    #[error(
        "a SUMO session is already running in this process (libsumo holds one simulation per process; close it first or use a worker process)"
    )]
    AlreadyRunning,
    #[error("{0}")]
    Install(#[from] sim_api::install::InstallError),
    #[error("{path}: {what} does not exist")]
    MissingInput { path: PathBuf, what: &'static str },
    #[error("{path}: cannot read the SUMO configuration: {message}")]
    BadConfig { path: PathBuf, message: String },
    #[error("cannot load libsumo in the embedded Python ({message}); run `diabench doctor`")]
    Python { message: String },
    #[error("SUMO failed in {call}: {kind}: {message}")]
    Sumo {
        call: &'static str,
        kind: String,
        message: String,
    },
    #[error("SUMO returned unexpected data from {call}: {message}")]
    Protocol { call: &'static str, message: String },
    #[error("{option}: {message}")]
    BadOption {
        option: &'static str,
        message: String,
    },
    #[error("the session failed earlier ({0}); start a new one")]
    Failed(String),
}
