//! Hand-built vehicle traces with known answers, for tests here and downstream: movers
//! driven along fixed lane sequences with SUMO's Euler update, as snapshots.

use scene::fixtures::NetBuilder;
use scene::math::{Point, point};
use scene::{Map, MapConfig};
use sim_api::{DepartedVehicle, LaneId, SignalState, StepSnapshot, VehicleId, VehicleState};

pub const DT: f64 = sim_api::STEP_LENGTH;

/// A straight two-point lane shape.
pub fn line(a: (f64, f64), b: (f64, f64)) -> Vec<Point> {
    vec![point(a.0, a.1), point(b.0, b.1)]
}

/// A vehicle driven along a fixed lane sequence with a speed law v(t, s).
pub struct Mover {
    pub id: &'static str,
    pub route: Vec<&'static str>,
    /// (lane id, length) in driving order.
    pub lanes: Vec<(&'static str, f64)>,
    pub depart: f64,
    pub s0: f64,
    pub speed: Box<dyn Fn(f64, f64) -> f64>,
    /// After this time, this lane id is replaced by the other (a lane change).
    pub switch: Option<(f64, &'static str, &'static str)>,
    /// The vehicle leaves the network at this time.
    pub leave: Option<f64>,
}

impl std::fmt::Debug for Mover {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Mover")
            .field("id", &self.id)
            .field("lanes", &self.lanes)
            .finish_non_exhaustive()
    }
}

impl Mover {
    pub fn new(
        id: &'static str,
        route: Vec<&'static str>,
        lanes: Vec<(&'static str, f64)>,
        s0: f64,
        speed: f64,
    ) -> Self {
        Self {
            id,
            route,
            lanes,
            depart: 0.0,
            s0,
            speed: Box::new(move |_, _| speed),
            switch: None,
            leave: None,
        }
    }
}

/// Simulates the movers with SUMO's Euler update (s += v·dt) and returns the snapshots.
/// Like SUMO, a vehicle appears at its start position in its departure step (t = 0.1 s for
/// `depart = 0`) and moves from the next step on, so it is at s0 + v·(t − 0.1).
pub fn trace(
    movers: &[Mover],
    duration: f64,
    signal: Option<&dyn Fn(f64) -> String>,
) -> Vec<StepSnapshot> {
    let mut s: Vec<f64> = movers.iter().map(|m| m.s0).collect();
    let mut alive = vec![false; movers.len()];
    let mut done = vec![false; movers.len()];
    let mut out = Vec::new();
    let steps = (duration / DT).round() as usize;
    for k in 1..=steps {
        let t = k as f64 * DT;
        let mut snap = StepSnapshot {
            time: t,
            ..StepSnapshot::default()
        };
        for (i, m) in movers.iter().enumerate() {
            if done[i] || t + 1e-9 < m.depart {
                continue;
            }
            if !alive[i] {
                alive[i] = true;
                snap.departed.push(DepartedVehicle {
                    id: VehicleId::new(m.id),
                    type_id: "car".into(),
                    length: 5.0,
                    route: m.route.iter().map(|e| (*e).to_owned()).collect(),
                });
            } else {
                let v = (m.speed)(t, s[i]);
                s[i] += v * DT;
            }
            let total: f64 = m.lanes.iter().map(|l| l.1).sum();
            if s[i] >= total || m.leave.is_some_and(|l| t >= l) {
                done[i] = true;
                snap.arrived.push(VehicleId::new(m.id));
                continue;
            }
            let (mut lane, mut pos, mut acc) = (m.lanes[0].0, s[i], 0.0);
            for &(id, len) in &m.lanes {
                if s[i] < acc + len {
                    lane = id;
                    pos = s[i] - acc;
                    break;
                }
                acc += len;
            }
            if let Some((at, from, to)) = m.switch
                && t >= at
                && lane == from
            {
                lane = to;
            }
            // The route index names the current edge; on an internal lane, the edge before it.
            // (A lane switched to is not in the mover's list: its own edge then.)
            let lane_k = m.lanes.iter().position(|l| l.0 == lane).unwrap_or(0);
            let normal = if lane.starts_with(':') {
                m.lanes[..=lane_k]
                    .iter()
                    .rev()
                    .find(|l| !l.0.starts_with(':'))
                    .map_or(lane, |l| l.0)
            } else {
                lane
            };
            let edge = normal.rsplit_once('_').map_or(normal, |(e, _)| e);
            let route_index = m.route.iter().position(|e| *e == edge).unwrap_or(0);
            snap.vehicles.push(VehicleState {
                id: VehicleId::new(m.id),
                x: 0.0,
                y: 0.0,
                heading_deg: 90.0,
                speed: (m.speed)(t, s[i]),
                accel: 0.0,
                lane: LaneId::new(lane),
                lane_pos: pos,
                lateral_offset: 0.0,
                route_index: i32::try_from(route_index).unwrap_or(0),
                next_signal: None,
            });
        }
        if let Some(f) = signal {
            snap.signals.push(SignalState {
                tls_id: "J".into(),
                state: f(t),
            });
        }
        out.push(snap);
    }
    out
}

/// West→east (major, `M`) crossing south→north (minor, `m`) at (1.6, −1.6); approach
/// lanes are 95 m long, so the crossing lies 101.6 m along WE and 98.4 m along SN.
pub fn crossing_map() -> Map {
    let mut b = NetBuilder::new("priority");
    b.edge("in_we", &[line((-100.0, -1.6), (-5.0, -1.6))], 13.89)
        .edge("out_we", &[line((5.0, -1.6), (100.0, -1.6))], 13.89)
        .edge("in_sn", &[line((1.6, -100.0), (1.6, -5.0))], 13.89)
        .edge("out_sn", &[line((1.6, 5.0), (1.6, 100.0))], 13.89);
    let we = b.link(
        ("in_we", 0),
        ("out_we", 0),
        line((-5.0, -1.6), (5.0, -1.6)),
        "M",
    );
    let sn = b.link(
        ("in_sn", 0),
        ("out_sn", 0),
        line((1.6, -5.0), (1.6, 5.0)),
        "M",
    );
    b.conflict(we, sn, Some(sn));
    Map::build(&b.build(), MapConfig::default())
}
