//! `diabench doctor`: is everything the harness needs present and consistent?

use std::path::Path;
use std::process::{Command, ExitCode};

use sim_api::install::SumoInstall;

/// The SUMO release the requirements file pins; anything else is a mismatch.
pub const PINNED_SUMO: &str = "1.28.0";

#[derive(Debug, clap::Args)]
pub struct Args {}

struct Check {
    name: &'static str,
    outcome: Result<String, String>,
}

pub fn run(_args: &Args) -> anyhow::Result<ExitCode> {
    let checks = checks();
    let mut failed = false;
    for check in &checks {
        match &check.outcome {
            Ok(detail) => println!("ok    {:<14} {detail}", check.name),
            Err(fix) => {
                failed = true;
                println!("FAIL  {:<14} {fix}", check.name);
            }
        }
    }
    if failed {
        println!("\nSome checks failed; each line above names its fix.");
        Ok(ExitCode::FAILURE)
    } else {
        Ok(ExitCode::SUCCESS)
    }
}

fn checks() -> Vec<Check> {
    let install = SumoInstall::locate().map_err(|e| e.to_string());
    let mut checks = vec![Check {
        name: "venv",
        outcome: install
            .as_ref()
            .map(|i| i.venv().display().to_string())
            .map_err(Clone::clone),
    }];
    let Ok(install) = install else {
        return checks;
    };
    checks.extend(python_checks());
    checks.push(Check {
        name: "sumo",
        outcome: binary_version(&install.sumo_binary()),
    });
    checks.push(Check {
        name: "netconvert",
        outcome: binary_version(&install.netconvert()),
    });
    checks.push(Check {
        name: "state reader",
        outcome: state_reader(),
    });
    checks.push(Check {
        name: "model backend",
        outcome: model_backend(),
    });
    checks
}

/// Which reader a SUMO session reads each step with, proven on the shipped fixture.
fn state_reader() -> Result<String, String> {
    use sumo_bridge::{SimInput, StartOptions, StateReader, SumoSession};
    let cfg = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../sumo_nets/t_priority_stop/scene.sumocfg"
    );
    let session = SumoSession::start(&StartOptions::new(SimInput::Config(cfg.into()))).map_err(
        |e| match e {
            sumo_bridge::BridgeError::BadOption { .. } => e.to_string(),
            _ => format!("{e} — fix: `make build` (the SUMO fixture must be there)"),
        },
    )?;
    let (reader, fallback) = session.state_reader();
    let fallback = fallback.map(str::to_owned);
    session.close().map_err(|e| e.to_string())?;
    match (reader, fallback) {
        (StateReader::Native, _) => {
            Ok("native (libsumo's C++ getters in the loaded _libsumo.so)".into())
        }
        (StateReader::Python, None) => Ok(format!("Python (pyo3), as {} asks", StateReader::ENV)),
        (StateReader::Python, Some(why)) => Err(format!(
            "the native reader cannot bind ({why}); steps are read through Python, ~4× slower — fix: `make build` against the pinned libsumo"
        )),
    }
}

/// burn's CPU backend, proven by loading the shipped model and predicting once.
fn model_backend() -> Result<String, String> {
    let dir = std::path::Path::new(crate::predictors::SHIPPED_MODEL);
    let device = burn::prelude::Device::flex();
    let trained = sgn::training::load(dir, &device).map_err(|e| {
        format!(
            "{e} — fix: restore models/sgn-roundabout (git checkout) or retrain it (see its README)"
        )
    })?;
    let predictor = sgn::SgnPredictor::new("sgn", trained);
    let history = predictor.trained().card.history;
    let per_step = predict_api::FEATURES.len();
    let graph = sgn::Graph {
        nodes: 2,
        history,
        features_per_step: per_step,
        features: vec![0.0; 2 * history * per_step],
    };
    let p = sgn::Predictor::predict(&predictor, std::slice::from_ref(&graph))
        .map_err(|e| format!("the shipped SGN cannot predict: {e}"))?;
    let sum: f64 = p.first().map_or(0.0, |p| p.probs.iter().sum());
    let mlp3_dir = std::path::Path::new(crate::predictors::SHIPPED_MLP3);
    let mlp3 = sgn::training::load_mlp3(mlp3_dir, &device).map_err(|e| {
        format!(
            "{e} — fix: restore models/mlp3-roundabout (git checkout) or retrain it (see its README)"
        )
    })?;
    let p3 = sgn::Predictor::predict(&mlp3.predictor("mlp3"), &[graph])
        .map_err(|e| format!("the shipped MLP3 cannot predict: {e}"))?;
    let sum3: f64 = p3.first().map_or(0.0, |p| p.probs.iter().sum());
    if (sum - 1.0).abs() < 1e-4 && (sum3 - 1.0).abs() < 1e-4 {
        Ok(format!(
            "burn 0.22 flex (CPU); shipped models {} and {} load and predict",
            dir.display(),
            mlp3_dir.display()
        ))
    } else {
        Err(format!(
            "the shipped models predict probabilities summing to {sum} (sgn) and {sum3} (mlp3) — fix: retrain them (see their READMEs under models/)"
        ))
    }
}

fn python_checks() -> Vec<Check> {
    let info = match sumo_bridge::python_info() {
        Ok(info) => info,
        Err(e) => {
            return vec![Check {
                name: "python",
                outcome: Err(format!("{e} — fix: `make build` (recreates the venv)")),
            }];
        }
    };
    let libpython = match (&info.loaded_libpython, sumo_bridge::BUILD_LIBPYTHON_DIR) {
        (Some(loaded), Some(dir)) if Path::new(loaded).starts_with(dir) => Ok(loaded.clone()),
        (Some(loaded), Some(dir)) => Err(format!(
            "loaded {loaded}, but the build linked against {dir} (another sys.prefix) — fix: `make build` (sets the rpath)"
        )),
        (loaded, _) => Ok(loaded.clone().unwrap_or_else(|| "statically linked".into())),
    };
    let libsumo = if info.libsumo_version == PINNED_SUMO {
        Ok(format!("{} ({})", info.libsumo_version, info.libsumo_path))
    } else {
        Err(format!(
            "libsumo {} at {}, but {PINNED_SUMO} is pinned — fix: `make build`",
            info.libsumo_version, info.libsumo_path
        ))
    };
    vec![
        Check {
            name: "python",
            outcome: Ok(format!(
                "{} (prefix {}, base {})",
                info.version, info.prefix, info.base_prefix
            )),
        },
        Check {
            name: "libpython",
            outcome: libpython,
        },
        Check {
            name: "libsumo",
            outcome: libsumo,
        },
    ]
}

fn binary_version(binary: &Path) -> Result<String, String> {
    let output = Command::new(binary)
        .arg("--version")
        .output()
        .map_err(|e| format!("{}: cannot run ({e}) — fix: `make build`", binary.display()))?;
    let text = String::from_utf8_lossy(&output.stdout);
    let first = text.lines().next().unwrap_or("").trim().to_owned();
    if first.contains(PINNED_SUMO) {
        Ok(format!("{first} ({})", binary.display()))
    } else {
        Err(format!(
            "{} reports `{first}`, but SUMO {PINNED_SUMO} is pinned — fix: `make build`",
            binary.display()
        ))
    }
}
