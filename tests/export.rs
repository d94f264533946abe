//! `diabench export`: sample files written with the `samples` crate (no SUMO) come out
//! as one `.npz` that plain `numpy.load` and `diabench.data.load_npz` read back exactly;
//! a truncated or mismatched input is an error naming it, with no output left behind.

use std::path::{Path, PathBuf};
use std::process::Command;

use diabench_tests::support::{self, diabench, stderr};
use samples::{Sample, SampleHeader, SceneInfo};
use serde_json::{Value, json};

const FEATURES: usize = 3;
const HISTORY: usize = 2;

fn scene(id: &str) -> SceneInfo {
    SceneInfo {
        id: id.into(),
        family: format!("fam-{id}"),
        regulation: format!("reg-{id}"),
    }
}

fn header(scenes: Vec<SceneInfo>, history: usize) -> SampleHeader {
    SampleHeader {
        feature_names: vec!["l".into(), "theta".into(), "v_f".into()],
        history,
        scenes,
        count: 0,
        provenance: json!({ "command": "test", "seed": 7 }),
    }
}

/// A sample whose every value says where it came from (`tag`), all exact in f32.
fn sample(tag: u32, scene: u32, run: u32, nodes: u16, class: u16) -> Sample {
    let n = usize::from(nodes);
    let base = tag as f32 * 100.0;
    Sample {
        scene,
        run,
        time: 0.5 * tag as f32,
        nodes,
        interactive: nodes >= 2,
        event_kind: (tag % 4) as u8,
        class,
        y: [base + 0.25, -base - 0.5, 1.0 + tag as f32],
        features: (0..n * HISTORY * FEATURES)
            .map(|i| base + 0.125 * i as f32)
            .collect(),
        mask: (0..n * HISTORY).map(|i| u8::from(i % 3 != 0)).collect(),
    }
}

fn write(path: &Path, header: &SampleHeader, samples: &[Sample]) {
    samples::write(path, header, samples).unwrap_or_else(|e| panic!("{e}"));
}

/// Runs the venv's Python on `script` (the repository's `python/` first on the path, so
/// it tests this tree's `diabench` package) and parses what it prints as JSON.
fn python_json(script: &str, args: &[&Path]) -> Value {
    let output = Command::new(support::install().python())
        .env("PYTHONPATH", support::repo_root().join("python"))
        .arg("-c")
        .arg(script)
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("cannot run python: {e}"));
    assert!(output.status.success(), "python: {}", stderr(&output));
    serde_json::from_slice(&output.stdout).unwrap_or_else(|e| {
        panic!(
            "python printed no JSON ({e}): {}",
            String::from_utf8_lossy(&output.stdout)
        )
    })
}

const READ: &str = r#"
import json, sys, zipfile
import numpy as np
from diabench.data import load_npz

path = sys.argv[1]
assert zipfile.ZipFile(path).testzip() is None
with np.load(path, allow_pickle=False) as z:
    raw = {k: {"dtype": z[k].dtype.str, "shape": list(z[k].shape), "values": z[k].tolist()} for k in z.files}
s = load_npz(path)
graphs = []
for i in range(len(s)):
    g = s.graph(i)
    graphs.append({"features": g.features.tolist(), "mask": g.mask.tolist(), "label_class": g.label_class, "y": g.y.tolist()})
# Importing diabench never imports torch; TorchDataset does, or says it needs it.
assert "torch" not in sys.modules
try:
    import torch
except ImportError:
    try:
        from diabench.data import TorchDataset
        raise AssertionError("TorchDataset without torch")
    except ImportError as e:
        assert "needs PyTorch" in str(e), e
    torch_checked = "absent"
else:
    from diabench.data import TorchDataset, collate, collate_padded
    ds = TorchDataset(path)
    batch = collate([ds[i] for i in range(len(ds))])
    assert batch["offsets"].tolist() == s.graph_offsets.tolist()
    assert batch["label_node"].tolist() == s.label_node().tolist()
    assert collate_padded([ds[i] for i in range(len(ds))])["node_mask"].sum() == s.nodes
    torch_checked = "present"
print(json.dumps({"raw": raw, "graphs": graphs, "names": list(s.feature_names), "scenes": list(s.scene_id), "nodes": s.nodes, "torch": torch_checked}))
"#;

/// `diabench export --data DATA… --out OUT`.
fn export(data: &[&Path], out: &Path) -> std::process::Output {
    let (data, out): (Vec<String>, String) = (
        data.iter()
            .map(|p| p.to_string_lossy().into_owned())
            .collect(),
        out.to_string_lossy().into_owned(),
    );
    let mut args = vec!["export", "--data"];
    args.extend(data.iter().map(String::as_str));
    args.extend(["--out", &out]);
    diabench(&args)
}

fn out_dir_entries(dir: &Path) -> Vec<PathBuf> {
    let mut names: Vec<PathBuf> = std::fs::read_dir(dir)
        .expect("read_dir")
        .map(|e| e.expect("entry").path())
        .collect();
    names.sort();
    names
}

fn f32s(v: &Value) -> Vec<f32> {
    let mut out = Vec::new();
    flatten(v, &mut out);
    out
}

fn flatten(v: &Value, out: &mut Vec<f32>) {
    match v {
        Value::Array(items) => items.iter().for_each(|i| flatten(i, out)),
        Value::Number(n) => out.push(n.as_f64().expect("number") as f32),
        Value::Bool(b) => out.push(f32::from(u8::from(*b))),
        other => panic!("not a number: {other}"),
    }
}

#[test]
fn export_reads_back_in_numpy_and_diabench_data_exactly() {
    let dir = tempfile::tempdir().expect("tempdir");
    let a = dir.path().join("a.diab");
    let b = dir.path().join("b.diab");
    let empty = dir.path().join("empty.diab");
    let a_samples = vec![
        sample(1, 0, 0, 1, 0),
        sample(2, 1, 1, 3, 2),
        sample(3, 1, 1, 2, 1),
    ];
    // b lists the scene `two` that a does too: they share its index.
    let b_samples = vec![sample(4, 1, 0, 4, 3), sample(5, 0, 2, 2, 0)];
    write(
        &a,
        &header(vec![scene("one"), scene("two")], HISTORY),
        &a_samples,
    );
    write(&empty, &header(vec![scene("one")], HISTORY), &[]);
    write(
        &b,
        &header(vec![scene("three"), scene("two")], HISTORY),
        &b_samples,
    );
    let out = dir.path().join("sub/all.npz");
    let output = export(&[&a, &empty, &b], &out);
    assert!(output.status.success(), "export: {}", stderr(&output));
    assert!(
        stderr(&output).contains("5 graphs (12 nodes"),
        "{}",
        stderr(&output)
    );

    let got = python_json(READ, &[&out]);
    let raw = &got["raw"];
    let all: Vec<&Sample> = a_samples.iter().chain(&b_samples).collect();
    let spec = |k: &str| (raw[k]["dtype"].clone(), raw[k]["shape"].clone());
    assert_eq!(spec("format_version"), (json!("<i8"), json!([])));
    assert_eq!(
        spec("features"),
        (json!("<f4"), json!([12, HISTORY, FEATURES]))
    );
    assert_eq!(spec("mask"), (json!("|u1"), json!([12, HISTORY])));
    assert_eq!(spec("graph_offsets"), (json!("<i8"), json!([6])));
    assert_eq!(spec("label_class"), (json!("<i8"), json!([5])));
    assert_eq!(spec("y"), (json!("<f4"), json!([5, 3])));
    assert_eq!(spec("time"), (json!("<f4"), json!([5])));
    for k in ["scene", "run", "file"] {
        assert_eq!(spec(k), (json!("<i4"), json!([5])), "{k}");
    }
    assert_eq!(spec("interactive"), (json!("|b1"), json!([5])));
    assert_eq!(spec("event_kind"), (json!("|u1"), json!([5])));
    assert_eq!(spec("feature_names"), (json!("<U5"), json!([3])));

    let values = |k: &str| raw[k]["values"].clone();
    assert_eq!(values("format_version"), json!(1));
    assert_eq!(values("graph_offsets"), json!([0, 1, 4, 6, 10, 12]));
    assert_eq!(values("label_class"), json!([0, 2, 1, 3, 0]));
    assert_eq!(values("scene"), json!([0, 1, 1, 1, 2]));
    // a's runs 0–1, then b's shifted past them (the empty file adds none).
    assert_eq!(values("run"), json!([0, 1, 1, 2, 4]));
    assert_eq!(values("file"), json!([0, 0, 0, 2, 2]));
    assert_eq!(
        values("interactive"),
        json!([false, true, true, true, true])
    );
    assert_eq!(values("event_kind"), json!([1, 2, 3, 0, 1]));
    assert_eq!(values("feature_names"), json!(["l", "theta", "v_f"]));
    assert_eq!(
        values("event_kind_names"),
        json!(["crossing", "merge", "lane_change", "stop_line"])
    );
    assert_eq!(values("scene_id"), json!(["one", "two", "three"]));
    assert_eq!(
        values("scene_family"),
        json!(["fam-one", "fam-two", "fam-three"])
    );
    assert_eq!(
        values("scene_regulation"),
        json!(["reg-one", "reg-two", "reg-three"])
    );
    assert_eq!(
        values("file_names"),
        json!([
            a.to_string_lossy(),
            empty.to_string_lossy(),
            b.to_string_lossy()
        ])
    );
    for p in values("file_provenance").as_array().expect("provenance") {
        let p: Value = serde_json::from_str(p.as_str().expect("text")).expect("JSON");
        assert_eq!(p, json!({ "command": "test", "seed": 7 }));
    }
    let features: Vec<f32> = all.iter().flat_map(|s| s.features.clone()).collect();
    let mask: Vec<f32> = all
        .iter()
        .flat_map(|s| s.mask.iter().map(|&m| f32::from(m)))
        .collect();
    assert_eq!(f32s(&values("features")), features);
    assert_eq!(f32s(&values("mask")), mask);
    assert_eq!(
        f32s(&values("y")),
        all.iter().flat_map(|s| s.y).collect::<Vec<f32>>()
    );
    assert_eq!(
        f32s(&values("time")),
        all.iter().map(|s| s.time).collect::<Vec<f32>>()
    );

    // diabench.data: graph(i) is sample i, node for node.
    assert_eq!(got["names"], json!(["l", "theta", "v_f"]));
    assert_eq!(got["scenes"], json!(["one", "two", "three"]));
    assert_eq!(got["nodes"], json!(12));
    assert!(["absent", "present"].contains(&got["torch"].as_str().unwrap_or("")));
    let graphs = got["graphs"].as_array().expect("graphs");
    assert_eq!(graphs.len(), all.len());
    for (i, (g, s)) in graphs.iter().zip(&all).enumerate() {
        let n = usize::from(s.nodes);
        assert_eq!(f32s(&g["features"]), s.features, "graph {i}");
        assert_eq!(
            g["features"].as_array().map(Vec::len),
            Some(n),
            "graph {i}: nodes"
        );
        assert_eq!(g["features"][0].as_array().map(Vec::len), Some(HISTORY));
        assert_eq!(
            f32s(&g["mask"]),
            s.mask.iter().map(|&m| f32::from(m)).collect::<Vec<f32>>()
        );
        assert_eq!(g["label_class"], json!(s.class), "graph {i}");
        assert_eq!(f32s(&g["y"]), s.y, "graph {i}");
    }

    // The same inputs give the same bytes.
    let again = dir.path().join("again.npz");
    let output = export(&[&a, &empty, &b], &again);
    assert!(output.status.success(), "export: {}", stderr(&output));
    assert_eq!(
        std::fs::read(&out).expect("out"),
        std::fs::read(&again).expect("again")
    );
}

#[test]
fn bad_inputs_fail_naming_the_file_and_leave_no_output() {
    let dir = tempfile::tempdir().expect("tempdir");
    let good = dir.path().join("good.diab");
    let cut = dir.path().join("cut.diab");
    let other = dir.path().join("other-history.diab");
    let samples = vec![sample(1, 0, 0, 2, 1), sample(2, 0, 0, 3, 0)];
    write(&good, &header(vec![scene("one")], HISTORY), &samples);
    let bytes = std::fs::read(&good).expect("read");
    std::fs::write(&cut, &bytes[..bytes.len() - 5]).expect("cut");
    let three: Vec<Sample> = samples
        .iter()
        .map(|s| {
            let n = usize::from(s.nodes);
            Sample {
                features: vec![0.5; n * 3 * FEATURES],
                mask: vec![1; n * 3],
                ..s.clone()
            }
        })
        .collect();
    write(&other, &header(vec![scene("one")], 3), &three);

    let out_dir = dir.path().join("out");
    std::fs::create_dir(&out_dir).expect("mkdir");
    let out = out_dir.join("x.npz");
    let kept = out_dir.join("kept.npz");
    std::fs::write(&kept, b"the previous export").expect("kept");
    for (bad, says, target) in [
        (&cut, "truncated", &out),
        (&other, "history 3", &out),
        (&cut, "truncated", &kept),
    ] {
        let output = export(&[&good, bad], target);
        let err = stderr(&output);
        assert_eq!(output.status.code(), Some(1), "{}: {err}", bad.display());
        assert!(
            err.contains(&*bad.to_string_lossy()) && err.contains(says),
            "{}: {err}",
            bad.display()
        );
        // Nothing new in the output folder: no x.npz, no temp file.
        assert_eq!(
            out_dir_entries(&out_dir),
            std::slice::from_ref(&kept),
            "{err}"
        );
        assert_eq!(
            std::fs::read(&kept).expect("kept"),
            b"the previous export",
            "{err}"
        );
    }
    let missing = dir.path().join("missing.diab");
    let output = export(&[&missing], &out);
    assert_eq!(output.status.code(), Some(1));
    assert!(
        stderr(&output).contains("missing.diab"),
        "{}",
        stderr(&output)
    );
    assert!(!out.exists());
}
