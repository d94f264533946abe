//! `diabench bench-map`: Frenet projection cost per call and map build time on the
//! largest network shipped with SUMO.

use std::hint::black_box;
use std::process::ExitCode;
use std::time::Instant;

use scene::math::point;
use scene::{FrenetLine, Map, MapConfig};
use sim_api::install::SumoInstall;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Projections to time.
    #[arg(long, default_value_t = 1_000_000)]
    calls: u32,
}

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    println!("| what | points | ns per call |");
    println!("|---|---|---|");
    for n in [10usize, 50, 200] {
        // A gentle S-curve: every segment is a plausible nearest one for some query.
        let pts: Vec<_> = (0..n)
            .map(|i| {
                let x = i as f64 * 2.0;
                point(x, 8.0 * (x / 20.0).sin())
            })
            .collect();
        let line = FrenetLine::from_points(&pts);
        let queries: Vec<_> = (0..1024)
            .map(|i| {
                let x = (i as f64 * 7.31) % (n as f64 * 2.0);
                point(x, 8.0 * (x / 20.0).sin() + ((i % 7) as f64 - 3.0))
            })
            .collect();
        let full = time_ns(args.calls, |i| {
            black_box(line.project(queries[i % queries.len()])).s
        });
        let tracked = time_ns(args.calls, |i| {
            let q = queries[i % queries.len()];
            let seg = ((q.x / 2.0) as usize).saturating_sub(2);
            black_box(line.project_within(q, seg, seg + 4)).s
        });
        println!("| project (all segments) | {n} | {full:.1} |");
        println!("| project_within (4-segment window, tracking) | {n} | {tracked:.1} |");
    }
    let install = SumoInstall::locate()?;
    let mut largest: Option<(usize, std::path::PathBuf)> = None;
    for path in shipped_nets(install.site_packages()) {
        let net = sumo_net::Net::from_file(&path)?;
        let lanes = net.summary().lanes;
        if largest.as_ref().is_none_or(|(l, _)| lanes > *l) {
            largest = Some((lanes, path));
        }
    }
    if let Some((lanes, path)) = largest {
        let t0 = Instant::now();
        let net = sumo_net::Net::from_file(&path)?;
        let parse_ms = t0.elapsed().as_secs_f64() * 1e3;
        let t1 = Instant::now();
        let map = Map::build(&net, MapConfig::default());
        let build_ms = t1.elapsed().as_secs_f64() * 1e3;
        println!(
            "\nlargest shipped net: {} ({lanes} lanes): parse {parse_ms:.1} ms, map build {build_ms:.1} ms ({} paths, {} points)",
            path.display(),
            map.paths.len(),
            map.points.len()
        );
    }
    Ok(ExitCode::SUCCESS)
}

fn time_ns(calls: u32, mut f: impl FnMut(usize) -> f64) -> f64 {
    let mut sink = 0.0;
    let t = Instant::now();
    for i in 0..calls as usize {
        sink += f(i);
    }
    black_box(sink);
    t.elapsed().as_nanos() as f64 / f64::from(calls.max(1))
}

fn shipped_nets(dir: &std::path::Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d)
            .into_iter()
            .flatten()
            .filter_map(Result::ok)
        {
            let p = entry.path();
            let name = p.to_string_lossy();
            if p.is_dir() {
                stack.push(p);
            } else if name.ends_with(".net.xml") || name.ends_with(".net.xml.gz") {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}
