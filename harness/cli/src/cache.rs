//! The content-addressed cache of `bench`'s artefacts: generated scenes, extracted
//! samples, trained models and scene runs. An artefact's key hashes everything that
//! determines it — the `diabench` binary itself (so a rebuild never serves stale
//! results), the command that makes it, and the *content* (not the path) of every file
//! or folder that command reads — so a second `bench` with nothing changed copies
//! instead of recomputing, and anything changed misses.
//!
//! Where: `$DIABENCH_CACHE`, else `$XDG_CACHE_HOME/diabench`, else `~/.cache/diabench`;
//! `DIABENCH_CACHE=off` or `bench --no-cache` bypasses it. Entries are written to a
//! temporary name and renamed, so a killed run leaves no half entry.

use std::collections::BTreeMap;
use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use anyhow::Context;
use serde::{Deserialize, Serialize};
use sim_api::Fnv1a;

/// The environment variable naming the cache folder (`off` disables it).
pub const CACHE_ENV: &str = "DIABENCH_CACHE";

/// What kind of artefact an entry holds (its folder in the cache).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Kind {
    Scene,
    Samples,
    Model,
    Run,
}

impl Kind {
    fn name(self) -> &'static str {
        match self {
            Kind::Scene => "scenes",
            Kind::Samples => "samples",
            Kind::Model => "models",
            Kind::Run => "runs",
        }
    }
}

/// Hits and misses of one kind; the names of what came from the cache.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct KindStats {
    pub hits: u64,
    pub misses: u64,
    pub from_cache: Vec<String>,
}

/// A 128-bit content key, as hex.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub struct Key(String);

/// Two FNV-1a streams with different offsets: 128 bits, so accidental collisions
/// between artefacts are out of reach (this is a cache, not a security boundary).
#[derive(Debug, Clone)]
struct Hasher(Fnv1a, Fnv1a);

impl Hasher {
    fn new() -> Self {
        Self(Fnv1a::default(), Fnv1a::from_state(0x6c62_272e_07bb_0142))
    }

    fn write(&mut self, bytes: &[u8]) -> &mut Self {
        // Length-prefixed: ("ab", "c") and ("a", "bc") differ.
        let len = (bytes.len() as u64).to_le_bytes();
        self.0.write(&len).write(bytes);
        self.1.write(&len).write(bytes);
        self
    }

    fn key(&self) -> Key {
        Key(format!("{:016x}{:016x}", self.0.finish(), self.1.finish()))
    }
}

/// Hashes a file's bytes, or a folder's relative names and files (sorted), into `h`.
fn hash_path(h: &mut Hasher, path: &Path) -> anyhow::Result<()> {
    if path.is_dir() {
        let mut entries: Vec<PathBuf> = std::fs::read_dir(path)
            .with_context(|| format!("{}: cannot list", path.display()))?
            .filter_map(Result::ok)
            .map(|e| e.path())
            .collect();
        entries.sort();
        h.write(b"dir");
        for entry in entries {
            h.write(entry.file_name().map_or(&[][..], |n| n.as_encoded_bytes()));
            hash_path(h, &entry)?;
        }
    } else {
        let bytes =
            std::fs::read(path).with_context(|| format!("{}: cannot read", path.display()))?;
        h.write(b"file").write(&bytes);
    }
    Ok(())
}

/// The 128-bit content digest of a file, or of a folder's names and files: what a run
/// result records of each model and Python file it was made with (never their paths).
pub fn content_digest(path: &Path) -> anyhow::Result<String> {
    let mut h = Hasher::new();
    hash_path(&mut h, path)?;
    Ok(h.key().0)
}

/// The cache, and what this run took from it.
#[derive(Debug)]
pub struct Cache {
    root: Option<PathBuf>,
    /// The hash of the running binary (every key starts with it).
    build: Key,
    stats: Mutex<BTreeMap<Kind, KindStats>>,
}

impl Cache {
    /// The cache of this machine, or a disabled one (`no_cache`, or `DIABENCH_CACHE=off`).
    pub fn open(no_cache: bool) -> anyhow::Result<Self> {
        let root = match std::env::var_os(CACHE_ENV) {
            _ if no_cache => None,
            Some(v) if v == "off" => None,
            Some(v) => Some(PathBuf::from(v)),
            None => std::env::var_os("XDG_CACHE_HOME")
                .map(PathBuf::from)
                .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache")))
                .map(|base| base.join("diabench")),
        };
        let build = match &root {
            Some(_) => {
                let exe = std::env::current_exe().context("cannot find the diabench binary")?;
                let mut h = Hasher::new();
                hash_path(&mut h, &exe)?;
                h.key()
            }
            None => Key(String::new()),
        };
        Ok(Self {
            root,
            build,
            stats: Mutex::new(BTreeMap::new()),
        })
    }

    pub fn enabled(&self) -> bool {
        self.root.is_some()
    }

    /// The key of what a worker command makes: the binary, then every argument, each
    /// token of it (split at `,`, `=`, `:`) that names an existing file or folder
    /// replaced by its content's hash — except the value of `--out`, the output.
    pub fn key_of_command(&self, kind: Kind, args: &[OsString]) -> anyhow::Result<Key> {
        use crate::workers::Piece;
        let mut h = Hasher::new();
        h.write(self.build.0.as_bytes())
            .write(kind.name().as_bytes());
        for arg in crate::workers::pieces(args) {
            h.write(b"arg");
            for piece in arg {
                match piece {
                    Piece::Input(path) => hash_path(&mut h, &path)?,
                    Piece::Text(text) => {
                        h.write(text.as_bytes());
                    }
                    Piece::Output(_) => {}
                }
            }
        }
        Ok(h.key())
    }

    fn entry(&self, kind: Kind, key: &Key) -> Option<PathBuf> {
        self.root.as_ref().map(|r| r.join(kind.name()).join(&key.0))
    }

    /// Copies the cached artefact `name` of `key` to `target`; whether it was there.
    /// Counted as a hit or a miss of `kind`.
    pub fn fetch(&self, kind: Kind, key: &Key, name: &str, target: &Path) -> anyhow::Result<bool> {
        let Some(entry) = self.entry(kind, key) else {
            return Ok(false);
        };
        let cached = entry.join("artefact");
        let mut hit = cached.exists();
        if hit && let Err(why) = verify(&entry) {
            // Never served: an entry edited or cut short after it was stored would
            // change or fail results. It is a miss, recomputed and stored anew.
            eprintln!(
                "warning: cache entry {} ({name}) {why}; it is recomputed",
                entry.display()
            );
            remove(&entry)?;
            hit = false;
        }
        if hit {
            if target.exists() {
                remove(target)?;
            }
            if let Some(parent) = target.parent() {
                std::fs::create_dir_all(parent)
                    .with_context(|| format!("{}: cannot create", parent.display()))?;
            }
            copy(&cached, target)?;
        }
        if let Ok(mut stats) = self.stats.lock() {
            let s = stats.entry(kind).or_default();
            if hit {
                s.hits += 1;
                s.from_cache.push(name.to_owned());
            } else {
                s.misses += 1;
            }
        }
        Ok(hit)
    }

    /// Stores `artefact` (a file or a folder) under `key`, atomically; an existing
    /// entry is kept.
    pub fn store(&self, kind: Kind, key: &Key, artefact: &Path) -> anyhow::Result<()> {
        let Some(entry) = self.entry(kind, key) else {
            return Ok(());
        };
        if entry.exists() {
            return Ok(());
        }
        let parent = entry.parent().unwrap_or(Path::new("."));
        std::fs::create_dir_all(parent)
            .with_context(|| format!("{}: cannot create the cache", parent.display()))?;
        let staging = parent.join(format!(".tmp-{}-{}", key.0, std::process::id()));
        if staging.exists() {
            remove(&staging)?;
        }
        std::fs::create_dir_all(&staging)
            .with_context(|| format!("{}: cannot create", staging.display()))?;
        copy(artefact, &staging.join("artefact"))?;
        let digest = content_digest(&staging.join("artefact"))?;
        std::fs::write(staging.join(DIGEST_FILE), &digest)
            .with_context(|| format!("{}: cannot write", staging.display()))?;
        if std::fs::rename(&staging, &entry).is_err() {
            // Another run stored the same key first: theirs is as good.
            remove(&staging)?;
        }
        Ok(())
    }

    /// What this run took from the cache, by kind.
    pub fn stats(&self) -> BTreeMap<String, KindStats> {
        self.stats
            .lock()
            .map(|s| {
                s.iter()
                    .map(|(k, v)| {
                        let mut v = v.clone();
                        v.from_cache.sort();
                        (k.name().to_owned(), v)
                    })
                    .collect()
            })
            .unwrap_or_default()
    }
}

/// The file beside an entry's artefact that holds the artefact's content digest,
/// written when it is stored and checked when it is read.
const DIGEST_FILE: &str = "digest";

/// Whether an entry's artefact still has the digest recorded when it was stored; why
/// not, otherwise (an entry of a version that recorded none is not trusted either).
fn verify(entry: &Path) -> Result<(), String> {
    let recorded = std::fs::read_to_string(entry.join(DIGEST_FILE))
        .map_err(|_| "records no digest of its content".to_owned())?;
    let now =
        content_digest(&entry.join("artefact")).map_err(|e| format!("cannot be read ({e:#})"))?;
    if now == recorded.trim() {
        Ok(())
    } else {
        Err(format!(
            "does not match the digest recorded when it was stored (edited or cut short: {now} against {})",
            recorded.trim()
        ))
    }
}

fn remove(path: &Path) -> anyhow::Result<()> {
    if path.is_dir() {
        std::fs::remove_dir_all(path)
    } else {
        std::fs::remove_file(path)
    }
    .with_context(|| format!("{}: cannot remove", path.display()))
}

/// Copies a file, or a folder recursively.
fn copy(from: &Path, to: &Path) -> anyhow::Result<()> {
    if from.is_dir() {
        std::fs::create_dir_all(to).with_context(|| format!("{}: cannot create", to.display()))?;
        for entry in std::fs::read_dir(from)
            .with_context(|| format!("{}: cannot list", from.display()))?
            .filter_map(Result::ok)
        {
            copy(&entry.path(), &to.join(entry.file_name()))?;
        }
    } else {
        std::fs::copy(from, to)
            .with_context(|| format!("{} → {}: cannot copy", from.display(), to.display()))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cache(dir: &Path) -> Cache {
        Cache {
            root: Some(dir.to_path_buf()),
            build: Key("build".into()),
            stats: Mutex::new(BTreeMap::new()),
        }
    }

    #[test]
    fn a_command_is_keyed_by_the_content_it_reads_not_by_paths_or_its_output() {
        let dir = tempfile::tempdir().expect("tempdir");
        let c = cache(&dir.path().join("cache"));
        let (a, b) = (dir.path().join("a.txt"), dir.path().join("b.txt"));
        std::fs::write(&a, "same").expect("write");
        std::fs::write(&b, "same").expect("write");
        let key = |input: &Path, out: &str| {
            let args: Vec<OsString> = vec![
                "extract".into(),
                input.as_os_str().into(),
                "--out".into(),
                out.into(),
            ];
            c.key_of_command(Kind::Samples, &args).expect("key")
        };
        assert_eq!(
            key(&a, "x"),
            key(&b, "y"),
            "same content, other path and output"
        );
        std::fs::write(&b, "changed").expect("write");
        assert_ne!(key(&a, "x"), key(&b, "x"));
        // Inside a predictor list too.
        let list =
            |p: &Path| -> Vec<OsString> { vec![format!("cv,mine=sgn:{}", p.display()).into()] };
        assert_ne!(
            c.key_of_command(Kind::Run, &list(&a)).expect("key"),
            c.key_of_command(Kind::Run, &list(&b)).expect("key")
        );
    }

    #[test]
    fn a_stored_folder_comes_back_and_misses_and_hits_are_counted() {
        let dir = tempfile::tempdir().expect("tempdir");
        let c = cache(&dir.path().join("cache"));
        let art = dir.path().join("model");
        std::fs::create_dir_all(art.join("sub")).expect("mkdir");
        std::fs::write(art.join("sub/w.bin"), [1u8, 2, 3]).expect("write");
        let key = c
            .key_of_command(Kind::Model, &["train".into()])
            .expect("key");
        let target = dir.path().join("out/model");
        assert!(!c.fetch(Kind::Model, &key, "m", &target).expect("fetch"));
        c.store(Kind::Model, &key, &art).expect("store");
        assert!(c.fetch(Kind::Model, &key, "m", &target).expect("fetch"));
        assert_eq!(
            std::fs::read(target.join("sub/w.bin")).expect("read"),
            [1, 2, 3]
        );
        let stats = c.stats();
        assert_eq!(
            stats["models"],
            KindStats {
                hits: 1,
                misses: 1,
                from_cache: vec!["m".into()],
            }
        );
        // An entry edited after it was stored, or cut short, is a miss and goes away;
        // storing again restores it.
        let stored = dir
            .path()
            .join("cache/models")
            .join(&key.0)
            .join("artefact");
        for damage in [&b"edited"[..], &[1u8][..]] {
            std::fs::write(stored.join("sub/w.bin"), damage).expect("damage");
            assert!(!c.fetch(Kind::Model, &key, "m", &target).expect("fetch"));
            assert!(!stored.exists(), "the damaged entry is removed");
            c.store(Kind::Model, &key, &art).expect("store");
            assert!(c.fetch(Kind::Model, &key, "m", &target).expect("fetch"));
        }
        // An entry that records no digest is not trusted either.
        std::fs::remove_file(stored.parent().expect("entry").join(DIGEST_FILE)).expect("rm");
        assert!(!c.fetch(Kind::Model, &key, "m", &target).expect("fetch"));
        // A disabled cache neither finds nor stores.
        let off = Cache {
            root: None,
            build: Key(String::new()),
            stats: Mutex::new(BTreeMap::new()),
        };
        assert!(!off.fetch(Kind::Model, &key, "m", &target).expect("fetch"));
    }
}
