//! `diabench doctor`: is everything the harness needs present and consistent? The
//! checks are `sumo_bridge::doctor`'s and `roster::model_backend`; this prints them.

use std::process::ExitCode;

#[derive(Debug, clap::Args)]
pub struct Args {}

pub fn run(_args: &Args) -> anyhow::Result<ExitCode> {
    let mut checks = sumo_bridge::doctor::checks();
    // Without a venv (then the only line) there is no model to load either.
    if checks.first().is_some_and(|venv| venv.outcome.is_ok()) {
        checks.push(roster::model_backend());
    }
    let mut failed = false;
    for check in &checks {
        match &check.outcome {
            Ok(detail) => println!("ok    {:<14} {detail}", check.name),
            Err(fix) => {
                failed = true;
                println!("FAIL  {:<14} {fix}", check.name);
            }
        }
    }
    if failed {
        println!("\nSome checks failed; each line above names its fix.");
        Ok(ExitCode::FAILURE)
    } else {
        Ok(ExitCode::SUCCESS)
    }
}
