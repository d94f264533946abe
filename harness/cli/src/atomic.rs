//! Atomic file writes for the commands: `sim_api::fs`'s (a temp file in the same folder,
//! renamed over the target), with anyhow errors so a command's `?` and its closures need
//! no annotation.

use std::path::Path;

pub fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    Ok(sim_api::fs::write_atomic(path, bytes)?)
}

/// As [`write_atomic`], for outputs too large to hold in memory: `write` streams into
/// the temp file (seekable); on any error the temp file is removed and `path` is left as
/// it was.
pub fn write_atomic_with(
    path: &Path,
    write: impl FnOnce(&mut std::fs::File) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    sim_api::fs::write_atomic_with(path, write)
}
