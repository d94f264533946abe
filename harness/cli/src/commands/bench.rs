//! `diabench bench --suite FILE --out OUT [--jobs N] [--resume]`: the main job. Generates
//! the suite's test scenes, runs every scene in its own worker process (libsumo holds one
//! simulation per process) with every predictor in the loop, and writes report.json,
//! report.md and results.csv. A worker that fails loses only its scene, which the report
//! lists; `--resume` keeps finished scenes and runs what is missing.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitCode, Stdio};

use anyhow::Context;
use bench::{RunResult, build_report};
use indicatif::{ProgressBar, ProgressStyle};
use scenario_gen::{Role, Suite};

use crate::atomic::write_atomic;

#[derive(Debug, clap::Args)]
pub struct Args {
    #[arg(long)]
    suite: PathBuf,
    #[arg(long)]
    out: PathBuf,
    /// Worker processes (each runs one scene with its own SUMO).
    #[arg(long, default_value_t = 1)]
    jobs: usize,
    /// Keep the per-scene results already in OUT and run only the missing scenes.
    #[arg(long)]
    resume: bool,
    /// Predictors (see `diabench score --help`); the first is compared with the others.
    #[arg(long, default_value = "sgn,cv,nearest")]
    predictors: String,
    /// Simulated seconds per scene (default: until the network empties).
    #[arg(long, default_value_t = 3600.0)]
    end: f64,
}

struct Job {
    family: String,
    scene: PathBuf,
    result: PathBuf,
}

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let suite = Suite::load(&args.suite)?;
    // Fail early on unknown predictors or a missing model, before any scene runs.
    let predictor_names: Vec<String> = super::score::predictors(&args.predictors)?
        .iter()
        .map(|p| p.name().to_owned())
        .collect();
    let jobs = plan(&suite, &args.out, args.resume)?;
    let todo: Vec<&Job> = jobs
        .iter()
        .filter(|j| !(args.resume && j.result.is_file()))
        .collect();
    eprintln!(
        "{} test scenes, {} to run, {} worker(s)",
        jobs.len(),
        todo.len(),
        args.jobs.max(1)
    );
    let failed = run_workers(&todo, args)?;
    let mut runs = Vec::new();
    let mut failed_runs: Vec<String> = failed;
    for job in &jobs {
        match std::fs::read_to_string(&job.result)
            .ok()
            .and_then(|t| serde_json::from_str::<RunResult>(&t).ok())
        {
            Some(r) => runs.push(r),
            None if !failed_runs.iter().any(|f| job.scene.ends_with(f)) => {
                failed_runs.push(scene_name(&job.scene))
            }
            None => {}
        }
    }
    failed_runs.sort();
    failed_runs.dedup();
    runs.sort_by(|a, b| {
        (a.family.as_str(), a.scene.as_str()).cmp(&(b.family.as_str(), b.scene.as_str()))
    });
    let mut versions = BTreeMap::new();
    versions.insert("diabench".to_owned(), env!("CARGO_PKG_VERSION").to_owned());
    versions.insert("sumo".to_owned(), super::doctor::PINNED_SUMO.to_owned());
    versions.insert(
        "generator".to_owned(),
        scenario_gen::GENERATOR_VERSION.to_owned(),
    );
    let config = serde_json::json!({ "extraction": extract::ExtractConfig::default(), "predictors": predictor_names, "suite_file": args.suite, "end_s": args.end });
    let report = build_report(
        &suite.name,
        suite.seed,
        &runs,
        &predictor_names,
        versions,
        config,
        failed_runs,
    );
    write_atomic(
        &args.out.join("report.json"),
        serde_json::to_string_pretty(&report)?.as_bytes(),
    )?;
    write_atomic(&args.out.join("report.md"), report.markdown().as_bytes())?;
    write_atomic(&args.out.join("results.csv"), csv(&report).as_bytes())?;
    for (name, svg) in bench::plots::plots(&report) {
        write_atomic(&args.out.join("plots").join(name), svg.as_bytes())?;
    }
    eprintln!(
        "{} runs scored ({} failed) → {}",
        runs.len(),
        report.failed_runs.len(),
        args.out.join("report.md").display()
    );
    Ok(if report.failed_runs.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(3)
    })
}

fn scene_name(p: &Path) -> String {
    p.file_name()
        .and_then(|n| n.to_str())
        .unwrap_or("?")
        .to_owned()
}

/// Generates (deterministically) every test set's scenes and lists the jobs.
fn plan(suite: &Suite, out: &Path, resume: bool) -> anyhow::Result<Vec<Job>> {
    let mut jobs = Vec::new();
    for set in suite.sets.iter().filter(|s| s.role == Role::Test) {
        let scenes_dir = out.join("scenes").join(&set.name);
        let results_dir = out.join("runs").join(&set.name);
        let mut dirs = Vec::new();
        let failures =
            super::generate::generate_all(&set.spec, &scenes_dir, |s| dirs.push(s.dir.clone()))?;
        anyhow::ensure!(
            failures.is_empty() || resume,
            "set {}: scene generation failed: {}",
            set.name,
            failures.join("; ")
        );
        for dir in dirs {
            let result = results_dir.join(format!("{}.json", scene_name(&dir)));
            jobs.push(Job {
                family: set.name.clone(),
                scene: dir,
                result,
            });
        }
    }
    Ok(jobs)
}

/// Runs `diabench bench-scene` workers, at most `jobs` at a time; returns failed scenes.
fn run_workers(todo: &[&Job], args: &Args) -> anyhow::Result<Vec<String>> {
    let exe = std::env::current_exe().context("cannot find the diabench binary")?;
    let bar = ProgressBar::new(todo.len() as u64);
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} scenes {msg}")
            .context("progress style")?,
    );
    let mut running: Vec<(Child, &Job)> = Vec::new();
    let mut failed = Vec::new();
    let mut queue = todo.iter();
    loop {
        while running.len() < args.jobs.max(1) {
            let Some(job) = queue.next() else { break };
            if let Some(parent) = job.result.parent() {
                std::fs::create_dir_all(parent)
                    .with_context(|| format!("{}: cannot create", parent.display()))?;
            }
            let child = Command::new(&exe)
                .args(["bench-scene", "--scenario"])
                .arg(&job.scene)
                .args(["--family", &job.family, "--out"])
                .arg(&job.result)
                .args([
                    "--predictors",
                    &args.predictors,
                    "--end",
                    &args.end.to_string(),
                ])
                .stdout(Stdio::null())
                .stderr(Stdio::piped())
                .spawn()
                .context("cannot start a worker")?;
            running.push((child, job));
        }
        if running.is_empty() {
            break;
        }
        let (child, job) = running.remove(0);
        let output = child.wait_with_output().context("lost a worker")?;
        if !output.status.success() {
            let why = String::from_utf8_lossy(&output.stderr);
            bar.println(format!(
                "scene {} failed ({}): {}",
                scene_name(&job.scene),
                output.status,
                why.lines().last().unwrap_or("")
            ));
            failed.push(scene_name(&job.scene));
        }
        bar.set_message(scene_name(&job.scene));
        bar.inc(1);
    }
    bar.finish_and_clear();
    Ok(failed)
}

fn csv(report: &bench::Report) -> String {
    let mut out = String::from(
        "predictor,family,regulation,horizon,runs,events,frames,metric,value,ci_lo,ci_hi\n",
    );
    for r in &report.results {
        for (name, m) in &r.metrics {
            out.push_str(&format!(
                "{},{},{},{},{},{},{},{name},{},{},{}\n",
                r.predictor,
                r.family,
                r.regulation,
                r.horizon,
                r.counts.runs,
                r.counts.events,
                r.counts.frames,
                m.value,
                m.ci[0],
                m.ci[1]
            ));
        }
    }
    out
}
