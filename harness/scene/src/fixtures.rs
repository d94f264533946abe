//! Hand-built one-junction networks for tests with known answers (here and downstream).
//!
//! ```text
//! let mut b = NetBuilder::new("priority");
//! b.edge("in_a", &[vec![point(-100.0, 0.0), point(-5.0, 0.0)]], 13.89);
//! b.edge("out_a", &[vec![point(5.0, 0.0), point(100.0, 0.0)]], 13.89);
//! let a = b.link(("in_a", 0), ("out_a", 0), vec![point(-5.0, 0.0), point(5.0, 0.0)], "M");
//! let net = b.build();
//! ```

use std::fmt::Write;
use std::path::Path;

use sumo_net::Net;

use crate::math::Point;

#[derive(Debug)]
struct FixtureLane {
    shape: Vec<Point>,
    speed: f64,
}

#[derive(Debug)]
struct FixtureLink {
    from: (String, usize),
    to: (String, usize),
    via: Vec<Point>,
    state: String,
    tl: Option<(String, usize)>,
    /// SUMO length of the internal lane per geometric metre.
    via_scale: f64,
}

/// Builds a network with one junction `J`: edges, links through `J` (each with one
/// internal lane `:J_<k>_0`), their conflicts, and optional signal control.
#[derive(Debug)]
pub struct NetBuilder {
    kind: String,
    edges: Vec<(String, Vec<FixtureLane>)>,
    links: Vec<FixtureLink>,
    /// (a, b, who yields: Some(a) / Some(b) / None)
    conflicts: Vec<(usize, usize, Option<usize>)>,
    tl_phases: Vec<String>,
}

fn shape(points: &[Point]) -> String {
    points
        .iter()
        .map(|p| format!("{:.4},{:.4}", p.x, p.y))
        .collect::<Vec<_>>()
        .join(" ")
}

fn length(points: &[Point]) -> f64 {
    points.windows(2).map(|w| (w[1] - w[0]).norm()).sum()
}

impl NetBuilder {
    pub fn new(junction_type: &str) -> Self {
        Self {
            kind: junction_type.to_owned(),
            edges: Vec::new(),
            links: Vec::new(),
            conflicts: Vec::new(),
            tl_phases: Vec::new(),
        }
    }

    /// An edge whose lanes (index 0 = rightmost) have these shapes.
    pub fn edge(&mut self, id: &str, lanes: &[Vec<Point>], speed: f64) -> &mut Self {
        let lanes = lanes
            .iter()
            .map(|s| FixtureLane {
                shape: s.clone(),
                speed,
            })
            .collect();
        self.edges.push((id.to_owned(), lanes));
        self
    }

    /// A link from `(edge, lane)` to `(edge, lane)` through an internal lane; returns a
    /// handle (its position in the order links were added).
    pub fn link(
        &mut self,
        from: (&str, usize),
        to: (&str, usize),
        via: Vec<Point>,
        state: &str,
    ) -> usize {
        self.links.push(FixtureLink {
            from: (from.0.to_owned(), from.1),
            to: (to.0.to_owned(), to.1),
            via,
            state: state.to_owned(),
            tl: None,
            via_scale: 1.0,
        });
        self.links.len() - 1
    }

    /// Makes link `handle`'s internal lane `scale` times longer in SUMO units than drawn.
    pub fn via_scale(&mut self, handle: usize, scale: f64) -> &mut Self {
        self.links[handle].via_scale = scale;
        self
    }

    /// Links `a` and `b` conflict; `yields` names the one that must yield (or none).
    pub fn conflict(&mut self, a: usize, b: usize, yields: Option<usize>) -> &mut Self {
        self.conflicts.push((a, b, yields));
        self
    }

    /// Puts link `handle` under signal `J` at `index` of a static program with `phases`.
    pub fn signal(&mut self, handle: usize, index: usize, phases: &[&str]) -> &mut Self {
        self.links[handle].tl = Some(("J".to_owned(), index));
        self.tl_phases = phases.iter().map(|p| (*p).to_owned()).collect();
        self
    }

    /// The request order of the links (sumolib's rule: incLanes in order, then each lane's
    /// connections in file order); `order[handle]` is the link index.
    fn order(&self) -> (Vec<String>, Vec<usize>) {
        let mut inc: Vec<String> = Vec::new();
        for (edge, lanes) in &self.edges {
            for (i, _) in lanes.iter().enumerate() {
                let id = format!("{edge}_{i}");
                if self
                    .links
                    .iter()
                    .any(|l| format!("{}_{}", l.from.0, l.from.1) == id)
                {
                    inc.push(id);
                }
            }
        }
        let mut order = vec![0; self.links.len()];
        let mut next = 0;
        for lane in &inc {
            for (h, l) in self.links.iter().enumerate() {
                if &format!("{}_{}", l.from.0, l.from.1) == lane {
                    order[h] = next;
                    next += 1;
                }
            }
        }
        (inc, order)
    }

    pub fn build(&self) -> Net {
        let (inc, order) = self.order();
        let n = self.links.len();
        let mut x = String::from("<net version=\"1.20\">\n");
        for (h, l) in self.links.iter().enumerate() {
            let k = order[h];
            let _ = writeln!(
                x,
                "<edge id=\":J_{k}\" function=\"internal\"><lane id=\":J_{k}_0\" index=\"0\" speed=\"10\" length=\"{:.4}\" shape=\"{}\"/></edge>",
                length(&l.via) * l.via_scale,
                shape(&l.via)
            );
        }
        for (id, lanes) in &self.edges {
            let _ = write!(x, "<edge id=\"{id}\" from=\"a\" to=\"b\" priority=\"1\">");
            for (i, lane) in lanes.iter().enumerate() {
                let _ = write!(
                    x,
                    "<lane id=\"{id}_{i}\" index=\"{i}\" speed=\"{}\" length=\"{:.4}\" shape=\"{}\"/>",
                    lane.speed,
                    length(&lane.shape),
                    shape(&lane.shape)
                );
            }
            x.push_str("</edge>\n");
        }
        if !self.tl_phases.is_empty() {
            x.push_str("<tlLogic id=\"J\" type=\"static\" programID=\"0\" offset=\"0\">");
            for p in &self.tl_phases {
                let _ = write!(x, "<phase duration=\"10\" state=\"{p}\"/>");
            }
            x.push_str("</tlLogic>\n");
        }
        let bits = |row: usize, yields_only: bool| -> String {
            (0..n)
                .rev()
                .map(|col| {
                    let hit = self.conflicts.iter().any(|&(a, b, y)| {
                        let (oa, ob) = (order[a], order[b]);
                        let pair = (oa == row && ob == col) || (ob == row && oa == col);
                        pair && (!yields_only || y.map(|h| order[h]) == Some(row))
                    });
                    if hit { '1' } else { '0' }
                })
                .collect()
        };
        let _ = writeln!(
            x,
            "<junction id=\"J\" type=\"{}\" x=\"0\" y=\"0\" incLanes=\"{}\" intLanes=\"\" shape=\"\">",
            self.kind,
            inc.join(" ")
        );
        for row in 0..n {
            let _ = writeln!(
                x,
                "<request index=\"{row}\" response=\"{}\" foes=\"{}\" cont=\"0\"/>",
                bits(row, true),
                bits(row, false)
            );
        }
        x.push_str("</junction>\n");
        let mut by_order: Vec<usize> = (0..n).collect();
        by_order.sort_by_key(|&h| order[h]);
        for h in by_order {
            let l = &self.links[h];
            let k = order[h];
            let tl =
                l.tl.as_ref()
                    .map(|(id, i)| format!(" tl=\"{id}\" linkIndex=\"{i}\""))
                    .unwrap_or_default();
            let _ = writeln!(
                x,
                "<connection from=\"{}\" to=\"{}\" fromLane=\"{}\" toLane=\"{}\" via=\":J_{k}_0\"{tl} dir=\"s\" state=\"{}\"/>",
                l.from.0, l.to.0, l.from.1, l.to.1, l.state
            );
            let _ = writeln!(
                x,
                "<connection from=\":J_{k}\" to=\"{}\" fromLane=\"0\" toLane=\"{}\" dir=\"s\" state=\"M\"/>",
                l.to.0, l.to.1
            );
        }
        x.push_str("</net>\n");
        Net::from_bytes(x.as_bytes(), Path::new("fixture.net.xml"))
            .unwrap_or_else(|e| panic!("fixture net does not parse: {e}\n{x}"))
    }
}
