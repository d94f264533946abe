//! The families and regulations a spec names, and what each family supports. Both the
//! spec reader and the family builders use them; neither owns them.

use std::str::FromStr;

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Family {
    Roundabout,
    TIntersection,
    Cross,
    Merge,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Regulation {
    Yield,
    Stop,
    AllwayStop,
    TrafficLight,
    RightBeforeLeft,
    AccelerationLane,
    Zipper,
}

impl Regulation {
    pub const ALL: [Regulation; 7] = [
        Regulation::Yield,
        Regulation::Stop,
        Regulation::AllwayStop,
        Regulation::TrafficLight,
        Regulation::RightBeforeLeft,
        Regulation::AccelerationLane,
        Regulation::Zipper,
    ];

    /// The netconvert node type of a junction under this regulation (notes §1.1: a yield
    /// sign is a `priority` node with a lower-priority minor road). Merges build their own
    /// junctions and do not use this.
    pub(crate) fn junction_type(self) -> &'static str {
        match self {
            Regulation::Yield | Regulation::AccelerationLane => "priority",
            Regulation::Stop => "priority_stop",
            Regulation::AllwayStop => "allway_stop",
            Regulation::TrafficLight => "traffic_light",
            Regulation::RightBeforeLeft => "right_before_left",
            Regulation::Zipper => "zipper",
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Regulation::Yield => "yield",
            Regulation::Stop => "stop",
            Regulation::AllwayStop => "allway-stop",
            Regulation::TrafficLight => "traffic-light",
            Regulation::RightBeforeLeft => "right-before-left",
            Regulation::AccelerationLane => "acceleration-lane",
            Regulation::Zipper => "zipper",
        }
    }
}

impl Family {
    pub const ALL: [Family; 4] = [
        Family::Roundabout,
        Family::TIntersection,
        Family::Cross,
        Family::Merge,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Family::Roundabout => "roundabout",
            Family::TIntersection => "t-intersection",
            Family::Cross => "cross",
            Family::Merge => "merge",
        }
    }

    /// The regulations this family supports (DESIGN.md, "Families and regulations").
    pub fn regulations(self) -> &'static [Regulation] {
        use Regulation::*;
        match self {
            Family::Roundabout => &[Yield, Stop, TrafficLight],
            Family::TIntersection | Family::Cross => {
                &[Yield, Stop, AllwayStop, TrafficLight, RightBeforeLeft]
            }
            Family::Merge => &[AccelerationLane, Zipper, Yield],
        }
    }

    /// Parses a regulation name and checks the family supports it.
    pub fn regulation(self, name: &str) -> Result<Regulation, String> {
        let supported = self.regulations();
        supported
            .iter()
            .copied()
            .find(|r| r.name() == name)
            .ok_or_else(|| {
                let names: Vec<&str> = supported.iter().map(|r| r.name()).collect();
                format!(
                    "regulation `{name}` is not one of {} for family {}: {}",
                    names.len(),
                    self.name(),
                    names.join(", ")
                )
            })
    }

    /// Geometry fields this family reads; any other one set in a spec is an error.
    pub(crate) fn geometry_fields(self) -> &'static [&'static str] {
        match self {
            Family::Roundabout => &[
                "legs",
                "radius_per_leg",
                "ring_lanes",
                "angle_jitter",
                "leg_length",
                "major_speed",
                "minor_speed",
            ],
            Family::TIntersection | Family::Cross => &[
                "road_angle",
                "major_lanes",
                "minor_lanes",
                "turn_lanes",
                "leg_length",
                "major_speed",
                "minor_speed",
            ],
            Family::Merge => &[
                "main_lanes",
                "ramp_angle",
                "ramp_length",
                "accel_length",
                "leg_length",
                "major_speed",
                "minor_speed",
            ],
        }
    }
}

impl FromStr for Family {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Family::ALL
            .into_iter()
            .find(|f| f.name() == s)
            .ok_or_else(|| {
                format!("unknown family `{s}` (one of: roundabout, t-intersection, cross, merge)")
            })
    }
}
