//! One scene in closed loop (issue 32): a seeded share of the vehicles is driven by the
//! gap-acceptance planner (`closed_loop::planner`) acting on one predictor's answers,
//! through libsumo, and each controlled vehicle's outcome is scored from what SUMO then
//! did (`closed_loop::outcome`).
//!
//! Each step: new departures the rule picks get SUMO's speed mode without the right of
//! way; the step's frames go to the predictor (as in the open loop, one batch); for each
//! controlled vehicle approaching a topological point, the vehicles whose active point is
//! the same point are its conflicts (approaching a stop line: the vehicles at any
//! topological point whose graph holds its stream) and the planner decides; a stop sets its speed to
//! stand before the point or the junction's entry, whichever comes first, a go hands it
//! back to SUMO's car-following. A vehicle already inside the junction is committed (a
//! stop there would block the vehicles it waits for). The commands take effect from the
//! next step.
//! With no predictor (`sumo`) the rule's vehicles are only tracked: SUMO drives them, the
//! reference every predictor's outcomes pair with (same scene, seed, vehicles).

use std::collections::{BTreeMap, BTreeSet};

use anyhow::Context;
use closed_loop::{
    ControlRule, Decision, Observed, Outcomes, PlannerConfig, Seen, SpeedMode, Summary,
    VehicleOutcome, decide, speed_command,
};
use extract::{ActiveKind, ExtractConfig, Frame};
use predict_api::{Prediction, Predictor};
use serde::Serialize;
use sim_api::VehicleId;
use sumo_bridge::{StateFields, SumoSession};

use crate::{LoopTiming, RunCounts, Scene};

/// What drives the controlled vehicles.
pub enum Driver<'p> {
    /// SUMO's own model: the reference, in which these predictors are scored open loop
    /// (the prior among them, for the skill).
    Sumo(&'p [Box<dyn Predictor>]),
    /// The planner on this predictor's answers; the most seconds it may take on one
    /// step's batch (`--predict-timeout`).
    Planner(&'p dyn Predictor, PlannerConfig, Option<f64>),
}

impl std::fmt::Debug for Driver<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Driver::Sumo(p) => f.debug_tuple("Sumo").field(&p.len()).finish(),
            Driver::Planner(p, c, _) => f.debug_tuple("Planner").field(&p.name()).field(c).finish(),
        }
    }
}

/// One closed-loop run's result (closed_loop.json).
#[derive(Debug, Clone, Serialize)]
pub struct ClosedRun {
    pub scene: String,
    pub family: String,
    pub regulation: String,
    /// The predictor the planner read, or `sumo`.
    pub driver: String,
    pub planner: Option<PlannerConfig>,
    pub rule: ControlRule,
    pub summary: Summary,
    pub vehicles: Vec<VehicleOutcome>,
    /// Planner decisions over all steps and controlled vehicles.
    pub decisions: Decisions,
    /// The reference run's open-loop scores of the predictors (empty for a planner run).
    pub open_loop: Vec<OpenLoop>,
    pub counts: RunCounts,
    pub simulated_s: f64,
    pub wall_s: f64,
}

/// One predictor's open-loop score in the reference run, on interactive frames.
#[derive(Debug, Clone, Serialize)]
pub struct OpenLoop {
    pub predictor: String,
    pub frames: u64,
    /// Top-1 accuracy.
    pub accuracy: Option<f64>,
    /// Its accuracy minus the prior's (the skill every report leads with).
    pub skill_over_prior: Option<f64>,
}

#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct Decisions {
    pub go: u64,
    pub stop: u64,
}

/// Free-flow time of a route: each edge's first lane at its speed limit (the junctions'
/// internal lanes, a few metres each, are left out), s.
fn free_flow_s(net: &sumo_net::Net, route: &[String]) -> f64 {
    route
        .iter()
        .filter_map(|e| net.edge(e))
        .filter_map(|e| e.lanes.first())
        .map(|l| l.length / l.speed.max(0.1))
        .sum()
}

/// Runs `scene` (its network `net`, parsed once by the caller for all its runs) for
/// `end` simulated seconds with the vehicles `rule` picks driven by `driver`.
pub fn run_closed(
    scene: &Scene,
    net: &sumo_net::Net,
    end: f64,
    config: ExtractConfig,
    rule: &ControlRule,
    driver: &Driver<'_>,
) -> anyhow::Result<ClosedRun> {
    let mut scene = scene.clone();
    // The outcome scorer reads positions and headings (footprints at the conflict point).
    scene.fields = StateFields::ALL;
    let mut state = LoopState::default();
    let mut scorer = match driver {
        Driver::Sumo(predictors) if !predictors.is_empty() => Some(arena::Scorer::new(
            predictors,
            &scene.regulation,
            config.labelling_delay(),
        )),
        _ => None,
    };
    let (timing, counts, _) = crate::run_acting(&scene, end, config, |ex, out, session| {
        if let Some(scorer) = scorer.as_mut() {
            scorer.on_step(ex, out)?;
        }
        state.step(ex, out, session, rule, driver, net)
    })
    .with_context(|| format!("scene {} in closed loop", scene.id))?;
    let open_loop = scorer.map_or_else(Vec::new, |s| open_loop_scores(&s.finish().cells));
    Ok(state.finish(&scene, rule, driver, timing, counts, open_loop))
}

/// Each predictor's interactive-frame accuracy and its gain over the prior's.
fn open_loop_scores(cells: &[(bench::Cell, bench::Sums)]) -> Vec<OpenLoop> {
    let names: BTreeSet<&str> = cells.iter().map(|(c, _)| c.predictor.as_str()).collect();
    let accuracy = |name: &str| {
        let s = bench::stress::interactive_sums_of(cells, name);
        (s.frames > 0).then(|| (s.top1 / s.frames as f64, s.frames))
    };
    let prior = accuracy(bench::report::PRIOR).map(|(a, _)| a);
    names
        .into_iter()
        .map(|name| {
            let (acc, frames) = accuracy(name).map_or((None, 0), |(a, f)| (Some(a), f));
            OpenLoop {
                predictor: name.to_owned(),
                frames,
                accuracy: acc,
                skill_over_prior: acc.zip(prior).map(|(a, p)| a - p),
            }
        })
        .collect()
}

#[derive(Default)]
struct LoopState {
    outcomes: Outcomes,
    lengths: BTreeMap<String, f64>,
    controlled: BTreeSet<String>,
    /// Controlled vehicles whose speed the planner set at the last step.
    held: BTreeSet<String>,
    /// Controlled vehicles whose conflict point is recorded.
    with_point: BTreeSet<String>,
    decisions: Decisions,
    /// Each vehicle's first route edge: its approach (a generated scene's legs are one
    /// edge each from the boundary to the junction), which makes it one stream with the
    /// vehicles behind and ahead of it there (not conflicts for the PET).
    approaches: BTreeMap<String, String>,
    /// The time of the last step handled: the loop hands the extractor's final labels
    /// over with the last step's snapshot again, which must not count twice.
    last_time: Option<f64>,
}

impl LoopState {
    fn step(
        &mut self,
        ex: &extract::Extractor,
        out: &extract::StepOutput,
        session: &SumoSession,
        rule: &ControlRule,
        driver: &Driver<'_>,
        net: &sumo_net::Net,
    ) -> anyhow::Result<()> {
        let snapshot = session.snapshot();
        let time = snapshot.time;
        if self.last_time == Some(time) {
            return Ok(());
        }
        self.last_time = Some(time);
        for d in &snapshot.departed {
            self.lengths.insert(d.id.as_str().to_owned(), d.length);
            let first = d.route.first().map_or("", String::as_str);
            self.approaches
                .insert(d.id.as_str().to_owned(), first.to_owned());
            if rule.controls(d.id.as_str(), first) {
                if matches!(driver, Driver::Planner(..)) {
                    session.set_speed_mode(&d.id, SpeedMode::CONTROLLED.0)?;
                }
                self.controlled.insert(d.id.as_str().to_owned());
                self.outcomes
                    .track(d.id.as_str(), time, free_flow_s(net, &d.route));
            }
        }
        for id in &snapshot.arrived {
            self.outcomes.arrived(id.as_str(), time);
            self.held.remove(id.as_str());
        }
        self.record_conflict_points(ex, out);
        if let Driver::Planner(predictor, planner, limit) = driver {
            let predictions = arena::ask(*predictor, ex, out, *limit)?;
            self.plan(ex, out, &predictions, session, planner, net)?;
        }
        let observed: Vec<Observed<'_>> = snapshot
            .vehicles
            .iter()
            .map(|v| Observed {
                id: v.id.as_str(),
                approach: self
                    .approaches
                    .get(v.id.as_str())
                    .map_or("", String::as_str),
                x: v.x,
                y: v.y,
                heading_deg: v.heading_deg,
                length: self.lengths.get(v.id.as_str()).copied().unwrap_or(5.0),
                accel: v.accel,
            })
            .collect();
        let colliding = session.colliding_vehicles()?;
        let colliding: Vec<&str> = colliding.iter().map(VehicleId::as_str).collect();
        self.outcomes.observe(time, &observed, &colliding);
        Ok(())
    }

    /// A controlled vehicle's conflict point: its first topological active point.
    fn record_conflict_points(&mut self, ex: &extract::Extractor, out: &extract::StepOutput) {
        for f in &out.frames {
            let id = ex.vehicle_name(f.vehicle);
            if matches!(f.active.kind, ActiveKind::Topological(_))
                && self.controlled.contains(id)
                && self.with_point.insert(id.to_owned())
            {
                self.outcomes.conflict_point(id, (f.active.x, f.active.y));
            }
        }
    }

    /// The planner's decision for each controlled vehicle with a topological frame; the
    /// others it held are handed back to SUMO.
    fn plan(
        &mut self,
        ex: &extract::Extractor,
        out: &extract::StepOutput,
        predictions: &[Prediction],
        session: &SumoSession,
        planner: &PlannerConfig,
        net: &sumo_net::Net,
    ) -> anyhow::Result<()> {
        let states: BTreeMap<&str, &sim_api::VehicleState> = session
            .snapshot()
            .vehicles
            .iter()
            .map(|v| (v.id.as_str(), v))
            .collect();
        let mut held_now = BTreeSet::new();
        for f in &out.frames {
            let id = ex.vehicle_name(f.vehicle);
            if !self.controlled.contains(id) || f.active.kind == ActiveKind::Default {
                continue;
            }
            let conflicting: Vec<(Seen<'_>, &Prediction)> = out
                .frames
                .iter()
                .zip(predictions)
                .filter(|(o, _)| o.vehicle != f.vehicle && conflicts_with(o, f))
                .map(|(o, p)| (Seen::from(&**o), p))
                .collect();
            let Some(state) = states.get(id) else {
                continue;
            };
            // Inside the junction a stop would block the very vehicles it waits for:
            // a vehicle that has entered is committed.
            let Some(entry) = junction_entry(net, state) else {
                continue;
            };
            let decision = decide(planner, &Seen::from(&**f), state.speed, &conflicting);
            let vehicle = VehicleId::new(id);
            let stop_at = f.active.distance.min(entry);
            let limit = net
                .lane(state.lane.as_str())
                .map_or(state.speed, |l| l.speed);
            match speed_command(planner, &decision, limit, stop_at) {
                Some(v) => {
                    session.set_speed(&vehicle, v)?;
                    held_now.insert(id.to_owned());
                }
                None if self.held.contains(id) => session.set_speed(&vehicle, -1.0)?,
                None => {}
            }
            match decision {
                Decision::Go => self.decisions.go += 1,
                Decision::Stop { .. } => self.decisions.stop += 1,
            }
        }
        for id in self.held.difference(&held_now) {
            if states.contains_key(id.as_str()) {
                session.set_speed(&VehicleId::new(id.as_str()), -1.0)?;
            }
        }
        self.held = held_now;
        Ok(())
    }

    fn finish(
        self,
        scene: &Scene,
        rule: &ControlRule,
        driver: &Driver<'_>,
        timing: LoopTiming,
        counts: RunCounts,
        open_loop: Vec<OpenLoop>,
    ) -> ClosedRun {
        let vehicles = self.outcomes.finish();
        let (name, planner) = match driver {
            Driver::Sumo(_) => ("sumo".to_owned(), None),
            Driver::Planner(p, c, _) => (p.name().to_owned(), Some(*c)),
        };
        ClosedRun {
            scene: scene.id.clone(),
            family: scene.family.clone(),
            regulation: scene.regulation.clone(),
            driver: name,
            planner,
            rule: rule.clone(),
            summary: Summary::of(&vehicles),
            vehicles,
            decisions: self.decisions,
            open_loop,
            counts,
            simulated_s: timing.simulated_s,
            wall_s: timing.wall_s,
        }
    }
}

/// How far the vehicle's front is from the end of its lane, where the junction begins,
/// m; `None` once it is on a junction's internal lane (SUMO's ids start with ':').
fn junction_entry(net: &sumo_net::Net, v: &sim_api::VehicleState) -> Option<f64> {
    let lane = v.lane.as_str();
    if lane.starts_with(':') {
        return None;
    }
    let length = net.lane(lane).map_or(f64::INFINITY, |l| l.length);
    Some((length - v.lane_pos).max(0.0))
}

/// Whether `other`'s frame is one the planner reads for the controlled vehicle's frame
/// `ego`: at a topological point, the frames at the same point; at a regulatory one (a
/// stop line, stage one, or a red light), the frames at any topological point (the
/// planner counts only those whose graph holds the ego's stream, see
/// `closed_loop::planner::p_passes_ahead`).
fn conflicts_with(other: &Frame, ego: &Frame) -> bool {
    match (ego.active.kind, other.active.kind) {
        (ActiveKind::Topological(p), ActiveKind::Topological(q)) => p == q,
        (ActiveKind::Regulatory(_), ActiveKind::Topological(_)) => true,
        _ => false,
    }
}
