//! `diabench export-model --model DIR --out FILE.safetensors`: a trained SGN's weights
//! for PyTorch, as one safetensors file (`sgn::export` lays it out and documents it;
//! `examples/torch-sgn/sgn_torch.py` loads it into the same network and reproduces the
//! harness's `sgn` in the loop).

use std::path::PathBuf;
use std::process::ExitCode;

use crate::atomic::write_atomic;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// A trained SGN model directory (config.json + model.bpk, as `diabench train`
    /// writes; e.g. models/sgn-roundabout).
    #[arg(long)]
    model: PathBuf,
    /// The `.safetensors` file to write (replaced atomically).
    #[arg(long)]
    out: PathBuf,
}

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let device = roster::model_device()?;
    let (tensors, metadata) = sgn::export::export(&args.model, &device)?;
    let bytes = sgn::export::safetensors(&tensors, &metadata)?;
    write_atomic(&args.out, &bytes)?;
    let parameters: usize = tensors.iter().map(|t| t.data.len()).sum();
    println!(
        "{}: {} tensors, {parameters} parameters, {} bytes (from {})",
        args.out.display(),
        tensors.len(),
        bytes.len(),
        args.model.display()
    );
    Ok(ExitCode::SUCCESS)
}
