//! `diabench run --closed-loop --predictors LIST`: one scene in closed loop. A seeded
//! share of the vehicles is driven by the gap-acceptance planner on each predictor's
//! answers (`closed_loop::planner`), one simulation per predictor and threshold, after
//! a reference run where SUMO drives the same vehicles; writes closed_loop.json.

use std::process::ExitCode;

use closed_loop::{ControlRule, PlannerConfig};
use extract::ExtractConfig;
use scene_loop::closed::{ClosedRun, Driver, run_closed};
use serde::Serialize;

use super::run::Args;
use crate::atomic::write_atomic;

#[derive(Serialize)]
struct ClosedLoopFile<'a> {
    scene: &'a str,
    rule: &'a ControlRule,
    /// The SUMO-driven reference first, then each predictor at each threshold.
    runs: &'a [ClosedRun],
}

pub fn run(scene: &scene_loop::Scene, list: &str, args: &Args) -> anyhow::Result<ExitCode> {
    if let Some(bad) = args
        .threshold
        .iter()
        .find(|t| !(t.is_finite() && (0.0..=1.0).contains(*t)))
    {
        anyhow::bail!("--threshold {bad}: a planner threshold is a probability in [0, 1]");
    }
    let specs = roster::PredictorSpec::parse_list(list)?;
    let predictors = roster::load_all(&specs)?;
    let rule = ControlRule {
        seed: scene.layout_seed.unwrap_or(0),
        every: args.control_every,
        approaches: args.control_from.clone(),
    };
    let config = ExtractConfig::default();
    let mut runs = vec![run_closed(scene, args.end, config, &rule, &Driver::Sumo)?];
    for predictor in &predictors {
        for &threshold in &args.threshold {
            let planner = PlannerConfig {
                threshold,
                ..PlannerConfig::default()
            };
            let driver = Driver::Planner(predictor.as_ref(), planner);
            runs.push(run_closed(scene, args.end, config, &rule, &driver)?);
        }
    }
    std::fs::create_dir_all(&args.out)?;
    let file = ClosedLoopFile {
        scene: &scene.id,
        rule: &rule,
        runs: &runs,
    };
    let path = args.out.join("closed_loop.json");
    write_atomic(&path, serde_json::to_string_pretty(&file)?.as_bytes())?;
    eprintln!(
        "{}: {} closed-loop run(s), {} controlled vehicle(s) each → {}",
        scene.id,
        runs.len(),
        runs[0].summary.vehicles,
        path.display()
    );
    print!("{}", table(&runs));
    Ok(ExitCode::SUCCESS)
}

/// The runs side by side, one row each (Markdown).
fn table(runs: &[ClosedRun]) -> String {
    let share = |v: Option<f64>| v.map_or("n/a".into(), |v| format!("{:.1} %", 100.0 * v));
    let mut s = String::from(
        "| driver | threshold | controlled | collisions | PET < 1 s | PET < 1.5 s | hard braking imposed | mean delay | deadlocks | go / stop steps |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in runs {
        let m = &r.summary;
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} / {} |\n",
            r.driver,
            r.planner
                .map_or("—".into(), |p| format!("{:.2}", p.threshold)),
            m.vehicles,
            m.collisions,
            share(m.pet_below_1s),
            share(m.pet_below_1_5s),
            m.hard_brakes_imposed,
            m.mean_delay_s.map_or("n/a".into(), |d| format!("{d:.1} s")),
            m.deadlocks,
            r.decisions.go,
            r.decisions.stop,
        ));
    }
    s
}
