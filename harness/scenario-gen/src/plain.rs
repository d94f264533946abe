//! SUMO plain XML (nodes, edges, connections) as netconvert reads it.

use std::fmt::Write;

#[derive(Debug, Clone, PartialEq)]
pub struct PlainNode {
    pub id: String,
    pub x: f64,
    pub y: f64,
    /// netconvert node type (`priority`, `priority_stop`, `allway_stop`, `traffic_light`, ...).
    pub kind: &'static str,
}

#[derive(Debug, Clone, PartialEq)]
pub struct PlainEdge {
    pub id: String,
    pub from: String,
    pub to: String,
    pub priority: i32,
    pub lanes: u32,
    pub speed: f64,
    /// Optional geometry between (and including) the end nodes.
    pub shape: Vec<[f64; 2]>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct PlainConnection {
    pub from: String,
    pub to: String,
    pub from_lane: u32,
    pub to_lane: u32,
}

/// A network before netconvert.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PlainNet {
    pub nodes: Vec<PlainNode>,
    pub edges: Vec<PlainEdge>,
    pub connections: Vec<PlainConnection>,
    /// `<roundabout nodes=… edges=…>` elements.
    pub roundabouts: Vec<(Vec<String>, Vec<String>)>,
}

fn shape_attr(points: &[[f64; 2]]) -> String {
    points
        .iter()
        .map(|[x, y]| format!("{x:.2},{y:.2}"))
        .collect::<Vec<_>>()
        .join(" ")
}

impl PlainNet {
    pub fn nodes_xml(&self) -> String {
        let mut out = String::from("<nodes>\n");
        for n in &self.nodes {
            let _ = writeln!(
                out,
                "    <node id=\"{}\" x=\"{:.2}\" y=\"{:.2}\" type=\"{}\"/>",
                n.id, n.x, n.y, n.kind
            );
        }
        out.push_str("</nodes>\n");
        out
    }

    pub fn edges_xml(&self) -> String {
        let mut out = String::from("<edges>\n");
        for e in &self.edges {
            let _ = write!(
                out,
                "    <edge id=\"{}\" from=\"{}\" to=\"{}\" priority=\"{}\" numLanes=\"{}\" speed=\"{:.2}\"",
                e.id, e.from, e.to, e.priority, e.lanes, e.speed
            );
            if !e.shape.is_empty() {
                let _ = write!(out, " shape=\"{}\"", shape_attr(&e.shape));
            }
            out.push_str("/>\n");
        }
        for (nodes, edges) in &self.roundabouts {
            let _ = writeln!(
                out,
                "    <roundabout nodes=\"{}\" edges=\"{}\"/>",
                nodes.join(" "),
                edges.join(" ")
            );
        }
        out.push_str("</edges>\n");
        out
    }

    /// `None` when netconvert should guess every connection.
    pub fn connections_xml(&self) -> Option<String> {
        if self.connections.is_empty() {
            return None;
        }
        let mut out = String::from("<connections>\n");
        for c in &self.connections {
            let _ = writeln!(
                out,
                "    <connection from=\"{}\" to=\"{}\" fromLane=\"{}\" toLane=\"{}\"/>",
                c.from, c.to, c.from_lane, c.to_lane
            );
        }
        out.push_str("</connections>\n");
        Some(out)
    }
}
