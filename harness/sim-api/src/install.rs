//! Where the pinned SUMO lives: the project's venv, SUMO_HOME inside the eclipse-sumo wheel,
//! and the `sumo` / `netconvert` binaries.

use std::path::{Path, PathBuf};

/// The venv `make build` creates, as seen from this source tree at compile time.
pub const BUILD_TREE_VENV: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../.venv");

/// Overrides the venv location at run time.
pub const VENV_ENV_VAR: &str = "DIABENCH_VENV";

/// What is missing from a SUMO installation, with the fix.
#[derive(Debug, thiserror::Error)]
pub enum InstallError {
    #[error(
        "no Python venv at {0} (run `make build`, or set {VENV_ENV_VAR} to a venv with the pinned SUMO wheels)"
    )]
    NoVenv(PathBuf),
    #[error(
        "{0} has no lib/python3.*/site-packages (a broken venv: delete it and run `make build`)"
    )]
    NoSitePackages(PathBuf),
    #[error("the eclipse-sumo wheel is not installed in {0} (run `make build`)")]
    NoSumoHome(PathBuf),
    #[error("{0} is missing (the eclipse-sumo wheel is incomplete: run `make build`)")]
    NoBinary(PathBuf),
}

/// A located SUMO installation.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SumoInstall {
    venv: PathBuf,
    site_packages: PathBuf,
    sumo_home: PathBuf,
}

impl SumoInstall {
    /// Finds the venv: `$DIABENCH_VENV` if set, else the build tree's `.venv`.
    pub fn locate() -> Result<Self, InstallError> {
        let venv = std::env::var_os(VENV_ENV_VAR)
            .map(PathBuf::from)
            .unwrap_or_else(|| PathBuf::from(BUILD_TREE_VENV));
        Self::from_venv(&venv)
    }

    /// Checks a given venv for site-packages, SUMO_HOME and the two binaries.
    pub fn from_venv(venv: &Path) -> Result<Self, InstallError> {
        if !venv.join("bin").is_dir() {
            return Err(InstallError::NoVenv(venv.to_path_buf()));
        }
        let venv = venv.canonicalize().unwrap_or_else(|_| venv.to_path_buf());
        let site_packages = find_site_packages(&venv)?;
        let sumo_home = site_packages.join("sumo");
        if !sumo_home.join("bin").is_dir() {
            return Err(InstallError::NoSumoHome(venv));
        }
        let install = Self {
            venv,
            site_packages,
            sumo_home,
        };
        for binary in [install.sumo_binary(), install.netconvert()] {
            if !binary.is_file() {
                return Err(InstallError::NoBinary(binary));
            }
        }
        Ok(install)
    }

    pub fn venv(&self) -> &Path {
        &self.venv
    }
    pub fn site_packages(&self) -> &Path {
        &self.site_packages
    }
    /// The SUMO_HOME that the wheel ships (data/, tools/, bin/).
    pub fn sumo_home(&self) -> &Path {
        &self.sumo_home
    }
    /// The ELF `sumo` binary (not the slower Python wrapper in the venv's bin/).
    pub fn sumo_binary(&self) -> PathBuf {
        self.sumo_home.join("bin").join("sumo")
    }
    /// The ELF `netconvert` binary.
    pub fn netconvert(&self) -> PathBuf {
        self.sumo_home.join("bin").join("netconvert")
    }
    /// The venv's interpreter, for the plain-Python comparison benchmark.
    pub fn python(&self) -> PathBuf {
        self.venv.join("bin").join("python3")
    }
}

fn find_site_packages(venv: &Path) -> Result<PathBuf, InstallError> {
    let lib = venv.join("lib");
    let mut candidates: Vec<PathBuf> = std::fs::read_dir(&lib)
        .map_err(|_| InstallError::NoSitePackages(venv.to_path_buf()))?
        .filter_map(Result::ok)
        .map(|entry| entry.path())
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("python3"))
        })
        .map(|p| p.join("site-packages"))
        .filter(|p| p.is_dir())
        .collect();
    candidates.sort();
    candidates
        .pop()
        .ok_or_else(|| InstallError::NoSitePackages(venv.to_path_buf()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_venv_names_the_fix() {
        let err = SumoInstall::from_venv(Path::new("/nonexistent/venv"))
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(
            err.contains("/nonexistent/venv") && err.contains("make build"),
            "{err}"
        );
    }
}
