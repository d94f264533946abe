//! `diabench-fuzz [--cases N] [--seed S] [--target NAME]`: the parser fuzzer at any
//! size (`make fuzz` runs 10⁶ inputs per parser). Exit 1 when any input panicked.
//! `--replay INDEX --target NAME --out FILE` writes the input a panic was reported for.

use std::process::ExitCode;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let value = |flag: &str| {
        args.iter()
            .position(|a| a == flag)
            .and_then(|k| args.get(k + 1))
            .cloned()
    };
    let cases: u64 = value("--cases")
        .and_then(|v| v.parse().ok())
        .unwrap_or(1_000_000);
    let seed: u64 = value("--seed").and_then(|v| v.parse().ok()).unwrap_or(2026);
    let only = value("--target");
    // `--replay INDEX --target NAME --out FILE`: write the input of a reported panic.
    if let (Some(index), Some(name), Some(out)) = (
        value("--replay").and_then(|v| v.parse::<u64>().ok()),
        only.as_deref(),
        value("--out"),
    ) {
        let Some(t) = fuzz::targets(&fuzz::repo_root())
            .into_iter()
            .find(|t| t.name == name)
        else {
            eprintln!("error: no parser `{name}`");
            return ExitCode::FAILURE;
        };
        return match std::fs::write(&out, fuzz::input_at(&t, seed, index)) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("error: {out}: {e}");
                ExitCode::FAILURE
            }
        };
    }
    let mut panicked = false;
    println!("| parser | inputs | accepted | rejected | panics | seconds |");
    println!("|---|---|---|---|---|---|");
    for t in fuzz::targets(&fuzz::repo_root()) {
        if only.as_deref().is_some_and(|o| o != t.name) {
            continue;
        }
        let started = std::time::Instant::now();
        let o = fuzz::run(&t, cases, seed);
        println!(
            "| {} | {} | {} | {} | {} | {:.1} |",
            t.name,
            o.inputs,
            o.accepted,
            o.rejected,
            o.panic_count,
            started.elapsed().as_secs_f64()
        );
        for (index, message) in &o.panics {
            println!("  panic at input {index} (seed {seed}): {message}");
        }
        panicked |= o.panic_count > 0;
    }
    if panicked {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    }
}
