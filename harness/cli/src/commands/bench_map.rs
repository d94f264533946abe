//! `diabench bench-map`: Frenet projection cost per call and map build time on the
//! largest network shipped with SUMO (`scene::speed`).

use std::process::ExitCode;
use std::time::Instant;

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
        let p = scene::speed::projection(n, args.calls);
        println!("| project (all segments) | {n} | {:.1} |", p.full_ns);
        println!(
            "| project_within (4-segment window, tracking) | {n} | {:.1} |",
            p.tracked_ns
        );
    }
    let install = SumoInstall::locate()?;
    let mut largest: Option<(usize, std::path::PathBuf)> = None;
    for path in sumo_net::net_files_under(install.site_packages()) {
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
        let (map, build_ms) = scene::speed::map_build(&net);
        println!(
            "\nlargest shipped net: {} ({lanes} lanes): parse {parse_ms:.1} ms, map build {build_ms:.1} ms ({} paths, {} points)",
            path.display(),
            map.paths.len(),
            map.points.len()
        );
    }
    Ok(ExitCode::SUCCESS)
}
