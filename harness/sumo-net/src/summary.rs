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
