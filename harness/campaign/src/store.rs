//! The verified store: a content-addressed cache of the campaign's artefacts
//! (generated scenes, extracted samples, trained models, scene runs) and, in OUT, the
//! journal `--resume` reads.
//!
//! A task's key is BLAKE3 over the `diabench` binary's digest (a rebuild never serves
//! stale results), the task's kind, and its command with every file or folder it reads
//! replaced by that input's content digest (never its path) and its output left out.
//! Each entry records its artefact's digest when stored and is verified when read: an
//! entry edited or cut short is a miss, recomputed, with one warning naming it.
//! `--resume` is the same check against OUT: the journal records each finished task's
//! key and output digest, and a task is reused only when both still match.
//!
//! Where: `$DIABENCH_CACHE`, else `$XDG_CACHE_HOME/diabench`, else `~/.cache/diabench`;
//! `DIABENCH_CACHE=off` or `bench --no-cache` bypasses it. Entries are staged under a
//! temporary name and renamed, so a killed run leaves no half entry.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use anyhow::Context;
use serde::{Deserialize, Serialize};

use crate::task::{Command, Kind, Piece};

/// The environment variable naming the cache folder (`off` disables it).
pub const CACHE_ENV: &str = "DIABENCH_CACHE";

/// Hits and misses of one kind; the names of what came from the cache.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct KindStats {
    pub hits: u64,
    pub misses: u64,
    pub from_cache: Vec<String>,
}

/// A task's key (BLAKE3, hex).
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Key(pub String);

/// Length-prefixed writes: ("ab", "c") and ("a", "bc") differ.
fn write(h: &mut blake3::Hasher, bytes: &[u8]) {
    h.update(&(bytes.len() as u64).to_le_bytes());
    h.update(bytes);
}

/// Hashes a file's bytes, or a folder's relative names and files (sorted), into `h`.
fn hash_path(h: &mut blake3::Hasher, path: &Path) -> anyhow::Result<()> {
    if path.is_dir() {
        let mut entries: Vec<PathBuf> = std::fs::read_dir(path)
            .with_context(|| format!("{}: cannot list", path.display()))?
            .filter_map(Result::ok)
            .map(|e| e.path())
            .collect();
        entries.sort();
        write(h, b"dir");
        for entry in entries {
            write(
                h,
                entry.file_name().map_or(&[][..], |n| n.as_encoded_bytes()),
            );
            hash_path(h, &entry)?;
        }
    } else {
        let bytes =
            std::fs::read(path).with_context(|| format!("{}: cannot read", path.display()))?;
        write(h, b"file");
        write(h, &bytes);
    }
    Ok(())
}

/// The content digest (BLAKE3, hex) of a file, or of a folder's names and files: what
/// a run result records of each model and Python file it was made with, and what the
/// store and the journal check.
pub fn content_digest(path: &Path) -> anyhow::Result<String> {
    let mut h = blake3::Hasher::new();
    hash_path(&mut h, path)?;
    Ok(h.finalize().to_hex().to_string())
}

/// The store, and what this run took from it.
#[derive(Debug)]
pub struct Store {
    root: Option<PathBuf>,
    /// The running binary's digest (every key starts with it).
    build: String,
    /// Input digests, each computed once (an input never changes once made).
    digests: Mutex<BTreeMap<PathBuf, String>>,
    stats: Mutex<BTreeMap<&'static str, KindStats>>,
}

impl Store {
    /// The cache of this machine, or a disabled one (`no_cache`, or `DIABENCH_CACHE=off`);
    /// `exe` is the binary whose digest starts every key.
    pub fn open(no_cache: bool, exe: &Path) -> anyhow::Result<Self> {
        let root = match std::env::var_os(CACHE_ENV) {
            _ if no_cache => None,
            Some(v) if v == "off" => None,
            Some(v) => Some(PathBuf::from(v)),
            None => std::env::var_os("XDG_CACHE_HOME")
                .map(PathBuf::from)
                .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache")))
                .map(|base| base.join("diabench")),
        };
        Ok(Self {
            root,
            build: content_digest(exe)?,
            digests: Mutex::new(BTreeMap::new()),
            stats: Mutex::new(BTreeMap::new()),
        })
    }

    pub fn enabled(&self) -> bool {
        self.root.is_some()
    }

    fn digest_of(&self, path: &Path) -> anyhow::Result<String> {
        if let Some(d) = self.digests.lock().ok().and_then(|m| m.get(path).cloned()) {
            return Ok(d);
        }
        let d = content_digest(path)?;
        if let Ok(mut m) = self.digests.lock() {
            m.insert(path.to_path_buf(), d.clone());
        }
        Ok(d)
    }

    /// The key of a task's command (its inputs must exist).
    pub fn key(&self, kind: Kind, command: &Command) -> anyhow::Result<Key> {
        let mut h = blake3::Hasher::new();
        write(&mut h, self.build.as_bytes());
        write(&mut h, format!("{kind:?}").as_bytes());
        for arg in &command.args {
            write(&mut h, b"arg");
            for piece in arg {
                match piece {
                    Piece::Text(text) => write(&mut h, text.as_bytes()),
                    Piece::Input(path) => write(&mut h, self.digest_of(path)?.as_bytes()),
                    Piece::Output(_) => {}
                }
            }
        }
        for path in &command.also_reads {
            write(&mut h, b"reads");
            write(&mut h, self.digest_of(path)?.as_bytes());
        }
        Ok(Key(h.finalize().to_hex().to_string()))
    }

    fn entry(&self, folder: &str, key: &Key) -> Option<PathBuf> {
        self.root.as_ref().map(|r| r.join(folder).join(&key.0))
    }

    /// Copies the cached artefact of `key` to `target`; whether it was there (and
    /// intact). Counted as a hit or a miss of `kind`.
    pub fn fetch(&self, kind: Kind, key: &Key, name: &str, target: &Path) -> anyhow::Result<bool> {
        let Some(folder) = kind.store_folder() else {
            return Ok(false);
        };
        let Some(entry) = self.entry(folder, key) else {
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
            let s = stats.entry(folder).or_default();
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
        let Some(entry) = kind.store_folder().and_then(|f| self.entry(f, key)) else {
            return Ok(());
        };
        if entry.exists() {
            return Ok(());
        }
        let parent = entry.parent().unwrap_or(Path::new("."));
        std::fs::create_dir_all(parent)
            .with_context(|| format!("{}: cannot create the cache", parent.display()))?;
        let staging = tempfile::Builder::new()
            .prefix(&format!(".tmp-{}-", key.0))
            .tempdir_in(parent)
            .with_context(|| format!("{}: cannot stage an entry", parent.display()))?;
        copy(artefact, &staging.path().join("artefact"))?;
        let digest = content_digest(&staging.path().join("artefact"))?;
        std::fs::write(staging.path().join(DIGEST_FILE), &digest)
            .with_context(|| format!("{}: cannot write", staging.path().display()))?;
        // Another run may have stored the same key first: theirs is as good, and the
        // staging folder goes away with `staging`.
        let _ = std::fs::rename(staging.path(), &entry);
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
                        ((*k).to_owned(), v)
                    })
                    .collect()
            })
            .unwrap_or_default()
    }
}

/// What `--resume` trusts in OUT: each finished task's output, key and output digest,
/// one JSON line each (OUT/.diabench/journal.jsonl), appended as tasks finish so a
/// killed run keeps what it did.
#[derive(Debug)]
pub struct Journal {
    file: PathBuf,
    done: BTreeMap<PathBuf, (Key, String)>,
}

#[derive(Debug, Serialize, Deserialize)]
struct Entry {
    output: PathBuf,
    key: Key,
    digest: String,
}

impl Journal {
    /// OUT's journal: read when resuming, else started afresh.
    pub fn open(out: &Path, resume: bool) -> anyhow::Result<Self> {
        let file = out.join(".diabench").join("journal.jsonl");
        let mut done = BTreeMap::new();
        if resume && let Ok(text) = std::fs::read_to_string(&file) {
            // A line cut short by a kill is not an entry.
            for entry in text
                .lines()
                .filter_map(|l| serde_json::from_str::<Entry>(l).ok())
            {
                done.insert(entry.output, (entry.key, entry.digest));
            }
        } else if file.exists() {
            std::fs::remove_file(&file)
                .with_context(|| format!("{}: cannot remove", file.display()))?;
        }
        Ok(Self { file, done })
    }

    /// Whether `output` was made by a task of `key` and is as it was made.
    pub fn is_done(&self, output: &Path, key: &Key) -> bool {
        self.done.get(output).is_some_and(|(k, digest)| {
            k == key && content_digest(output).is_ok_and(|now| &now == digest)
        })
    }

    /// Records that the task of `key` made `output`.
    pub fn record(&mut self, output: &Path, key: &Key) -> anyhow::Result<()> {
        let digest = content_digest(output)?;
        let line = serde_json::to_string(&Entry {
            output: output.to_path_buf(),
            key: key.clone(),
            digest: digest.clone(),
        })?;
        if let Some(parent) = self.file.parent() {
            std::fs::create_dir_all(parent)
                .with_context(|| format!("{}: cannot create", parent.display()))?;
        }
        let mut f = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&self.file)
            .with_context(|| format!("{}: cannot open", self.file.display()))?;
        writeln!(f, "{line}").with_context(|| format!("{}: cannot write", self.file.display()))?;
        self.done
            .insert(output.to_path_buf(), (key.clone(), digest));
        Ok(())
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

    fn store(dir: &Path) -> Store {
        Store {
            root: Some(dir.to_path_buf()),
            build: "build".into(),
            digests: Mutex::new(BTreeMap::new()),
            stats: Mutex::new(BTreeMap::new()),
        }
    }

    fn extract(input: &Path, out: &str) -> Command {
        Command {
            args: vec![
                vec![Piece::Text("extract".into())],
                vec![Piece::Input(input.to_path_buf())],
                vec![Piece::Text("--out".into())],
                vec![Piece::Output(out.into())],
            ],
            also_reads: vec![],
        }
    }

    #[test]
    fn a_command_is_keyed_by_the_content_it_reads_not_by_paths_or_its_output() {
        let dir = tempfile::tempdir().expect("tempdir");
        let (a, b) = (dir.path().join("a.txt"), dir.path().join("b.txt"));
        std::fs::write(&a, "same").expect("write");
        std::fs::write(&b, "same").expect("write");
        let key = |input: &Path, out: &str| {
            // A fresh store each time: digests are remembered within one.
            store(&dir.path().join("cache"))
                .key(Kind::Extract, &extract(input, out))
                .expect("key")
        };
        assert_eq!(
            key(&a, "x"),
            key(&b, "y"),
            "same content, other path and output"
        );
        std::fs::write(&b, "changed").expect("write");
        assert_ne!(key(&a, "x"), key(&b, "x"));
        // What a command reads unnamed counts too, and so does its kind.
        let s = store(&dir.path().join("cache"));
        let mut reading = extract(&a, "x");
        reading.also_reads.push(b.clone());
        assert_ne!(s.key(Kind::Extract, &reading).expect("key"), key(&a, "x"));
        assert_ne!(
            s.key(Kind::Run, &extract(&a, "x")).expect("key"),
            s.key(Kind::Extract, &extract(&a, "x")).expect("key")
        );
    }

    #[test]
    fn a_stored_folder_comes_back_and_a_damaged_entry_is_a_miss() {
        let dir = tempfile::tempdir().expect("tempdir");
        let c = store(&dir.path().join("cache"));
        let art = dir.path().join("model");
        std::fs::create_dir_all(art.join("sub")).expect("mkdir");
        std::fs::write(art.join("sub/w.bin"), [1u8, 2, 3]).expect("write");
        let key = Key("k".into());
        let target = dir.path().join("out/model");
        assert!(!c.fetch(Kind::Train, &key, "m", &target).expect("fetch"));
        c.store(Kind::Train, &key, &art).expect("store");
        assert!(c.fetch(Kind::Train, &key, "m", &target).expect("fetch"));
        assert_eq!(
            std::fs::read(target.join("sub/w.bin")).expect("read"),
            [1, 2, 3]
        );
        assert_eq!(
            c.stats()["models"],
            KindStats {
                hits: 1,
                misses: 1,
                from_cache: vec!["m".into()],
            }
        );
        // An entry edited after it was stored, or cut short, is a miss and goes away;
        // storing again restores it.
        let stored = dir.path().join("cache/models/k/artefact");
        for damage in [&b"edited"[..], &[1u8][..]] {
            std::fs::write(stored.join("sub/w.bin"), damage).expect("damage");
            assert!(!c.fetch(Kind::Train, &key, "m", &target).expect("fetch"));
            assert!(!stored.exists(), "the damaged entry is removed");
            c.store(Kind::Train, &key, &art).expect("store");
            assert!(c.fetch(Kind::Train, &key, "m", &target).expect("fetch"));
        }
        // An entry that records no digest is not trusted either.
        std::fs::remove_file(dir.path().join("cache/models/k").join(DIGEST_FILE)).expect("rm");
        assert!(!c.fetch(Kind::Train, &key, "m", &target).expect("fetch"));
        // A disabled store neither finds nor stores.
        let off = Store {
            root: None,
            ..store(dir.path())
        };
        assert!(!off.fetch(Kind::Train, &key, "m", &target).expect("fetch"));
    }

    #[test]
    fn resume_trusts_an_output_only_with_its_key_and_its_content() {
        let dir = tempfile::tempdir().expect("tempdir");
        let out = dir.path().join("r.json");
        std::fs::write(&out, "{}").expect("write");
        let key = Key("k".into());
        Journal::open(dir.path(), false)
            .expect("journal")
            .record(&out, &key)
            .expect("record");
        let resumed = Journal::open(dir.path(), true).expect("journal");
        assert!(resumed.is_done(&out, &key));
        assert!(
            !resumed.is_done(&out, &Key("other".into())),
            "made otherwise"
        );
        std::fs::write(&out, "{ }").expect("edit");
        assert!(!resumed.is_done(&out, &key), "changed since");
        // Not resuming starts afresh.
        let fresh = Journal::open(dir.path(), false).expect("journal");
        std::fs::write(&out, "{}").expect("write");
        assert!(!fresh.is_done(&out, &key));
    }
}
