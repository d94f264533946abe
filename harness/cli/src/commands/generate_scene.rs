//! `diabench generate-scene --spec SPEC.json --regulation R --index I --out DIR`: one
//! validated scene of a spec, a worker process of `bench` (libsumo holds one simulation
//! per process, so scenes are generated in parallel as processes, locally or as Ray
//! tasks). `DIR` is the scene's folder; its name must be the scene's id.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use scenario_gen::{Spec, scene_id};
use sim_api::install::SumoInstall;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The spec as JSON (what `bench` writes beside a set's scenes).
    #[arg(long)]
    spec: PathBuf,
    #[arg(long)]
    regulation: String,
    #[arg(long)]
    index: u32,
    /// The scene folder to create (`<scene-id>`, in its parent folder).
    #[arg(long)]
    out: PathBuf,
}

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let text = std::fs::read_to_string(&args.spec)
        .with_context(|| format!("{}: cannot read", args.spec.display()))?;
    let spec: Spec = serde_json::from_str(&text)
        .with_context(|| format!("{}: not a spec", args.spec.display()))?;
    spec.check()
        .with_context(|| format!("{}", args.spec.display()))?;
    let regulation = spec
        .family
        .regulation(&args.regulation)
        .map_err(anyhow::Error::msg)?;
    let id = scene_id(spec.family, regulation, spec.seed, args.index);
    let (parent, name) = match (args.out.parent(), args.out.file_name()) {
        (Some(parent), Some(name)) => (parent, name),
        _ => anyhow::bail!("--out {}: not a folder path", args.out.display()),
    };
    anyhow::ensure!(
        name == id.as_str(),
        "--out {}: scene {} of {} must go to a folder named {id}",
        args.out.display(),
        args.index,
        regulation.name()
    );
    super::generate::generate_one(
        &spec,
        regulation,
        args.index,
        parent,
        &SumoInstall::locate()?,
    )?;
    Ok(ExitCode::SUCCESS)
}
