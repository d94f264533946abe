//! One scene end to end: sample, write plain XML and demand, netconvert, validate, and
//! move the finished folder into place (a scene that fails is never emitted).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::Serialize;
use sim_api::Simulation;
use sim_api::install::SumoInstall;

use crate::demand::{DemandStats, routes_xml};
use crate::families::{self, Approach, Family, Regulation};
use crate::netconvert::build_net;
use crate::sample::{Sampler, scene_seed};
use crate::validate::{
    CheckOutcome, DRAIN_BOUND_S, DrainStats, InteractionZones, RunStats, StandstillWatch,
    check_net, drain_run, judge_drain, judge_run, measure_run,
};
use crate::{GENERATOR_VERSION, GenError, Spec};

/// Everything `scenario.json` records. It holds no timing, so it is as reproducible as the
/// net and route files.
#[derive(Debug, Clone, Serialize)]
pub struct SceneRecord {
    pub id: String,
    pub family: Family,
    pub regulation: Regulation,
    pub spec_seed: u64,
    pub index: u32,
    pub scene_seed: u64,
    /// Validation attempts rejected before this one (each attempt draws anew).
    pub rejected_attempts: Vec<String>,
    /// The seed written into scene.sumocfg.
    pub sumo_seed: u32,
    pub generator_version: &'static str,
    pub duration_s: f64,
    pub parameters: BTreeMap<String, f64>,
    pub approaches: Vec<Approach>,
    pub demand: DemandStats,
    pub conflict_junctions: Vec<String>,
    pub lane_change_edges: Vec<String>,
    pub validation: Validation,
}

/// What a reader of `scenario.json` needs of a scene: its id, family and regulation
/// (the rest of the record documents how it was made).
#[derive(Debug, Clone, PartialEq, Eq, serde::Deserialize)]
pub struct SceneIdentity {
    pub id: String,
    pub family: Family,
    pub regulation: Regulation,
    /// The seed the scene's layout and demand were drawn from: scenes of one paired set
    /// with equal seeds differ only in their regulation.
    #[serde(default)]
    pub scene_seed: Option<u64>,
}

impl SceneIdentity {
    /// Reads a scene folder's `scenario.json`; errors name the file and what is wrong.
    pub fn read(path: &Path) -> Result<Self, GenError> {
        let text = std::fs::read_to_string(path).map_err(|e| GenError::io(path, e))?;
        serde_json::from_str(&text).map_err(|e| GenError::Spec {
            path: path.to_path_buf(),
            message: format!("not a scene record: {e}"),
        })
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct Validation {
    pub netconvert_warnings: Vec<String>,
    pub checks: Vec<CheckOutcome>,
    /// The run's first `validate_s` seconds.
    pub run: RunStats,
    /// The run after them, until the network emptied (`None` only while a draw whose
    /// earlier checks failed is rejected: every written scene has it).
    pub drain: Option<DrainStats>,
}

/// A scene written to disk, with how long each part took (not part of scenario.json).
#[derive(Debug, Clone)]
pub struct GeneratedScene {
    pub dir: PathBuf,
    pub record: SceneRecord,
    pub netconvert_s: f64,
    pub total_s: f64,
}

pub fn scene_id(family: Family, regulation: Regulation, spec_seed: u64, index: u32) -> String {
    format!(
        "{}-{}-s{spec_seed}-{index:03}",
        family.name(),
        regulation.name()
    )
}

/// Generates scene `index` of `regulation` under `out_dir`. `start` opens a simulation
/// of a `.sumocfg` for the validation run (the CLI passes a libsumo session).
///
/// A draw that fails validation is redrawn (up to `spec.max_attempts`, each attempt with
/// its own seed, so the result is still a pure function of the spec); the rejected
/// attempts are listed in scenario.json. Other errors end the scene at once.
pub fn generate_scene<S, F>(
    spec: &Spec,
    regulation: Regulation,
    index: u32,
    out_dir: &Path,
    install: &SumoInstall,
    mut start: F,
) -> Result<GeneratedScene, GenError>
where
    S: Simulation,
    F: FnMut(&Path) -> Result<S, String>,
{
    let started = Instant::now();
    let mut rejected = Vec::new();
    for attempt in 0..spec.max_attempts {
        match attempt_scene(
            spec, regulation, index, attempt, &rejected, out_dir, install, &mut start,
        ) {
            Ok(mut scene) => {
                scene.total_s = started.elapsed().as_secs_f64();
                return Ok(scene);
            }
            Err(e @ GenError::Validation { .. }) if attempt + 1 < spec.max_attempts => {
                rejected.push(e.to_string())
            }
            Err(e) => return Err(e),
        }
    }
    Err(GenError::parameter("max_attempts", "must be at least 1"))
}

#[allow(clippy::too_many_arguments)]
fn attempt_scene<S, F>(
    spec: &Spec,
    regulation: Regulation,
    index: u32,
    attempt: u32,
    rejected: &[String],
    out_dir: &Path,
    install: &SumoInstall,
    start: &mut F,
) -> Result<GeneratedScene, GenError>
where
    S: Simulation,
    F: FnMut(&Path) -> Result<S, String>,
{
    let started = Instant::now();
    let id = scene_id(spec.family, regulation, spec.seed, index);
    // Paired: every regulation's scene `index` draws the same layout and demand.
    let seed_regulation = if spec.paired_regulations {
        "paired"
    } else {
        regulation.name()
    };
    let first_seed = scene_seed(spec.seed, spec.family.name(), seed_regulation, index);
    let seed = if attempt == 0 {
        first_seed
    } else {
        scene_seed(first_seed, "attempt", "", attempt)
    };
    let mut sampler = Sampler::new(seed);
    let blueprint = families::build(spec, regulation, &mut sampler)?;
    let (routes, demand) = routes_xml(
        &blueprint.approaches,
        &spec.drivers,
        spec.duration_s,
        &mut sampler,
    )?;
    let sumo_seed = u32::try_from(seed % (1 << 31)).unwrap_or(0);

    let dir = out_dir.join(&id);
    // Built in a staging folder beside `dir` and renamed into place: an error (the
    // staging folder's guard removes it) or a crash leaves no half-built scene.
    let staged = sim_api::fs::staging_dir(&dir)?;
    let staging = staged.path();
    let result = (|| {
        let write = |name: &str, text: &str| {
            let path = staging.join(name);
            std::fs::write(&path, text).map_err(|e| GenError::io(&path, e))
        };
        write("scene.nod.xml", &blueprint.plain.nodes_xml())?;
        write("scene.edg.xml", &blueprint.plain.edges_xml())?;
        if let Some(connections) = blueprint.plain.connections_xml() {
            write("scene.con.xml", &connections)?;
        }
        write("scene.rou.xml", &routes)?;
        write("scene.sumocfg", &sumocfg(spec.duration_s, sumo_seed))?;
        let netconvert = build_net(
            &install.netconvert(),
            install.sumo_home(),
            staging,
            &blueprint.netconvert_args,
            &id,
        )?;
        if let Some(first) = netconvert.warnings.first() {
            return Err(GenError::Validation {
                scene: id.clone(),
                check: "netconvert_warnings".into(),
                message: first.clone(),
            });
        }
        let net = sumo_net::Net::from_file(&staging.join("scene.net.xml")).map_err(|source| {
            GenError::Net {
                scene: id.clone(),
                source,
            }
        })?;
        let mut checks = check_net(&net, &blueprint.checks);
        let zones = InteractionZones {
            junctions: blueprint.conflict_junctions.clone(),
            lane_change_edges: blueprint.lane_change_edges.clone(),
        };
        let (run, drain) = {
            let mut sim =
                start(&staging.join("scene.sumocfg")).map_err(|message| GenError::Validation {
                    scene: id.clone(),
                    check: "simulation_start".into(),
                    message,
                })?;
            let run_failed = |e: S::Error| GenError::Validation {
                scene: id.clone(),
                check: "simulation_run".into(),
                message: e.to_string(),
            };
            let limit = sim_api::standstill::standstill_limit_s(net.longest_signal_cycle_s());
            let mut watch = StandstillWatch::new(limit);
            let run =
                measure_run(&mut sim, &zones, spec.validate_s, &mut watch).map_err(run_failed)?;
            checks.extend(judge_run(&run, spec.min_interactions));
            // The drain only decides a draw the first seconds passed: a draw rejected
            // already does not pay for it, and keeps the reason it was rejected for.
            let drain = if checks.iter().all(|c| c.passed) {
                let bound = spec.duration_s + DRAIN_BOUND_S;
                Some(drain_run(&mut sim, bound, &mut watch).map_err(run_failed)?)
            } else {
                None
            };
            (run, drain)
        };
        checks.extend(drain.as_ref().map(judge_drain));
        if let Some(failed) = checks.iter().find(|c| !c.passed) {
            return Err(GenError::Validation {
                scene: id.clone(),
                check: failed.check.clone(),
                message: failed.detail.clone(),
            });
        }
        let record = SceneRecord {
            id: id.clone(),
            family: spec.family,
            regulation,
            spec_seed: spec.seed,
            index,
            scene_seed: seed,
            rejected_attempts: rejected.to_vec(),
            sumo_seed,
            generator_version: GENERATOR_VERSION,
            duration_s: spec.duration_s,
            parameters: sampler.drawn.clone(),
            approaches: blueprint.approaches.clone(),
            demand: demand.clone(),
            conflict_junctions: blueprint.conflict_junctions.clone(),
            lane_change_edges: blueprint.lane_change_edges.clone(),
            validation: Validation {
                netconvert_warnings: netconvert.warnings.clone(),
                checks,
                run,
                drain,
            },
        };
        let json = serde_json::to_string_pretty(&record)
            .map_err(|e| GenError::io(staging, std::io::Error::other(e)))?;
        write("scenario.json", &(json + "\n"))?;
        Ok((record, netconvert.seconds))
    })();
    let (record, netconvert_s) = result?;
    sim_api::fs::replace_dir(staged, &dir)?;
    Ok(GeneratedScene {
        dir,
        record,
        netconvert_s,
        total_s: started.elapsed().as_secs_f64(),
    })
}

/// Every option the harness simulates with, so `sumo -c scene.sumocfg` (or sumo-gui)
/// simulates exactly what the harness does (bridge defaults agree; notes §4.1).
pub fn sumocfg(duration_s: f64, seed: u32) -> String {
    let step = sim_api::STEP_LENGTH;
    format!(
        r#"<configuration>
    <input>
        <net-file value="scene.net.xml"/>
        <route-files value="scene.rou.xml"/>
    </input>
    <time>
        <begin value="0"/>
        <end value="{duration_s}"/>
        <step-length value="{step}"/>
    </time>
    <processing>
        <time-to-teleport value="-1"/>
        <collision.action value="warn"/>
        <collision.check-junctions value="true"/>
        <lanechange.duration value="3"/>
    </processing>
    <random_number>
        <seed value="{seed}"/>
    </random_number>
    <report>
        <no-step-log value="true"/>
        <no-warnings value="true"/>
    </report>
</configuration>
"#
    )
}
