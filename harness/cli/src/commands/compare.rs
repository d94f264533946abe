//! `diabench compare A B [C…] [--out DIR]`: reports side by side (`bench::compare`).
//! Reads each report.json and its folder's runs, prints the comparison as Markdown, and
//! with `--out` writes compare.md, compare.json and compare.html. Exit 0 when compared,
//! 1 when the reports are not comparable (or an input cannot be read).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;

use crate::atomic::write_atomic;

#[derive(Debug, clap::Args)]
#[command(
    after_help = "Each REPORT is a `diabench bench` (or `report`) output folder, or a report.json file; a folder's runs/ pairs its runs with the other report's by scene, for the intervals. A lone report file (e.g. scenarios/suites/ci.baseline.json) compares without intervals.\n\nExit status: 0 compared (whatever got worse), 1 not comparable (the differences are printed) or an input that cannot be read."
)]
pub struct Args {
    /// Two or more reports (OUT folders or report.json files); the first is A, the
    /// reference every other is compared with.
    #[arg(required = true, num_args = 2.., value_name = "REPORT")]
    reports: Vec<PathBuf>,
    /// Also write compare.md, compare.json and compare.html into this folder.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
}

/// The report file and the folder whose runs/ go with it: a folder (or a path that is
/// not a .json file) is its report.json and runs/; a file named report.json brings its
/// folder's runs/, any other file none.
fn locate(path: &Path) -> (PathBuf, Option<PathBuf>) {
    if path.is_dir() || path.extension().is_none_or(|x| x != "json") {
        return (path.join("report.json"), Some(path.to_path_buf()));
    }
    let folder = (path.file_name().is_some_and(|n| n == "report.json"))
        .then(|| path.parent().unwrap_or(Path::new(".")).to_path_buf());
    (path.to_path_buf(), folder)
}

fn load(label: &str, path: &Path) -> anyhow::Result<bench::compare::Input> {
    let (file, folder) = locate(path);
    let text = std::fs::read_to_string(&file).with_context(|| {
        format!(
            "{}: cannot read (not a `diabench bench` output folder or report.json?)",
            file.display()
        )
    })?;
    let report: serde_json::Value = serde_json::from_str(&text)
        .with_context(|| format!("{}: not a report (bad JSON)", file.display()))?;
    let runs = match folder.filter(|f| f.join("runs").is_dir()) {
        Some(folder) => Some(campaign::report::results_in(&folder)?),
        None => None,
    };
    bench::compare::Input::new(label, &path.display().to_string(), report, runs)
        .with_context(|| format!("{}: not a report", file.display()))
}

/// A, B, …, Z, then R27, R28, …
fn label(k: usize) -> String {
    u8::try_from(k).ok().filter(|&k| k < 26).map_or_else(
        || format!("R{}", k + 1),
        |k| char::from(b'A' + k).to_string(),
    )
}

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let inputs = args
        .reports
        .iter()
        .enumerate()
        .map(|(k, path)| load(&label(k), path))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let compared = bench::compare::compare(&inputs);
    let markdown = compared.markdown();
    print!("{markdown}");
    if let Some(out) = &args.out {
        std::fs::create_dir_all(out)
            .with_context(|| format!("{}: cannot create", out.display()))?;
        write_atomic(&out.join("compare.md"), markdown.as_bytes())?;
        write_atomic(&out.join("compare.json"), compared.json().as_bytes())?;
        write_atomic(&out.join("compare.html"), compared.html().as_bytes())?;
        eprintln!(
            "→ {}",
            ["compare.md", "compare.json", "compare.html"]
                .map(|f| out.join(f).display().to_string())
                .join(", ")
        );
    }
    Ok(if compared.comparable {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
