//! The counts `diabench net` prints (conventions in DESIGN.md's command table).

use serde::Serialize;

use crate::model::{EdgeFunction, Net};

/// Counts of a network, as the command-line contract defines them.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct NetSummary {
    /// Edges whose function is not `internal`.
    pub edges: usize,
    /// Lanes of those edges.
    pub lanes: usize,
    /// Junctions whose type is not `internal`.
    pub junctions: usize,
    /// Connections whose from-edge is not internal.
    pub connections: usize,
    /// `<tlLogic>` programs.
    pub traffic_lights: usize,
    pub roundabouts: usize,
    /// Element names that were read but not modelled, with counts.
    pub ignored_elements: std::collections::BTreeMap<String, usize>,
}

impl Net {
    pub fn summary(&self) -> NetSummary {
        let non_internal = self
            .edges
            .iter()
            .filter(|e| e.function != EdgeFunction::Internal);
        let internal_edge = |id: &str| {
            self.edge(id)
                .is_some_and(|e| e.function == EdgeFunction::Internal)
        };
        NetSummary {
            edges: non_internal.clone().count(),
            lanes: non_internal.map(|e| e.lanes.len()).sum(),
            junctions: self.junctions.iter().filter(|j| !j.is_internal()).count(),
            connections: self
                .connections
                .iter()
                .filter(|c| !internal_edge(&c.from))
                .count(),
            traffic_lights: self.tl_logics.len(),
            roundabouts: self.roundabouts.len(),
            ignored_elements: self.ignored_elements.clone(),
        }
    }
}

/// The harness's name for a SUMO junction type, as regulations are named in reports.
fn regulation_name(kind: &str) -> &str {
    match kind {
        "traffic_light" | "traffic_light_right_on_red" | "traffic_light_unregulated" => {
            "traffic-light"
        }
        "priority_stop" => "stop",
        "allway_stop" => "allway-stop",
        "right_before_left" => "right-before-left",
        "left_before_right" => "left-before-right",
        other => other,
    }
}

impl Net {
    /// How a network's intersections are regulated, read from their junction types: the
    /// distinct types of junctions where two or more normal edges come in, in report
    /// names, sorted and joined with `+` (e.g. `priority+traffic-light`); `unregulated`
    /// when no junction joins two edges. External test sets are reported under it.
    pub fn regulation_label(&self) -> String {
        let mut kinds = std::collections::BTreeSet::new();
        for junction in self.junctions.iter().filter(|j| !j.is_internal()) {
            let incoming: std::collections::BTreeSet<usize> = junction
                .inc_lanes
                .iter()
                .filter(|lane| !lane.starts_with(':'))
                .filter_map(|lane| self.lane_index.get(lane.as_str()).map(|&(e, _)| e))
                .collect();
            if incoming.len() >= 2 {
                kinds.insert(regulation_name(&junction.kind).to_owned());
            }
        }
        if kinds.is_empty() {
            "unregulated".into()
        } else {
            kinds.into_iter().collect::<Vec<_>>().join("+")
        }
    }

    /// The longest cycle of the net's signal programs (the sum of a program's phase
    /// durations), s; 0 without signals. A vehicle waits at most about this long for its
    /// green, so a standstill detector must wait at least as long.
    pub fn longest_signal_cycle_s(&self) -> f64 {
        self.tl_logics
            .iter()
            .map(|t| t.phases.iter().map(|p| p.duration).sum::<f64>())
            .fold(0.0, f64::max)
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use crate::model::Net;

    fn net(junctions: &str) -> Net {
        let xml = format!(
            r#"<net version="1.20">
<location netOffset="0.00,0.00" convBoundary="0,0,200,200" origBoundary="0,0,200,200" projParameter="!"/>
<edge id="a" from="A" to="J" priority="1"><lane id="a_0" index="0" speed="13.9" length="100" shape="0,100 100,100"/></edge>
<edge id="b" from="B" to="J" priority="1"><lane id="b_0" index="0" speed="13.9" length="100" shape="100,0 100,100"/></edge>
<edge id="c" from="J" to="K" priority="1"><lane id="c_0" index="0" speed="13.9" length="100" shape="100,100 200,100"/></edge>
<edge id="d" from="K" to="L" priority="1"><lane id="d_0" index="0" speed="13.9" length="100" shape="200,100 200,200"/></edge>
{junctions}
</net>"#
        );
        Net::from_bytes(xml.as_bytes(), Path::new("t.net.xml")).expect("parses")
    }

    #[test]
    fn the_regulation_is_the_types_of_junctions_where_edges_meet() {
        let two = net(
            r#"<junction id="J" type="traffic_light" x="100" y="100" incLanes="a_0 b_0" intLanes="" shape=""/>
<junction id="K" type="priority" x="200" y="100" incLanes="c_0" intLanes="" shape=""/>"#,
        );
        // K joins one edge: a bend, not an intersection.
        assert_eq!(two.regulation_label(), "traffic-light");
        let stop = net(
            r#"<junction id="J" type="priority_stop" x="100" y="100" incLanes="a_0 b_0" intLanes="" shape=""/>"#,
        );
        assert_eq!(stop.regulation_label(), "stop");
        assert_eq!(net("").regulation_label(), "unregulated");
    }

    #[test]
    fn the_longest_cycle_is_the_largest_sum_of_a_programs_phases() {
        let signals = net(r#"<tlLogic id="J" type="static" programID="0" offset="0">
    <phase duration="31" state="Gr"/><phase duration="3" state="yr"/><phase duration="31" state="rG"/>
</tlLogic>
<tlLogic id="K" type="static" programID="0" offset="0"><phase duration="90" state="G"/></tlLogic>"#);
        assert_eq!(signals.longest_signal_cycle_s(), 90.0);
        assert_eq!(net("").longest_signal_cycle_s(), 0.0);
    }
}
