//! The parsed network: plain data with lookups by id.

use std::collections::{BTreeMap, HashMap};

use serde::Serialize;

/// A point in SUMO's network coordinates (m).
pub type Point2 = [f64; 2];

/// What an `<edge>` is for (`function` attribute).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EdgeFunction {
    Normal,
    Internal,
    Connector,
    Crossing,
    WalkingArea,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Lane {
    pub id: String,
    pub index: usize,
    /// Speed limit, m/s.
    pub speed: f64,
    /// SUMO's lane length, which may differ from the shape's geometric length:
    /// SUMO places a vehicle at shape(pos · geom_len / length) (notes §2.1).
    pub length: f64,
    pub width: f64,
    pub shape: Vec<Point2>,
    /// `acceleration="1"`: an acceleration lane (merge by lane change).
    pub acceleration: bool,
    pub allow: Option<String>,
    pub disallow: Option<String>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Edge {
    pub id: String,
    pub function: EdgeFunction,
    pub from: Option<String>,
    pub to: Option<String>,
    pub priority: Option<i32>,
    pub lanes: Vec<Lane>,
}

/// One row of a junction's request table. Bit strings in the file are reversed; here
/// `response[j]` means "this link must yield to link j" and `foes[j]` "this link conflicts
/// with link j" (which includes merging onto the same lane).
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Request {
    pub index: usize,
    pub response: Vec<bool>,
    pub foes: Vec<bool>,
    /// `cont="1"`: the link may wait inside the junction (split left turn).
    pub cont: bool,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Junction {
    pub id: String,
    /// The node type as written (`priority`, `priority_stop`, `allway_stop`,
    /// `traffic_light`, `right_before_left`, `zipper`, `internal`, `dead_end`, ...).
    pub kind: String,
    pub x: f64,
    pub y: f64,
    pub inc_lanes: Vec<String>,
    pub int_lanes: Vec<String>,
    pub shape: Vec<Point2>,
    pub requests: Vec<Request>,
}

impl Junction {
    pub fn is_internal(&self) -> bool {
        self.kind == "internal"
    }
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Connection {
    pub from: String,
    pub to: String,
    pub from_lane: usize,
    pub to_lane: usize,
    /// The internal lane this connection drives through, if any.
    pub via: Option<String>,
    /// Controlling traffic light and its index into the phase state string.
    pub tl: Option<String>,
    pub link_index: Option<usize>,
    /// `s`, `l`, `r`, `t`, `L`, `R`, `invalid`.
    pub dir: String,
    /// Static link state: `M`, `m`, `=`, `s`, `w`, `Z`, `O`, `o`, ...
    pub state: String,
}

impl Connection {
    pub fn from_lane_id(&self) -> String {
        format!("{}_{}", self.from, self.from_lane)
    }
    pub fn to_lane_id(&self) -> String {
        format!("{}_{}", self.to, self.to_lane)
    }
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Phase {
    pub duration: f64,
    pub state: String,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TlLogic {
    pub id: String,
    pub kind: String,
    pub program_id: String,
    pub offset: f64,
    pub phases: Vec<Phase>,
}

#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Roundabout {
    pub nodes: Vec<String>,
    pub edges: Vec<String>,
}

#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Location {
    pub net_offset: Point2,
    pub conv_boundary: [f64; 4],
}

/// A parsed network. Fields are public data; lookups go through the methods.
#[derive(Debug, Clone, Default)]
pub struct Net {
    pub location: Location,
    pub edges: Vec<Edge>,
    pub junctions: Vec<Junction>,
    pub connections: Vec<Connection>,
    pub tl_logics: Vec<TlLogic>,
    pub roundabouts: Vec<Roundabout>,
    /// Elements this parser does not model, with their counts (nothing is dropped silently).
    pub ignored_elements: BTreeMap<String, usize>,
    pub(crate) edge_index: HashMap<String, usize>,
    pub(crate) lane_index: HashMap<String, (usize, usize)>,
    pub(crate) junction_index: HashMap<String, usize>,
    /// Outgoing connections per from-lane id, in file order.
    pub(crate) outgoing: HashMap<String, Vec<usize>>,
}

impl Net {
    pub fn edge(&self, id: &str) -> Option<&Edge> {
        self.edge_index.get(id).map(|&i| &self.edges[i])
    }

    pub fn lane(&self, id: &str) -> Option<&Lane> {
        self.lane_index
            .get(id)
            .map(|&(e, l)| &self.edges[e].lanes[l])
    }

    /// The edge a lane belongs to.
    pub fn lane_edge(&self, lane_id: &str) -> Option<&Edge> {
        self.lane_index.get(lane_id).map(|&(e, _)| &self.edges[e])
    }

    pub fn junction(&self, id: &str) -> Option<&Junction> {
        self.junction_index.get(id).map(|&i| &self.junctions[i])
    }

    /// Connections leaving a lane (normal or internal), in file order.
    pub fn outgoing(&self, lane_id: &str) -> impl Iterator<Item = &Connection> {
        self.outgoing
            .get(lane_id)
            .into_iter()
            .flatten()
            .map(|&i| &self.connections[i])
    }

    /// The junction's links in request (link index) order: walk `incLanes` in order and,
    /// for each lane, its outgoing connections in file order, skipping pedestrian
    /// walking-area links as sumolib's `Node.getLinkIndex` does (notes §2.1).
    pub fn junction_links(&self, junction: &Junction) -> Vec<&Connection> {
        let function = |edge: &str| self.edge(edge).map(|e| e.function);
        junction
            .inc_lanes
            .iter()
            .flat_map(|lane| self.outgoing(lane))
            .filter(|c| {
                let from = function(&c.from);
                let to = function(&c.to);
                let from_walking = from == Some(EdgeFunction::WalkingArea);
                let to_walking = to == Some(EdgeFunction::WalkingArea);
                // A pedestrian crossing is a link (walking area → crossing); the walking
                // areas' other connections are not.
                !(to_walking || (from_walking && to != Some(EdgeFunction::Crossing)))
            })
            .collect()
    }

    /// The internal lanes a connection drives through, in order (`via` chain), followed
    /// by nothing else: `[via1, via2, ...]`.
    pub fn via_chain(&self, connection: &Connection) -> Vec<String> {
        let mut chain = Vec::new();
        let mut next = connection.via.clone();
        // A via chain is short (≤ 3 in practice); the bound guards against a cyclic file.
        while let Some(lane) = next.take() {
            if chain.len() > 16 || chain.contains(&lane) {
                break;
            }
            next = self
                .outgoing(&lane)
                .find(|c| c.to == connection.to && c.to_lane == connection.to_lane)
                .and_then(|c| c.via.clone());
            chain.push(lane);
        }
        chain
    }
}
