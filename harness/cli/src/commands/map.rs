//! `diabench map NET --out FILE`: reference paths and points as JSON (DESIGN.md contract).

use std::path::PathBuf;
use std::process::ExitCode;

use scene::{Map, MapConfig};
use serde::Serialize;

use crate::atomic::write_atomic;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// A .net.xml or .net.xml.gz file.
    net: PathBuf,
    /// Where to write the JSON.
    #[arg(long)]
    out: PathBuf,
    /// Observation range the paths are extended to, m.
    #[arg(long, default_value_t = 80.0)]
    observation_range: f64,
    /// Virtual stop line distance before stop and yield lines, m.
    #[arg(long, default_value_t = 3.0)]
    d_tr: f64,
}

#[derive(Serialize)]
struct PathJson<'a> {
    id: u32,
    junction: &'a str,
    link_index: usize,
    state: String,
    tl: Option<&'a (String, usize)>,
    lanes: Vec<&'a str>,
    lane_s: Vec<f64>,
    length: f64,
    polyline: Vec<[f64; 2]>,
    points: Vec<(u32, f64)>,
}

#[derive(Serialize)]
struct MapJson<'a> {
    net: String,
    config: MapConfig,
    paths: Vec<PathJson<'a>>,
    points: &'a [scene::RefPoint],
    parallel: &'a [scene::ParallelLanes],
    unsupported: &'a std::collections::BTreeMap<String, usize>,
}

pub fn load(net: &std::path::Path, config: MapConfig) -> anyhow::Result<Map> {
    let parsed = sumo_net::Net::from_file(net)?;
    Ok(Map::build(&parsed, config))
}

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(
        args.observation_range.is_finite() && args.observation_range > 0.0,
        "--observation-range must be positive"
    );
    anyhow::ensure!(
        args.d_tr.is_finite() && args.d_tr >= 0.0,
        "--d-tr must be non-negative"
    );
    let config = MapConfig {
        observation_range: args.observation_range,
        d_tr: args.d_tr,
    };
    let map = load(&args.net, config)?;
    let paths = map
        .paths
        .iter()
        .map(|p| PathJson {
            id: p.id.0,
            junction: &p.junction,
            link_index: p.link_index,
            state: p.state.to_string(),
            tl: p.tl.as_ref(),
            lanes: p.lanes.iter().map(|l| l.lane.as_str()).collect(),
            lane_s: p.lanes.iter().map(|l| round(l.s_start)).collect(),
            length: round(p.line.length()),
            polyline: p
                .line
                .points()
                .iter()
                .map(|q| [round(q.x), round(q.y)])
                .collect(),
            points: p.points.iter().map(|q| (q.point.0, round(q.s))).collect(),
        })
        .collect();
    let json = MapJson {
        net: args.net.display().to_string(),
        config,
        paths,
        points: &map.points,
        parallel: &map.parallel,
        unsupported: &map.unsupported,
    };
    write_atomic(&args.out, serde_json::to_string_pretty(&json)?.as_bytes())?;
    eprintln!(
        "{} paths, {} points, {} unsupported kinds → {}",
        map.paths.len(),
        map.points.len(),
        map.unsupported.len(),
        args.out.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// Millimetre rounding keeps the JSON readable and stable.
fn round(x: f64) -> f64 {
    (x * 1000.0).round() / 1000.0
}
