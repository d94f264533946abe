//! Atomic outputs: a file is written to a temp file in its own folder and renamed over
//! the target ([`write_atomic`], [`write_atomic_with`]); a folder is built in a staging
//! folder beside it and renamed into place ([`staging_dir`], [`replace_dir`]). A crash
//! or an error never leaves a half-written output, and the temp file or folder is
//! removed on every error (`tempfile`'s guards).
//!
//! Here rather than in the CLI because every stage writes outputs (scenario-gen's scene
//! folders, the CLI's files) and sim-api is the lowest crate they share.

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

use tempfile::TempDir;

/// An output that could not be written, naming it. The IO error is part of the message
/// (not a `source`), so `{:#}` through anyhow prints it once.
#[derive(Debug, thiserror::Error)]
#[error("{}: {what}: {io}", path.display())]
pub struct WriteError {
    pub path: PathBuf,
    /// What failed: "cannot write", "cannot create the folder", "cannot replace".
    pub what: &'static str,
    pub io: std::io::Error,
}

impl WriteError {
    fn new(path: &Path, what: &'static str) -> impl FnOnce(std::io::Error) -> Self {
        let path = path.to_path_buf();
        move |io| Self { path, what, io }
    }
}

/// Writes `bytes` to `path` atomically.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), WriteError> {
    write_atomic_with(path, |file| {
        file.write_all(bytes)
            .map_err(WriteError::new(path, "cannot write"))
    })
}

/// As [`write_atomic`], for outputs too large to hold in memory: `write` streams into
/// the temp file (seekable); on any error the temp file is removed and `path` is left
/// as it was. The folder is created when missing.
pub fn write_atomic_with<E: From<WriteError>>(
    path: &Path,
    write: impl FnOnce(&mut File) -> Result<(), E>,
) -> Result<(), E> {
    let dir = parent_of(path);
    std::fs::create_dir_all(dir).map_err(WriteError::new(dir, "cannot create the folder"))?;
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("out");
    let mut tmp = temp_builder(&format!(".{name}."))
        .suffix(".tmp")
        .tempfile_in(dir)
        .map_err(WriteError::new(path, "cannot write"))?;
    write(tmp.as_file_mut())?;
    tmp.persist(path)
        .map_err(|e| WriteError::new(path, "cannot write")(e.error))?;
    Ok(())
}

/// A fresh, empty folder beside `out` (in the same parent, so the final rename stays on
/// one file system) to build `out`'s contents in; removed when dropped, unless
/// [`replace_dir`] moved it into place. The parent is created when missing.
pub fn staging_dir(out: &Path) -> Result<TempDir, WriteError> {
    let dir = parent_of(out);
    std::fs::create_dir_all(dir).map_err(WriteError::new(dir, "cannot create the folder"))?;
    let name = out.file_name().and_then(|n| n.to_str()).unwrap_or("out");
    temp_builder(&format!(".{name}.partial-"))
        .tempdir_in(dir)
        .map_err(WriteError::new(out, "cannot write"))
}

/// Moves a finished staging folder to `out`, replacing what was there; on an error the
/// staging folder is removed.
pub fn replace_dir(staging: TempDir, out: &Path) -> Result<(), WriteError> {
    if out.exists() {
        std::fs::remove_dir_all(out).map_err(WriteError::new(out, "cannot replace"))?;
    }
    std::fs::rename(staging.path(), out).map_err(WriteError::new(out, "cannot write"))?;
    // Moved: nothing is left to remove.
    let _moved = staging.keep();
    Ok(())
}

/// The folder `path` is in ("." for a bare file name).
fn parent_of(path: &Path) -> &Path {
    path.parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."))
}

/// Hidden temp names with `prefix`; files get the mode `File::create` gives (0o666 less
/// the umask), not tempfile's private 0o600, since they become the outputs.
fn temp_builder(prefix: &str) -> tempfile::Builder<'_, '_> {
    let mut builder = tempfile::Builder::new();
    builder.prefix(prefix);
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        builder.permissions(std::fs::Permissions::from_mode(0o666));
    }
    builder
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(dir: &Path) -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(dir)
            .expect("dir")
            .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        names
    }

    #[test]
    fn a_failed_streaming_write_leaves_the_old_file_and_no_temp_file() {
        let root = tempfile::tempdir().expect("tempdir");
        let dir = root.path().join("new folder");
        let path = dir.join("out.npz");
        write_atomic(&path, b"old").expect("first write");
        let err = write_atomic_with(&path, |f| -> Result<(), Box<dyn std::error::Error>> {
            f.write_all(b"half")?;
            Err("stopped halfway".into())
        })
        .expect_err("fails");
        assert!(err.to_string().contains("halfway"), "{err}");
        assert_eq!(std::fs::read(&path).expect("read"), b"old");
        assert_eq!(names(&dir), ["out.npz"]);
        write_atomic_with(&path, |f| {
            f.write_all(b"new").map_err(WriteError::new(&path, "x"))
        })
        .expect("second write");
        assert_eq!(std::fs::read(&path).expect("read"), b"new");
        assert_eq!(names(&dir), ["out.npz"]);
    }

    #[cfg(unix)]
    #[test]
    fn an_atomic_write_has_the_mode_a_plain_create_gives() {
        use std::os::unix::fs::PermissionsExt;
        let root = tempfile::tempdir().expect("tempdir");
        let plain = root.path().join("plain");
        File::create(&plain).expect("create");
        let atomic = root.path().join("atomic");
        write_atomic(&atomic, b"x").expect("write");
        let mode = |p: &Path| p.metadata().expect("metadata").permissions().mode() & 0o777;
        assert_eq!(mode(&atomic), mode(&plain));
    }

    #[test]
    fn an_error_names_the_file() {
        let root = tempfile::tempdir().expect("tempdir");
        // A file where the output's folder should be.
        let blocker = root.path().join("blocker");
        std::fs::write(&blocker, b"").expect("write");
        let err = write_atomic(&blocker.join("out.json"), b"x").expect_err("no folder");
        assert!(
            err.to_string().starts_with(&blocker.display().to_string()),
            "{err}"
        );
    }

    #[test]
    fn a_staged_folder_replaces_the_old_one_and_a_dropped_one_leaves_nothing() {
        let root = tempfile::tempdir().expect("tempdir");
        let out = root.path().join("model");
        std::fs::create_dir_all(&out).expect("mkdir");
        std::fs::write(out.join("stale"), b"old").expect("write");
        let staging = staging_dir(&out).expect("staging");
        write_atomic(&staging.path().join("config.json"), b"{}").expect("write");
        replace_dir(staging, &out).expect("replace");
        assert_eq!(names(&out), ["config.json"]);
        assert_eq!(names(root.path()), ["model"]);
        // Dropped before it was moved (a failed build): removed.
        let staging = staging_dir(&out).expect("staging");
        std::fs::write(staging.path().join("half"), b"").expect("write");
        drop(staging);
        assert_eq!(names(root.path()), ["model"]);
        assert_eq!(names(&out), ["config.json"]);
    }
}
