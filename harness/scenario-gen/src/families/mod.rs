//! The families and their regulations; each family module turns sampled parameters into a
//! [`Blueprint`]: plain XML, demand, and what validation must find.

use serde::Serialize;

use crate::GenError;
use crate::plain::PlainNet;
use crate::sample::Sampler;
use crate::spec::{Range, Spec};
use crate::validate::StaticCheck;

mod intersection;
mod merge;
mod roundabout;

pub use crate::kinds::{Family, Regulation};

/// Rejects geometry fields the family would silently ignore.
pub(crate) fn check_applicable(spec: &Spec) -> Result<(), GenError> {
    let g = &spec.geometry;
    let set: [(&str, Option<Range>); 15] = [
        ("legs", g.legs),
        ("radius_per_leg", g.radius_per_leg),
        ("ring_lanes", g.ring_lanes),
        ("angle_jitter", g.angle_jitter),
        ("leg_length", g.leg_length),
        ("road_angle", g.road_angle),
        ("major_lanes", g.major_lanes),
        ("minor_lanes", g.minor_lanes),
        ("turn_lanes", g.turn_lanes),
        ("main_lanes", g.main_lanes),
        ("ramp_angle", g.ramp_angle),
        ("ramp_length", g.ramp_length),
        ("accel_length", g.accel_length),
        ("major_speed", g.major_speed),
        ("minor_speed", g.minor_speed),
    ];
    let allowed = spec.family.geometry_fields();
    for (name, value) in set {
        if value.is_some() && !allowed.contains(&name) {
            return Err(GenError::parameter(
                &format!("geometry.{name}"),
                format!("does not apply to family {}", spec.family.name()),
            ));
        }
    }
    Ok(())
}

/// One stream of arrivals: a Poisson rate and the routes it splits into.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Approach {
    pub name: String,
    pub rate_vph: f64,
    /// (edge ids, share); shares sum to 1.
    pub routes: Vec<(Vec<String>, f64)>,
}

/// Everything the generator needs to write and validate one scene.
#[derive(Debug, Clone)]
pub struct Blueprint {
    pub plain: PlainNet,
    /// Extra netconvert options (signal timing, ...).
    pub netconvert_args: Vec<String>,
    pub approaches: Vec<Approach>,
    /// What the built net must contain (topology and link states).
    pub checks: Vec<StaticCheck>,
    /// Junctions whose entries count as interactions in the validation run.
    pub conflict_junctions: Vec<String>,
    /// Edges on which a lane change counts as an interaction (acceleration lanes).
    pub lane_change_edges: Vec<String>,
    /// Total entering demand the layout carries without queues growing, veh/h.
    pub capacity_vph: f64,
}

/// Samples the family's parameters and builds its blueprint.
pub fn build(
    spec: &Spec,
    regulation: Regulation,
    sampler: &mut Sampler,
) -> Result<Blueprint, GenError> {
    if !spec.family.regulations().contains(&regulation) {
        return Err(GenError::parameter(
            "regulation",
            format!(
                "{} is not a regulation of {}",
                regulation.name(),
                spec.family.name()
            ),
        ));
    }
    let mut blueprint = match spec.family {
        Family::Roundabout => roundabout::build(spec, regulation, sampler)?,
        Family::TIntersection => intersection::build(spec, regulation, sampler, 3)?,
        Family::Cross => intersection::build(spec, regulation, sampler, 4)?,
        Family::Merge => merge::build(spec, regulation, sampler)?,
    };
    keep_below_capacity(&mut blueprint, sampler);
    Ok(blueprint)
}

/// Scales every approach down by one factor when the sampled total exceeds the layout's
/// capacity, so queues cannot grow without bound ("kept below capacity by construction").
fn keep_below_capacity(blueprint: &mut Blueprint, sampler: &mut Sampler) {
    let total: f64 = blueprint.approaches.iter().map(|a| a.rate_vph).sum();
    let factor = if total > blueprint.capacity_vph {
        blueprint.capacity_vph / total
    } else {
        1.0
    };
    for a in &mut blueprint.approaches {
        a.rate_vph *= factor;
    }
    sampler.record("demand.capacity_vph", blueprint.capacity_vph);
    sampler.record("demand.scale_to_capacity", factor);
    sampler.record("demand.total_vph", total * factor);
}

/// Draws route shares: `straight` gets 1 − turn_share, the others split the rest at random.
pub(crate) fn shares(
    sampler: &mut Sampler,
    turn_share: f64,
    count: usize,
    straight: Option<usize>,
) -> Vec<f64> {
    if count == 1 {
        return vec![1.0];
    }
    let weights: Vec<f64> = (0..count).map(|_| 0.5 + sampler.unit()).collect();
    match straight {
        Some(s) => {
            let others: f64 = weights
                .iter()
                .enumerate()
                .filter(|(i, _)| *i != s)
                .map(|(_, w)| w)
                .sum();
            weights
                .iter()
                .enumerate()
                .map(|(i, w)| {
                    if i == s {
                        1.0 - turn_share
                    } else {
                        turn_share * w / others
                    }
                })
                .collect()
        }
        None => {
            let total: f64 = weights.iter().sum();
            weights.iter().map(|w| w / total).collect()
        }
    }
}

/// A straight polyline point at `angle` (radians) and `distance` from `origin`.
pub(crate) fn polar(origin: [f64; 2], angle: f64, distance: f64) -> [f64; 2] {
    [
        origin[0] + distance * angle.cos(),
        origin[1] + distance * angle.sin(),
    ]
}
