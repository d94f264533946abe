//! `diabench export --data FILE.diab… --out FILE.npz`: labelled samples for training
//! elsewhere, as one numpy `.npz` that `numpy.load` reads with no project code
//! (`diabench.data.load_npz` wraps it; see README "Exporting samples").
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
//! mismatched file is an error naming it, and the output is written to a temp file and
//! renamed, so an error leaves no output. No zip64: an array or the archive past 4 GiB is
//! an error (export fewer files at a time).

use std::io::BufWriter;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use samples::SceneInfo;
use samples::npz::{self, Dtype, NpzWriter};

use crate::atomic::write_atomic_with;

/// Bumped when an array's name, dtype or meaning changes.
pub const FORMAT_VERSION: i64 = 1;

/// `event_kind`'s codes, in order (as `extract::event_code` writes them).
pub const EVENT_KIND_NAMES: [&str; 4] = ["crossing", "merge", "lane_change", "stop_line"];

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Sample files (the binary form `diabench extract` writes).
    #[arg(long, required = true, num_args = 1..)]
    data: Vec<PathBuf>,
    /// The `.npz` to write (replaced atomically); `.npz` is appended to a name without
    /// it, as `numpy.savez` does.
    #[arg(long)]
    out: PathBuf,
}

/// `out`, ending in `.npz`.
fn npz_path(out: &std::path::Path) -> PathBuf {
    if out.extension().is_some_and(|e| e == "npz") {
        out.to_path_buf()
    } else {
        let mut name = out.as_os_str().to_owned();
        name.push(".npz");
        PathBuf::from(name)
    }
}

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let out = npz_path(&args.out);
    // One layout for all files, runs numbered across them (`samples::read_all`).
    let inputs = samples::read_all(&args.data)?;
    let history = inputs[0].header.history;
    let feature_names = inputs[0].header.feature_names.clone();
    let f = feature_names.len();

    // The per-graph arrays, and one scene table for all files.
    let graphs: usize = inputs.iter().map(|i| i.samples.len()).sum();
    let mut offsets: Vec<i64> = Vec::with_capacity(graphs + 1);
    offsets.push(0);
    let mut label_class = Vec::with_capacity(graphs);
    let mut y = Vec::with_capacity(3 * graphs);
    let mut time = Vec::with_capacity(graphs);
    let mut scene = Vec::with_capacity(graphs);
    let mut run = Vec::with_capacity(graphs);
    let mut file_index = Vec::with_capacity(graphs);
    let mut interactive = Vec::with_capacity(graphs);
    let mut event_kind = Vec::with_capacity(graphs);
    let mut scenes: Vec<SceneInfo> = Vec::new();
    let mut nodes: i64 = 0;
    for (k, input) in inputs.iter().enumerate() {
        let name = || input.path.display().to_string();
        // The file's scene indices → the export's (parse checked them against the header).
        let mut scene_map = Vec::with_capacity(input.header.scenes.len());
        for info in &input.header.scenes {
            let at = match scenes.iter().position(|s| s == info) {
                Some(at) => at,
                None => {
                    scenes.push(info.clone());
                    scenes.len() - 1
                }
            };
            scene_map
                .push(i32::try_from(at).with_context(|| format!("{}: too many scenes", name()))?);
        }
        for (i, s) in input.samples.iter().enumerate() {
            nodes += i64::from(s.nodes);
            offsets.push(nodes);
            label_class.push(i64::from(s.class));
            y.extend_from_slice(&s.y);
            time.push(s.time);
            scene.push(*scene_map.get(s.scene as usize).with_context(|| {
                format!(
                    "{}: sample {i} names scene {}, but the header lists {}",
                    name(),
                    s.scene,
                    scene_map.len()
                )
            })?);
            run.push(i32::try_from(s.run).with_context(|| {
                format!(
                    "{}: sample {i}: run {} does not fit an int32",
                    name(),
                    s.run
                )
            })?);
            file_index.push(i32::try_from(k)?);
            interactive.push(s.interactive);
            event_kind.push(s.event_kind);
        }
    }
    let n = usize::try_from(nodes)?;
    let provenance: Vec<String> = inputs
        .iter()
        .map(|i| serde_json::to_string(&i.header.provenance))
        .collect::<Result<_, _>>()?;
    let file_names: Vec<String> = args.data.iter().map(|p| p.display().to_string()).collect();
    let strings = |get: fn(&SceneInfo) -> &String| -> Vec<&str> {
        scenes.iter().map(|s| get(s).as_str()).collect()
    };

    write_atomic_with(&out, |file| {
        let mut zip = NpzWriter::new(BufWriter::new(file));
        zip.i64s("format_version", &[], &[FORMAT_VERSION])?;
        // The big ones first: past the zip32 limit fails before the rest is written.
        zip.array("features", Dtype::F32, &[n, history, f], |w| {
            for s in inputs.iter().flat_map(|i| &i.samples) {
                npz::write_le(w, &s.features, |v| v.to_le_bytes())?;
            }
            Ok(())
        })?;
        zip.array("mask", Dtype::U8, &[n, history], |w| {
            for s in inputs.iter().flat_map(|i| &i.samples) {
                w.write_all(&s.mask)?;
            }
            Ok(())
        })?;
        zip.i64s("graph_offsets", &[graphs + 1], &offsets)?;
        zip.i64s("label_class", &[graphs], &label_class)?;
        zip.f32s("y", &[graphs, 3], &y)?;
        zip.f32s("time", &[graphs], &time)?;
        zip.i32s("scene", &[graphs], &scene)?;
        zip.i32s("run", &[graphs], &run)?;
        zip.i32s("file", &[graphs], &file_index)?;
        zip.bools("interactive", &interactive)?;
        zip.u8s("event_kind", &[graphs], &event_kind)?;
        zip.strings("feature_names", &feature_names)?;
        zip.strings("event_kind_names", &EVENT_KIND_NAMES)?;
        zip.strings("scene_id", &strings(|s| &s.id))?;
        zip.strings("scene_family", &strings(|s| &s.family))?;
        zip.strings("scene_regulation", &strings(|s| &s.regulation))?;
        zip.strings("file_names", &file_names)?;
        zip.strings("file_provenance", &provenance)?;
        zip.finish()?.into_inner().map_err(|e| e.into_error())?;
        Ok(())
    })
    .with_context(|| format!("{}: cannot write the export", out.display()))?;
    eprintln!(
        "{graphs} graphs ({n} nodes, {} interactive) from {} files → {}",
        interactive.iter().filter(|&&i| i).count(),
        args.data.len(),
        out.display()
    );
    Ok(ExitCode::SUCCESS)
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
