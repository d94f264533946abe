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
    /// The SUMO-driven reference first (with every predictor's open-loop scores), then
    /// each predictor at each threshold.
    runs: &'a [ClosedRun],
    /// Per threshold: does a better open-loop predictor make the planner safer here?
    agreement: Vec<Agreement>,
}

/// Spearman's ρ across the planner's predictors of open-loop skill over the prior (the
/// reference run's) and closed-loop safety (1 − the share of controlled vehicles that
/// collided or had a PET under 1.5 s) at one threshold; `None` with fewer than three
/// predictors or no spread.
#[derive(Serialize)]
struct Agreement {
    threshold: f64,
    predictors: Vec<String>,
    skill: Vec<Option<f64>>,
    safety: Vec<Option<f64>>,
    /// The predictors with both a skill and a safety: what ρ ranks.
    n: usize,
    rho: Option<f64>,
}

pub fn run(scene: &scene_loop::Scene, list: &str, args: &Args) -> anyhow::Result<ExitCode> {
    if let Some(bad) = args
        .threshold
        .iter()
        .find(|t| !(t.is_finite() && **t > 0.0 && **t <= 1.0))
    {
        anyhow::bail!(
            "--threshold {bad}: a planner threshold is a probability in (0, 1] (at 0 every vehicle sharing the point would stop it)"
        );
    }
    let specs = roster::PredictorSpec::parse_list(list)?;
    let planned: Vec<String> = specs.iter().map(|p| p.name().to_owned()).collect();
    // Scored open loop in the reference run: the prior joins them for the skill.
    let predictors = roster::load_all(&roster::with_prior(specs))?;
    // The scene's layout seed (0 for an external scene): every run of it controls the
    // same vehicles.
    let rule = ControlRule {
        seed: scene.layout_seed.unwrap_or(0),
        every: args.control_every,
        approaches: args.control_from.clone(),
    };
    let config = ExtractConfig::default();
    // Parsed once for all the runs (free-flow times, lane limits, junction entries).
    let net = sumo_net::Net::from_file(&scene.net)?;
    let mut runs = vec![run_closed(
        scene,
        &net,
        args.end,
        config,
        &rule,
        &Driver::Sumo(&predictors),
    )?];
    for predictor in predictors
        .iter()
        .filter(|p| planned.iter().any(|n| n == p.name()))
    {
        for &threshold in &args.threshold {
            let planner = PlannerConfig {
                threshold,
                ..PlannerConfig::default()
            };
            let driver = Driver::Planner(predictor.as_ref(), planner, Some(args.predict_timeout));
            runs.push(run_closed(scene, &net, args.end, config, &rule, &driver)?);
        }
    }
    std::fs::create_dir_all(&args.out)?;
    let agreement = args
        .threshold
        .iter()
        .map(|&t| agreement(&runs, &planned, t))
        .collect();
    let file = ClosedLoopFile {
        scene: &scene.id,
        rule: &rule,
        runs: &runs,
        agreement,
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
    for a in &file.agreement {
        println!(
            "open-loop skill vs closed-loop safety at threshold {:.2}, Spearman ρ over {} predictors: {}",
            a.threshold,
            a.n,
            a.rho.map_or(
                "n/a (fewer than 3 predictors, or no spread)".into(),
                |r| format!("{r:.2}")
            )
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// A predictor's open-loop skill over the prior, as the reference run (the first)
/// scored it.
fn open_loop_skill(runs: &[ClosedRun], name: &str) -> Option<f64> {
    runs[0]
        .open_loop
        .iter()
        .find(|o| o.predictor == name)
        .and_then(|o| o.skill_over_prior)
}

fn agreement(runs: &[ClosedRun], planned: &[String], threshold: f64) -> Agreement {
    let safety_of = |name: &str| {
        runs.iter()
            .find(|r| r.driver == name && r.planner.is_some_and(|p| p.threshold == threshold))
            .and_then(|r| closed_loop::agreement::safety(&r.vehicles))
    };
    let skill: Vec<Option<f64>> = planned.iter().map(|n| open_loop_skill(runs, n)).collect();
    let safety: Vec<Option<f64>> = planned.iter().map(|n| safety_of(n)).collect();
    let pairs: Vec<(f64, f64)> = skill
        .iter()
        .zip(&safety)
        .filter_map(|(a, b)| a.zip(*b))
        .collect();
    let (xs, ys): (Vec<f64>, Vec<f64>) = pairs.into_iter().unzip();
    Agreement {
        threshold,
        predictors: planned.to_vec(),
        skill,
        safety,
        n: xs.len(),
        rho: closed_loop::agreement::spearman(&xs, &ys),
    }
}

/// The runs side by side, one row each (Markdown).
fn table(runs: &[ClosedRun]) -> String {
    let share = |v: Option<f64>| v.map_or("n/a".into(), |v| format!("{:.1} %", 100.0 * v));
    let mut s = String::from(
        "| driver | open-loop skill | threshold | controlled | collisions | PET < 1 s | PET < 1.5 s | hard-braking steps imposed | mean delay (arrived) | not arrived | deadlocks | go / stop steps |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let skill =
        |name: &str| open_loop_skill(runs, name).map_or("—".into(), |v| format!("{v:+.3}"));
    for r in runs {
        let m = &r.summary;
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} / {} |\n",
            r.driver,
            skill(&r.driver),
            r.planner
                .map_or("—".into(), |p| format!("{:.2}", p.threshold)),
            m.vehicles,
            m.collisions,
            share(m.pet_below_1s),
            share(m.pet_below_1_5s),
            m.hard_brakes_imposed,
            m.mean_delay_s.map_or("n/a".into(), |d| format!("{d:.1} s")),
            m.not_arrived,
            m.deadlocks,
            r.decisions.go,
            r.decisions.stop,
        ));
    }
    s
}
