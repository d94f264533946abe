//! `diabench render --net NET --out F.svg`: a picture of the map, to check that a network
//! was understood.

use std::path::PathBuf;
use std::process::ExitCode;

use scene::MapConfig;
use scene::render::{Overlay, map_svg};

use crate::atomic::write_atomic;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The network to draw.
    #[arg(long)]
    net: PathBuf,
    /// The SVG to write.
    #[arg(long)]
    out: PathBuf,
}

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let map = super::map::load(&args.net, MapConfig::default())?;
    write_atomic(&args.out, map_svg(&map, &Overlay::default()).as_bytes())?;
    Ok(ExitCode::SUCCESS)
}
