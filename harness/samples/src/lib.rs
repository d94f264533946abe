//! samples: labelled semantic-graph samples in a compact binary form for training.
//!
//! File layout (little-endian), version 1:
//! ```text
//! b"DIAB1\n"                    magic
//! u32 header_len, header        JSON: SampleHeader (feature names, history, scenes, count)
//! per sample:
//!   u32 scene, u32 run, f32 time, u16 nodes, u8 interactive, u8 event_kind,
//!   u16 class, f32 y_s1, f32 y_s2, f32 y_t,
//!   f32 × nodes × history × features   (node-major, oldest history step first)
//!   u8  × nodes × history              (1 = the DIA existed at that step)
//! ```
//! `run` groups samples of one scenario run: validation splits by run, never by frame.

pub mod export;
mod load;
pub mod npz;
mod recipe;

pub use load::{SampleFile, format_error, read_all};
pub use recipe::Recipe;

use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

pub const MAGIC: &[u8; 6] = b"DIAB1\n";

/// What every sample in a file shares.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SampleHeader {
    pub feature_names: Vec<String>,
    pub history: usize,
    /// Scene ids, indexed by `Sample::scene`.
    pub scenes: Vec<SceneInfo>,
    pub count: u64,
    /// Free-form provenance (commands, seeds, configuration).
    pub provenance: serde_json::Value,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneInfo {
    pub id: String,
    pub family: String,
    pub regulation: String,
}

/// One labelled graph.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    pub scene: u32,
    pub run: u32,
    pub time: f32,
    pub nodes: u16,
    pub interactive: bool,
    /// 0 crossing, 1 merge, 2 lane change, 3 stop line.
    pub event_kind: u8,
    pub class: u16,
    pub y: [f32; 3],
    /// nodes × history × features.
    pub features: Vec<f32>,
    /// nodes × history.
    pub mask: Vec<u8>,
}

#[derive(Debug, thiserror::Error)]
pub enum SampleError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {message}")]
    Format { path: PathBuf, message: String },
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> SampleError + '_ {
    move |source| SampleError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Writes samples; `finish` patches nothing (the count is in the header), so callers
/// collect first or write to a temp file and rename ([`write_to`]).
pub fn write(path: &Path, header: &SampleHeader, samples: &[Sample]) -> Result<(), SampleError> {
    let file = std::fs::File::create(path).map_err(io(path))?;
    write_to(BufWriter::new(file), path, header, samples)
}

/// As [`write`], into `w` (an atomic writer's temp file); errors name `path`.
pub fn write_to(
    mut w: impl Write,
    path: &Path,
    header: &SampleHeader,
    samples: &[Sample],
) -> Result<(), SampleError> {
    let mut header = header.clone();
    header.count = samples.len() as u64;
    let json = serde_json::to_vec(&header).map_err(|e| SampleError::Format {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    let per_node = header.history * header.feature_names.len();
    let mut buf: Vec<u8> = Vec::with_capacity(json.len() + 64);
    buf.extend_from_slice(MAGIC);
    buf.extend_from_slice(&(json.len() as u32).to_le_bytes());
    buf.extend_from_slice(&json);
    w.write_all(&buf).map_err(io(path))?;
    for s in samples {
        let n = usize::from(s.nodes);
        if s.features.len() != n * per_node || s.mask.len() != n * header.history {
            return Err(SampleError::Format {
                path: path.to_path_buf(),
                message: format!("sample at t={} has inconsistent sizes", s.time),
            });
        }
        buf.clear();
        buf.extend_from_slice(&s.scene.to_le_bytes());
        buf.extend_from_slice(&s.run.to_le_bytes());
        buf.extend_from_slice(&s.time.to_le_bytes());
        buf.extend_from_slice(&s.nodes.to_le_bytes());
        buf.push(u8::from(s.interactive));
        buf.push(s.event_kind);
        buf.extend_from_slice(&s.class.to_le_bytes());
        for y in s.y {
            buf.extend_from_slice(&y.to_le_bytes());
        }
        for f in &s.features {
            buf.extend_from_slice(&f.to_le_bytes());
        }
        buf.extend_from_slice(&s.mask);
        w.write_all(&buf).map_err(io(path))?;
    }
    w.flush().map_err(io(path))
}

/// A digest of what samples say, never of where they came from: the feature layout,
/// then every sample in order — its scene by id, family and regulation (not by index or
/// path), run, time, label and every feature and mask value. Two extractions of the same
/// scenes hash the same wherever their files and scenes live; the header's provenance
/// (commands, paths) is left out. 128 bits from two FNV-1a streams: a check of
/// reproduction, not a security boundary.
#[derive(Debug, Clone)]
pub struct ContentDigest([u64; 2]);

impl Default for ContentDigest {
    fn default() -> Self {
        Self([0xcbf2_9ce4_8422_2325, 0x6c62_272e_07bb_0142])
    }
}

impl ContentDigest {
    fn write(&mut self, bytes: &[u8]) {
        // Length-prefixed, so ("ab", "c") and ("a", "bc") differ.
        for b in (bytes.len() as u64).to_le_bytes().iter().chain(bytes) {
            for h in &mut self.0 {
                *h ^= u64::from(*b);
                *h = h.wrapping_mul(0x0100_0000_01b3);
            }
        }
    }

    /// Adds one file's samples (files in the order a model reads them).
    pub fn add(&mut self, header: &SampleHeader, samples: &[Sample]) {
        self.write(header.feature_names.join(",").as_bytes());
        self.write(&(header.history as u64).to_le_bytes());
        let mut record = Vec::new();
        for s in samples {
            let scene = header.scenes.get(s.scene as usize);
            for text in [
                scene.map_or("", |x| x.id.as_str()),
                scene.map_or("", |x| x.family.as_str()),
                scene.map_or("", |x| x.regulation.as_str()),
            ] {
                self.write(text.as_bytes());
            }
            record.clear();
            record.extend_from_slice(&s.run.to_le_bytes());
            record.extend_from_slice(&s.time.to_bits().to_le_bytes());
            record.extend_from_slice(&s.nodes.to_le_bytes());
            record.push(u8::from(s.interactive));
            record.push(s.event_kind);
            record.extend_from_slice(&s.class.to_le_bytes());
            for v in s.y.iter().chain(&s.features) {
                record.extend_from_slice(&v.to_bits().to_le_bytes());
            }
            record.extend_from_slice(&s.mask);
            self.write(&record);
        }
    }

    /// The digest of sample files' samples, files in the order given (what a trained
    /// model records as `samples_digest`), as [`ContentDigest::hex`].
    pub fn of_files(files: &[PathBuf]) -> Result<String, SampleError> {
        let mut digest = Self::default();
        for file in files {
            let (header, samples) = read(file)?;
            digest.add(&header, &samples);
        }
        Ok(digest.hex())
    }

    /// The digest as 32 hex digits.
    pub fn hex(&self) -> String {
        format!("{:016x}{:016x}", self.0[0], self.0[1])
    }
}

/// Reads a whole file.
pub fn read(path: &Path) -> Result<(SampleHeader, Vec<Sample>), SampleError> {
    let bytes = std::fs::read(path).map_err(io(path))?;
    parse(&bytes).map_err(|(offset, message)| SampleError::Format {
        path: path.to_path_buf(),
        message: format!("{message} (at byte {offset})"),
    })
}

/// The fixed part of a sample record before its features: scene, run, time, nodes,
/// interactive, event kind, class, y.
const RECORD_FIXED: usize = 4 + 4 + 4 + 2 + 1 + 1 + 2 + 3 * 4;

/// A cursor over the file's bytes: every read is checked against what is left, so a
/// corrupt size can neither overrun the buffer nor ask for an unbounded allocation.
struct Cursor<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Cursor<'a> {
    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], (usize, String)> {
        let left = self.bytes.len() - self.at;
        if n > left {
            return Err((
                self.at,
                format!("truncated: {what} needs {n} bytes, {left} left"),
            ));
        }
        let out = &self.bytes[self.at..self.at + n];
        self.at += n;
        Ok(out)
    }

    fn u32(&mut self, what: &str) -> Result<u32, (usize, String)> {
        let b = self.take(4, what)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }

    fn u16(&mut self, what: &str) -> Result<u16, (usize, String)> {
        let b = self.take(2, what)?;
        Ok(u16::from_le_bytes([b[0], b[1]]))
    }

    fn f32(&mut self, what: &str) -> Result<f32, (usize, String)> {
        self.u32(what).map(f32::from_bits)
    }
}

/// Parses a sample file's bytes; an error carries the byte offset and what is wrong.
pub fn parse(bytes: &[u8]) -> Result<(SampleHeader, Vec<Sample>), (usize, String)> {
    let mut c = Cursor { bytes, at: 0 };
    if c.take(MAGIC.len(), "the magic").ok() != Some(MAGIC.as_slice()) {
        // `extract --out FILE.jsonl` writes JSON lines, for people: say so.
        let json_lines = bytes.iter().find(|b| !b.is_ascii_whitespace()) == Some(&b'{');
        return Err((
            0,
            if json_lines {
                "JSON lines, not the binary sample format that train, score and export read: extract it again with an --out that does not end in .jsonl (e.g. FILE.diab)".into()
            } else {
                "not a diabench sample file (bad magic)".into()
            },
        ));
    }
    let len = c.u32("the header length")? as usize;
    let json = c.take(len, "the header")?;
    let header: SampleHeader =
        serde_json::from_slice(json).map_err(|e| (10, format!("bad header: {e}")))?;
    let per_node = header
        .history
        .checked_mul(header.feature_names.len())
        .filter(|&n| n > 0 && n <= 1 << 16)
        .ok_or_else(|| {
            (
                10,
                format!(
                    "bad header: {} history steps × {} features",
                    header.history,
                    header.feature_names.len()
                ),
            )
        })?;
    // Every record holds at least its fixed part: a count the bytes left cannot hold is
    // corrupt, and it bounds the allocation below.
    let left = bytes.len() - c.at;
    let count = usize::try_from(header.count).unwrap_or(usize::MAX);
    if count > left / RECORD_FIXED {
        return Err((
            c.at,
            format!(
                "the header counts {} samples, but only {left} bytes follow",
                header.count
            ),
        ));
    }
    let mut samples = Vec::with_capacity(count);
    for i in 0..count {
        let start = c.at;
        let what = format!("sample {i} of {count}");
        let scene = c.u32(&what)?;
        let run = c.u32(&what)?;
        let time = c.f32(&what)?;
        let nodes = c.u16(&what)?;
        let two = c.take(2, &what)?;
        let (interactive, event_kind) = (two[0] != 0, two[1]);
        let class = c.u16(&what)?;
        let y = [c.f32(&what)?, c.f32(&what)?, c.f32(&what)?];
        let n = usize::from(nodes);
        let features: Vec<f32> = c
            .take(n * per_node * 4, &what)?
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect();
        let mask = c.take(n * header.history, &what)?.to_vec();
        // A sample needs a DIA to insert into: no nodes is as malformed as a class past them.
        if usize::from(class) >= n
            || features.iter().any(|f| !f.is_finite())
            || y.iter().any(|v| !v.is_finite())
        {
            return Err((
                start,
                format!("sample {i}: class out of range or non-finite values"),
            ));
        }
        if scene as usize >= header.scenes.len().max(1) {
            return Err((
                start,
                format!(
                    "sample {i}: scene {scene}, but the header lists {}",
                    header.scenes.len()
                ),
            ));
        }
        samples.push(Sample {
            scene,
            run,
            time,
            nodes,
            interactive,
            event_kind,
            class,
            y,
            features,
            mask,
        });
    }
    if c.at != bytes.len() {
        return Err((
            c.at,
            format!("{} bytes after the last sample", bytes.len() - c.at),
        ));
    }
    Ok((header, samples))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn json_lines_are_named_as_such_with_what_to_do() {
        let (at, why) = parse(b"{\"scene\": 0}\n").expect_err("JSON lines");
        assert_eq!(at, 0);
        assert!(why.contains("JSON lines") && why.contains(".diab"), "{why}");
        let (_, why) = parse(b"PK\x03\x04").expect_err("a zip");
        assert!(why.contains("bad magic"), "{why}");
    }

    fn header() -> SampleHeader {
        SampleHeader {
            feature_names: vec!["a".into(), "b".into()],
            history: 2,
            scenes: vec![SceneInfo {
                id: "s".into(),
                family: "f".into(),
                regulation: "r".into(),
            }],
            count: 0,
            provenance: serde_json::json!({}),
        }
    }

    fn sample(nodes: u16) -> Sample {
        let n = usize::from(nodes);
        Sample {
            scene: 0,
            run: 3,
            time: 1.5,
            nodes,
            interactive: nodes > 1,
            event_kind: 1,
            class: nodes - 1,
            y: [1.0, 2.0, 3.0],
            features: (0..n * 4).map(|i| i as f32).collect(),
            mask: vec![1; n * 2],
        }
    }

    fn digest(header: &SampleHeader, samples: &[Sample]) -> String {
        let mut d = ContentDigest::default();
        d.add(header, samples);
        d.hex()
    }

    #[test]
    fn the_content_digest_ignores_paths_and_provenance_but_not_a_value() {
        let samples = vec![sample(1), sample(3)];
        let here = digest(&header(), &samples);
        // Extracted elsewhere: other provenance (paths, commands), the scene listed at
        // another index.
        let mut elsewhere = header();
        elsewhere.provenance = serde_json::json!({"scenarios": ["/other/place/s"]});
        elsewhere.scenes.insert(
            0,
            SceneInfo {
                id: "unused".into(),
                family: "f".into(),
                regulation: "r".into(),
            },
        );
        let moved: Vec<Sample> = samples
            .iter()
            .cloned()
            .map(|mut s| {
                s.scene = 1;
                s
            })
            .collect();
        assert_eq!(digest(&elsewhere, &moved), here);
        // One feature value, one label or the order of samples moves it.
        let mut changed = samples.clone();
        changed[1].features[5] += 1e-3;
        assert_ne!(digest(&header(), &changed), here);
        let mut relabelled = samples.clone();
        relabelled[1].y[0] = 1.5;
        assert_ne!(digest(&header(), &relabelled), here);
        let reversed: Vec<Sample> = samples.iter().rev().cloned().collect();
        assert_ne!(digest(&header(), &reversed), here);
        assert_eq!(here.len(), 32);
    }

    #[test]
    fn round_trip() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("s.diab");
        let samples = vec![sample(1), sample(3)];
        write(&path, &header(), &samples).expect("write");
        let (h, back) = read(&path).expect("read");
        assert_eq!(h.count, 2);
        assert_eq!(back, samples);
    }

    #[test]
    fn a_sample_without_nodes_or_with_its_class_past_them_is_an_error() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("s.diab");
        let mut empty = sample(1);
        empty.nodes = 0;
        empty.class = 0;
        empty.features.clear();
        empty.mask.clear();
        let mut past = sample(2);
        past.class = 2;
        for bad in [empty, past] {
            write(&path, &header(), &[sample(2), bad]).expect("write");
            let err = read(&path).expect_err("malformed").to_string();
            assert!(err.contains("s.diab") && err.contains("sample 1"), "{err}");
        }
    }

    #[test]
    fn truncated_and_foreign_files_are_errors_naming_the_file() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("s.diab");
        write(&path, &header(), &[sample(2)]).expect("write");
        let bytes = std::fs::read(&path).expect("read");
        std::fs::write(&path, &bytes[..bytes.len() - 3]).expect("cut");
        let err = read(&path).expect_err("truncated").to_string();
        assert!(err.contains("s.diab") && err.contains("truncated"), "{err}");
        std::fs::write(&path, b"hello world").expect("write");
        assert!(
            read(&path)
                .expect_err("foreign")
                .to_string()
                .contains("magic")
        );
    }
}
