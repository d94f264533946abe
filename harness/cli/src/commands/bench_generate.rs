//! `diabench bench-generate`: generation time per scene, by family and regulation.

use std::process::ExitCode;

use scenario_gen::{Family, Spec};

use super::generate::generate_all;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Scenes per family × regulation.
    #[arg(long, default_value_t = 3)]
    count: u32,
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let dir = tempfile_dir()?;
    println!(
        "| family | regulation | scenes | failed | netconvert s/scene | total s/scene (incl. validation run) |"
    );
    println!("|---|---|---|---|---|---|");
    for family in Family::ALL {
        for &regulation in family.regulations() {
            let spec = Spec::for_family(family, vec![regulation], args.seed, args.count)?;
            let (mut netconvert, mut total, mut scenes) = (0.0, 0.0, 0u32);
            let failures = generate_all(&spec, &dir, |_, s| {
                netconvert += s.netconvert_s;
                total += s.total_s;
                scenes += 1;
            })?;
            let per = |x: f64| {
                if scenes > 0 {
                    x / f64::from(scenes)
                } else {
                    f64::NAN
                }
            };
            println!(
                "| {} | {} | {scenes} | {} | {:.3} | {:.3} |",
                family.name(),
                regulation.name(),
                failures.len(),
                per(netconvert),
                per(total)
            );
        }
    }
    std::fs::remove_dir_all(&dir).ok();
    Ok(ExitCode::SUCCESS)
}

fn tempfile_dir() -> anyhow::Result<std::path::PathBuf> {
    let dir = std::env::temp_dir().join(format!("diabench-bench-generate-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    Ok(dir)
}
