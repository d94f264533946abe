//! sumo-bridge: libsumo and Python predictors embedded with pyo3 — the only crate that
//! names Python or libsumo.
//!
//! A [`SumoSession`] starts SUMO in-process, steps it, and reads the whole dynamic state
//! once per step through one call into `python/diabench_bridge.py` (plain getters: in
//! libsumo, subscriptions are slower; notes §5.3). The rest of the harness sees it only
//! as a [`sim_api::Simulation`].
//!
//! A [`PyPredictor`] is a predictor written in Python (`--predictors py:PATH.py:CLASS`),
//! run in the same embedded interpreter, behind [`predict_api::Predictor`].
//!
//! libsumo is a process-wide singleton and not thread-safe (notes §3): at most one session
//! exists per process, enforced here, and every call holds the GIL.

mod error;
mod options;
mod py_predictor;
mod python;
mod session;

pub use error::BridgeError;
pub use options::{SimInput, StartOptions};
pub use py_predictor::contract::SUM_TOLERANCE;
pub use py_predictor::{
    ContractError, LayoutError, PyPredictor, PyPredictorError, PySource, PythonTrace,
};
pub use python::{PythonInfo, python_info};
pub use session::SumoSession;
pub use sim_api::StepTiming;

/// The bridge's Python source, for the plain-Python benchmark baseline.
pub const BRIDGE_PY: &str = include_str!("../python/diabench_bridge.py");

/// The libpython directory this crate was linked against.
pub const BUILD_LIBPYTHON_DIR: Option<&str> = option_env!("DIABENCH_BUILD_LIBPYTHON_DIR");
