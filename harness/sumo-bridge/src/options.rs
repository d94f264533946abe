//! How a session starts: the inputs and SUMO's deterministic option set (notes §4.1).

use std::path::{Path, PathBuf};

use crate::BridgeError;

/// What to simulate.
#[derive(Debug, Clone, PartialEq)]
pub enum SimInput {
    /// A `.sumocfg` (its own options apply, then ours override).
    Config(PathBuf),
    /// A network plus route files.
    NetRoutes { net: PathBuf, routes: Vec<PathBuf> },
}

impl SimInput {
    /// The network file this input simulates (read from a configuration's `net-file`).
    pub fn net_file(&self) -> Result<PathBuf, BridgeError> {
        match self {
            SimInput::NetRoutes { net, .. } => Ok(net.clone()),
            SimInput::Config(cfg) => {
                let base = cfg.parent().unwrap_or(Path::new("."));
                config_inputs(cfg)?
                    .into_iter()
                    .find(|(_, what)| what.starts_with("the network"))
                    .map(|(file, _)| base.join(file))
                    .ok_or_else(|| BridgeError::BadConfig {
                        path: cfg.clone(),
                        message: "no <net-file> entry".into(),
                    })
            }
        }
    }
}

/// Which optional per-vehicle values each step reads. Values left out are NaN (`x`, `y`,
/// `heading_deg`) or `None` (`next_signal`); each costs one libsumo call per vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StateFields {
    /// `x`, `y`, `heading_deg`: drawing and scene validation need them, extraction does
    /// not (it works in the map's Frenet frame from lane and lane position).
    pub pose: bool,
    /// `next_signal`: no stage of the harness reads it; kept for `simulate`'s traces.
    pub next_signal: bool,
}

impl StateFields {
    /// Everything: the default.
    pub const ALL: Self = Self {
        pose: true,
        next_signal: true,
    };
    /// What extraction reads: ids, lanes, lane positions, lateral offsets, speeds,
    /// accelerations and route indices.
    pub const EXTRACTION: Self = Self {
        pose: false,
        next_signal: false,
    };
}

/// How the per-step state is read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StateReader {
    /// libsumo's C++ getters, called natively (`native/state_reader.cpp`); falls back to
    /// [`StateReader::Python`] when the loaded libsumo lacks them.
    Native,
    /// The getters called from `diabench_bridge.read()` through Python.
    Python,
}

impl StateReader {
    /// The environment variable that picks the reader: `python` or `native` (default).
    pub const ENV: &'static str = "DIABENCH_STATE_READER";

    /// The reader the environment asks for.
    pub fn from_env() -> Result<Self, BridgeError> {
        match std::env::var(Self::ENV).as_deref() {
            Err(_) | Ok("") | Ok("native") => Ok(Self::Native),
            Ok("python") => Ok(Self::Python),
            Ok(other) => Err(BridgeError::BadOption {
                option: Self::ENV,
                message: format!("`{other}` is not a state reader (use `native` or `python`)"),
            }),
        }
    }
}

/// Start options. `Default` is the harness's deterministic set.
#[derive(Debug, Clone, PartialEq)]
pub struct StartOptions {
    pub input: SimInput,
    /// SUMO's `--seed`. `None` keeps the configuration's own seed, so that
    /// `sumo -c scene.sumocfg` and the harness simulate exactly the same thing.
    pub seed: Option<u64>,
    /// Seconds per step; the harness runs at 10 Hz like INTERACTION.
    pub step_length: f64,
    /// Extra SUMO arguments, appended last.
    pub extra_args: Vec<String>,
    /// The optional values each step reads.
    pub fields: StateFields,
    /// The per-step reader (`None`: [`StateReader::from_env`]).
    pub reader: Option<StateReader>,
}

impl StartOptions {
    pub fn new(input: SimInput) -> Self {
        Self {
            input,
            seed: None,
            step_length: sim_api::STEP_LENGTH,
            extra_args: Vec::new(),
            fields: StateFields::ALL,
            reader: None,
        }
    }

    /// Reads only the values in `fields` each step.
    pub fn with_fields(mut self, fields: StateFields) -> Self {
        self.fields = fields;
        self
    }

    /// Reads through `reader` whatever the environment says.
    pub fn with_reader(mut self, reader: StateReader) -> Self {
        self.reader = Some(reader);
        self
    }

    pub fn with_seed(mut self, seed: u64) -> Self {
        self.seed = Some(seed);
        self
    }

    /// Sets the seed when one is given, else keeps the configuration's.
    pub fn with_optional_seed(mut self, seed: Option<u64>) -> Self {
        self.seed = seed.or(self.seed);
        self
    }

    /// The full libsumo argument list. Teleports are off and junction collisions are
    /// checked, so a run that goes wrong shows up in the counts rather than vanishing;
    /// these override what an external configuration says (generated ones agree).
    pub fn to_args(&self) -> Vec<String> {
        let mut args = vec!["sumo".to_owned()];
        match &self.input {
            SimInput::Config(cfg) => args.extend(["-c".to_owned(), path_arg(cfg)]),
            SimInput::NetRoutes { net, routes } => {
                args.extend(["-n".to_owned(), path_arg(net)]);
                if !routes.is_empty() {
                    let joined: Vec<String> = routes.iter().map(|r| path_arg(r)).collect();
                    args.extend(["-r".to_owned(), joined.join(",")]);
                }
            }
        }
        for (key, value) in [
            ("--step-length", format!("{}", self.step_length)),
            ("--no-step-log", "true".to_owned()),
            ("--no-warnings", "true".to_owned()),
            ("--time-to-teleport", "-1".to_owned()),
            ("--collision.action", "warn".to_owned()),
            ("--collision.check-junctions", "true".to_owned()),
        ] {
            args.extend([key.to_owned(), value]);
        }
        if let Some(seed) = self.seed {
            args.extend(["--seed".to_owned(), seed.to_string()]);
        }
        args.extend(self.extra_args.iter().cloned());
        args
    }

    /// Checks that every input file exists before SUMO sees it: libsumo reports a
    /// missing net only as "Process Error".
    pub fn check_inputs(&self) -> Result<(), BridgeError> {
        match &self.input {
            SimInput::Config(cfg) => {
                exists(cfg, "the SUMO configuration")?;
                let base = cfg.parent().unwrap_or(Path::new("."));
                for (file, what) in config_inputs(cfg)? {
                    exists(&base.join(file), what)?;
                }
                Ok(())
            }
            SimInput::NetRoutes { net, routes } => {
                exists(net, "the network file")?;
                routes.iter().try_for_each(|r| exists(r, "the route file"))
            }
        }
    }
}

fn path_arg(path: &Path) -> String {
    path.to_string_lossy().into_owned()
}

fn exists(path: &Path, what: &'static str) -> Result<(), BridgeError> {
    if path.is_file() {
        Ok(())
    } else {
        Err(BridgeError::MissingInput {
            path: path.to_path_buf(),
            what,
        })
    }
}

/// The net and route files a `.sumocfg` names (`<net-file value=…>`, `<route-files value=…>`).
fn config_inputs(cfg: &Path) -> Result<Vec<(String, &'static str)>, BridgeError> {
    let bad = |message: String| BridgeError::BadConfig {
        path: cfg.to_path_buf(),
        message,
    };
    let text = std::fs::read_to_string(cfg).map_err(|e| bad(e.to_string()))?;
    let config = sumo_net::SumoConfig::parse(&text).map_err(bad)?;
    let mut inputs: Vec<(String, &'static str)> = Vec::new();
    inputs.extend(
        config
            .net_file
            .map(|f| (f, "the network file named by the configuration")),
    );
    inputs.extend(
        config
            .route_files
            .into_iter()
            .map(|f| (f, "a route file named by the configuration")),
    );
    inputs.extend(
        config
            .additional_files
            .into_iter()
            .map(|f| (f, "an additional file named by the configuration")),
    );
    Ok(inputs)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sumo_configuration_roots_are_accepted() {
        let dir = std::env::temp_dir().join(format!("diabench-cfg-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let cfg = dir.join("game.sumocfg");
        std::fs::write(
            &cfg,
            r#"<sumoConfiguration><input><net-file value="g.net.xml"/></input></sumoConfiguration>"#,
        )
        .expect("write");
        let inputs = config_inputs(&cfg).expect("a <sumoConfiguration> is a configuration");
        assert_eq!(inputs[0].0, "g.net.xml");
        std::fs::write(&cfg, "<routes/>").expect("write");
        assert!(config_inputs(&cfg).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn deterministic_options_are_always_passed() {
        let args = StartOptions::new(SimInput::Config("x.sumocfg".into()))
            .with_seed(7)
            .to_args();
        let joined = args.join(" ");
        assert!(joined.contains("--seed 7"));
        assert!(joined.contains("--time-to-teleport -1"));
        assert!(joined.contains("--collision.check-junctions true"));
        assert!(joined.contains("--step-length 0.1"));
    }
}
