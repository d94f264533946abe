//! Labelled samples for training elsewhere (`diabench export`), as one numpy `.npz` that
//! `numpy.load` reads with no project code (`diabench.data.load_npz` wraps it; see
//! README "Exporting samples").
//!
//! The graphs of every input file, in order (file by file, each file's samples as
//! stored), laid out ragged ("CSR"): graph `g` owns the node rows
//! `graph_offsets[g]:graph_offsets[g + 1]` of `features` and `mask`. `N` = nodes over
//! all graphs, `G` = graphs, `H` = history steps, `F` = features, `S` = scenes,
//! `D` = input files. Arrays (format version 1):
//!
//! | name | dtype | shape | holds |
//! |---|---|---|---|
//! | `format_version` | int64 | `()` | 1; bumped when a name, dtype or meaning changes |
//! | `features` | float32 | `[N, H, F]` | each node's Table I features, oldest step first, raw units |
//! | `mask` | uint8 | `[N, H]` | 1 = the DIA existed at that step (else the value repeats a newer step's) |
//! | `graph_offsets` | int64 | `[G + 1]` | `0`, …, `N`; every graph has ≥ 1 node, node 0 is the ego's own front gap |
//! | `label_class` | int64 | `[G]` | index of the inserted DIA within its graph (`0 ≤ c < nodes`) |
//! | `y` | float32 | `[G, 3]` | `y_s1` (m), `y_s2` (m), `y_t` (s) |
//! | `time` | float32 | `[G]` | simulation time of the frame (s) |
//! | `scene` | int32 | `[G]` | index into `scene_id`, `scene_family`, `scene_regulation` |
//! | `run` | int32 | `[G]` | the scenario run: split train/validation by it, never by frame; unique across files |
//! | `file` | int32 | `[G]` | index into `file_names` and `file_provenance` |
//! | `interactive` | bool | `[G]` | the graph has ≥ 2 candidate DIAs |
//! | `event_kind` | uint8 | `[G]` | index into `event_kind_names` |
//! | `feature_names` | unicode | `[F]` | the last axis of `features` (`l`, `theta`, `v_f`, …) |
//! | `event_kind_names` | unicode | `[4]` | `crossing`, `merge`, `lane_change`, `stop_line` |
//! | `scene_id`, `scene_family`, `scene_regulation` | unicode | `[S]` | the scenes; files that list the same scene share its index |
//! | `file_names` | unicode | `[D]` | the input files as given on the command line |
//! | `file_provenance` | unicode | `[D]` | each file's provenance (command, scenarios, configuration), JSON text |
//!
//! Unicode arrays are numpy's fixed-width `<U…`; nothing needs `allow_pickle`. A file's
//! own `run` numbers are shifted past the previous files' (`samples::read_all`, the
//! loader `train` and `score` share), so runs of different files never collide. Every
//! input must have the same feature names and history; an unreadable, truncated or
//! mismatched file is an error naming it (the command writes to a temp file and renames
//! it, so an error leaves no output). No zip64: an array or the archive past 4 GiB is an
//! error (export fewer files at a time).

use std::io::{Seek, Write};
use std::path::{Path, PathBuf};

use crate::npz::{self, Dtype, NpzError, NpzWriter};
use crate::{SampleError, SampleFile, SceneInfo};

/// Bumped when an array's name, dtype or meaning changes.
pub const FORMAT_VERSION: i64 = 1;

/// `event_kind`'s codes, in order (as `extract::event_code` writes them).
pub const EVENT_KIND_NAMES: [&str; 4] = ["crossing", "merge", "lane_change", "stop_line"];

/// `out`, ending in `.npz` (appended to a name without it, as `numpy.savez` does).
pub fn npz_path(out: &Path) -> PathBuf {
    if out.extension().is_some_and(|e| e == "npz") {
        out.to_path_buf()
    } else {
        let mut name = out.as_os_str().to_owned();
        name.push(".npz");
        PathBuf::from(name)
    }
}

/// The export of sample files read together (`crate::read_all`: one layout, runs
/// numbered across files): the per-graph arrays and one scene table for all files.
#[derive(Debug)]
pub struct Export<'a> {
    inputs: &'a [SampleFile],
    offsets: Vec<i64>,
    label_class: Vec<i64>,
    y: Vec<f32>,
    time: Vec<f32>,
    scene: Vec<i32>,
    run: Vec<i32>,
    file_index: Vec<i32>,
    interactive: Vec<bool>,
    event_kind: Vec<u8>,
    scenes: Vec<SceneInfo>,
    file_names: Vec<String>,
    provenance: Vec<String>,
}

impl<'a> Export<'a> {
    /// Gathers the arrays of `inputs` (at least one file); `file_names` are the files as
    /// the user named them.
    pub fn gather(inputs: &'a [SampleFile], file_names: Vec<String>) -> Result<Self, SampleError> {
        let graphs: usize = inputs.iter().map(|i| i.samples.len()).sum();
        let mut e = Export {
            inputs,
            offsets: Vec::with_capacity(graphs + 1),
            label_class: Vec::with_capacity(graphs),
            y: Vec::with_capacity(3 * graphs),
            time: Vec::with_capacity(graphs),
            scene: Vec::with_capacity(graphs),
            run: Vec::with_capacity(graphs),
            file_index: Vec::with_capacity(graphs),
            interactive: Vec::with_capacity(graphs),
            event_kind: Vec::with_capacity(graphs),
            scenes: Vec::new(),
            file_names,
            provenance: Vec::with_capacity(inputs.len()),
        };
        e.offsets.push(0);
        let mut nodes: i64 = 0;
        for (k, input) in inputs.iter().enumerate() {
            let bad = |message: String| SampleError::Format {
                path: input.path.clone(),
                message,
            };
            let scene_map = e.scene_map(input).map_err(&bad)?;
            let k = i32::try_from(k).map_err(|err| bad(format!("too many files: {err}")))?;
            for (i, s) in input.samples.iter().enumerate() {
                nodes += i64::from(s.nodes);
                e.offsets.push(nodes);
                e.label_class.push(i64::from(s.class));
                e.y.extend_from_slice(&s.y);
                e.time.push(s.time);
                e.scene
                    .push(*scene_map.get(s.scene as usize).ok_or_else(|| {
                        bad(format!(
                            "sample {i} names scene {}, but the header lists {}",
                            s.scene,
                            scene_map.len()
                        ))
                    })?);
                e.run.push(i32::try_from(s.run).map_err(|err| {
                    bad(format!(
                        "sample {i}: run {} does not fit an int32: {err}",
                        s.run
                    ))
                })?);
                e.file_index.push(k);
                e.interactive.push(s.interactive);
                e.event_kind.push(s.event_kind);
            }
            let provenance = serde_json::to_string(&input.header.provenance)
                .map_err(|err| bad(format!("its provenance: {err}")))?;
            e.provenance.push(provenance);
        }
        Ok(e)
    }

    /// The file's scene indices → the export's, adding its new scenes to the table
    /// (parsing checked them against the header).
    fn scene_map(&mut self, input: &SampleFile) -> Result<Vec<i32>, String> {
        let mut map = Vec::with_capacity(input.header.scenes.len());
        for info in &input.header.scenes {
            let at = match self.scenes.iter().position(|s| s == info) {
                Some(at) => at,
                None => {
                    self.scenes.push(info.clone());
                    self.scenes.len() - 1
                }
            };
            map.push(i32::try_from(at).map_err(|err| format!("too many scenes: {err}"))?);
        }
        Ok(map)
    }

    pub fn graphs(&self) -> usize {
        self.label_class.len()
    }

    /// Node rows over all graphs (`N`).
    pub fn nodes(&self) -> usize {
        self.offsets.last().map_or(0, |&n| n as usize)
    }

    /// Graphs with two or more candidate DIAs.
    pub fn interactive(&self) -> usize {
        self.interactive.iter().filter(|&&i| i).count()
    }

    /// Writes the archive into `out` (seekable: entries are patched); returns `out`.
    pub fn write<W: Write + Seek>(&self, out: W) -> Result<W, NpzError> {
        let (n, graphs) = (self.nodes(), self.graphs());
        let header = &self.inputs[0].header;
        let (history, f) = (header.history, header.feature_names.len());
        let samples = || self.inputs.iter().flat_map(|i| &i.samples);
        let mut zip = NpzWriter::new(out);
        zip.i64s("format_version", &[], &[FORMAT_VERSION])?;
        // The big ones first: past the zip32 limit fails before the rest is written.
        zip.array("features", Dtype::F32, &[n, history, f], |w| {
            for s in samples() {
                npz::write_le(w, &s.features, |v| v.to_le_bytes())?;
            }
            Ok(())
        })?;
        zip.array("mask", Dtype::U8, &[n, history], |w| {
            for s in samples() {
                w.write_all(&s.mask)?;
            }
            Ok(())
        })?;
        zip.i64s("graph_offsets", &[graphs + 1], &self.offsets)?;
        zip.i64s("label_class", &[graphs], &self.label_class)?;
        zip.f32s("y", &[graphs, 3], &self.y)?;
        zip.f32s("time", &[graphs], &self.time)?;
        zip.i32s("scene", &[graphs], &self.scene)?;
        zip.i32s("run", &[graphs], &self.run)?;
        zip.i32s("file", &[graphs], &self.file_index)?;
        zip.bools("interactive", &self.interactive)?;
        zip.u8s("event_kind", &[graphs], &self.event_kind)?;
        zip.strings("feature_names", &header.feature_names)?;
        zip.strings("event_kind_names", &EVENT_KIND_NAMES)?;
        let strings = |get: fn(&SceneInfo) -> &String| -> Vec<&str> {
            self.scenes.iter().map(|s| get(s).as_str()).collect()
        };
        zip.strings("scene_id", &strings(|s| &s.id))?;
        zip.strings("scene_family", &strings(|s| &s.family))?;
        zip.strings("scene_regulation", &strings(|s| &s.regulation))?;
        zip.strings("file_names", &self.file_names)?;
        zip.strings("file_provenance", &self.provenance)?;
        zip.finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_name_without_npz_gets_it_as_numpy_does() {
        assert_eq!(npz_path("data/s".as_ref()), PathBuf::from("data/s.npz"));
        assert_eq!(npz_path("data/s.npz".as_ref()), PathBuf::from("data/s.npz"));
        assert_eq!(
            npz_path("data/s.v2".as_ref()),
            PathBuf::from("data/s.v2.npz")
        );
    }
}
