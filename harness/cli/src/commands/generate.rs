//! `diabench generate`: seeded scenes from a family or a spec file, validated in SUMO.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;

use crate::cache::{Cache, Kind};
use indicatif::{ProgressBar, ProgressStyle};
use scenario_gen::{Family, GeneratedScene, Regulation, Spec, generate_scene, scene_id};
use sim_api::install::SumoInstall;
use sumo_bridge::{SimInput, StartOptions, SumoSession};

#[derive(Debug, clap::Args)]
#[command(group(clap::ArgGroup::new("source").required(true).args(["family", "spec", "suite"])))]
pub struct Args {
    /// roundabout, t-intersection, cross or merge (default ranges of that family).
    #[arg(long)]
    family: Option<String>,
    /// A regulation of the family; repeat or omit for every one.
    #[arg(long, requires = "family")]
    regulation: Vec<String>,
    /// Seed of the spec; with the family, regulation and index it fixes every scene.
    #[arg(long, default_value_t = 0, requires = "family")]
    seed: u64,
    /// Scenes per regulation.
    #[arg(long, default_value_t = 1, requires = "family")]
    count: u32,
    /// A spec file (TOML; see scenarios/).
    #[arg(long, conflicts_with = "family")]
    spec: Option<PathBuf>,
    /// A suite file: generates the set named by --set (or every set).
    #[arg(long, conflicts_with_all = ["family", "spec"])]
    suite: Option<PathBuf>,
    /// With --suite: the set to generate.
    #[arg(long, requires = "suite")]
    set: Option<String>,
    /// Output folder; each scene goes to OUT/<scene-id>/.
    #[arg(long)]
    out: PathBuf,
}

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    if let Some(suite) = &args.suite {
        return run_suite(suite, args.set.as_deref(), &args.out);
    }
    let spec = match (&args.spec, &args.family) {
        (Some(path), _) => Spec::load(path)?,
        (None, Some(family)) => {
            let family: Family = family.parse().map_err(anyhow::Error::msg)?;
            let regulations = args
                .regulation
                .iter()
                .map(|r| family.regulation(r).map_err(anyhow::Error::msg))
                .collect::<anyhow::Result<Vec<_>>>()?;
            Spec::for_family(family, regulations, args.seed, args.count)?
        }
        (None, None) => anyhow::bail!("give --family or --spec"),
    };
    let failures = generate_all(&spec, &args.out, None, |dir, _| {
        println!("{}", dir.display())
    })?;
    if failures.is_empty() {
        Ok(ExitCode::SUCCESS)
    } else {
        for failure in &failures {
            eprintln!("error: {failure}");
        }
        eprintln!(
            "error: {} scene(s) failed and were not written",
            failures.len()
        );
        Ok(ExitCode::FAILURE)
    }
}

fn run_suite(path: &Path, set: Option<&str>, out: &Path) -> anyhow::Result<ExitCode> {
    let suite = scenario_gen::Suite::load(path)?;
    let sets: Vec<_> = suite
        .sets
        .iter()
        .filter(|s| set.is_none_or(|n| n == s.name))
        .collect();
    anyhow::ensure!(
        !sets.is_empty(),
        "{}: no set named {:?}",
        path.display(),
        set.unwrap_or("")
    );
    let mut failures = Vec::new();
    for s in sets {
        let Some(spec) = s.spec() else {
            eprintln!("set {}: external scenes, nothing to generate", s.name);
            continue;
        };
        failures.extend(generate_all(spec, &out.join(&s.name), None, |dir, _| {
            println!("{}", dir.display())
        })?);
    }
    for failure in &failures {
        eprintln!("error: {failure}");
    }
    Ok(if failures.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

/// Generates every scene of a spec into `out` (scenes `cache` holds are copied from it);
/// `on_scene` gets each scene's folder, and what generating it took (`None` for a
/// scene from the cache). Returns the failures (each names its check).
pub fn generate_all(
    spec: &Spec,
    out: &Path,
    cache: Option<&Cache>,
    mut on_scene: impl FnMut(&Path, Option<&GeneratedScene>),
) -> anyhow::Result<Vec<String>> {
    let install = SumoInstall::locate()?;
    let jobs: Vec<(Regulation, u32)> = spec
        .regulations
        .iter()
        .flat_map(|&r| (0..spec.count).map(move |i| (r, i)))
        .collect();
    let bar = ProgressBar::new(jobs.len() as u64);
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} scenes {msg}")
            .context("progress style")?,
    );
    let mut failures = Vec::new();
    for (regulation, index) in jobs {
        bar.set_message(format!("{} {}", spec.family.name(), regulation.name()));
        let start = |cfg: &Path| {
            SumoSession::start(&StartOptions::new(SimInput::Config(cfg.to_path_buf())))
                .map_err(|e| e.to_string())
        };
        let id = scene_id(spec.family, regulation, spec.seed, index);
        let key = match cache {
            Some(c) => Some(c.key_of_value(Kind::Scene, &(spec, regulation.name(), index))?),
            None => None,
        };
        if let (Some(c), Some(key)) = (cache, &key)
            && c.fetch(Kind::Scene, key, &id, &out.join(&id))?
        {
            on_scene(&out.join(&id), None);
            bar.inc(1);
            continue;
        }
        match generate_scene(spec, regulation, index, out, &install, start) {
            Ok(scene) => {
                if let (Some(c), Some(key)) = (cache, &key) {
                    c.store(Kind::Scene, key, &scene.dir)?;
                }
                on_scene(&scene.dir, Some(&scene))
            }
            Err(e) => failures.push(e.to_string()),
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    Ok(failures)
}
