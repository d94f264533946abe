//! Scenario specs: the TOML a user writes (`SpecFile`), checked into a `Spec`.
//!
//! ```toml
//! family = "roundabout"
//! regulations = ["yield", "stop"]   # default: every regulation of the family
//! count = 4                          # scenes per regulation
//! seed = 1
//! [geometry]
//! legs = [3, 5]                      # a range [lo, hi] or one fixed value
//! ```

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::GenError;
use crate::kinds::{Family, Regulation};

/// A closed interval to sample from; one number means a fixed value.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Range {
    Fixed(f64),
    Span([f64; 2]),
}

impl Range {
    pub fn bounds(self) -> (f64, f64) {
        match self {
            Range::Fixed(v) => (v, v),
            Range::Span([lo, hi]) => (lo, hi),
        }
    }

    /// Checks the range is finite, ordered and inside `[min, max]`.
    pub fn check(self, parameter: &str, min: f64, max: f64) -> Result<Self, GenError> {
        let (lo, hi) = self.bounds();
        if !(lo.is_finite() && hi.is_finite()) {
            return Err(GenError::parameter(
                parameter,
                "bounds must be finite numbers",
            ));
        }
        if lo > hi {
            return Err(GenError::parameter(
                parameter,
                format!("lower bound {lo} is above upper bound {hi}"),
            ));
        }
        if lo < min || hi > max {
            return Err(GenError::parameter(
                parameter,
                format!("[{lo}, {hi}] is outside the supported [{min}, {max}]"),
            ));
        }
        Ok(self)
    }
}

/// Geometry ranges; each family uses its own subset (others are rejected).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GeometryRanges {
    /// Roundabout legs (3–8).
    pub legs: Option<Range>,
    /// Roundabout radius per leg, m (radius = legs × this, at least 15 m).
    pub radius_per_leg: Option<Range>,
    /// Roundabout ring lanes (1–2).
    pub ring_lanes: Option<Range>,
    /// Leg angle jitter as a fraction of the even spacing (0–0.3).
    pub angle_jitter: Option<Range>,
    /// Length of every approach leg, m.
    pub leg_length: Option<Range>,
    /// T-intersection / cross: angle between the two roads, degrees (60–120).
    pub road_angle: Option<Range>,
    /// T-intersection / cross: lanes per direction on the major and minor road (1–2).
    pub major_lanes: Option<Range>,
    pub minor_lanes: Option<Range>,
    /// T-intersection / cross: 1 gives every approach an extra lane for its last 50 m
    /// (a turn bay), 0 none; [0, 1] draws per scene.
    pub turn_lanes: Option<Range>,
    /// Merge: main-road lanes (1–2), ramp angle (deg), ramp and acceleration-lane lengths (m).
    pub main_lanes: Option<Range>,
    pub ramp_angle: Option<Range>,
    pub ramp_length: Option<Range>,
    pub accel_length: Option<Range>,
    /// Speed limits, m/s.
    pub major_speed: Option<Range>,
    pub minor_speed: Option<Range>,
}

/// Demand ranges, in vehicles per hour and shares.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DemandRanges {
    /// Poisson rate per approach of the major road (or every roundabout entry).
    pub major_rate: Option<Range>,
    /// Poisson rate per minor approach (T/cross) or of the ramp (merge).
    pub minor_rate: Option<Range>,
    /// Share of turning vehicles per approach.
    pub turn_share: Option<Range>,
}

/// Driver parameter ranges: every vehicle gets its own vType sampled from these.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DriverRanges {
    pub sigma: Option<Range>,
    pub tau: Option<Range>,
    pub speed_factor: Option<Range>,
    pub impatience: Option<Range>,
    pub jm_timegap_minor: Option<Range>,
    pub jm_ignore_foe_prob: Option<Range>,
    pub lc_cooperative: Option<Range>,
    pub lc_assertive: Option<Range>,
    pub accel: Option<Range>,
    pub decel: Option<Range>,
}

/// The file as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct SpecFile {
    family: String,
    #[serde(default)]
    regulations: Vec<String>,
    #[serde(default)]
    count: Option<u32>,
    #[serde(default)]
    seed: Option<u64>,
    #[serde(default)]
    duration_s: Option<f64>,
    #[serde(default)]
    validate_s: Option<f64>,
    #[serde(default)]
    min_interactions: Option<u32>,
    #[serde(default)]
    max_attempts: Option<u32>,
    #[serde(default)]
    paired_regulations: Option<bool>,
    #[serde(default)]
    geometry: GeometryRanges,
    #[serde(default)]
    demand: DemandRanges,
    #[serde(default)]
    drivers: DriverRanges,
}

/// A checked spec: known family and regulations, ranges inside what the recipes support.
/// (Serialized as JSON it is what a `generate-scene` worker gets; read back, run
/// [`Spec::check`] again.)
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Spec {
    pub family: Family,
    pub regulations: Vec<Regulation>,
    /// Scenes per regulation.
    pub count: u32,
    pub seed: u64,
    /// Simulated seconds of demand written into the scene.
    pub duration_s: f64,
    /// Simulated seconds of the validation run that its collision, teleport, standstill
    /// and interaction checks judge (the run then goes on until the network empties).
    pub validate_s: f64,
    /// Fewest interactions at the conflict points that the validation run must see.
    pub min_interactions: u32,
    /// Draws per scene before it counts as failed (a draw that fails validation is redrawn).
    pub max_attempts: u32,
    /// Scene `i` of every regulation draws from one seed: the same layout and demand with
    /// the rule swapped, so regulations compare paired (a test set's default in suites).
    /// Off, each regulation draws its own scenes (more varied layouts for training).
    pub paired_regulations: bool,
    pub geometry: GeometryRanges,
    pub demand: DemandRanges,
    pub drivers: DriverRanges,
}

impl Spec {
    /// A spec with the family's default ranges.
    pub fn for_family(
        family: Family,
        regulations: Vec<Regulation>,
        seed: u64,
        count: u32,
    ) -> Result<Self, GenError> {
        let spec = Self {
            family,
            regulations: if regulations.is_empty() {
                family.regulations().to_vec()
            } else {
                regulations
            },
            count,
            seed,
            duration_s: 600.0,
            validate_s: 300.0,
            min_interactions: 10,
            max_attempts: 5,
            paired_regulations: false,
            geometry: GeometryRanges::default(),
            demand: DemandRanges::default(),
            drivers: DriverRanges::default(),
        };
        spec.check()?;
        Ok(spec)
    }

    /// Reads and checks a spec file. Syntax errors carry toml's line, column and field.
    pub fn load(path: &Path) -> Result<Self, GenError> {
        let text = std::fs::read_to_string(path).map_err(|e| GenError::io(path, e))?;
        Self::parse(&text, path)
    }

    pub fn parse(text: &str, origin: &Path) -> Result<Self, GenError> {
        let spec_err = |message: String| GenError::Spec {
            path: PathBuf::from(origin),
            message,
        };
        let file: SpecFile = toml::from_str(text).map_err(|e| spec_err(e.to_string()))?;
        let family: Family = file.family.parse().map_err(spec_err)?;
        let regulations = file
            .regulations
            .iter()
            .map(|r| family.regulation(r).map_err(spec_err))
            .collect::<Result<Vec<_>, _>>()?;
        let mut spec = Self::for_family(
            family,
            regulations,
            file.seed.unwrap_or(0),
            file.count.unwrap_or(1),
        )
        .map_err(|e| spec_err(locate(text, &e)))?;
        spec.duration_s = file.duration_s.unwrap_or(spec.duration_s);
        spec.validate_s = file.validate_s.unwrap_or(spec.validate_s);
        spec.min_interactions = file.min_interactions.unwrap_or(spec.min_interactions);
        spec.max_attempts = file.max_attempts.unwrap_or(spec.max_attempts);
        spec.paired_regulations = file.paired_regulations.unwrap_or(false);
        spec.geometry = file.geometry;
        spec.demand = file.demand;
        spec.drivers = file.drivers;
        spec.check()
            .and_then(|()| spec.dry_run())
            .map_err(|e| spec_err(locate(text, &e)))?;
        Ok(spec)
    }

    /// Samples every regulation once and draws a few vehicles, so that every range the
    /// generator will use is checked when the spec is read, not scenes later.
    pub fn dry_run(&self) -> Result<(), GenError> {
        for &regulation in &self.regulations {
            let mut sampler = crate::sample::Sampler::new(self.seed);
            let blueprint = crate::families::build(self, regulation, &mut sampler)?;
            crate::demand::routes_xml(&blueprint.approaches, &self.drivers, 60.0, &mut sampler)?;
        }
        Ok(())
    }

    /// Parameter checks that do not need sampling (sampling checks each range it uses).
    pub fn check(&self) -> Result<(), GenError> {
        if self.max_attempts == 0 {
            return Err(GenError::parameter("max_attempts", "must be at least 1"));
        }
        if self.count == 0 {
            return Err(GenError::parameter("count", "must be at least 1"));
        }
        if !(self.duration_s.is_finite() && (30.0..=86_400.0).contains(&self.duration_s)) {
            return Err(GenError::parameter(
                "duration_s",
                "must be within [30, 86400] s",
            ));
        }
        if !(self.validate_s.is_finite()
            && self.validate_s > 0.0
            && self.validate_s <= self.duration_s)
        {
            return Err(GenError::parameter(
                "validate_s",
                "must be positive and at most duration_s",
            ));
        }
        crate::families::check_applicable(self)
    }
}

/// Prefixes a parameter error with the line of the spec that sets it, when there is one.
fn locate(text: &str, error: &GenError) -> String {
    let GenError::Parameter { parameter, .. } = error else {
        return error.to_string();
    };
    let key = parameter.rsplit('.').next().unwrap_or(parameter);
    let line = text.lines().position(|l| {
        let l = l.trim_start();
        l.strip_prefix(key)
            .is_some_and(|rest| rest.trim_start().starts_with('='))
    });
    match line {
        Some(i) => format!("line {}: {error}", i + 1),
        None => error.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> String {
        Spec::parse(text, Path::new("spec.toml"))
            .map(|_| String::new())
            .unwrap_or_else(|e| e.to_string())
    }

    #[test]
    fn a_good_spec_parses() {
        assert_eq!(
            parse(
                "family = \"cross\"\nregulations = [\"stop\"]\n[geometry]\nroad_angle = [70, 80]\n"
            ),
            ""
        );
    }

    #[test]
    fn malformed_specs_name_file_line_and_field() {
        let cases = [
            (
                "family = \"roundabout\"\n[geometry]\nlegs = [3, \"x\"]\n",
                &["spec.toml", "line 3", "legs"][..],
            ),
            (
                "family = \"roundabout\"\n[geometry]\nlegz = [3, 5]\n",
                &["spec.toml", "line 3", "legz"][..],
            ),
            (
                "family = \"roundabout\"\n\n[geometry]\nlegs = [2, 9]\n",
                &["spec.toml", "line 4", "geometry.legs", "outside"][..],
            ),
            (
                "family = \"roundabout\"\n[drivers]\nsigma = [0.9, 0.1]\n",
                &["spec.toml", "line 3", "drivers.sigma"][..],
            ),
            (
                "family = \"boulevard\"\n",
                &["spec.toml", "unknown family"][..],
            ),
            (
                "family = \"merge\"\nregulations = [\"stop\"]\n",
                &["spec.toml", "regulation `stop`"][..],
            ),
            (
                "family = \"merge\"\n[geometry]\nlegs = 4\n",
                &["spec.toml", "line 3", "geometry.legs", "does not apply"][..],
            ),
            (
                "family = \"cross\"\ncount = 0\n",
                &["spec.toml", "line 2", "count"][..],
            ),
            ("family = [\n", &["spec.toml", "line"][..]),
        ];
        for (text, expected) in cases {
            let err = parse(text);
            for needle in expected {
                assert!(err.contains(needle), "`{err}` should contain `{needle}`");
            }
        }
    }
}
