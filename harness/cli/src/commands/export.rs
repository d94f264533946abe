//! `diabench export --data FILE.diab… --out FILE.npz`: labelled samples for training
//! elsewhere, as one numpy `.npz` (`samples::export`, which documents its arrays).

use std::io::BufWriter;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use samples::export::{Export, npz_path};

use crate::atomic::write_atomic_with;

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

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let out = npz_path(&args.out);
    // One layout for all files, runs numbered across them (`samples::read_all`).
    let inputs = samples::read_all(&args.data)?;
    let file_names = args.data.iter().map(|p| p.display().to_string()).collect();
    let export = Export::gather(&inputs, file_names)?;
    write_atomic_with(&out, |file| {
        let w = export.write(BufWriter::new(file))?;
        w.into_inner().map_err(|e| e.into_error())?;
        Ok(())
    })
    .with_context(|| format!("{}: cannot write the export", out.display()))?;
    eprintln!(
        "{} graphs ({} nodes, {} interactive) from {} files → {}",
        export.graphs(),
        export.nodes(),
        export.interactive(),
        args.data.len(),
        out.display()
    );
    Ok(ExitCode::SUCCESS)
}
