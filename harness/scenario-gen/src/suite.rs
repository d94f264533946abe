//! Benchmark suites: named sets of scenes (training, test, in-domain training), each a
//! family spec with overrides.
//!
//! ```toml
//! name = "default"
//! seed = 2026
//! [[set]]
//! role = "train"                # train | test | in-domain
//! name = "roundabout-3to5"
//! spec = "../roundabout.toml"   # relative to the suite file
//! count = 4                     # overrides of the spec (any spec field)
//! geometry = { legs = [3, 5] }
//! ```

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::{GenError, Spec};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Role {
    /// Scenes the zero-shot model is trained on.
    Train,
    /// Scenes every predictor is scored on.
    Test,
    /// Conventional training sets, one per test family, for the transfer gap.
    InDomain,
}

/// Not `deny_unknown_fields`: every other key is a spec override, and the spec parser
/// rejects unknown ones.
#[derive(Debug, Clone, Deserialize)]
struct SetFile {
    role: Role,
    name: String,
    spec: PathBuf,
    /// For in-domain sets: the test set they are the conventional counterpart of.
    #[serde(default)]
    pairs_with: Option<String>,
    #[serde(flatten)]
    overrides: toml::Table,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct SuiteFile {
    name: String,
    seed: u64,
    #[serde(default)]
    set: Vec<SetFile>,
}

/// One checked set of a suite.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SuiteSet {
    pub role: Role,
    pub name: String,
    pub pairs_with: Option<String>,
    pub spec: Spec,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Suite {
    pub name: String,
    pub seed: u64,
    pub sets: Vec<SuiteSet>,
}

impl Suite {
    /// Reads a suite, loads each set's spec (relative to the suite file), applies the
    /// set's overrides, and derives each set's seed from the suite seed and set name.
    pub fn load(path: &Path) -> Result<Self, GenError> {
        let text = std::fs::read_to_string(path).map_err(|e| GenError::io(path, e))?;
        let err = |message: String| GenError::Spec {
            path: path.to_path_buf(),
            message,
        };
        let file: SuiteFile = toml::from_str(&text).map_err(|e| err(e.to_string()))?;
        let base = path.parent().unwrap_or(Path::new("."));
        let mut sets = Vec::new();
        for set in file.set {
            let spec_path = base.join(&set.spec);
            let spec_text =
                std::fs::read_to_string(&spec_path).map_err(|e| GenError::io(&spec_path, e))?;
            let mut table: toml::Table =
                toml::from_str(&spec_text).map_err(|e| GenError::Spec {
                    path: spec_path.clone(),
                    message: e.to_string(),
                })?;
            merge(&mut table, set.overrides);
            table.insert(
                "seed".into(),
                toml::Value::Integer(set_seed(file.seed, &set.name)),
            );
            let merged = toml::to_string(&table).map_err(|e| err(e.to_string()))?;
            let spec = Spec::parse(&merged, &spec_path)
                .map_err(|e| err(format!("set `{}`: {e}", set.name)))?;
            sets.push(SuiteSet {
                role: set.role,
                name: set.name,
                pairs_with: set.pairs_with,
                spec,
            });
        }
        for set in sets.iter().filter(|s| s.role == Role::InDomain) {
            let pair = set.pairs_with.as_deref().unwrap_or("");
            if !sets.iter().any(|t| t.role == Role::Test && t.name == pair) {
                return Err(err(format!(
                    "in-domain set `{}` pairs_with `{pair}`, which is no test set",
                    set.name
                )));
            }
        }
        if !sets.iter().any(|s| s.role == Role::Test) {
            return Err(err("the suite has no test set".into()));
        }
        Ok(Self {
            name: file.name,
            seed: file.seed,
            sets,
        })
    }
}

/// Tables merge key by key (so `geometry = { legs = … }` keeps the spec's other ranges).
fn merge(base: &mut toml::Table, overrides: toml::Table) {
    for (key, value) in overrides {
        match (base.get_mut(&key), value) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            (_, value) => {
                base.insert(key, value);
            }
        }
    }
}

/// A set's seed: the suite seed mixed with the set's name (non-negative for TOML).
fn set_seed(suite_seed: u64, name: &str) -> i64 {
    let mixed = crate::sample::scene_seed(suite_seed, "suite-set", name, 0);
    i64::try_from(mixed >> 1).unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overrides_merge_into_nested_tables() {
        let mut base: toml::Table =
            toml::from_str("count = 2\n[geometry]\nlegs = [3, 8]\nleg_length = 200.0\n")
                .unwrap_or_default();
        let overrides: toml::Table =
            toml::from_str("count = 5\ngeometry = { legs = [6, 8] }\n").unwrap_or_default();
        merge(&mut base, overrides);
        assert_eq!(base["count"].as_integer(), Some(5));
        assert_eq!(base["geometry"]["leg_length"].as_float(), Some(200.0));
        assert_eq!(base["geometry"]["legs"].as_array().map(Vec::len), Some(2));
    }
}
