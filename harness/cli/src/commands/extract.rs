//! `diabench extract --scenario DIR… --out FILE`: labelled samples for training.
//!
//! `FILE.jsonl` gets one JSON object per sample (for people); any other name gets the
//! compact binary format of the `samples` crate (for training). Both hold, per sample,
//! the graph sequence (nodes × history × the ten Table I features, with masks), the label
//! (class, y_s1, y_s2, y_t), ids and the scenario's metadata. docs: ARCHITECTURE.md.

use std::path::PathBuf;
use std::process::ExitCode;

use extract::{ExtractConfig, Extractor, FEATURE_NAMES, LabelledFrame};
use samples::{Sample, SampleHeader, SceneInfo};
use serde_json::json;

use crate::atomic::{write_atomic, write_atomic_with};
use scene_loop::Scene;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Scenario folder(s): `--scenario A B` or `--scenario A --scenario B`.
    #[arg(long, required = true, num_args = 1..)]
    scenario: Vec<PathBuf>,
    /// Output file: `.jsonl` for JSON lines, anything else for the binary format.
    #[arg(long)]
    out: PathBuf,
    /// Simulated seconds per scene at most (a scene ends earlier when its network
    /// empties).
    #[arg(long, default_value_t = 3600.0)]
    end: f64,
}

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let config = ExtractConfig::default();
    let jsonl = args.out.extension().is_some_and(|e| e == "jsonl");
    let mut lines = String::new();
    let mut all = Vec::new();
    let mut scenes = Vec::new();
    for (run, dir) in args.scenario.iter().enumerate() {
        let scene = scene_loop::open(dir)?;
        let run = u32::try_from(run)?;
        scenes.push(SceneInfo {
            id: scene.id.clone(),
            family: scene.family.clone(),
            regulation: scene.regulation.clone(),
        });
        let (_, _, extractor) = scene_loop::run(&scene, args.end, None, config, |ex, out| {
            for lf in &out.labelled {
                if jsonl {
                    lines.push_str(&sample_json(ex, &scene, lf).to_string());
                    lines.push('\n');
                } else {
                    all.push(to_sample(lf, run, run));
                }
            }
            Ok(())
        })?;
        eprintln!("{}: dropped frames {:?}", scene.id, extractor.dropped());
    }
    if jsonl {
        write_atomic(&args.out, lines.as_bytes())?;
    } else {
        let header = SampleHeader {
            feature_names: FEATURE_NAMES.iter().map(|s| (*s).to_owned()).collect(),
            history: config.history,
            scenes,
            count: 0,
            provenance: json!({ "command": "diabench extract", "scenarios": args.scenario, "end": args.end, "config": config }),
        };
        write_atomic_with(&args.out, |file| {
            Ok(samples::write_to(
                std::io::BufWriter::new(file),
                &args.out,
                &header,
                &all,
            )?)
        })?;
        let mut digest = samples::ContentDigest::default();
        digest.add(&header, &all);
        eprintln!(
            "samples digest {} (content only: paths and provenance left out)",
            digest.hex()
        );
    }
    eprintln!(
        "{} samples → {}",
        if jsonl {
            lines.lines().count()
        } else {
            all.len()
        },
        args.out.display()
    );
    Ok(ExitCode::SUCCESS)
}

pub fn event_code(kind: extract::EventKind) -> u8 {
    match kind {
        extract::EventKind::Crossing => 0,
        extract::EventKind::Merge => 1,
        extract::EventKind::LaneChange => 2,
        extract::EventKind::StopLine => 3,
    }
}

/// The binary sample of a labelled frame.
pub fn to_sample(lf: &LabelledFrame, scene: u32, run: u32) -> Sample {
    let f = &lf.frame;
    Sample {
        scene,
        run,
        time: f.time as f32,
        nodes: u16::try_from(f.dias.len()).unwrap_or(u16::MAX),
        interactive: f.is_interactive(),
        event_kind: event_code(lf.label.event_kind),
        class: u16::try_from(lf.label.class).unwrap_or(0),
        y: [
            lf.label.y_s1 as f32,
            lf.label.y_s2 as f32,
            lf.label.y_t as f32,
        ],
        features: f.features_f32(),
        mask: f
            .history_mask
            .iter()
            .flatten()
            .map(|&m| u8::from(m))
            .collect(),
    }
}

fn sample_json(ex: &Extractor, scene: &Scene, lf: &LabelledFrame) -> serde_json::Value {
    let f = &lf.frame;
    let name = |v: u32| ex.vehicle_name(v).to_owned();
    let nodes: Vec<serde_json::Value> = f
        .dias
        .iter()
        .zip(&f.history)
        .zip(&f.history_mask)
        .map(|((d, h), m)| json!({ "id": extract::labels::dia_id(d, name), "relation": d.relation, "state": d.state, "features": h, "mask": m }))
        .collect();
    json!({
        "scene": scene.id, "family": scene.family, "regulation": scene.regulation,
        "vehicle": ex.vehicle_name(f.vehicle), "time": f.time, "active": f.active,
        "interactive": f.is_interactive(), "nodes": nodes, "label": lf.label,
    })
}
