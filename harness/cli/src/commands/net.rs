//! `diabench net FILE`: the JSON summary of a network (DESIGN.md command table).

use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// A .net.xml or .net.xml.gz file.
    file: PathBuf,
}

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let net = sumo_net::Net::from_file(&args.file)?;
    println!("{}", serde_json::to_string_pretty(&net.summary())?);
    Ok(ExitCode::SUCCESS)
}
