//! Atomic file writes: write a sibling temp file, then rename, so a crash or an error
//! never leaves a half-written output.

use std::path::Path;

use anyhow::Context;

pub fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    write_atomic_with(path, |mut file| {
        use std::io::Write;
        file.write_all(bytes)
            .with_context(|| format!("{}: cannot write", path.display()))
    })
}

/// As [`write_atomic`], for outputs too large to hold in memory: `write` streams into
/// the sibling temp file (a seekable `File`); on any error the temp file is removed and
/// `path` is left as it was.
pub fn write_atomic_with(
    path: &Path,
    write: impl FnOnce(std::fs::File) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir)
        .with_context(|| format!("{}: cannot create the folder", dir.display()))?;
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("out");
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    let result = std::fs::File::create(&tmp)
        .with_context(|| format!("{}: cannot write", tmp.display()))
        .and_then(write)
        .and_then(|()| {
            std::fs::rename(&tmp, path).with_context(|| format!("{}: cannot write", path.display()))
        });
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

#[cfg(test)]
mod tests {
    use std::io::Write;

    use super::*;

    #[test]
    fn a_failed_streaming_write_leaves_the_old_file_and_no_temp_file() {
        let dir = std::env::temp_dir().join(format!("diabench-atomic-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let path = dir.join("out.npz");
        write_atomic(&path, b"old").expect("first write");
        let err = write_atomic_with(&path, |mut f| {
            f.write_all(b"half")?;
            anyhow::bail!("stopped halfway")
        })
        .expect_err("fails");
        assert!(err.to_string().contains("halfway"), "{err}");
        assert_eq!(std::fs::read(&path).expect("read"), b"old");
        let names: Vec<_> = std::fs::read_dir(&dir)
            .expect("dir")
            .map(|e| e.expect("entry").file_name())
            .collect();
        assert_eq!(names, ["out.npz"]);
        write_atomic_with(&path, |mut f| Ok(f.write_all(b"new")?)).expect("second write");
        assert_eq!(std::fs::read(&path).expect("read"), b"new");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
