//! `diabench`: the command line. Each subcommand lives in `commands/` and wires stages
//! together; the stages themselves are library crates (see ARCHITECTURE.md).

use std::process::ExitCode;

use clap::Parser;

mod atomic;
mod commands;

/// mimalloc, not glibc's malloc: the loop allocates small, short-lived buffers every
/// step (the forward pass's activations, extraction's frames, the scorer's windows).
/// Which allocator runs changes no value computed, only how fast.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// Simulation-in-the-loop benchmark for interaction-aware behaviour prediction.
#[derive(Debug, Parser)]
#[command(name = "diabench", version, about)]
struct Cli {
    #[command(subcommand)]
    command: commands::Command,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match commands::run(cli.command) {
        Ok(code) => code,
        Err(err) => {
            eprintln!("error: {err:#}");
            ExitCode::FAILURE
        }
    }
}
