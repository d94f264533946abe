//! `diabench generate`: seeded scenes from a family or a spec file, validated in SUMO.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;

use indicatif::{ProgressBar, ProgressStyle};
use scenario_gen::{Family, GeneratedScene, Regulation, Spec, generate_scene};
use sim_api::install::SumoInstall;
use sumo_bridge::{SimInput, StartOptions, StateFields, SumoSession};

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
    let failures = generate_all(&spec, &args.out, |dir, _| println!("{}", dir.display()))?;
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
        failures.extend(generate_all(spec, &out.join(&s.name), |dir, _| {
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

/// Generates scene `index` of `regulation` under `out_dir` (in `<out_dir>/<scene-id>`),
/// validated in a libsumo session of this process.
pub fn generate_one(
    spec: &Spec,
    regulation: Regulation,
    index: u32,
    out_dir: &Path,
    install: &SumoInstall,
) -> Result<GeneratedScene, scenario_gen::GenError> {
    // Validation measures interactions by distance, so it reads positions; nothing in it
    // reads the next signal.
    let fields = StateFields {
        pose: true,
        next_signal: false,
    };
    let start = |cfg: &Path| {
        SumoSession::start(
            &StartOptions::new(SimInput::Config(cfg.to_path_buf())).with_fields(fields),
        )
        .map_err(|e| e.to_string())
    };
    generate_scene(spec, regulation, index, out_dir, install, start)
}

/// Generates every scene of a spec into `out`, one after another in this process;
/// `on_scene` gets each scene's folder and what generating it took. Returns the failures
/// (each names its check). (`bench` generates in worker processes instead.)
pub fn generate_all(
    spec: &Spec,
    out: &Path,
    mut on_scene: impl FnMut(&Path, &GeneratedScene),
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
        match generate_one(spec, regulation, index, out, &install) {
            Ok(scene) => on_scene(&scene.dir, &scene),
            Err(e) => failures.push(e.to_string()),
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    Ok(failures)
}
