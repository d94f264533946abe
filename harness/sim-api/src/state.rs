//! The per-step dynamic state: vehicles and signals, read once per step.

use serde::{Deserialize, Serialize};

/// A SUMO vehicle id.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(transparent)]
pub struct VehicleId(String);

impl VehicleId {
    pub fn new(id: impl Into<String>) -> Self {
        Self(id.into())
    }
    pub fn as_str(&self) -> &str {
        &self.0
    }
}

impl std::fmt::Display for VehicleId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

/// A SUMO lane id (internal lanes start with ':').
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(transparent)]
pub struct LaneId(String);

impl LaneId {
    pub fn new(id: impl Into<String>) -> Self {
        Self(id.into())
    }
    pub fn as_str(&self) -> &str {
        &self.0
    }
    /// Internal lanes (inside a junction) have ids starting with ':'.
    pub fn is_internal(&self) -> bool {
        self.0.starts_with(':')
    }
}

impl std::fmt::Display for LaneId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

/// The next traffic signal ahead of a vehicle (libsumo `vehicle.getNextTLS`, first entry).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NextSignal {
    pub tls_id: String,
    pub link_index: i32,
    /// Distance from the front bumper to the stop line, m.
    pub distance: f64,
    /// The link's current state letter (`G`, `g`, `y`, `r`, `u`, `o`, `O`).
    pub state: char,
}

/// One vehicle after a step. Positions are SUMO's: the front bumper.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VehicleState {
    pub id: VehicleId,
    pub x: f64,
    pub y: f64,
    /// SUMO angle in degrees: 0 = north, clockwise.
    pub heading_deg: f64,
    pub speed: f64,
    pub accel: f64,
    pub lane: LaneId,
    /// Front-bumper position along the lane, in SUMO lane-length units.
    pub lane_pos: f64,
    /// Lateral offset from the lane centre, m (+ = left).
    pub lateral_offset: f64,
    /// Index of the current edge in the vehicle's route.
    pub route_index: i32,
    /// The next signal ahead, if the net has signals and one lies on the route.
    pub next_signal: Option<NextSignal>,
}

/// Static facts about a vehicle, read once when it departs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DepartedVehicle {
    pub id: VehicleId,
    pub type_id: String,
    pub length: f64,
    /// Edge ids of the route, in order.
    pub route: Vec<String>,
}

/// One conflict SUMO sees ahead of a vehicle (`vehicle.getJunctionFoes`): distances are
/// along each vehicle's route to the entry and exit of the conflict zone.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JunctionFoe {
    pub foe: VehicleId,
    pub ego_dist: f64,
    pub foe_dist: f64,
    pub ego_exit_dist: f64,
    pub foe_exit_dist: f64,
    /// The internal lanes on which the zone lies.
    pub ego_lane: LaneId,
    pub foe_lane: LaneId,
    pub ego_response: bool,
    pub foe_response: bool,
}

/// The state of one traffic-light program: one letter per link index.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct SignalState {
    pub tls_id: String,
    pub state: String,
}

/// Everything the harness reads after one step.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct StepSnapshot {
    /// Simulation time after the step, s.
    pub time: f64,
    /// Vehicles in the network, in SUMO's id-list order.
    pub vehicles: Vec<VehicleState>,
    /// Vehicles that entered the network in this step.
    pub departed: Vec<DepartedVehicle>,
    /// Vehicles that left the network in this step.
    pub arrived: Vec<VehicleId>,
    pub signals: Vec<SignalState>,
    /// Collisions SUMO detected in this step.
    pub collisions: u32,
    /// Vehicles that started a teleport in this step (should stay 0: teleports are disabled).
    pub teleports: u32,
}

/// FNV-1a over the bits of a snapshot sequence: equal runs give equal fingerprints.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Fingerprint(crate::Fnv1a);

impl Fingerprint {
    fn mix_bytes(&mut self, bytes: &[u8]) {
        self.0.write(bytes);
    }

    /// Mixes time, every vehicle's id, position and speed, and every signal state.
    pub fn mix(&mut self, snapshot: &StepSnapshot) {
        self.mix_bytes(&snapshot.time.to_bits().to_le_bytes());
        for v in &snapshot.vehicles {
            self.mix_bytes(v.id.as_str().as_bytes());
            for value in [v.x, v.y, v.speed] {
                self.mix_bytes(&value.to_bits().to_le_bytes());
            }
        }
        for s in &snapshot.signals {
            self.mix_bytes(s.state.as_bytes());
        }
    }

    pub fn value(self) -> u64 {
        self.0.finish()
    }
}

impl std::fmt::Display for Fingerprint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:016x}", self.0.finish())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn one_vehicle(x: f64) -> StepSnapshot {
        StepSnapshot {
            time: 0.1,
            vehicles: vec![VehicleState {
                id: VehicleId::new("a"),
                x,
                y: 0.0,
                heading_deg: 90.0,
                speed: 1.0,
                accel: 0.0,
                lane: LaneId::new("e_0"),
                lane_pos: 1.0,
                lateral_offset: 0.0,
                route_index: 0,
                next_signal: None,
            }],
            ..StepSnapshot::default()
        }
    }

    #[test]
    fn fingerprint_changes_with_position() {
        let (mut a, mut b) = (Fingerprint::default(), Fingerprint::default());
        a.mix(&one_vehicle(1.0));
        b.mix(&one_vehicle(1.0 + 1e-12));
        assert_ne!(a, b);
        let mut c = Fingerprint::default();
        c.mix(&one_vehicle(1.0));
        assert_eq!(a, c);
    }

    #[test]
    fn internal_lanes_are_recognised() {
        assert!(LaneId::new(":C_1_0").is_internal());
        assert!(!LaneId::new("SC_0").is_internal());
    }
}
