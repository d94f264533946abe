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

use std::io::{BufReader, BufWriter, Read, Write};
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
/// collect first or write to a temp file and rename.
pub fn write(path: &Path, header: &SampleHeader, samples: &[Sample]) -> Result<(), SampleError> {
    let file = std::fs::File::create(path).map_err(io(path))?;
    let mut w = BufWriter::new(file);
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

/// Reads a whole file.
pub fn read(path: &Path) -> Result<(SampleHeader, Vec<Sample>), SampleError> {
    let file = std::fs::File::open(path).map_err(io(path))?;
    let mut r = BufReader::new(file);
    let bad = |message: String| SampleError::Format {
        path: path.to_path_buf(),
        message,
    };
    let mut magic = [0u8; 6];
    r.read_exact(&mut magic)
        .map_err(|_| bad("too short to be a sample file".into()))?;
    if &magic != MAGIC {
        return Err(bad("not a diabench sample file (bad magic)".into()));
    }
    let len = read_u32(&mut r).map_err(|_| bad("truncated header".into()))? as usize;
    let mut json = vec![0u8; len];
    r.read_exact(&mut json)
        .map_err(|_| bad("truncated header".into()))?;
    let header: SampleHeader =
        serde_json::from_slice(&json).map_err(|e| bad(format!("bad header: {e}")))?;
    let per_node = header.history * header.feature_names.len();
    let mut samples = Vec::with_capacity(usize::try_from(header.count).unwrap_or(0).min(1 << 24));
    for i in 0..header.count {
        let truncated = |_| bad(format!("truncated at sample {i} of {}", header.count));
        let scene = read_u32(&mut r).map_err(truncated)?;
        let run = read_u32(&mut r).map_err(truncated)?;
        let time = f32::from_bits(read_u32(&mut r).map_err(truncated)?);
        let nodes = read_u16(&mut r).map_err(truncated)?;
        let mut two = [0u8; 2];
        r.read_exact(&mut two).map_err(truncated)?;
        let class = read_u16(&mut r).map_err(truncated)?;
        let mut y = [0f32; 3];
        for v in &mut y {
            *v = f32::from_bits(read_u32(&mut r).map_err(truncated)?);
        }
        let n = usize::from(nodes);
        let mut raw = vec![0u8; n * per_node * 4];
        r.read_exact(&mut raw).map_err(truncated)?;
        let features: Vec<f32> = raw
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        let mut mask = vec![0u8; n * header.history];
        r.read_exact(&mut mask).map_err(truncated)?;
        // A sample needs a DIA to insert into: no nodes is as malformed as a class past them.
        if usize::from(class) >= n
            || features.iter().any(|f| !f.is_finite())
            || y.iter().any(|v| !v.is_finite())
        {
            return Err(bad(format!(
                "sample {i}: class out of range or non-finite values"
            )));
        }
        samples.push(Sample {
            scene,
            run,
            time,
            nodes,
            interactive: two[0] != 0,
            event_kind: two[1],
            class,
            y,
            features,
            mask,
        });
    }
    Ok((header, samples))
}

fn read_u32(r: &mut impl Read) -> std::io::Result<u32> {
    let mut b = [0u8; 4];
    r.read_exact(&mut b)?;
    Ok(u32::from_le_bytes(b))
}

fn read_u16(r: &mut impl Read) -> std::io::Result<u16> {
    let mut b = [0u8; 2];
    r.read_exact(&mut b)?;
    Ok(u16::from_le_bytes(b))
}

#[cfg(test)]
mod tests {
    use super::*;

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
